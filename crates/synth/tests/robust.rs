//! Robust estimation: outliers found and left out, covariances whitening the residual, and
//! the same fit whatever frame the poses are in.
#![allow(clippy::unwrap_used)] // tests may panic on a broken invariant
mod support;

use handsynth_dualquat::nalgebra::{UnitQuaternion, Vector3};
use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{nominal_hand, PoseFrame, Task};
use handsynth_synth::{solve, Control, SolveOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `task` with Gaussian pose noise in the nail frame (`sigma_mm` per translation component,
/// `sigma_rad` per rotation component) and those covariances recorded.
fn noisy(task: &Task, sigma_mm: f64, sigma_rad: f64, seed: u64) -> Task {
    let mut out = support::noisy(task, sigma_mm, sigma_rad, seed);
    let mut cov = [[0.0; 6]; 6];
    for i in 0..3 {
        cov[i][i] = sigma_rad * sigma_rad;
        cov[i + 3][i + 3] = sigma_mm * sigma_mm;
    }
    out.covariances = out
        .poses
        .iter()
        .map(|b| b.iter().map(|p| p.map(|_| cov)).collect())
        .collect();
    out
}

/// The whole hand of a subject, `m` frames. (With fewer fingers the design is barely
/// over-determined: two fingers leave about one checkable number per frame, and a swapped
/// nail is absorbed by the angles.)
fn hand(seed: u64, m: usize) -> Task {
    let subj = support::subject(seed, 5f64.to_radians(), 2.0);
    let q = support::angles(&subj, m, seed + 1000);
    support::task(&subj, &q)
}

/// Covariances that match the noise pass the chi-square check, and the standard deviations
/// are theirs; covariances that understate it four times are rejected, the noise level is
/// raised to what the residual shows and the standard deviations with it.
#[test]
fn covariances_are_checked_against_the_residual() {
    let sigma = (0.1, 0.002);
    let data = noisy(&hand(31, 40), sigma.0, sigma.1, 31);
    let go = |t: &Task| {
        solve(t, &nominal_hand(), &SolveOptions::default(), &mut |_| {
            Control::Continue
        })
        .unwrap()
    };
    let honest = go(&data);
    let r = honest.robust.as_ref().unwrap();
    let chi = r.chi_square.expect("covariances given");
    assert!(r.from_covariances);
    assert!(chi.scale > 0.7 && chi.scale < 1.4, "{chi:?}");
    assert!(r.outliers.is_empty());
    // Fitted to its noise: the attempts end there, not after every scaled one.
    let all = 1 + SolveOptions::default().restart_scales.len();
    assert!(honest.attempts < all, "{} attempts", honest.attempts);
    assert!((r.noise_mm - sigma.0).abs() < 1e-9, "{}", r.noise_mm);
    // The same residual, covariances four times too small.
    let mut low = data.clone();
    for c in low.covariances.iter_mut().flatten().flatten() {
        for row in c.iter_mut() {
            for x in row.iter_mut() {
                *x /= 16.0;
            }
        }
    }
    let under = go(&low);
    let ru = under.robust.as_ref().unwrap();
    let cu = ru.chi_square.unwrap();
    // Never at the stated noise level: every scaled attempt runs.
    assert_eq!(under.attempts, all);
    assert!(
        cu.p_value < 0.01 && cu.scale > 3.0 && cu.scale < 5.5,
        "{cu:?}"
    );
    let ratio = ru.noise_mm / (sigma.0 / 4.0);
    assert!((ratio - cu.scale).abs() < 1e-6, "{ratio} vs {}", cu.scale);
    // Whitening by a uniformly scaled covariance does not change the fit; the standard
    // deviations follow the raised level, so they match the honest ones.
    let sd = |s: &handsynth_synth::Solution| {
        s.identifiability
            .std_devs
            .iter()
            .filter_map(|x| x.direction)
            .fold(0.0, f64::max)
    };
    let (a, b) = (sd(&honest), sd(&under));
    assert!(
        b > 0.5 * a && b < 2.0 * a,
        "std devs {b:.3e} vs honest {a:.3e}"
    );
}

/// The same poses moved into random rigid frames, declared as in the model's frame (as a
/// thesis folder is read): with the default `pose_frame` auto every fit is the first one
/// moved by the same transform.
#[test]
fn any_rigid_frame_gives_the_same_fit() {
    let task = hand(41, 40);
    let opts = SolveOptions::default();
    let first = solve(&task, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for _ in 0..10 {
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let b = DualQuat::from_rotation_translation(
            &UnitQuaternion::from_scaled_axis(axis.normalize() * rng.random_range(0.3..3.0)),
            &Vector3::new(
                rng.random_range(-300.0..300.0),
                rng.random_range(-300.0..300.0),
                rng.random_range(-300.0..600.0),
            ),
        );
        let mut moved = task.clone();
        moved.pose_frame = PoseFrame::Model;
        for p in moved.poses.iter_mut().flatten().flatten() {
            *p = b * *p;
        }
        let sol = solve(&moved, &nominal_hand(), &opts, &mut |_| Control::Continue).unwrap();
        let back: Vec<_> = first
            .state
            .lines()
            .iter()
            .map(|l| b.transform_line(l))
            .collect();
        let errs = handsynth_synth::quality::axis_errors(
            &sol.problem.model.qualified_joint_names(),
            &sol.state.lines(),
            &sol.state.axes.iter().map(|x| x.point).collect::<Vec<_>>(),
            &back,
        );
        for e in errs {
            assert!(
                e.direction < 1e-6 && e.position < 1e-4,
                "{}: {:.2e} rad, {:.2e} mm",
                e.joint,
                e.direction,
                e.position
            );
        }
    }
}
