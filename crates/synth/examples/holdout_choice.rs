//! Does the held-out validation pick the fit that is nearer the truth, and is that fit never
//! worse than the initial model?
//!
//! `cargo run --release -p handsynth-synth --example holdout_choice -- [M] [SUBJECTS] [SIGMA_MM]`
//!
//! For each random generic subject (lengths ±15 %, axes tilted up to 5° and offset up to
//! 2 mm from the nominal hand): `M` frames (default 40) of the whole hand, every nail pose
//! moved in its own frame by N(0, σ) per translation component (default 0.5 mm) and
//! N(0, σ/50) rad per rotation component, no covariances (the noise level is estimated).
//! `solve` from the nominal hand with `posterior` and the default 5-fold validation, one
//! attempt (no scaled restarts, no hops: the choice is what is measured, not the search).
//! Per subject: the three held-out scores, the RMS axis errors against the truth (direction
//! rad, position mm) of the least-squares fit, the MAP fit, the initial model and the answer;
//! then how often the validation's choice between the two fits is the one nearer the truth
//! in position, and how often the answer is no worse than the initial model.
//!
//! `GIVEN=1`: the noise level is given (`pose_noise` = σ) instead of estimated.
#![allow(clippy::unwrap_used)] // examples may panic on a broken invariant
#[path = "../tests/support/mod.rs"]
mod support;

use handsynth_dualquat::Line;
use handsynth_kinematics::{axes_at, nominal_hand};
use handsynth_synth::prior::Variability;
use handsynth_synth::quality::axis_errors;
use handsynth_synth::{solve, Control, SolveOptions, State};

/// RMS direction (rad) and position (mm) axis errors.
type Errors = (f64, f64);

/// RMS over axes of the direction (rad) and position (mm) errors of `st` against `truth`.
fn rms_errors(names: &[String], st: &State, truth: &[Line]) -> Errors {
    let points: Vec<_> = st.axes.iter().map(|a| a.point).collect();
    let e = axis_errors(names, &st.lines(), &points, truth);
    let k = e.len().max(1) as f64;
    (
        (e.iter().map(|x| x.direction.powi(2)).sum::<f64>() / k).sqrt(),
        (e.iter().map(|x| x.position.powi(2)).sum::<f64>() / k).sqrt(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40);
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let sigma: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let given = std::env::var("GIVEN").as_deref() == Ok("1");
    let opts = SolveOptions {
        posterior: Some(Variability::default()),
        pose_noise: given.then_some(sigma),
        restart_scales: vec![],
        axis_hops: 0,
        ..SolveOptions::default()
    };
    let (mut right, mut never_worse, mut counted) = (0, 0, 0);
    let mut seconds = Vec::new();
    // Per subject: (answer, initial model) RMS axis errors.
    let mut pairs: Vec<(Errors, Errors)> = Vec::new();
    for s in 0..n {
        let subj = support::subject(500 + s, 5f64.to_radians(), 2.0);
        let q = support::angles(&subj, m, 600 + s);
        let task = support::noisy(&support::task(&subj, &q), sigma, sigma / 50.0, 700 + s);
        let tr = task.truth.clone().unwrap();
        let truth = axes_at(&tr.model, &tr.angles[0]);
        let sol = solve(&task, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
        let names = sol.problem.model.qualified_joint_names();
        let ls = rms_errors(&names, &sol.state, &truth);
        let init = rms_errors(&names, &sol.initial.state, &truth);
        let post = sol.posterior.as_ref().and_then(|p| p.as_ref().ok());
        let map = post.map(|p| rms_errors(&names, &p.state, &truth));
        let noise = post.map_or(f64::NAN, |p| p.pose_noise);
        let fit = sol.fit();
        let answer = rms_errors(&names, fit.state, &truth);
        let Some(h) = &sol.holdout else {
            println!("subject {s}: no validation");
            continue;
        };
        seconds.push(h.seconds);
        let scores: Vec<String> = h
            .scores
            .iter()
            .map(|c| format!("{} {:.3}", c.fit, c.score_mm))
            .collect();
        println!(
            "subject {s}: noise {noise:.3} mm; held-out [{}] mm -> {}; RMS axis errors: least squares {:.3} rad / {:.1} mm, MAP {}, initial {:.3} rad / {:.1} mm, answer {:.3} rad / {:.1} mm",
            scores.join(", "),
            fit.estimate.name(),
            ls.0,
            ls.1,
            map.map_or("-".to_string(), |x| format!("{:.3} rad / {:.1} mm", x.0, x.1)),
            init.0,
            init.1,
            answer.0,
            answer.1
        );
        if let Some(map) = map {
            counted += 1;
            let nearer_ls = ls.1 < map.1;
            if nearer_ls == (fit.estimate == handsynth_synth::Estimate::LeastSquares) {
                right += 1;
            }
        }
        pairs.push((answer, init));
        if answer.1 <= init.1 && answer.0 <= init.0 {
            never_worse += 1;
        }
    }
    seconds.sort_by(f64::total_cmp);
    let rms = |f: &dyn Fn(&(Errors, Errors)) -> f64| {
        (pairs.iter().map(|p| f(p).powi(2)).sum::<f64>() / pairs.len().max(1) as f64).sqrt()
    };
    println!(
        "RMS over subjects: answer {:.3} rad / {:.2} mm, initial model {:.3} rad / {:.2} mm",
        rms(&|p| p.0 .0),
        rms(&|p| p.0 .1),
        rms(&|p| p.1 .0),
        rms(&|p| p.1 .1)
    );
    println!(
        "{n} subjects, {m} frames, sigma {sigma} mm: the validation chose the fit nearer the truth (position) in {right} of {counted}; the answer no worse than the initial model (direction and position) in {never_worse} of {n}; validation median {:.1} s",
        seconds.get(seconds.len() / 2).copied().unwrap_or(0.0)
    );
}
