//! Least-squares rigid fit of point sets (Kabsch / Umeyama without scale) and the
//! first-order covariance of the fitted pose.
//!
//! [`rigid_fit`] finds the pose `T = (R, t)` minimising `Σ |R a_i + t − b_i|²` by the SVD of
//! the centred cross-covariance (Kabsch 1976, with Umeyama's 1991 reflection correction).
//! nalgebra has no such routine, and the few crates that offer one either take `f32`
//! matrices or bring a whole point-cloud registration framework for these twenty lines.
//!
//! [`rigid_fit_information`] gives the Gauss–Newton information matrix `JᵀJ` of that fit in
//! the pose's own frame: with the error convention `measured = true · D`, `D = (R(w), v)`,
//! `d = (w, v)` (rotation vector in rad, translation in mm, both in the frame of the points
//! `a_i`), independent isotropic noise of variance `σ²` on every `b_i` gives
//! `Cov(d) ≈ σ² (JᵀJ)⁻¹` to first order ([`rigid_fit_covariance`]).

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};

use crate::{DualQuat, Error};

/// Relative size of the second singular value of the centred point set below which its
/// points count as collinear (the rotation about their line is not determined).
pub const COLLINEAR_TOLERANCE: f64 = 1e-9;

/// The result of [`rigid_fit`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidFit {
    /// `T` with `b_i ≈ T a_i` (`T` maps the frame of the `a_i` into the frame of the `b_i`).
    pub pose: DualQuat,
    /// The residual sum of squares `Σ |T a_i − b_i|²` (mm²).
    pub rss: f64,
}

/// The pose `T` minimising `Σ |T a_i − b_i|²` over rigid motions (no scale).
///
/// Refused (never a panic): fewer than three pairs, `a` and `b` of different lengths,
/// non-finite coordinates, or points of `a` or of `b` that are collinear within
/// [`COLLINEAR_TOLERANCE`] (the rotation about their line would be arbitrary).
pub fn rigid_fit(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Result<RigidFit, Error> {
    if a.len() != b.len() {
        return Err(Error::PointCount {
            found: b.len(),
            expected: a.len(),
        });
    }
    if a.len() < 3 {
        return Err(Error::TooFewPoints { found: a.len() });
    }
    if a.iter().chain(b).any(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(Error::NotFinite);
    }
    let n = a.len() as f64;
    let ca = a.iter().sum::<Vector3<f64>>() / n;
    let cb = b.iter().sum::<Vector3<f64>>() / n;
    check_spread(a.iter().map(|p| p - ca))?;
    check_spread(b.iter().map(|p| p - cb))?;
    // H = Σ (b_i − cb)(a_i − ca)ᵀ;  R = U diag(1, 1, det(U Vᵀ)) Vᵀ.
    let h: Matrix3<f64> = a
        .iter()
        .zip(b)
        .map(|(p, q)| (q - cb) * (p - ca).transpose())
        .sum();
    let svd = h.svd(true, true);
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(Error::Collinear),
    };
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    let t = cb - r * ca;
    let pose = DualQuat::try_from_rotation_matrix(&r, &t)?;
    let rss = a
        .iter()
        .zip(b)
        .map(|(p, q)| (r * p + t - q).norm_squared())
        .sum();
    Ok(RigidFit { pose, rss })
}

/// Refuses a centred point set whose second singular value is below
/// [`COLLINEAR_TOLERANCE`] times its first (all points on one line, or one point).
fn check_spread(centred: impl Iterator<Item = Vector3<f64>>) -> Result<(), Error> {
    let s: Matrix3<f64> = centred.map(|p| p * p.transpose()).sum();
    let mut ev: Vec<f64> = s
        .symmetric_eigenvalues()
        .iter()
        .map(|e| e.max(0.0))
        .collect();
    ev.sort_by(|x, y| y.total_cmp(x));
    // Eigenvalues of the scatter are squared singular values.
    if ev[0] <= 0.0 || (ev[1] / ev[0]).sqrt() < COLLINEAR_TOLERANCE {
        return Err(Error::Collinear);
    }
    Ok(())
}

/// The information matrix `JᵀJ = Σ A_iᵀ A_i`, `A_i = [−[a_i]× | I]`, of a rigid fit to the
/// points `a` (in the frame the pose maps from), for the error `d = (w, v)` of
/// `measured = true · D` (see the module docs). Rows and columns `(wx, wy, wz, vx, vy, vz)`.
pub fn rigid_fit_information(a: &[Vector3<f64>]) -> Matrix6<f64> {
    let mut info = Matrix6::zeros();
    for p in a {
        let mut j = SMatrix::<f64, 3, 6>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-p.cross_matrix()));
        j.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        info += j.transpose() * j;
    }
    info
}

/// The first-order covariance `σ² (JᵀJ)⁻¹` of the pose error `d = (w, v)` of a rigid fit to
/// the points `a` with isotropic noise of variance `sigma2` (mm²) on each measured point;
/// `None` when `JᵀJ` is singular (collinear points) or `sigma2` is not positive and finite.
pub fn rigid_fit_covariance(a: &[Vector3<f64>], sigma2: f64) -> Option<Matrix6<f64>> {
    if !(sigma2.is_finite() && sigma2 > 0.0) {
        return None;
    }
    let inv = rigid_fit_information(a).cholesky()?.inverse();
    // Symmetrise away the rounding of the inverse.
    Some((inv + inv.transpose()) * (0.5 * sigma2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::UnitQuaternion;

    fn cluster() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(-4.0, -2.0, 0.5),
            Vector3::new(4.0, -2.0, -0.5),
            Vector3::new(0.0, 4.0, 0.0),
            Vector3::new(1.0, 0.0, 3.0),
        ]
    }

    fn pose() -> DualQuat {
        DualQuat::from_rotation_translation(
            &UnitQuaternion::from_scaled_axis(Vector3::new(0.7, -1.9, 2.4)),
            &Vector3::new(120.0, -35.0, 410.0),
        )
    }

    #[test]
    fn noise_free_points_give_the_pose_exactly() {
        let a = cluster();
        let t = pose();
        for k in 3..=4 {
            let b: Vec<_> = a[..k].iter().map(|p| t.transform_point(p)).collect();
            let fit = rigid_fit(&a[..k], &b).expect("fit");
            let (dr, dt) = crate::pose_distance(&fit.pose, &t);
            assert!(dr < 1e-13 && dt < 1e-11, "{k} points: {dr} rad, {dt} mm");
            assert!(fit.rss < 1e-20, "{}", fit.rss);
        }
    }

    #[test]
    fn a_reflected_point_set_still_gives_a_rotation() {
        // b is a mirror image of a: the best rotation, not the reflection.
        let a = cluster();
        let b: Vec<_> = a.iter().map(|p| Vector3::new(-p.x, p.y, p.z)).collect();
        let fit = rigid_fit(&a, &b).expect("fit");
        assert!(fit.pose.is_unit(1e-12));
        assert!(fit.rss > 1.0);
    }

    #[test]
    fn degenerate_input_is_refused() {
        let a = cluster();
        let line: Vec<_> = (0..4)
            .map(|i| Vector3::new(i as f64, 2.0 * i as f64, 0.0))
            .collect();
        assert_eq!(rigid_fit(&line, &line), Err(Error::Collinear));
        assert_eq!(rigid_fit(&a, &line), Err(Error::Collinear));
        assert_eq!(
            rigid_fit(&a[..2], &a[..2]),
            Err(Error::TooFewPoints { found: 2 })
        );
        assert_eq!(
            rigid_fit(&a, &a[..3]),
            Err(Error::PointCount {
                found: 3,
                expected: 4
            })
        );
        let mut bad = a.clone();
        bad[1].y = f64::NAN;
        assert_eq!(rigid_fit(&a, &bad), Err(Error::NotFinite));
        assert!(rigid_fit_covariance(&line, 1.0).is_none());
        assert!(rigid_fit_covariance(&a, 0.0).is_none());
    }

    #[test]
    fn information_matches_a_numerical_jacobian() {
        let a = cluster();
        let t = pose();
        // r_i(d) = T D(d) a_i expressed in T's frame; J = ∂r/∂d at 0.
        let h = 1e-6;
        let mut j = nalgebra::DMatrix::<f64>::zeros(3 * a.len(), 6);
        for c in 0..6 {
            let mut d = [0.0; 6];
            d[c] = h;
            let dq = DualQuat::from_rotation_translation(
                &UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])),
                &Vector3::new(d[3], d[4], d[5]),
            );
            d[c] = -h;
            let dm = DualQuat::from_rotation_translation(
                &UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])),
                &Vector3::new(d[3], d[4], d[5]),
            );
            for (i, p) in a.iter().enumerate() {
                let plus = t
                    .inverse_unit()
                    .transform_point(&(t * dq).transform_point(p));
                let minus = t
                    .inverse_unit()
                    .transform_point(&(t * dm).transform_point(p));
                let col = (plus - minus) / (2.0 * h);
                for (r, v) in col.iter().enumerate() {
                    j[(3 * i + r, c)] = *v;
                }
            }
        }
        let num = j.transpose() * &j;
        let info = rigid_fit_information(&a);
        for r in 0..6 {
            for c in 0..6 {
                assert_relative_eq!(num[(r, c)], info[(r, c)], epsilon = 1e-6);
            }
        }
    }

    /// Monte Carlo: with Gaussian marker noise of known σ, the Mahalanobis distance of the
    /// fitted pose's error under `σ² (JᵀJ)⁻¹` has the mean of a χ² with 6 degrees of freedom.
    #[test]
    fn covariance_is_consistent_with_injected_noise() {
        use rand::{Rng, SeedableRng};
        let a = cluster();
        let t = pose();
        let sigma = 0.05;
        let cov = rigid_fit_covariance(&a, sigma * sigma).expect("cov");
        let inv = cov.try_inverse().expect("invertible");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let normal = rand_distr::Normal::new(0.0, sigma).expect("normal");
        let trials = 4000;
        let mut sum = 0.0;
        for _ in 0..trials {
            let b: Vec<_> = a
                .iter()
                .map(|p| t.transform_point(p) + Vector3::from_fn(|_, _| rng.sample(normal)))
                .collect();
            let fit = rigid_fit(&a, &b).expect("fit");
            // D = true⁻¹ · measured, d = (log R_D, t_D).
            let dd = t.inverse_unit() * fit.pose;
            let w = dd.rotation().scaled_axis();
            let v = dd.translation();
            let d = nalgebra::Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
            sum += (d.transpose() * inv * d)[0];
        }
        let mean = sum / trials as f64;
        // χ²₆ has mean 6 and variance 12: the mean of 4000 has σ ≈ 0.055.
        assert!((mean - 6.0).abs() < 0.3, "mean Mahalanobis {mean}");
    }
}
