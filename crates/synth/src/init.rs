//! Initialisation of the unknowns from a model (thesis §5.3: the thesis drew the angles at
//! random in the joint ranges; we solve for them).
//!
//! The data are absolute nail (marker) poses `T_jk`, in an unknown frame (a camera's), with
//! unknown marker mountings: `T_jk = B · FK_k(q_j) · M_k`, where `B` is the constant
//! `data_from_model` transform, `FK_k` the initial model's forward kinematics and `M_k` the
//! marker's pose on nail `k` (its in-plane rotation by a multiple of 90° for a square marker,
//! a small tilt and offset). The relative displacements `P_1j` do not depend on `M_k`, but
//! inverse kinematics on absolute poses does, so we estimate all three by alternation:
//!
//! 1. angles at mid-range; `B` the identity (poses in the model frame) or the rigid
//!    alignment (Kabsch) of the model's nail positions to the measured ones (camera frame);
//! 2. per frame, inverse kinematics on the nail positions and normals only (insensitive
//!    to the marker's unknown in-plane rotation: the roll residual is dropped), damped
//!    towards mid-range (25 equations, 26 unknowns for the hand), then `B` again from all
//!    frames; twice;
//! 3. `M_k` as the average of `(B FK_k(q_j))⁻¹ T_jk` over frames (no 90° snapping needed:
//!    the average is a full 6-DoF estimate);
//! 4. per frame, inverse kinematics on the full poses, then `B` and `M_k` re-estimated;
//!    three rounds.
//!
//! Each inverse kinematics round is the design-equation problem itself with every axis
//! held fixed (so one Levenberg-Marquardt over the angles, frames in parallel). Finally the
//! axes are moved to the configuration of frame 1 and mapped into the data's frame
//! (`fk::reconfigured`), and the relative angles are `q_j − q_1`.

use handsynth_dualquat::nalgebra::{Matrix3, UnitQuaternion, Vector3};
use handsynth_dualquat::{DualQuat, Line};
use handsynth_kinematics::{axes_at, fk_all, Task, TreeModel};

use crate::lm::{levenberg_marquardt, Control, LmOptions};
use crate::problem::{Axis, Problem, State};
use crate::Error;

/// What the initialisation found.
#[derive(Clone, Debug)]
pub struct Initial {
    /// The unknowns for the solver.
    pub state: State,
    /// `data_from_model`.
    pub base: DualQuat,
    /// Per branch: `nail_from_marker`.
    pub mounts: Vec<DualQuat>,
    /// Absolute angles of the initial model per frame (frame 1 included).
    pub angles: Vec<Vec<f64>>,
    /// RMS nail position error of the initial model after inverse kinematics, mm.
    pub rms_position: f64,
}

/// Average of rigid displacements: sign-aligned, normalised rotation sum and mean
/// translation.
pub(crate) fn average_pose(poses: &[DualQuat]) -> DualQuat {
    let Some(first) = poses.first() else {
        return DualQuat::identity();
    };
    let r0 = first.rotation();
    let mut q = handsynth_dualquat::nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0);
    let mut t = Vector3::zeros();
    for p in poses {
        let r = p.rotation();
        let r = if r.dot(&r0) < 0.0 {
            -*r.quaternion()
        } else {
            *r.quaternion()
        };
        q += r;
        t += p.translation();
    }
    let n = poses.len() as f64;
    DualQuat::from_rotation_translation(&UnitQuaternion::new_normalize(q), &(t / n))
}

/// Rigid alignment `B` minimising `Σ |B a_i − b_i|²` (Kabsch).
pub(crate) fn kabsch(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> DualQuat {
    let n = a.len().max(1) as f64;
    let ca: Vector3<f64> = a.iter().sum::<Vector3<f64>>() / n;
    let cb: Vector3<f64> = b.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (x, y) in a.iter().zip(b) {
        h += (y - cb) * (x - ca).transpose();
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return DualQuat::from_translation(&(cb - ca));
    };
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = u * d * vt;
    let rq = UnitQuaternion::from_matrix(&r);
    DualQuat::from_rotation_translation(&rq, &(cb - rq * ca))
}

// The anchor points of the axes live in the kinematics crate; this path stays for the
// callers of `handsynth_synth::init::anchors`.
pub use handsynth_kinematics::anchors;

/// Plateau stop of every inverse-kinematics round: less than 0.1 % lower cost in 5 iterations.
const IK_PLATEAU_WINDOW: usize = 5;
const IK_PLATEAU_REDUCTION: f64 = 1e-3;

/// Inverse kinematics of every frame: the design-equation problem with the axes of
/// `model` (mapped by `base`) held fixed, tools `base · tool_k · mount_k`, frames `0..m`.
#[allow(clippy::too_many_arguments)]
fn ik_round(
    model: &TreeModel,
    task: &Task,
    base: &DualQuat,
    mounts: &[DualQuat],
    q: &mut [Vec<f64>],
    rot_scale: f64,
    ignore_roll: bool,
    target: &[f64],
    damping: f64,
) -> Result<(), Error> {
    let lines: Vec<Line> = model
        .axes()
        .iter()
        .map(|l| base.transform_line(l))
        .collect();
    let tools: Vec<DualQuat> = model
        .branches
        .iter()
        .zip(mounts)
        .map(|(b, m)| *base * b.tool * *m)
        .collect();
    let mut p = Problem::for_ik(model, task, &tools, rot_scale)?;
    p.set_angle_prior(Some((target.to_vec(), damping)));
    p.ignore_roll = ignore_roll;
    let (lo, hi) = model.limits();
    p.limits = Some((lo, hi, 1e4));
    let near = anchors(model, &vec![0.0; model.dof()]);
    let axes = lines
        .iter()
        .zip(&near)
        .map(|(l, n)| Axis::from_line(l, &base.transform_point(n)))
        .collect();
    let st = State {
        axes,
        angles: q.to_vec(),
        offsets: Vec::new(),
    };
    // Each round only feeds the next estimate of the base and mountings, and without a
    // plateau stop every round creeps for its whole iteration budget after its first tens
    // of iterations; the stop saves most of that time at practically the same initial RMS.
    let opts = LmOptions {
        max_iterations: 100,
        tolerance: 1e-10,
        plateau_window: IK_PLATEAU_WINDOW,
        plateau_reduction: IK_PLATEAU_REDUCTION,
        ..LmOptions::default()
    };
    let (st, _) = levenberg_marquardt(&p, st, None, &opts, &mut |_| Control::Continue)?;
    for (d, s) in q.iter_mut().zip(st.angles) {
        *d = s;
    }
    Ok(())
}

/// The initial unknowns from `model` (in its own base frame, angles relative to its
/// reference configuration) for the problem of `task` (whose branches `model` must have,
/// in the task's order: see [`Problem::new`]).
pub fn initialise(model: &TreeModel, task: &Task, rot_scale: f64) -> Result<Initial, Error> {
    let names: Vec<&str> = task.branches.iter().map(String::as_str).collect();
    let model = model.select_branches(&names)?;
    let m = task.n_frames();
    let nb = model.n_branches();
    let mid: Vec<f64> = model.joints().map(|j| j.mid_range()).collect();
    let mut q = vec![mid.clone(); m];
    let mut mounts = vec![DualQuat::identity(); nb];
    let observed = |k: usize, j: usize| task.poses[k][j];
    let positions = |q: &[Vec<f64>]| {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (j, qj) in q.iter().enumerate() {
            let nails = fk_all(&model, qj);
            for (k, n) in nails.iter().enumerate() {
                if let Some(t) = observed(k, j) {
                    a.push(n.translation());
                    b.push(t.translation());
                }
            }
        }
        (a, b)
    };
    let mut base = match task.pose_frame {
        handsynth_kinematics::PoseFrame::Model => DualQuat::identity(),
        handsynth_kinematics::PoseFrame::Camera => {
            let (a, b) = positions(&q);
            kabsch(&a, &b)
        }
    };
    let camera = task.pose_frame == handsynth_kinematics::PoseFrame::Camera;
    // Positions only.
    for _ in 0..2 {
        ik_round(
            &model, task, &base, &mounts, &mut q, rot_scale, true, &mid, 1e-3,
        )?;
        if camera {
            let (a, b) = positions(&q);
            base = kabsch(&a, &b);
        }
    }
    // Mountings, then full poses.
    let estimate_mounts = |base: &DualQuat, q: &[Vec<f64>]| -> Vec<DualQuat> {
        (0..nb)
            .map(|k| {
                let rel: Vec<DualQuat> = (0..m)
                    .filter_map(|j| {
                        observed(k, j).map(|t| {
                            (*base * fk_all(&model, &q[j])[k]).inverse_unit() * t.normalize()
                        })
                    })
                    .collect();
                average_pose(&rel)
            })
            .collect()
    };
    mounts = estimate_mounts(&base, &q);
    for _ in 0..3 {
        ik_round(
            &model, task, &base, &mounts, &mut q, rot_scale, false, &mid, 1e-4,
        )?;
        let mut bs = Vec::new();
        for (j, qj) in q.iter().enumerate() {
            let nails = fk_all(&model, qj);
            for k in 0..nb {
                if let Some(t) = observed(k, j) {
                    bs.push(t.normalize() * (nails[k] * mounts[k]).inverse_unit());
                }
            }
        }
        if camera {
            base = average_pose(&bs);
        }
        mounts = estimate_mounts(&base, &q);
    }
    // Residual of the initial model.
    let mut se = 0.0;
    let mut n = 0usize;
    for (j, qj) in q.iter().enumerate() {
        let nails = fk_all(&model, qj);
        for k in 0..nb {
            if let Some(t) = observed(k, j) {
                se +=
                    ((base * nails[k] * mounts[k]).translation() - t.translation()).norm_squared();
                n += 1;
            }
        }
    }
    let rms_position = (se / n.max(1) as f64).sqrt();
    let state = state_from_model(&model, &base, &q);
    Ok(Initial {
        state,
        base,
        mounts,
        angles: q,
        rms_position,
    })
}

/// The solver's unknowns for `model` moved by `base` with absolute angles `q[j]`: axes at
/// frame 1's configuration, angles relative to frame 1.
pub fn state_from_model(model: &TreeModel, base: &DualQuat, q: &[Vec<f64>]) -> State {
    let axes1 = axes_at(model, &q[0]);
    let near = anchors(model, &q[0]);
    let axes = axes1
        .iter()
        .zip(&near)
        .map(|(l, p)| Axis::from_line(&base.transform_line(l), &base.transform_point(p)))
        .collect();
    let angles = q[1..]
        .iter()
        .map(|qj| qj.iter().zip(&q[0]).map(|(a, b)| a - b).collect())
        .collect();
    State {
        axes,
        angles,
        offsets: Vec::new(),
    }
}
