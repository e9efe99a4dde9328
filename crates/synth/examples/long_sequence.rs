//! Where the time of a long noisy sequence goes: `solve` with its default strategy on one
//! subject's whole hand, per stage.
//!
//! `RAYON_NUM_THREADS=1 cargo run --release -p handsynth-synth --example long_sequence -- [M] [SIGMA_MM] [SEED]`
//!
//! `M` frames (default 300), every nail pose moved in its frame by N(0, σ) per translation
//! component (default 0.5 mm) and N(0, σ/50) rad per rotation component. Three solves: the
//! default options without covariances (the noise level unknown), the same with every pose's
//! covariance in the task (the noise level known: the attempts end at it), and the latter
//! with `posterior`. Per solve: the seconds of each attempt (from the progress reports),
//! of the MAP fit's LM run and of the held-out validation, the total, and the RMS axis
//! errors of the answer against the truth. `ONLY=K` runs the K-th (0, 1, 2) alone.
#![allow(clippy::unwrap_used)] // examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use std::time::Instant;

use handsynth_kinematics::{axes_at, nominal_hand};
use handsynth_synth::prior::Variability;
use handsynth_synth::quality::axis_errors;
use handsynth_synth::{solve, Control, SolveOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(300);
    let sigma: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let subj = support::subject(900 + seed, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, m, 950 + seed);
    let clean = support::task(&subj, &q);
    let bare = support::noisy(&clean, sigma, sigma / 50.0, 990 + seed);
    let mut with_cov = bare.clone();
    let sr = sigma / 50.0;
    let mut c = [[0.0; 6]; 6];
    for i in 0..3 {
        c[i][i] = sr * sr;
        c[i + 3][i + 3] = sigma * sigma;
    }
    handsynth_kinematics::set_pose_covariance(&mut with_cov, &c).unwrap();
    let tr = clean.truth.clone().unwrap();
    let truth = axes_at(&tr.model, &tr.angles[0]);
    let runs = [
        ("no covariances", &bare, None),
        ("covariances", &with_cov, None),
        (
            "covariances, posterior",
            &with_cov,
            Some(Variability::default()),
        ),
    ];
    let only: Option<usize> = std::env::var("ONLY").ok().and_then(|s| s.parse().ok());
    for (i, (name, task, posterior)) in runs.into_iter().enumerate() {
        if only.is_some_and(|k| k != i) {
            continue;
        }
        let opts = SolveOptions {
            posterior,
            ..SolveOptions::default()
        };
        let t0 = Instant::now();
        let mut starts: Vec<f64> = Vec::new();
        let sol = solve(task, &nominal_hand(), &opts, &mut |p| {
            while starts.len() <= p.attempt {
                starts.push(t0.elapsed().as_secs_f64());
            }
            Control::Continue
        })
        .unwrap();
        let total = t0.elapsed().as_secs_f64();
        let attempts: Vec<String> = starts
            .windows(2)
            .map(|w| format!("{:.1}", w[1] - w[0]))
            .collect();
        let fit = sol.fit();
        let names = sol.problem.model.qualified_joint_names();
        let points: Vec<_> = fit.state.axes.iter().map(|a| a.point).collect();
        let e = axis_errors(&names, &fit.state.lines(), &points, &truth);
        let k = e.len().max(1) as f64;
        let rd = (e.iter().map(|x| x.direction.powi(2)).sum::<f64>() / k).sqrt();
        let rp = (e.iter().map(|x| x.position.powi(2)).sum::<f64>() / k).sqrt();
        println!(
            "{m} frames, {name}: {:.1} s total; {} attempt(s), the first starting at {:.1} s, attempt seconds (but the last) [{}], the last from {:.1} s; MAP LM run {}; held-out {}; answer {} {:.3} rad / {:.2} mm RMS",
            total,
            sol.attempts,
            starts.first().copied().unwrap_or(0.0),
            attempts.join(", "),
            starts.last().copied().unwrap_or(0.0),
            sol.posterior
                .as_ref()
                .and_then(|p| p.as_ref().ok())
                .map_or("-".to_string(), |p| format!("{:.1} s", p.run.seconds)),
            sol.holdout
                .as_ref()
                .map_or("-".to_string(), |h| format!("{:.1} s", h.seconds)),
            fit.estimate.name(),
            rd,
            rp
        );
    }
}
