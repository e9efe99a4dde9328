//! Solver behaviour: Schur = dense, manifold constraints, under-determined data, identifiability.
#![allow(clippy::unwrap_used)] // tests and examples may panic on a broken invariant
mod support;

use handsynth_kinematics::nominal_hand;
use handsynth_synth::quality::ParamKind;
use handsynth_synth::{
    initialise, levenberg_marquardt, solve, Control, Error, LinearSolver, LmOptions, Problem,
    SolveOptions,
};

#[test]
fn schur_step_equals_dense_step() {
    let subj = support::subject(11, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 30, 11);
    let task = support::task(&subj, &q);
    let p = Problem::new(&nominal_hand(), &task, 50.0).unwrap();
    let init = initialise(&nominal_hand(), &task, 50.0).unwrap();
    let mut one = LmOptions {
        max_iterations: 1,
        ..LmOptions::default()
    };
    let (a, _) = levenberg_marquardt(&p, init.state.clone(), None, &one, &mut |_| {
        Control::Continue
    })
    .unwrap();
    one.linear = LinearSolver::Dense;
    let (b, _) =
        levenberg_marquardt(&p, init.state, None, &one, &mut |_| Control::Continue).unwrap();
    for (x, y) in a.axes.iter().zip(&b.axes) {
        assert!((x.dir - y.dir).norm() < 1e-9 && (x.point - y.point).norm() < 1e-7);
    }
    for (x, y) in a.angles.iter().flatten().zip(b.angles.iter().flatten()) {
        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
    }
}

#[test]
fn square_root_schur_step_equals_normal_equation_step_with_penalty_and_prior() {
    let subj = support::subject(13, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 30, 13);
    let task = support::task(&subj, &q);
    let mut p = Problem::new(&nominal_hand(), &task, 50.0).unwrap();
    let (lo, hi) = p.model.limits();
    // Narrowed ranges so that the penalty rows and the offsets are active.
    p.set_relative_limits(Some((
        lo.iter().map(|l| l + 0.05).collect(),
        hi.iter().map(|h| h - 0.05).collect(),
        1e2,
    )));
    let init = initialise(&nominal_hand(), &task, 50.0).unwrap();
    let prior = handsynth_synth::Prior::new(init.state.axes.clone(), 0.1);
    let mut one = LmOptions {
        max_iterations: 1,
        ..LmOptions::default()
    };
    let (a, sa) = levenberg_marquardt(&p, init.state.clone(), Some(&prior), &one, &mut |_| {
        Control::Continue
    })
    .unwrap();
    one.linear = LinearSolver::SchurQr;
    let (b, sb) = levenberg_marquardt(&p, init.state, Some(&prior), &one, &mut |_| {
        Control::Continue
    })
    .unwrap();
    assert!(sa.history[0].accepted && sb.history[0].accepted);
    assert!((sa.final_cost - sb.final_cost).abs() < 1e-6 * sa.final_cost);
    for (x, y) in a.axes.iter().zip(&b.axes) {
        assert!((x.dir - y.dir).norm() < 1e-8 && (x.point - y.point).norm() < 1e-6);
    }
    for (x, y) in a.angles.iter().flatten().zip(b.angles.iter().flatten()) {
        assert!((x - y).abs() < 1e-8, "{x} vs {y}");
    }
    for (x, y) in a.offsets.iter().zip(&b.offsets) {
        assert!((x - y).abs() < 1e-8, "{x} vs {y}");
    }
}

#[test]
fn lines_stay_on_their_manifold() {
    let subj = support::subject(12, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 30, 12);
    let task = support::in_camera(&support::task(&subj, &q), 12);
    let p = Problem::new(&nominal_hand(), &task, 50.0).unwrap();
    let init = initialise(&nominal_hand(), &task, 50.0).unwrap();
    let opts = LmOptions {
        max_iterations: 15,
        ..LmOptions::default()
    };
    let (st, _) =
        levenberg_marquardt(&p, init.state, None, &opts, &mut |_| Control::Continue).unwrap();
    for l in st.lines() {
        let (n, o) = l.constraint_residual();
        assert!(n.abs() < 1e-14 && o.abs() < 1e-11, "{n} {o}");
    }
}

#[test]
fn too_few_frames_is_an_error_saying_how_many() {
    let h = nominal_hand();
    let q = support::angles(&h, 20, 3);
    let task = support::task(&h, &q);
    match solve(&task, &h, &SolveOptions::default(), &mut |_| {
        Control::Continue
    }) {
        Err(Error::TooFewFrames { needed, have, .. }) => {
            assert_eq!((needed, have), (27, 20));
        }
        other => panic!("expected TooFewFrames, got {:?}", other.map(|s| s.cost)),
    }
}

#[test]
fn exact_start_on_a_generic_subject_stays_exact_and_is_determined() {
    let subj = support::subject(1001, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 50, 2001);
    let task = support::task(&subj, &q);
    let sol = solve(&task, &subj, &SolveOptions::default(), &mut |_| {
        Control::Continue
    })
    .unwrap();
    let (ed, ep) = support::max_errors(&sol, &task);
    assert!(ed < 1e-6 && ep < 1e-6, "{ed} {ep}");
    assert!(sol.identifiability.undetermined.is_empty());
    assert_eq!(sol.identifiability.rank, 104);
}

/// Data from the nominal hand (parallel flexion axes, concurrent wrist axes)
/// leaves parameters undetermined, and the report names them without standard deviations.
#[test]
fn nominal_hand_data_reports_undetermined_parameters() {
    let h = nominal_hand();
    let q = support::angles(&h, 30, 4);
    let task = support::task(&h, &q);
    let opts = SolveOptions {
        restarts: 0,
        ..SolveOptions::default()
    };
    let sol = solve(&task, &h, &opts, &mut |_| Control::Continue).unwrap();
    let id = &sol.identifiability;
    assert!(
        id.rank < id.parameters,
        "rank {} of {}",
        id.rank,
        id.parameters
    );
    assert!(!id.undetermined.is_empty());
    // The concurrent wrist axes: a wrist parameter is among them (measured: common/PS
    // direction and position, each half in the null space).
    assert!(
        id.undetermined
            .iter()
            .any(|u| u.joint.starts_with("common/")),
        "{:?}",
        id.undetermined
    );
    // The fit is close (the singular directions slow the last digits down).
    assert!(sol.rms.0 < 1e-4, "rms {}", sol.rms.0);
    // Undetermined parameters carry no standard deviation.
    for u in &id.undetermined {
        let s = id.std_devs.iter().find(|s| s.joint == u.joint).unwrap();
        match u.kind {
            ParamKind::Direction => assert!(s.direction.is_none()),
            ParamKind::Position => assert!(s.position.is_none()),
        }
    }
}

#[test]
fn geodesic_acceleration_converges_from_a_perturbed_truth() {
    let subj = support::subject(14, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 50, 14);
    let task = support::task(&subj, &q);
    let (p, truth) = handsynth_synth::noise::truth_state(&task, 50.0).unwrap();
    let mut s0 = truth.clone();
    for (i, ax) in s0.axes.iter_mut().enumerate() {
        let k = (i as f64 * 0.37).sin();
        *ax = ax.retract(&[0.003 * k, -0.002 * k, 0.1 * k, 0.05]);
    }
    let opts = LmOptions {
        max_iterations: 100,
        geodesic: true,
        ..LmOptions::default()
    };
    let (st, sum) = levenberg_marquardt(&p, s0, None, &opts, &mut |_| Control::Continue).unwrap();
    assert!(
        sum.final_cost < 1e-20,
        "{:e} after {:?}",
        sum.final_cost,
        sum.termination
    );
    for (a, b) in st.axes.iter().zip(&truth.axes) {
        assert!(a.dir.dot(&b.dir).abs() > 1.0 - 1e-12);
    }
}

/// Recovery on one subject: from the nominal hand, a generic subject at m = 50 is
/// recovered to 1e-6 by the default strategy. This subject (support seed 9, as in
/// `examples/recovery`) ends the prior path at a local minimum (cost 0.1, some frames in a
/// wrong inverse-kinematics basin); the basin hopping brings it to
/// the truth, so this test covers `hop`.
#[test]
fn default_strategy_recovers_a_generic_subject_from_the_nominal_hand() {
    let subj = support::subject(1009, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 50, 2009);
    let task = support::task(&subj, &q);
    let opts = SolveOptions::default();
    let sol = solve(&task, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
    let (ed, ep) = support::max_errors(&sol, &task);
    assert!(
        ed < 1e-6 && ep < 1e-6,
        "direction {ed:.2e} rad, position {ep:.2e} mm after {} runs",
        sol.runs.len()
    );
    assert!(sol.rms.0 < 1e-9, "{:?}", sol.rms);
}

/// The predicted standard deviations (shared first-pose noise included) equal the dense
/// sandwich `σ² [M⁻¹ + M⁻¹JᵀU (M⁻¹JᵀU)ᵀ]` of the axis parameters, `M = JᵀJ`, and the
/// estimated `σ²` is `Σr² / tr((I − H)(I + UUᵀ))`.
#[test]
fn predicted_std_devs_equal_the_dense_sandwich_with_shared_first_pose_noise() {
    use faer::linalg::solvers::Solve;
    use handsynth_dualquat::nalgebra::{UnitQuaternion, Vector3};
    use handsynth_dualquat::DualQuat;
    use handsynth_synth::quality::identifiability_with;
    use rand::{Rng, SeedableRng};

    let subj = support::subject(21, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, 30, 21);
    let mut task = support::task(&subj, &q);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let mut g = || rng.random_range(-1.0..1.0);
    for b in &mut task.poses {
        for p in b.iter_mut().flatten() {
            let w = Vector3::new(g(), g(), g()) * 0.003;
            let t = Vector3::new(g(), g(), g()) * 0.15;
            *p = *p * DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(w), &t);
        }
    }
    let p = Problem::new(&nominal_hand(), &task, 50.0).unwrap();
    let truth = handsynth_synth::init::state_from_model(&subj, &DualQuat::identity(), &q);
    let opts = LmOptions {
        max_iterations: 200,
        ..LmOptions::default()
    };
    let (st, _) = levenberg_marquardt(&p, truth, None, &opts, &mut |_| Control::Continue).unwrap();

    let j = p.jacobian_dense(&st);
    let (rows, n) = (j.nrows(), j.ncols());
    let nb = p.n_branches();
    let nl = 4 * p.n_free();
    let u = faer::Mat::<f64>::from_fn(rows, 6 * nb, |row, col| {
        let (k, c) = (col / 6, col % 6);
        f64::from(u8::from((row / 6) % nb == k && row % 6 == c))
    });
    let m = j.transpose() * &j;
    let llt = m.llt(faer::Side::Lower).expect("full rank");
    let e = faer::Mat::<f64>::from_fn(n, nl, |r, c| f64::from(u8::from(r == c)));
    let y = llt.solve(&e);
    let jtu = j.transpose() * &u;
    let gm = llt.solve(&jtu);
    let sigma = 0.2;
    let id = identifiability_with(&p, &st, 1e-10, Some(sigma));
    // (Equal to 1e-3: the reduced system's condition here is ~1e7, and the wrist's
    // direction σ ~1 rad; a wrong term would differ by O(1).)
    assert!(id.noise_given);
    for (a, s) in id.std_devs.iter().enumerate() {
        let var = |i: usize| {
            let first: f64 = (0..6 * nb).map(|c| gm[(i, c)] * gm[(i, c)]).sum();
            sigma * sigma * (y[(i, i)] + first)
        };
        let dir = (var(4 * a) + var(4 * a + 1)).sqrt();
        let pos = (var(4 * a + 2) + var(4 * a + 3)).sqrt();
        let (sd, sp) = (s.direction.unwrap(), s.position.unwrap());
        assert!((sd - dir).abs() <= 1e-3 * dir, "{}: {sd} vs {dir}", s.joint);
        assert!((sp - pos).abs() <= 1e-3 * pos, "{}: {sp} vs {pos}", s.joint);
    }
    // The estimate of σ².
    let hat_u: f64 = (0..6 * nb)
        .map(|c| (0..n).map(|i| jtu[(i, c)] * gm[(i, c)]).sum::<f64>())
        .sum();
    let dof = (rows - n) as f64 + (rows as f64 - hat_u);
    let est = identifiability_with(&p, &st, 1e-10, None);
    let (cost, _) = p.data_cost(&st);
    assert!(!est.noise_given);
    assert!(
        (est.residual_variance - cost / dof).abs() <= 1e-3 * cost / dof,
        "{} vs {}",
        est.residual_variance,
        cost / dof
    );
}

/// Square design equations (index+middle at Table 5.2's minimum of 45 frames) have many
/// exact solutions: every attempt runs even after an exact fit, the distinct exact fits are
/// counted and the one nearest the initial model is returned; the attempts run with both
/// pulls. With one frame more the system is over-determined and the first exact fit ends the
/// solve.
#[test]
fn square_data_run_every_attempt_and_count_their_exact_fits() {
    let subj = support::subject(1003, 5f64.to_radians(), 2.0)
        .select_branches(&["index", "middle"])
        .unwrap();
    let opts = SolveOptions {
        restart_scales: vec![0.92],
        ..SolveOptions::default()
    };
    for (m, square) in [(45, true), (46, false)] {
        let q = support::angles(&subj, m, 2003);
        let task = support::task(&subj, &q);
        let sol = solve(&task, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
        assert_eq!(handsynth_synth::is_square(&sol.problem), square, "m = {m}");
        assert!(sol.rms.0 <= opts.accept_rms, "m = {m}: {:?}", sol.rms);
        assert!(sol.exact_fits >= 1, "m = {m}");
        // The other distinct exact fits are handed back, none the same as the returned one.
        assert_eq!(sol.alternatives.len(), sol.exact_fits - 1, "m = {m}");
        for alt in &sol.alternatives {
            let fr = sol.problem.frame_residuals(alt);
            let rms = (fr.iter().map(|f| f.0 * f.0).sum::<f64>() / fr.len() as f64).sqrt();
            assert!(
                rms <= opts.accept_rms,
                "m = {m}: an alternative at {rms:e} mm"
            );
            assert_ne!(alt, &sol.state, "m = {m}");
        }
        if !square {
            // The first exact fit ends the solve: a second attempt only when the first
            // (the same run alone, without further scales) did not fit exactly.
            let single = solve(
                &task,
                &nominal_hand(),
                &SolveOptions {
                    restart_scales: Vec::new(),
                    ..opts.clone()
                },
                &mut |_| Control::Continue,
            )
            .unwrap();
            let first_exact = single.rms.0 <= opts.accept_rms;
            assert_eq!(
                sol.attempts,
                if first_exact { 1 } else { 2 },
                "m = {m}: {:?}",
                single.rms
            );
            assert_eq!(sol.exact_fits, 1, "m = {m}");
            continue;
        }
        // Every attempt runs on square data, once per pull (shaped, then plain).
        assert_eq!(
            sol.attempts, 4,
            "every attempt runs on square data, with both pulls"
        );
        // Each pull's attempts are those of a solve with that pull alone: the exact fits
        // pooled are at least those of either.
        for (what, o) in [
            (
                "shaped pull only",
                SolveOptions {
                    square_plain_pull: false,
                    ..opts.clone()
                },
            ),
            (
                "plain pull",
                SolveOptions {
                    prior_shape: None,
                    ..opts.clone()
                },
            ),
        ] {
            let alone = solve(&task, &nominal_hand(), &o, &mut |_| Control::Continue).unwrap();
            assert_eq!(alone.attempts, 2, "{what}");
            assert!(
                sol.exact_fits >= alone.exact_fits,
                "{what}: {} exact fits alone, {} pooled",
                alone.exact_fits,
                sol.exact_fits
            );
        }
        let first = solve(
            &task,
            &nominal_hand(),
            &SolveOptions {
                nearest_exact: false,
                ..opts.clone()
            },
            &mut |_| Control::Continue,
        )
        .unwrap();
        if first.rms.0 <= opts.accept_rms {
            assert_eq!(
                first.attempts, 1,
                "m = {m}: --first-exact stops at the first"
            );
        }
    }
}
