//! With anisotropic pose noise of known covariance, are the actual axis errors of the
//! whitened least-squares fit consistent with its predicted standard deviations?
//!
//! `cargo run --release -p handsynth-synth --example covariance_consistency -- [M] [SUBJECTS] [K]`
//!
//! For each random generic subject: a noise-free task of `M` frames (default 50), then every
//! nail pose moved in its own frame by noise drawn from one anisotropic covariance, the one a
//! camera tracking a square nail marker gives (tilt about the marker's x and y poorly
//! measured, 1° each; its in-plane rotation 0.2°; position across the line of sight 0.05 mm,
//! along it 0.5 mm, the nail's z; a correlation of 0.8 between the x tilt and the y position,
//! as a tilt and a shift explain the same corner motion), every standard deviation times `K`
//! (default 1), written as every pose's covariance.
//! LM (no prior, no range penalty) started AT THE TRUTH, so that what is measured is the
//! statistics of the least-squares minimum, not the basin. Two fits of the same data:
//! whitened by the covariances (the default `solve` does this) with the covariances' noise
//! level, and unweighted with the noise level estimated from the residual (every pose
//! alike, as without covariances). Prints, per fit, the RMS over all axes and subjects of the
//! actual direction and position errors, of the predicted standard deviations, and their
//! ratios (1 when the error bars are right), and the covariances' chi-square scale.
//!
//! `SOLVE=1`: also the default `solve` from the nominal hand on each subject, twice: with the
//! covariances (the noise level known: the attempts end once the fit is at the noise level)
//! and with them removed (every scaled attempt and the hops run); per subject the attempts,
//! seconds and RMS axis errors against the truth of both, then their medians.
#![allow(clippy::unwrap_used)] // examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{add_pose_noise_with_covariance, nominal_hand, PoseCovariance};
use handsynth_synth::init::state_from_model;
use handsynth_synth::quality::{axis_errors, identifiability_with};
use handsynth_synth::robust::{chi_square_of, whitening};
use handsynth_synth::{levenberg_marquardt, solve, Control, LmOptions, Problem, SolveOptions};
use rand::SeedableRng;

/// The tracked-marker-like covariance (order wx wy wz vx vy vz; rad², mm²).
fn marker_covariance(k: f64) -> PoseCovariance {
    let sd = [
        1f64.to_radians() * k,
        1f64.to_radians() * k,
        0.2f64.to_radians() * k,
        0.05 * k,
        0.05 * k,
        0.5 * k,
    ];
    let mut c = [[0.0; 6]; 6];
    for i in 0..6 {
        c[i][i] = sd[i] * sd[i];
    }
    // A tilt about x and a shift along y move the corners alike.
    let r = 0.8 * sd[0] * sd[4];
    c[0][4] = r;
    c[4][0] = r;
    c
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(50);
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let k: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let ell = 50.0;
    let cov = marker_covariance(k);
    // Per fit (whitened, unweighted): actual and predicted, direction and position.
    let mut acc: [[Vec<f64>; 4]; 2] = Default::default();
    let mut scales = Vec::new();
    let t0 = std::time::Instant::now();
    let with_solve = std::env::var("SOLVE").as_deref() == Ok("1");
    // Per subject: (seconds, attempts, RMS direction, RMS position) with and without.
    let mut solves: Vec<[(f64, usize, f64, f64); 2]> = Vec::new();
    for s in 0..n {
        let subj = support::subject(1000 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 2000 + s);
        let mut task = support::task(&subj, &q);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7000 + s);
        add_pose_noise_with_covariance(&mut task, &cov, &mut rng).unwrap();
        let truth = state_from_model(&subj, &DualQuat::identity(), &q);
        let opts = LmOptions {
            max_iterations: 3000,
            ..LmOptions::default()
        };
        if with_solve {
            let mut row = [(0.0, 0, 0.0, 0.0); 2];
            for (i, keep) in [true, false].into_iter().enumerate() {
                let mut t = task.clone();
                if !keep {
                    t.covariances.clear();
                }
                let opts = SolveOptions::default();
                let sol = solve(&t, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
                let names = sol.problem.model.qualified_joint_names();
                let errs = axis_errors(
                    &names,
                    &sol.state.lines(),
                    &sol.state.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
                    &truth.lines(),
                );
                let k = errs.len().max(1) as f64;
                let d = (errs.iter().map(|e| e.direction.powi(2)).sum::<f64>() / k).sqrt();
                let p = (errs.iter().map(|e| e.position.powi(2)).sum::<f64>() / k).sqrt();
                row[i] = (sol.seconds, sol.attempts, d, p);
            }
            println!(
                "subject {s}: with covariances {:.1} s, {} attempt(s), RMS {:.4} rad / {:.2} mm | without {:.1} s, {} attempt(s), RMS {:.4} rad / {:.2} mm",
                row[0].0, row[0].1, row[0].2, row[0].3, row[1].0, row[1].1, row[1].2, row[1].3
            );
            solves.push(row);
        }
        let w = whitening(&task, ell);
        for (fit, weighted) in [true, false].into_iter().enumerate() {
            let mut problem = Problem::new(&nominal_hand(), &task, ell).unwrap();
            if weighted {
                problem.set_weights(w.matrices.clone());
            }
            let (st, _) = levenberg_marquardt(&problem, truth.clone(), None, &opts, &mut |_| {
                Control::Continue
            })
            .unwrap();
            let noise = if weighted { w.pose_noise() } else { None };
            let id = identifiability_with(&problem, &st, 1e-10, noise);
            if weighted {
                if let Some(c) = chi_square_of(&id, w.noise.unwrap()) {
                    scales.push(c.scale);
                }
            }
            let names = problem.model.qualified_joint_names();
            let errs = axis_errors(
                &names,
                &st.lines(),
                &st.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
                &truth.lines(),
            );
            for (e, sd) in errs.iter().zip(&id.std_devs) {
                let (Some(d), Some(p)) = (sd.direction, sd.position) else {
                    continue;
                };
                acc[fit][0].push(e.direction);
                acc[fit][1].push(e.position);
                acc[fit][2].push(d);
                acc[fit][3].push(p);
            }
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    println!(
        "{n} subjects, {m} frames, marker-like anisotropic covariance x {k}; {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    for (fit, name) in ["whitened by the covariances", "unweighted, noise estimated"]
        .iter()
        .enumerate()
    {
        let a = &acc[fit];
        println!(
            "{name}: actual {:.4} rad / {:.3} mm, predicted {:.4} rad / {:.3} mm, ratio direction {:.2}, position {:.2}",
            rms(&a[0]),
            rms(&a[1]),
            rms(&a[2]),
            rms(&a[3]),
            rms(&a[0]) / rms(&a[2]),
            rms(&a[1]) / rms(&a[3])
        );
    }
    if !solves.is_empty() {
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        for (i, name) in ["with covariances", "without"].iter().enumerate() {
            println!(
                "solve {name}: median {:.1} s, {:.1} attempts on average, median RMS {:.4} rad / {:.2} mm",
                median(solves.iter().map(|r| r[i].0).collect()),
                solves.iter().map(|r| r[i].1 as f64).sum::<f64>() / solves.len() as f64,
                median(solves.iter().map(|r| r[i].2).collect()),
                median(solves.iter().map(|r| r[i].3).collect()),
            );
        }
    }
    let mean = scales.iter().sum::<f64>() / scales.len().max(1) as f64;
    println!(
        "covariances' chi-square scale: mean {mean:.3} over {} subjects",
        scales.len()
    );
}
