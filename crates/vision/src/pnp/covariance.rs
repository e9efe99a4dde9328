//! First-order covariance of a square marker's pose from its four corner observations.
//!
//! The pose error is `d = (w, v)` of `measured = true · D`, `D = (R(w), v)`: a rotation
//! vector `w` (rad) and a translation `v` (mm), both in the marker's (the nail's) own frame,
//! rows and columns `(wx, wy, wz, vx, vy, vz)`, the convention of the task file's
//! covariances and of the rigid fit's (`handsynth_dualquat::fit`). Each corner `X_i` of the
//! marker maps to the camera point `P_i = R exp(w) X_i + t + R v`, so
//! `∂P_i/∂(w, v) = [−R [X_i]× | R]`; with `∂π/∂P` the projection's 2x3 derivative (distortion
//! included, by central differences), `J_i = ∂π/∂P · [−R [X_i]× | R]` and independent
//! isotropic pixel noise of variance `σ²` on each corner coordinate gives
//! `Cov(d) ≈ σ² (Σ J_iᵀ J_i)⁻¹`.
//!
//! What this captures: a frontal marker's tilt is poorly measured (the corners move only to
//! second order), its in-plane position well; a small or distant marker is worse than a large
//! or near one. What it does not: the two-fold ambiguity of a near-frontal square (the other
//! minimum, see [`super::PoseEstimate::alternative`]) is a global error, not a local one.

use nalgebra::{Matrix3, Matrix6, Point2, SMatrix, Vector3};

use crate::camera::Camera;

use super::square_corners;

/// Relative step of the central differences of the projection (times the point's distance).
const PROJECTION_STEP: f64 = 1e-6;

/// The information matrix `Σ J_iᵀ J_i` (px⁻² per unit noise variance) of the pose
/// `(rotation, translation)` (`camera_from_marker`) of a square of side `side_mm` seen
/// through `project` (a camera-frame point to pixels, `None` behind the camera); `None` when a
/// corner does not project or a derivative is not finite.
pub fn square_pose_information(
    project: &impl Fn(&Vector3<f64>) -> Option<Point2<f64>>,
    rotation: &Matrix3<f64>,
    translation: &Vector3<f64>,
    side_mm: f64,
) -> Option<Matrix6<f64>> {
    let mut info = Matrix6::zeros();
    for x in square_corners(side_mm) {
        let p = rotation * x + translation;
        let h = PROJECTION_STEP * p.norm().max(1.0);
        let mut dpi = SMatrix::<f64, 2, 3>::zeros();
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let a = project(&(p + e))?;
            let b = project(&(p - e))?;
            dpi[(0, k)] = (a.x - b.x) / (2.0 * h);
            dpi[(1, k)] = (a.y - b.y) / (2.0 * h);
        }
        let mut dp = SMatrix::<f64, 3, 6>::zeros();
        dp.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-(rotation * x.cross_matrix())));
        dp.fixed_view_mut::<3, 3>(0, 3).copy_from(rotation);
        let j = dpi * dp;
        info += j.transpose() * j;
    }
    info.iter().all(|v| v.is_finite()).then_some(info)
}

/// `σ² (Σ J_iᵀ J_i)⁻¹` (see the module docs) for the pose of a square of side `side_mm` seen
/// by `camera`, with corner noise `sigma_px` (px, per coordinate); `None` when the information
/// matrix is singular, a corner does not project, or `sigma_px` is not positive and finite.
pub fn square_pose_covariance(
    camera: &Camera,
    rotation: &Matrix3<f64>,
    translation: &Vector3<f64>,
    side_mm: f64,
    sigma_px: f64,
) -> Option<Matrix6<f64>> {
    covariance_from_information(
        &square_pose_information(
            &|p: &Vector3<f64>| camera.project(p),
            rotation,
            translation,
            side_mm,
        )?,
        sigma_px,
    )
}

/// `σ² I⁻¹`, symmetrised; `None` when `info` has no Cholesky factor or `sigma_px` is not
/// positive and finite.
pub fn covariance_from_information(info: &Matrix6<f64>, sigma_px: f64) -> Option<Matrix6<f64>> {
    if !(sigma_px.is_finite() && sigma_px > 0.0) {
        return None;
    }
    let inv = info.cholesky()?.inverse();
    let c = (inv + inv.transpose()) * (0.5 * sigma_px * sigma_px);
    c.iter().all(|v| v.is_finite()).then_some(c)
}

/// The covariance of the error of `est.best` (the reported pose) for a square of side
/// `side_mm` seen through `project`, with corner noise `sigma_px`: the local first-order
/// covariance at the best minimum, plus the second moment that the other minimum adds when it
/// explains the corners nearly as well. With `p` the other minimum's posterior probability
/// under Gaussian corner noise, `p = 1 / (1 + exp((E_alt − E_best) / 2σ²))` (`E`: the sums of
/// squared corner residuals, px²), and `Δ` the pose error between the two minima, the error
/// about the reported pose has second moment `Σ_best + p Δ Δᵀ` (the mixture of the two
/// minima, moment-matched about the reported one). `None` as for
/// [`covariance_from_information`].
pub fn estimate_covariance(
    project: impl Fn(&Vector3<f64>) -> Option<Point2<f64>>,
    est: &super::PoseEstimate,
    side_mm: f64,
    sigma_px: f64,
) -> Option<Matrix6<f64>> {
    let b = &est.best;
    let info = square_pose_information(&project, &b.rotation, &b.translation, side_mm)?;
    let cov_best = covariance_from_information(&info, sigma_px)?;
    let Some(a) = &est.alternative else {
        return Some(cov_best);
    };
    let Some(cov_alt) = square_pose_information(&project, &a.rotation, &a.translation, side_mm)
        .and_then(|i| covariance_from_information(&i, sigma_px))
    else {
        return Some(cov_best);
    };
    // Laplace weights of the two minima: exp(−E / 2σ²) · sqrt(det Σ), in logs.
    let log_w = |rms: f64, c: &Matrix6<f64>| {
        -4.0 * rms * rms / (2.0 * sigma_px * sigma_px) + 0.5 * c.determinant().max(0.0).ln()
    };
    let z = log_w(a.reprojection_px, &cov_alt) - log_w(b.reprojection_px, &cov_best);
    let p = 1.0 / (1.0 + (-z).exp());
    if !(p.is_finite() && p > 0.0) {
        return Some(cov_best);
    }
    let d = pose_error((&a.rotation, &a.translation), (&b.rotation, &b.translation));
    let cov = cov_best * (1.0 - p) + (cov_alt + d * d.transpose()) * p;
    cov.iter().all(|v| v.is_finite()).then_some(cov)
}

/// The error `d = (w, v)` of `measured` against `truth` (both `camera_from_marker` as
/// rotation and translation), in the convention of the module docs:
/// `w = log(R_trueᵀ R_measured)`, `v = R_trueᵀ (t_measured − t_true)`.
pub fn pose_error(
    truth: (&Matrix3<f64>, &Vector3<f64>),
    measured: (&Matrix3<f64>, &Vector3<f64>),
) -> nalgebra::Vector6<f64> {
    let dr = truth.0.transpose() * measured.0;
    let w = nalgebra::Rotation3::from_matrix_unchecked(dr).scaled_axis();
    let v = truth.0.transpose() * (measured.1 - truth.1);
    nalgebra::Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn pinhole(f: f64) -> impl Fn(&Vector3<f64>) -> Option<Point2<f64>> {
        move |p: &Vector3<f64>| (p.z > 0.0).then(|| Point2::new(f * p.x / p.z, f * p.y / p.z))
    }

    #[test]
    fn frontal_tilt_is_worse_measured_than_position_and_small_markers_are_worse() {
        let face = *Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI).matrix();
        let t = Vector3::new(0.0, 0.0, 100.0);
        let info = square_pose_information(&pinhole(1000.0), &face, &t, 10.0).expect("info");
        let c = covariance_from_information(&info, 1.0).expect("cov");
        // The tilt about x as the displacement of the marker's edge (sd × half side, mm)
        // against the in-plane position x (sd, mm): a frontal tilt moves the corners only
        // through perspective, so it is measured several times worse.
        assert!(c[(0, 0)].sqrt() * 5.0 > 5.0 * c[(3, 3)].sqrt(), "{c}");
        let small = square_pose_information(&pinhole(1000.0), &face, &t, 5.0).expect("info");
        let cs = covariance_from_information(&small, 1.0).expect("cov");
        // A smaller marker: its rotation and depth are worse measured; its in-plane position
        // (every corner moves alike) is not.
        for i in [0, 1, 2, 5] {
            assert!(
                cs[(i, i)] > 1.5 * c[(i, i)],
                "diagonal {i}: {} vs {}",
                cs[(i, i)],
                c[(i, i)]
            );
        }
        for i in [3, 4] {
            assert!((cs[(i, i)] / c[(i, i)] - 1.0).abs() < 1e-6, "diagonal {i}");
        }
    }

    #[test]
    fn pose_error_is_zero_at_the_truth_and_recovers_a_known_perturbation() {
        let r = *Rotation3::from_euler_angles(0.3, -0.2, 1.1).matrix();
        let t = Vector3::new(5.0, -3.0, 200.0);
        assert!(pose_error((&r, &t), (&r, &t)).norm() < 1e-15);
        let w = Vector3::new(1e-3, -2e-3, 5e-4);
        let v = Vector3::new(0.1, 0.2, -0.3);
        let rm = r * *Rotation3::from_scaled_axis(w).matrix();
        let tm = t + r * v;
        let d = pose_error((&r, &t), (&rm, &tm));
        assert!(
            (d.fixed_rows::<3>(0) - w).norm() < 1e-12 && (d.fixed_rows::<3>(3) - v).norm() < 1e-12
        );
    }

    #[test]
    fn non_positive_noise_or_a_corner_behind_the_camera_gives_none() {
        let t = Vector3::new(0.0, 0.0, 100.0);
        let info = square_pose_information(&pinhole(1000.0), &Matrix3::identity(), &t, 10.0)
            .expect("info");
        assert!(covariance_from_information(&info, 0.0).is_none());
        assert!(covariance_from_information(&info, f64::NAN).is_none());
        let behind = Vector3::new(0.0, 0.0, -100.0);
        assert!(
            square_pose_information(&pinhole(1000.0), &Matrix3::identity(), &behind, 10.0)
                .is_none()
        );
    }
}
