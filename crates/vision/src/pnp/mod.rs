//! Pose of a square marker from its four corners (the P4P problem, thesis §3.4, §3.5.5).
//!
//! The marker frame is centred on the black square, `x` along its first edge, `z` out of its
//! face (towards a camera that sees it), so that a marker seen face-on has
//! `R_camera_from_marker ≈ diag(1, −1, −1)`. Corners are in the order of OpenCV's
//! `SOLVEPNP_IPPE_SQUARE`: `(−s/2, s/2)`, `(s/2, s/2)`, `(s/2, −s/2)`, `(−s/2, −s/2)`, which a
//! camera sees clockwise on screen (positive shoelace area in pixel coordinates, `v` down).
//!
//! Three solvers, one entry point ([`solve_square`]):
//! * [`PoseMethod::Ippe`] — Infinitesimal Plane-based Pose Estimation \[1\]: both planar
//!   minima in closed form from the homography, each polished by Gauss-Newton on the image
//!   error. The default.
//! * [`PoseMethod::OrthogonalIteration`] — Lu, Hager, Mjolsness \[2\], started the classic way
//!   (weak perspective). Guarded: rotations are forced proper, but it returns the one minimum
//!   it reached, which is the mirror pose more often than not at large tilt (see the tests).
//! * [`PoseMethod::Rpp`] — Robust Pose Estimation from a Planar target, Schweighofer and
//!   Pinz \[3\]: OI, then the second minimum of the error along the ambiguity direction, OI from
//!   there, the lower error wins (thesis §3.5.5 "OI refined by RPE").
//!
//! Every solver returns both minima where it finds them ([`PoseEstimate`]), their image
//! errors and an ambiguity measure, so that a tracker can use the previous frame's pose to
//! choose between them ([`PoseEstimate::choose_with_prior`]).
//!
//! \[1\] T. Collins, A. Bartoli, "Infinitesimal Plane-Based Pose Estimation", IJCV 109, 2014.
//! \[2\] C.-P. Lu, G. D. Hager, E. Mjolsness, "Fast and globally convergent pose estimation
//!     from video images", IEEE TPAMI 22(6), 2000.
//! \[3\] G. Schweighofer, A. Pinz, "Robust pose estimation from a planar target", IEEE TPAMI
//!     28(12), 2006.

pub mod covariance;
mod ippe;
mod oi;

pub use oi::{orthogonal_iteration, OI_MAX_ITERATIONS, OI_TOLERANCE, RPP_SCAN_STEPS};

use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, Point2, Rotation3, UnitQuaternion, Vector3};

use crate::Camera;

/// Which P4P solver to use.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum PoseMethod {
    /// IPPE (Collins & Bartoli) with Gauss-Newton polish; both minima.
    #[default]
    Ippe,
    /// Orthogonal Iteration (Lu, Hager, Mjolsness), classic start; one minimum.
    OrthogonalIteration,
    /// OI followed by the Schweighofer-Pinz second-minimum search; both minima.
    Rpp,
}

/// A second minimum whose image error is within this factor of the best one's (plus
/// [`AMBIGUOUS_SLACK_PX`]) is a plausible pose: [`PoseEstimate::choose_with_prior`] then lets
/// the prior decide.
pub const AMBIGUOUS_RATIO: f64 = 2.0;

/// Absolute slack (px RMS) added to [`AMBIGUOUS_RATIO`] so that noise-free near-ties count
/// as ambiguous.
pub const AMBIGUOUS_SLACK_PX: f64 = 0.05;

/// Gauss-Newton iterations of the image-error polish.
pub const REFINE_ITERATIONS: usize = 10;

/// The marker's corners in its own frame (mm), in OpenCV `SOLVEPNP_IPPE_SQUARE` order.
pub fn square_corners(side_mm: f64) -> [Vector3<f64>; 4] {
    let h = 0.5 * side_mm;
    [
        Vector3::new(-h, h, 0.0),
        Vector3::new(h, h, 0.0),
        Vector3::new(h, -h, 0.0),
        Vector3::new(-h, -h, 0.0),
    ]
}

/// One pose hypothesis `camera_from_marker`, with its image error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseCandidate {
    /// `R_camera_from_marker`.
    pub rotation: Matrix3<f64>,
    /// `t_camera_from_marker` in mm (the marker centre in the camera frame).
    pub translation: Vector3<f64>,
    /// RMS reprojection error over the four corners, px.
    pub reprojection_px: f64,
}

impl PoseCandidate {
    /// As a unit dual quaternion.
    pub fn camera_from_marker(&self) -> DualQuat {
        let rot =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        DualQuat::from_rotation_translation(&rot, &self.translation)
    }

    /// The marker normal (its `z` axis) in the camera frame.
    pub fn normal(&self) -> Vector3<f64> {
        self.rotation.column(2).into_owned()
    }
}

/// The result of a P4P solve: the lower-error minimum and, where found, the other one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseEstimate {
    /// The minimum with the lower reprojection error.
    pub best: PoseCandidate,
    /// The other planar minimum, when the solver found one.
    pub alternative: Option<PoseCandidate>,
}

impl PoseEstimate {
    /// `best.reprojection_px / alternative.reprojection_px` in `[0, 1]`: near 1 both minima
    /// explain the corners equally well (the pose may flip); near 0 the choice is clear.
    /// 0 when there is no alternative. Errors below 1e-9 px count as 1e-9.
    pub fn ambiguity(&self) -> f64 {
        match &self.alternative {
            None => 0.0,
            Some(a) => {
                let e = |x: f64| x.max(1e-9);
                (e(self.best.reprojection_px) / e(a.reprojection_px)).min(1.0)
            }
        }
    }

    /// Angle (rad) between the two minima's rotations; 0 without an alternative.
    pub fn alternative_angle(&self) -> f64 {
        self.alternative.map_or(0.0, |a| {
            let r = self.best.rotation.transpose() * a.rotation;
            ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0).acos()
        })
    }

    /// True when the alternative is plausible by [`AMBIGUOUS_RATIO`] and [`AMBIGUOUS_SLACK_PX`].
    pub fn is_ambiguous(&self) -> bool {
        self.alternative.is_some_and(|a| {
            a.reprojection_px <= AMBIGUOUS_RATIO * self.best.reprojection_px + AMBIGUOUS_SLACK_PX
        })
    }

    /// The candidate to use when the previous frame's rotation `prior` is known: when the two
    /// minima are ambiguous ([`PoseEstimate::is_ambiguous`]), the one nearer the prior;
    /// otherwise the best. Returns it and whether the prior changed the choice.
    pub fn choose_with_prior(&self, prior: &Matrix3<f64>) -> (PoseCandidate, bool) {
        match self.alternative {
            Some(a) if self.is_ambiguous() => {
                let ang = |r: &Matrix3<f64>| ((prior.transpose() * r).trace() - 1.0) * 0.5;
                // Larger cosine = nearer.
                if ang(&a.rotation) > ang(&self.best.rotation) {
                    (a, true)
                } else {
                    (self.best, false)
                }
            }
            _ => (self.best, false),
        }
    }

    /// Swaps best and alternative when the alternative has the lower error.
    fn sorted(mut self) -> Self {
        if let Some(a) = self.alternative {
            if a.reprojection_px < self.best.reprojection_px {
                self.alternative = Some(self.best);
                self.best = a;
            }
        }
        self
    }
}

/// Why a pose could not be computed (an outcome of degenerate corners, not an input error).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PoseFailure {
    /// The four corners are collinear, coincident or not finite.
    #[error("degenerate corners (collinear, coincident or not finite)")]
    Degenerate,
    /// No solution puts the marker in front of the camera.
    #[error("no pose puts the marker in front of the camera")]
    BehindCamera,
}

/// Solves the pose of a square of side `side_mm` from its corners' *normalised, undistorted*
/// image coordinates (in [`square_corners`] order). Image errors are reported in pixels of a
/// camera with focal length `focal_px` (use `sqrt(fx fy)`).
pub fn solve_square(
    normalized: &[Point2<f64>; 4],
    side_mm: f64,
    focal_px: f64,
    method: PoseMethod,
) -> Result<PoseEstimate, PoseFailure> {
    if !normalized
        .iter()
        .all(|p| p.x.is_finite() && p.y.is_finite())
        || side_mm.is_nan()
        || side_mm <= 0.0
    {
        return Err(PoseFailure::Degenerate);
    }
    let model = square_corners(side_mm);
    let err = |r: &Matrix3<f64>, t: &Vector3<f64>| rms_error(&model, normalized, r, t) * focal_px;
    let make = |(r, t): (Matrix3<f64>, Vector3<f64>)| PoseCandidate {
        rotation: r,
        translation: t,
        reprojection_px: err(&r, &t),
    };
    let in_front = |c: &PoseCandidate| {
        model
            .iter()
            .all(|p| (c.rotation * p + c.translation).z > 0.0)
            && c.reprojection_px.is_finite()
    };
    let cands: Vec<PoseCandidate> = match method {
        PoseMethod::Ippe => {
            let sols = ippe::ippe_square(normalized, side_mm).ok_or(PoseFailure::Degenerate)?;
            sols.into_iter()
                .map(|(r, t)| make(refine(&model, normalized, r, t)))
                .collect()
        }
        PoseMethod::OrthogonalIteration => {
            let r0 =
                oi::weak_perspective_start(&model, normalized).ok_or(PoseFailure::Degenerate)?;
            let (r, t, _) = oi::orthogonal_iteration(&model, normalized, &r0);
            vec![make((r, t))]
        }
        // OI converges linearly and slowly near the minima; both are polished like IPPE's.
        PoseMethod::Rpp => oi::rpp(&model, normalized)
            .ok_or(PoseFailure::Degenerate)?
            .into_iter()
            .map(|(r, t)| make(refine(&model, normalized, r, t)))
            .collect(),
    };
    let mut good = cands.into_iter().filter(in_front);
    let best = good.next().ok_or(PoseFailure::BehindCamera)?;
    let alternative = good.next();
    Ok(PoseEstimate { best, alternative }.sorted())
}

/// [`solve_square`] from raw pixel corners: undistorts them with `camera`, solves, and
/// reports the reprojection error through the full camera model (distortion included)
/// against the raw corners.
pub fn solve_square_px(
    camera: &Camera,
    corners_px: &[Point2<f64>; 4],
    side_mm: f64,
    method: PoseMethod,
) -> Result<PoseEstimate, PoseFailure> {
    let n = corners_px.map(|p| camera.normalized_from_pixel(p));
    let focal = (camera.fx * camera.fy).sqrt();
    let mut est = solve_square(&n, side_mm, focal, method)?;
    let model = square_corners(side_mm);
    let px_err = |c: &mut PoseCandidate| {
        let mut s = 0.0;
        for (p, o) in model.iter().zip(corners_px) {
            match camera.project(&(c.rotation * p + c.translation)) {
                Some(q) => s += (q - o).norm_squared(),
                None => s = f64::INFINITY,
            }
        }
        c.reprojection_px = (s / 4.0).sqrt();
    };
    px_err(&mut est.best);
    if let Some(a) = est.alternative.as_mut() {
        px_err(a);
    }
    Ok(est.sorted())
}

/// RMS of the normalised image residuals of a pose.
pub(crate) fn rms_error(
    model: &[Vector3<f64>],
    image: &[Point2<f64>],
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
) -> f64 {
    let mut s = 0.0;
    for (p, u) in model.iter().zip(image) {
        let x = r * p + t;
        if x.z <= 0.0 {
            return f64::INFINITY;
        }
        s += (Point2::new(x.x / x.z, x.y / x.z) - u).norm_squared();
    }
    (s / model.len() as f64).sqrt()
}

/// Skew-symmetric matrix `[v]×`.
pub(crate) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Gauss-Newton (with Levenberg damping) on the normalised image error, rotation updated on
/// the left by `exp([ω]×)`. Keeps the start when no step lowers the error.
pub(crate) fn refine(
    model: &[Vector3<f64>],
    image: &[Point2<f64>],
    mut r: Matrix3<f64>,
    mut t: Vector3<f64>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let mut cost = rms_error(model, image, &r, &t);
    let mut lambda = 1e-6;
    for _ in 0..REFINE_ITERATIONS {
        let mut jtj = nalgebra::Matrix6::<f64>::zeros();
        let mut jtr = nalgebra::Vector6::<f64>::zeros();
        for (p, u) in model.iter().zip(image) {
            let rp = r * p;
            let x = rp + t;
            let iz = 1.0 / x.z;
            let res = nalgebra::Vector2::new(x.x * iz - u.x, x.y * iz - u.y);
            let dpi = nalgebra::Matrix2x3::new(iz, 0.0, -x.x * iz * iz, 0.0, iz, -x.y * iz * iz);
            let mut dx = nalgebra::Matrix3x6::<f64>::zeros();
            dx.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&rp)));
            dx.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&Matrix3::identity());
            let j = dpi * dx;
            jtj += j.transpose() * j;
            jtr += j.transpose() * res;
        }
        let mut improved = false;
        for _ in 0..6 {
            let mut a = jtj;
            for k in 0..6 {
                a[(k, k)] += lambda * (1.0 + jtj[(k, k)]);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let w = Vector3::new(step[0], step[1], step[2]);
            let r_new = Rotation3::new(w).matrix() * r;
            let t_new = t + Vector3::new(step[3], step[4], step[5]);
            let c_new = rms_error(model, image, &r_new, &t_new);
            if c_new < cost {
                r = r_new;
                t = t_new;
                let rel = (cost - c_new) / cost.max(1e-300);
                cost = c_new;
                lambda = (lambda * 0.1).max(1e-12);
                improved = rel > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (r, t)
}

/// Projects `m` onto SO(3) (nearest proper rotation in the Frobenius norm).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let d = (u * vt).determinant().signum();
    Some(u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt)
}

#[cfg(test)]
mod tests;
