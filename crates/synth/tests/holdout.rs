//! Held-out validation over frames: the least-squares fit, the maximum a posteriori fit and
//! the initial model scored by how well they predict frames they were not fitted to, and the
//! answer the better-predicting fit.
#![allow(clippy::unwrap_used)] // tests may panic on a broken invariant
mod support;

use handsynth_kinematics::nominal_hand;
use handsynth_synth::prior::Variability;
use handsynth_synth::{solve, Control, Estimate, Solution, SolveOptions};

fn score(sol: &Solution, name: &str) -> f64 {
    let h = sol.holdout.as_ref().expect("held-out validation");
    h.scores
        .iter()
        .find(|s| s.fit == name)
        .unwrap_or_else(|| panic!("no {name} in {h:?}"))
        .score_mm
}

/// Exact data: the least-squares fit is the hand, so it predicts held-out frames exactly;
/// the initial model, a different hand, cannot.
#[test]
fn exact_data_the_fit_predicts_what_the_initial_model_cannot() {
    let subj = support::subject(7, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 40, 1007);
    let t = support::task(&subj, &q);
    let sol = solve(&t, &nominal_hand(), &SolveOptions::default(), &mut |_| {
        Control::Continue
    })
    .unwrap();
    let h = sol.holdout.as_ref().unwrap();
    eprintln!("{h:?}");
    assert_eq!(h.folds, 5);
    assert_eq!(h.frames, 39);
    assert_eq!(h.best, "least squares");
    assert!(score(&sol, "least squares") < 1e-3, "{h:?}");
    assert!(score(&sol, "initial model") > 0.5, "{h:?}");
    assert_eq!(sol.fit().estimate, Estimate::LeastSquares);
    // At 34 frames a fold leaves out 7 of 33 and keeps 27, the minimum for the whole hand:
    // validated; at 33 it keeps 26, too few, and there is no validation.
    for (m, some) in [(34, true), (33, false)] {
        let q = support::angles(&subj, m, 1007);
        let t = support::task(&subj, &q);
        let sol = solve(&t, &nominal_hand(), &SolveOptions::default(), &mut |_| {
            Control::Continue
        })
        .unwrap();
        assert_eq!(sol.holdout.is_some(), some, "{m} frames");
    }
}

/// Noisy data with the posterior: all three are scored, the answer is the better-predicting
/// of the two fits, and both fits predict better than the initial model.
#[test]
fn noisy_data_the_answer_is_the_better_predicting_fit() {
    let subj = support::subject(11, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 40, 1011);
    let t = support::noisy(&support::task(&subj, &q), 0.5, 0.01, 11);
    let opts = SolveOptions {
        posterior: Some(Variability::default()),
        // One attempt, no hops: the validation is what is tested, not the search.
        restart_scales: vec![],
        axis_hops: 0,
        ..SolveOptions::default()
    };
    let t0 = std::time::Instant::now();
    let sol = solve(&t, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
    let h = sol.holdout.as_ref().unwrap();
    eprintln!("{h:?} total {:.1} s", t0.elapsed().as_secs_f64());
    eprintln!("{:?}", support::max_errors(&sol, &t));
    let (ls, map, init) = (
        score(&sol, "least squares"),
        score(&sol, "maximum a posteriori"),
        score(&sol, "initial model"),
    );
    assert!(ls < init && map < init, "{h:?}");
    let want = if ls < map {
        Estimate::LeastSquares
    } else {
        Estimate::MaximumAPosteriori
    };
    assert_eq!(sol.fit().estimate, want);
    assert_eq!(h.best, want.name());
}
