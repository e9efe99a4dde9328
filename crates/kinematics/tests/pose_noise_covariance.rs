//! Pose noise drawn from a covariance has that covariance, in the convention the task's
//! covariances define (`measured = true * D`, `D` in the nail frame).

use handsynth_kinematics::{
    add_pose_noise, add_pose_noise_with_covariance, diagonal_pose_covariance, generate_task,
    nominal_hand, rng_for, GenOptions, PoseCovariance, Task,
};
use nalgebra::{Matrix6, Vector6};

/// An anisotropic covariance with correlations between and within rotation and translation:
/// `A Aᵀ + diag` for a fixed `A` (rad², rad·mm, mm²).
fn correlated() -> PoseCovariance {
    let a = Matrix6::from_fn(|i, j| {
        let s = if i < 3 { 2e-3 } else { 0.4 };
        s * (((i * 7 + j * 3) % 5) as f64 - 2.0) / 2.0
    });
    let d = Matrix6::from_diagonal(&Vector6::new(1e-6, 4e-6, 2e-6, 0.01, 0.04, 0.02));
    let m = a * a.transpose() + d;
    let mut c = [[0.0; 6]; 6];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = 0.5 * (m[(i, j)] + m[(j, i)]);
        }
    }
    c
}

fn clean(poses: usize) -> Task {
    let o = GenOptions {
        poses,
        ..Default::default()
    };
    generate_task(&nominal_hand(), &o, &mut rng_for(11, 0))
}

/// The errors `d = (w, v)` with `measured = true * D`, `D = (R(w), v)`.
fn errors(clean: &Task, noisy: &Task) -> Vec<Vector6<f64>> {
    let mut out = Vec::new();
    for (cb, nb) in clean.poses.iter().zip(&noisy.poses) {
        for (c, n) in cb.iter().zip(nb) {
            let (c, n) = (c.expect("observed"), n.expect("observed"));
            let d = c.inverse_unit() * n;
            let w = d.rotation().scaled_axis();
            let v = d.translation();
            out.push(Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z));
        }
    }
    out
}

#[test]
fn empirical_covariance_matches_within_sampling_error() {
    let c = correlated();
    let base = clean(2000);
    let mut noisy = base.clone();
    add_pose_noise_with_covariance(&mut noisy, &c, &mut rng_for(11, 2)).expect("noise");
    let d = errors(&base, &noisy);
    let n = d.len() as f64;
    assert_eq!(d.len(), 10_000);
    let mean = d.iter().sum::<Vector6<f64>>() / n;
    let s = d
        .iter()
        .map(|x| (x - mean) * (x - mean).transpose())
        .sum::<Matrix6<f64>>()
        / (n - 1.0);
    for i in 0..6 {
        // The mean is zero within 5 standard errors.
        assert!(
            mean[i].abs() < 5.0 * (c[i][i] / n).sqrt(),
            "mean {i}: {}",
            mean[i]
        );
        for j in 0..6 {
            // Var(s_ij) = (c_ii c_jj + c_ij²) / n for Gaussian samples.
            let se = ((c[i][i] * c[j][j] + c[i][j] * c[i][j]) / n).sqrt();
            assert!(
                (s[(i, j)] - c[i][j]).abs() < 5.0 * se,
                "entry ({i}, {j}): sample {} vs {} (se {se})",
                s[(i, j)],
                c[i][j]
            );
        }
    }
    // The correlations are really there (this matrix is not nearly diagonal).
    let corr = |i: usize, j: usize| c[i][j] / (c[i][i] * c[j][j]).sqrt();
    assert!((0..6).any(|i| (0..6).any(|j| i != j && corr(i, j).abs() > 0.5)));
    // Every observed pose carries the covariance.
    assert!(noisy.covariances.iter().flatten().all(|x| x == &Some(c)));
    noisy.validate("noisy").expect("valid");
    assert_eq!(noisy.truth, base.truth);
}

#[test]
fn isotropic_noise_is_the_diagonal_case_in_the_same_convention() {
    let (mm, rad) = (0.3, 0.3f64.to_radians());
    let base = clean(50);
    let mut a = base.clone();
    add_pose_noise(&mut a, mm, rad, &mut rng_for(3, 2)).expect("noise");
    let mut b = base.clone();
    let c = diagonal_pose_covariance(mm, rad);
    assert_eq!(c[0][0], rad * rad);
    assert_eq!(c[5][5], mm * mm);
    assert_eq!(c[0][3], 0.0);
    add_pose_noise_with_covariance(&mut b, &c, &mut rng_for(3, 2)).expect("noise");
    for (x, y) in errors(&base, &a).iter().zip(&errors(&base, &b)) {
        assert!((x - y).norm() < 1e-12, "{x} vs {y}");
    }
    assert!(
        a.covariances.is_empty(),
        "add_pose_noise writes no covariances"
    );
}

#[test]
fn a_bad_covariance_is_refused() {
    let mut c = correlated();
    c[1][4] += 1.0;
    let mut t = clean(3);
    let e = add_pose_noise_with_covariance(&mut t, &c, &mut rng_for(0, 2)).expect_err("refused");
    assert!(e.to_string().contains("not symmetric"), "{e}");
    assert_eq!(t, clean(3), "the task is left as it was");
}
