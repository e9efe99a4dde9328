//! How well do nail poses determine the hand's axes? The predicted standard deviations of
//! every axis (`quality::identifiability_with`, the pose noise given, shared first-pose noise
//! included) at the truth of random generic subjects, for several numbers of frames and
//! ranges of motion. The σ scale linearly with the pose noise, so the pose noise that would
//! bring the worst axis to a target follows: this sizes an experiment (which frames, noise
//! and views would reach, say, 1° and 1 mm on every axis).
//!
//! `cargo run --release -p handsynth-synth --example uncertainty_study -- [SUBJECTS]
//! [NOISE_MM] [NOISE_DEG]` (defaults 5, 0.5, 0.5: about the demo's tracked pose noise).
//!
//! Linear theory: it says what the data cannot give (a σ of 10° means no fit is better than
//! that, whatever the solver), not that a fit reaches its σ (beyond the linear regime the
//! errors are larger: see BENCHMARKS.md, "Synthesis: pose noise").
#![allow(clippy::unwrap_used)] // examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::nominal_hand;
use handsynth_synth::init::state_from_model;
use handsynth_synth::quality::identifiability_with;
use handsynth_synth::Problem;
use rand::{Rng, SeedableRng};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let st_mm: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let sr_deg: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let ell = st_mm / sr_deg.to_radians();
    println!(
        "pose noise {st_mm} mm / {sr_deg} deg per component (ℓ = {ell:.1} mm/rad), {n} subjects; \
         per setting: median over subjects of the worst and of the median axis σ"
    );
    println!("| frames | range of motion | worst direction σ | median direction σ | worst position σ | median position σ | pose noise for 1° and 1 mm on every axis |");
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for m in [50usize, 100, 200, 500, 1000] {
        for frac in [0.3, 0.6, 1.0] {
            let mut rows = Vec::new();
            for s in 0..n {
                let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7000 + s);
                let q: Vec<Vec<f64>> = (0..m)
                    .map(|_| {
                        subj.joints()
                            .map(|j| {
                                let mid = 0.5 * (j.lower + j.upper);
                                let half = 0.5 * frac * (j.upper - j.lower);
                                mid + half * rng.random_range(-1.0..=1.0)
                            })
                            .collect()
                    })
                    .collect();
                let task = support::task(&subj, &q);
                let problem = Problem::new(&nominal_hand(), &task, ell).unwrap();
                let truth = state_from_model(&subj, &DualQuat::identity(), &q);
                let id = identifiability_with(&problem, &truth, 1e-12, Some(st_mm));
                let dir: Vec<f64> = id
                    .std_devs
                    .iter()
                    .map(|s| s.direction.unwrap_or(f64::INFINITY))
                    .collect();
                let pos: Vec<f64> = id
                    .std_devs
                    .iter()
                    .map(|s| s.position.unwrap_or(f64::INFINITY))
                    .collect();
                rows.push((worst(&dir), median(&dir), worst(&pos), median(&pos)));
            }
            let col = |f: fn(&(f64, f64, f64, f64)) -> f64| {
                median(&rows.iter().map(f).collect::<Vec<_>>())
            };
            let (wd, md, wp, mp) = (col(|r| r.0), col(|r| r.1), col(|r| r.2), col(|r| r.3));
            // σ ∝ pose noise: the noise at which the worst axis has σ = 1° and 1 mm.
            let scale = (1f64.to_radians() / wd).min(1.0 / wp);
            println!(
                "| {m} | {:.0} % | {:.2}° | {:.3}° | {:.2} mm | {:.3} mm | {:.4} mm / {:.4}° |",
                100.0 * frac,
                wd.to_degrees(),
                md.to_degrees(),
                wp,
                mp,
                st_mm * scale,
                sr_deg * scale
            );
        }
    }
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

fn median(v: &[f64]) -> f64 {
    let mut w = v.to_vec();
    w.sort_by(f64::total_cmp);
    w.get(w.len() / 2).copied().unwrap_or(f64::NAN)
}
