//! Tracked observations to a task: the poses of the chosen frames, one branch per finger in
//! the model's order, and each pose's error covariance.
//!
//! The covariance of a pose is that of [`crate::pnp::covariance::estimate_covariance`] at the
//! pose the tracker chose (with the other planar minimum's share when it explains the corners
//! nearly as well), for corner noise `σ` pooled over the sequence: each good observation's
//! four corners leave `8 − 6 = 2` degrees of freedom, so
//! `σ² = Σ 4 rms² / Σ 2` over the good observations (`rms`: the chosen pose's RMS corner
//! reprojection error, px), floored at [`MIN_CORNER_SIGMA_PX`].

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::task::{PoseCovariance, PoseFrame, Task, TASK_SCHEMA};
use nalgebra::Matrix3;

use super::{Finger, FrameObservation, MarkerObservation, Quality};
use crate::camera::Camera;
use crate::pnp::covariance::estimate_covariance;
use crate::pnp::{solve_square_px, PoseCandidate, PoseEstimate, PoseMethod};

/// Smallest pooled corner noise, px: rendered or rounded corners can fit their pose almost
/// exactly, and a covariance of nearly zero would claim more than any detector delivers.
pub const MIN_CORNER_SIGMA_PX: f64 = 0.05;

/// The corner noise σ (px) pooled over the good observations of `frames` (see the module
/// docs); `None` without a good observation.
pub fn pooled_corner_sigma(frames: &[FrameObservation]) -> Option<f64> {
    let (mut ss, mut dof) = (0.0, 0.0);
    for m in frames.iter().flat_map(|f| &f.markers) {
        if m.quality == Quality::Good && m.reprojection_px.is_finite() {
            ss += 4.0 * m.reprojection_px * m.reprojection_px;
            dof += 2.0;
        }
    }
    (dof > 0.0).then(|| (ss / dof).sqrt().max(MIN_CORNER_SIGMA_PX))
}

/// The task of the frames `keep` (indices into `frames`, named `names[index]`): for each
/// finger of [`Finger::ALL`] (the model's branch order) its pose in each kept frame where it
/// was seen with good quality (or at all, with `keep_flagged`), `None` elsewhere, and each
/// pose's covariance (see the module docs) for a marker of side `side_mm` seen by `camera`.
/// A pose whose covariance cannot be formed (a corner that does not project, no good
/// observation to pool the noise from) has none; the task then carries covariances only
/// where they exist.
pub fn task_from_frames(
    frames: &[FrameObservation],
    names: &[String],
    keep: &[usize],
    keep_flagged: bool,
    camera: &Camera,
    side_mm: f64,
) -> Task {
    let sigma = pooled_corner_sigma(frames);
    let usable = |f: &FrameObservation, finger: Finger| {
        f.finger(finger)
            .filter(|m| keep_flagged || m.quality == Quality::Good)
            .copied()
    };
    let mut poses: Vec<Vec<Option<DualQuat>>> = Vec::with_capacity(5);
    let mut covariances: Vec<Vec<Option<PoseCovariance>>> = Vec::with_capacity(5);
    for finger in Finger::ALL {
        let mut p = Vec::with_capacity(keep.len());
        let mut c = Vec::with_capacity(keep.len());
        for &i in keep {
            let m = usable(&frames[i], finger);
            p.push(m.map(|m| m.camera_from_marker));
            c.push(m.and_then(|m| observation_covariance(&m, camera, side_mm, sigma?)));
        }
        poses.push(p);
        covariances.push(c);
    }
    let any_covariance = covariances.iter().flatten().any(Option::is_some);
    Task {
        schema: TASK_SCHEMA.to_string(),
        branches: Finger::ALL.iter().map(|f| f.name().to_string()).collect(),
        pose_frame: PoseFrame::Camera,
        frame_names: keep
            .iter()
            .map(|&i| {
                names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("frame {i}"))
            })
            .collect(),
        poses,
        covariances: if any_covariance {
            covariances
        } else {
            Vec::new()
        },
        truth: None,
    }
}

/// The covariance of one observation's chosen pose: both planar minima are solved again
/// from its corners, the one nearer the chosen pose stands for it, the other is its
/// alternative.
fn observation_covariance(
    m: &MarkerObservation,
    camera: &Camera,
    side_mm: f64,
    sigma_px: f64,
) -> Option<PoseCovariance> {
    let (rot, t) = (
        *m.camera_from_marker
            .rotation()
            .to_rotation_matrix()
            .matrix(),
        m.camera_from_marker.translation(),
    );
    let chosen = PoseCandidate {
        rotation: rot,
        translation: t,
        reprojection_px: m.reprojection_px,
    };
    let alternative = solve_square_px(camera, &m.corners_px, side_mm, PoseMethod::Ippe)
        .ok()
        .and_then(|est| {
            let angle = |c: &PoseCandidate| rotation_angle(&c.rotation, &rot);
            let mut cands: Vec<PoseCandidate> =
                std::iter::once(est.best).chain(est.alternative).collect();
            cands.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
            cands.into_iter().nth(1)
        });
    let est = PoseEstimate {
        best: chosen,
        alternative,
    };
    let c = estimate_covariance(
        |p: &nalgebra::Vector3<f64>| camera.project(p),
        &est,
        side_mm,
        sigma_px,
    )?;
    let out: PoseCovariance = std::array::from_fn(|i| std::array::from_fn(|j| c[(i, j)]));
    handsynth_kinematics::task::check_covariance(&out)
        .ok()
        .map(|()| out)
}

fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let c = ((a.transpose() * b).trace() - 1.0) / 2.0;
    c.clamp(-1.0, 1.0).acos()
}
