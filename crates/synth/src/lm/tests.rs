#![allow(clippy::unwrap_used)]
use super::*;
use handsynth_kinematics::nominal_hand;
use rand::{Rng, SeedableRng};

/// A nominal-hand problem at random angles, with the relative range penalty on and a
/// state whose angles are perturbed so that some exceed their ranges.
fn setup() -> (Problem, State) {
    let h = nominal_hand();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (q, task) = crate::test_support::random_task(&h, 8, &mut rng);
    let mut p = Problem::new(&h, &task, 50.0).unwrap();
    let (lo, hi) = p.model.limits();
    p.set_relative_limits(Some((lo, hi, 1e2)));
    let mut st = crate::init::state_from_model(&h, &handsynth_dualquat::DualQuat::identity(), &q);
    for f in &mut st.angles {
        for x in f.iter_mut() {
            *x *= 1.3;
            *x += rng.random_range(-0.05..0.05);
        }
    }
    st.offsets = p.optimal_offsets(&st);
    for c in &mut st.offsets {
        *c += 0.01;
    }
    (p, st)
}

#[test]
fn gradient_with_range_penalty_matches_central_differences() {
    let (p, st) = setup();
    assert!(p.n_offsets() > 0);
    let cost = p.cost(&st, None);
    let data = {
        let mut q = p.clone();
        q.set_limits(None);
        q.cost(&st, None)
    };
    assert!(
        cost > data * 1.0001,
        "the perturbed angles must violate some ranges"
    );
    let n = p.normal(&st, None);
    let nl = p.n_global();
    let h = 1e-6;
    let mut worst = 0.0f64;
    // Offsets and a few angles of frame 0.
    let mut check = |dl: Vec<f64>, dt: Vec<Vec<f64>>, analytic: f64| {
        let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<_>>();
        let cp = p.cost(&p.retract(&st, &dl, &dt), None);
        let cm = p.cost(
            &p.retract(
                &st,
                &neg(&dl),
                &dt.iter().map(|d| neg(d)).collect::<Vec<_>>(),
            ),
            None,
        );
        let fd = (cp - cm) / (2.0 * h);
        worst = worst.max((fd - analytic).abs() / (1.0 + analytic.abs()));
    };
    let r = p.n_joints();
    let zeros_t = vec![vec![0.0; r]; p.n_frames - 1];
    for i in 0..r {
        let mut dl = vec![0.0; nl];
        dl[nl - r + i] = h;
        check(dl, zeros_t.clone(), n.gl[nl - r + i]);
    }
    for i in 0..r {
        let mut dt = zeros_t.clone();
        dt[0][i] = h;
        check(vec![0.0; nl], dt, n.frames[0].gt[i]);
    }
    assert!(worst < 1e-5, "relative gradient mismatch {worst:e}");
}

#[test]
fn inner_iterations_never_raise_the_cost_and_lm_with_penalty_descends() {
    let (p, st) = setup();
    let c0 = p.cost(&st, None);
    let st2 = p.optimise_angles(st.clone(), 10);
    let c1 = p.cost(&st2, None);
    assert!(c1 <= c0 && c1 < 0.5 * c0, "{c0:e} -> {c1:e}");
    let opts = LmOptions {
        max_iterations: 30,
        inner_iterations: 5,
        ..LmOptions::default()
    };
    let (st3, sum) = levenberg_marquardt(&p, st, None, &opts, &mut |_| Control::Continue).unwrap();
    assert!(sum.final_cost < c1, "{:e} vs {c1:e}", sum.final_cost);
    assert_eq!(st3.offsets.len(), p.n_joints());
}

#[test]
fn per_branch_starts_find_the_fingers_basins_and_never_raise_the_cost() {
    // True axes (the data are the nominal hand's own), every frame's angles scrambled:
    // the exact angles are one minimum of each frame, the starts must find it.
    let (mut p, mut st) = setup();
    p.set_limits(None);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for f in &mut st.angles {
        for x in f.iter_mut() {
            *x = rng.random_range(-1.0..1.0);
        }
    }
    let (lo, hi) = p.model.limits();
    let starts: Vec<Vec<f64>> = (0..16)
        .map(|_| {
            (0..p.n_joints())
                .map(|i| rng.random_range(lo[i]..=hi[i]) - st.offsets[i])
                .collect()
        })
        .collect();
    let c0 = p.cost(&st, None);
    let local = p.optimise_angles(st.clone(), 100);
    let split = p.optimise_angles_split(st.clone(), &starts, 100, true);
    let whole = p.optimise_angles_split(st.clone(), &starts, 100, false);
    let (cl, cs, cw) = (
        p.cost(&local, None),
        p.cost(&split, None),
        p.cost(&whole, None),
    );
    assert!(
        cs <= cl && cs < c0,
        "{c0:e} -> local {cl:e}, per branch {cs:e}"
    );
    assert!(cw <= cl, "{cw:e} vs {cl:e}");
    // Measured here: the local solve alone leaves 2 of the 7 frames in another basin;
    // the per-branch starts find one (a finger's), not the other (the wrist's: held),
    // which the whole-frame starts find.
    let exact = |s: &State| {
        p.frame_residuals(s)
            .iter()
            .filter(|(pos, _)| *pos < 1e-9)
            .count()
    };
    let n = p.n_frames - 1;
    assert_eq!(
        exact(&local),
        n - 2,
        "the scramble should leave two frames to find"
    );
    assert_eq!(
        exact(&split),
        n - 1,
        "per-branch starts: the finger's basin"
    );
    assert_eq!(exact(&whole), n, "whole-frame starts: every frame");
}

#[test]
fn plateau_stop_ends_the_run_at_the_first_window_below_the_reduction() {
    let (p, st) = setup();
    let plain = LmOptions {
        max_iterations: 60,
        ..LmOptions::default()
    };
    let (_, full) =
        levenberg_marquardt(&p, st.clone(), None, &plain, &mut |_| Control::Continue).unwrap();
    let opts = LmOptions {
        plateau_window: 3,
        plateau_reduction: 0.5,
        ..plain.clone()
    };
    let (_, sum) = levenberg_marquardt(&p, st, None, &opts, &mut |_| Control::Continue).unwrap();
    assert_eq!(sum.termination, Termination::SmallReduction);
    let h: Vec<f64> = sum.history.iter().map(|x| x.cost).collect();
    let n = h.len();
    assert!(n > 3 && n < full.iterations, "{n} vs {}", full.iterations);
    // Stopped at the first window whose reduction is at most half, not before.
    assert!(h[n - 4] - h[n - 1] <= 0.5 * h[n - 4]);
    for e in 3..n - 1 {
        assert!(h[e - 3] - h[e] > 0.5 * h[e - 3], "window ending at {e}");
    }
    // The same path as the plain run up to there.
    assert_eq!(sum.history[n - 1].cost, full.history[n - 1].cost);
    let bad = LmOptions {
        plateau_reduction: 1.0,
        ..opts
    };
    assert!(bad.validate().is_err());
}

#[test]
fn damping_increase_factor_is_checked_and_reaches_the_loop() {
    for bad in [1.0, 0.5, f64::NAN, f64::INFINITY] {
        let o = LmOptions {
            lambda_increase: bad,
            ..LmOptions::default()
        };
        let e = o.validate().expect_err("refused").to_string();
        assert!(e.contains("lambda_increase"), "{e}");
    }
    let keys: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(r#"{"lambda_increase": 4.0}"#).expect("json");
    let o = crate::SolveOptions::from_keys(&keys).expect("options");
    assert_eq!(o.lm.lambda_increase, 4.0);
    assert_eq!(crate::SolveOptions::default().lm.lambda_increase, 2.0);
}
