//! Forward kinematics by the product of exponentials (thesis eqs. 4.27, 4.28) and the axes
//! of a tree at any configuration.

use handsynth_dualquat::{exp_revolute, DualQuat, Line};

use crate::TreeModel;

/// `base_from_tool` of branch `k` at the joint angles `q` (global joint order, angles relative
/// to the model's reference configuration): `e^{q₁/2 S₁} ⋯ e^{qₙ/2 Sₙ} · tool` (eq. 4.27 with
/// `Ĝ` the tool pose in the reference configuration).
///
/// # Panics
/// When `q.len() != model.dof()` or `k` is not a branch.
#[track_caller]
pub fn fk_branch(model: &TreeModel, k: usize, q: &[f64]) -> DualQuat {
    assert_eq!(q.len(), model.dof(), "one angle per joint");
    chain_product(model, k, q) * model.branches[k].tool
}

/// The nail pose of every branch at `q`, in branch order.
#[track_caller]
pub fn fk_all(model: &TreeModel, q: &[f64]) -> Vec<DualQuat> {
    assert_eq!(q.len(), model.dof(), "one angle per joint");
    let c = common_product(model, q);
    (0..model.n_branches())
        .map(|k| c * branch_product(model, k, q) * model.branches[k].tool)
        .collect()
}

fn common_product(model: &TreeModel, q: &[f64]) -> DualQuat {
    model
        .common
        .iter()
        .zip(q)
        .fold(DualQuat::identity(), |acc, (j, &t)| {
            acc * exp_revolute(&j.axis, t)
        })
}

fn branch_product(model: &TreeModel, k: usize, q: &[f64]) -> DualQuat {
    let off = model.branch_offset(k);
    model.branches[k]
        .joints
        .iter()
        .zip(&q[off..])
        .fold(DualQuat::identity(), |acc, (j, &t)| {
            acc * exp_revolute(&j.axis, t)
        })
}

/// The product of exponentials of branch `k`'s whole chain (no tool): the relative
/// displacement `P = T(q) T(0)⁻¹` of eq. (4.28).
#[track_caller]
pub fn chain_product(model: &TreeModel, k: usize, q: &[f64]) -> DualQuat {
    common_product(model, q) * branch_product(model, k, q)
}

/// The axes of every joint at configuration `q`, in the global order: joint `i` of a chain
/// moved by the displacement of the joints before it in that chain.
#[track_caller]
pub fn axes_at(model: &TreeModel, q: &[f64]) -> Vec<Line> {
    assert_eq!(q.len(), model.dof(), "one angle per joint");
    let mut out = Vec::with_capacity(model.dof());
    let mut acc = DualQuat::identity();
    for (j, &t) in model.common.iter().zip(q) {
        out.push(acc.transform_line(&j.axis));
        acc = acc * exp_revolute(&j.axis, t);
    }
    let common = acc;
    for k in 0..model.n_branches() {
        let off = model.branch_offset(k);
        let mut acc = common;
        for (j, &t) in model.branches[k].joints.iter().zip(&q[off..]) {
            out.push(acc.transform_line(&j.axis));
            acc = acc * exp_revolute(&j.axis, t);
        }
    }
    out
}

/// The same mechanism with `q` as its new reference configuration: axes at `q`, tools at
/// their poses at `q`, limits shifted by `−q`. Relative displacements from `q` computed with
/// it equal those of the original model (thesis §4.10, eq. 4.28).
#[track_caller]
pub fn reconfigured(model: &TreeModel, q: &[f64]) -> TreeModel {
    let axes = axes_at(model, q);
    let tools = fk_all(model, q);
    let mut m = model
        .with_axes(&axes)
        .expect("axes_at returns one axis per joint");
    for (j, &t) in m.joints_mut().zip(q) {
        j.lower -= t;
        j.upper -= t;
    }
    for (b, t) in m.branches.iter_mut().zip(tools) {
        b.tool = t;
    }
    m
}

/// A frame for every joint of branch `k`'s chain at `q` (z along the axis, origin at the
/// axis point nearest the previous joint's origin, the first at the point nearest the base
/// origin), followed by the tool pose: the "all joint frames" form of the thesis's FK files.
#[track_caller]
pub fn joint_frames(model: &TreeModel, k: usize, q: &[f64]) -> Vec<DualQuat> {
    let axes = axes_at(model, q);
    let idx = model.chain_indices(k);
    let mut frames = Vec::with_capacity(idx.len() + 1);
    let mut prev = nalgebra::Vector3::zeros();
    let mut prev_x = nalgebra::Vector3::x();
    for &i in &idx {
        let a = &axes[i];
        let o = a.closest_point(&prev);
        let z = *a.direction();
        let mut x = prev_x - z * z.dot(&prev_x);
        if x.norm() < 1e-9 {
            x = z.cross(&nalgebra::Vector3::y());
            if x.norm() < 1e-9 {
                x = z.cross(&nalgebra::Vector3::x());
            }
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let r = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        frames.push(DualQuat::from_rotation_translation(
            &nalgebra::UnitQuaternion::from_rotation_matrix(&r),
            &o,
        ));
        prev = o;
        prev_x = x;
    }
    frames.push(fk_branch(model, k, q));
    frames
}

/// The relative displacement `P̂₁ⱼ = T̂ⱼ T̂₁⁻¹` of branch `k`'s nail from configuration `q1`
/// to `qj` (the task of the design equations, thesis eq. 4.29). It equals the product of
/// exponentials of the axes at `q1` with the angle differences `qj − q1`, which is what the
/// synthesis fits.
#[track_caller]
pub fn relative_displacement(model: &TreeModel, k: usize, q1: &[f64], qj: &[f64]) -> DualQuat {
    fk_branch(model, k, qj) * fk_branch(model, k, q1).inverse_unit()
}

/// The relative displacements `P̂₁ⱼ = T̂ⱼ T̂₁⁻¹`, `j = 2, …, m`, of a sequence of measured
/// poses `T̂₁, …, T̂ₘ` (eq. 4.29).
pub fn relative_poses(poses: &[DualQuat]) -> Vec<DualQuat> {
    let Some(first) = poses.first() else {
        return Vec::new();
    };
    let inv = first.inverse_unit();
    poses[1..].iter().map(|t| *t * inv).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{gen, nominal_hand};
    use handsynth_dualquat::pose_distance;
    use rand::Rng;

    #[test]
    fn relative_displacement_is_the_poe_of_the_axes_at_the_first_pose() {
        let s = gen::random_subject(
            &nominal_hand(),
            &gen::SubjectOptions::default(),
            &mut gen::rng_for(3, 1),
        )
        .expect("subject");
        let mut rng = gen::rng_for(3, 0);
        for _ in 0..200 {
            let q1: Vec<f64> = (0..s.dof()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let qj: Vec<f64> = (0..s.dof()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let r = reconfigured(&s, &q1);
            let dq: Vec<f64> = qj.iter().zip(&q1).map(|(a, b)| a - b).collect();
            for k in 0..s.n_branches() {
                let p = relative_displacement(&s, k, &q1, &qj);
                let (ang, d) = pose_distance(&p, &chain_product(&r, k, &dq));
                assert!(ang < 1e-12 && d < 1e-10, "{ang} {d}");
                // And from the poses themselves.
                let rel = relative_poses(&[fk_branch(&s, k, &q1), fk_branch(&s, k, &qj)]);
                let (ang, d) = pose_distance(&rel[0], &p);
                assert!(ang < 1e-12 && d < 1e-10, "{ang} {d}");
            }
        }
        assert!(relative_poses(&[]).is_empty());
    }
}
