//! Test and benchmark helpers: random generic subjects and their tasks.
#![allow(dead_code)]

use handsynth_dualquat::nalgebra::{UnitQuaternion, Vector3};
use handsynth_dualquat::{DualQuat, Line};
use handsynth_kinematics::{fk_all, nominal_hand, PoseFrame, Task, TreeModel, Truth};
use handsynth_synth::init::anchors;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn perp(rng: &mut ChaCha8Rng, d: &Vector3<f64>) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let p = v - d * d.dot(&v);
        if p.norm() > 0.1 && v.norm() <= 1.0 {
            return p.normalize();
        }
    }
}

/// A personalised hand: link lengths scaled by U[0.85, 1.15], each axis tilted by up to
/// `tilt` rad about its anchor and offset by up to `offset` mm.
pub fn subject(seed: u64, tilt: f64, offset: f64) -> TreeModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut m = nominal_hand();
    let q0 = vec![0.0; m.dof()];
    let anc = anchors(&m, &q0);
    let mut axes = m.axes();
    let mut shift = vec![Vector3::zeros(); m.dof()];
    let mut tool_shift = Vec::new();
    let mut done = vec![false; m.dof()];
    for k in 0..m.n_branches() {
        let chain = m.chain_indices(k);
        let mut pts: Vec<Vector3<f64>> = chain.iter().map(|&i| anc[i]).collect();
        pts.push(m.branches[k].tool.translation());
        let mut cur = pts[0] + shift[chain[0]];
        let mut new = vec![cur];
        for c in 1..pts.len() {
            let f: f64 = rng.random_range(0.85..1.15);
            if c < chain.len() && done[chain[c]] {
                cur = pts[c] + shift[chain[c]];
            } else {
                cur += (pts[c] - pts[c - 1]) * f;
            }
            new.push(cur);
        }
        for (c, &i) in chain.iter().enumerate() {
            if !done[i] {
                shift[i] = new[c] - pts[c];
                done[i] = true;
            }
        }
        tool_shift.push(new[chain.len()] - pts[chain.len()]);
    }
    for (i, a) in axes.iter_mut().enumerate() {
        let d = *a.direction();
        let p = a.closest_point(&anc[i]) + shift[i];
        let ang = rng.random_range(0.0..tilt);
        let w = perp(&mut rng, &d);
        let d2 = UnitQuaternion::from_scaled_axis(w * ang) * d;
        let off = perp(&mut rng, &d2) * rng.random_range(0.0..offset);
        *a = Line::from_point_dir(&(p + off), &d2);
    }
    m = m.with_axes(&axes).expect("same count");
    for (b, s) in m.branches.iter_mut().zip(tool_shift) {
        b.tool = DualQuat::from_translation(&s) * b.tool;
    }
    m.name = format!("subject {seed}");
    m
}

/// Uniform random angles in the limits, `m` frames.
pub fn angles(model: &TreeModel, m: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    (0..m)
        .map(|_| {
            model
                .joints()
                .map(|j| rng.random_range(j.lower..=j.upper))
                .collect()
        })
        .collect()
}

/// The noise-free task of `model` at `angles` (model frame).
pub fn task(model: &TreeModel, angles: &[Vec<f64>]) -> Task {
    let poses: Vec<Vec<DualQuat>> = {
        let per_frame: Vec<Vec<DualQuat>> = angles.iter().map(|q| fk_all(model, q)).collect();
        (0..model.n_branches())
            .map(|k| per_frame.iter().map(|f| f[k]).collect())
            .collect()
    };
    let mut t = Task::from_poses(
        model.branches.iter().map(|b| b.name.clone()).collect(),
        poses,
    );
    t.truth = Some(Truth {
        model: model.clone(),
        angles: angles.to_vec(),
    });
    t
}

/// The same task seen from a camera: poses `B · T · M_k` with a random base `B` and marker
/// mountings rotated by a multiple of 90° about the nail normal, tilted by up to 3° and
/// offset by up to 1 mm; the truth model moved by `B` (its tools by the mountings).
pub fn in_camera(t: &Task, seed: u64) -> Task {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xca);
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let base = DualQuat::from_rotation_translation(
        &UnitQuaternion::from_scaled_axis(axis.normalize() * rng.random_range(0.0..3.0)),
        &Vector3::new(
            rng.random_range(-100.0..100.0),
            rng.random_range(-100.0..100.0),
            rng.random_range(300.0..600.0),
        ),
    );
    let mounts: Vec<DualQuat> = t
        .branches
        .iter()
        .map(|_| {
            let quarter = rng.random_range(0..4) as f64 * std::f64::consts::FRAC_PI_2;
            let tilt = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                0.0,
            ) * 0.05;
            let r = UnitQuaternion::from_scaled_axis(Vector3::z() * quarter)
                * UnitQuaternion::from_scaled_axis(tilt);
            DualQuat::from_rotation_translation(
                &r,
                &Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    0.0,
                ),
            )
        })
        .collect();
    let mut out = t.clone();
    out.pose_frame = PoseFrame::Camera;
    for (b, m) in out.poses.iter_mut().zip(&mounts) {
        for p in b.iter_mut().flatten() {
            *p = base * *p * *m;
        }
    }
    if let Some(tr) = &mut out.truth {
        let axes: Vec<Line> = tr
            .model
            .axes()
            .iter()
            .map(|l| base.transform_line(l))
            .collect();
        tr.model = tr.model.with_axes(&axes).expect("same count");
        for (b, m) in tr.model.branches.iter_mut().zip(&mounts) {
            b.tool = base * b.tool * *m;
        }
    }
    out
}

/// Every axis's error against the truth at frame 1.
pub fn axis_errors(
    sol: &handsynth_synth::Solution,
    t: &Task,
) -> Vec<handsynth_synth::quality::AxisError> {
    let tr = t.truth.as_ref().expect("truth");
    let truth_axes = handsynth_kinematics::axes_at(&tr.model, &tr.angles[0]);
    handsynth_synth::quality::axis_errors(
        &sol.problem.model.qualified_joint_names(),
        &sol.state.lines(),
        &sol.state.axes.iter().map(|a| a.point).collect::<Vec<_>>(),
        &truth_axes,
    )
}

/// Recovery check: max direction (rad) and position (mm) error of the solution's axes
/// against the truth at frame 1.
pub fn max_errors(sol: &handsynth_synth::Solution, t: &Task) -> (f64, f64) {
    let errs = axis_errors(sol, t);
    (
        errs.iter().map(|e| e.direction).fold(0.0, f64::max),
        errs.iter().map(|e| e.position).fold(0.0, f64::max),
    )
}

/// `model` with each axis tilted by up to `tilt` rad and offset by up to `offset` mm.
pub fn perturb(model: &TreeModel, seed: u64, tilt: f64, offset: f64) -> TreeModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e);
    let anc = anchors(model, &vec![0.0; model.dof()]);
    let axes: Vec<Line> = model
        .axes()
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let d = *a.direction();
            let p = a.closest_point(&anc[i]);
            let w = perp(&mut rng, &d);
            let d2 =
                UnitQuaternion::from_scaled_axis(w * rng.random_range(0.0..tilt.max(1e-300))) * d;
            let off = perp(&mut rng, &d2) * rng.random_range(0.0..offset.max(1e-300));
            Line::from_point_dir(&(p + off), &d2)
        })
        .collect();
    model.with_axes(&axes).expect("same count")
}

/// `task` with Gaussian pose noise in the nail frame: `sigma_mm` per translation component,
/// `sigma_rad` per rotation component (no covariances recorded).
pub fn noisy(task: &Task, sigma_mm: f64, sigma_rad: f64, seed: u64) -> Task {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = rand_distr::Normal::new(0.0, 1.0).expect("unit normal");
    let mut g = || rng.sample(normal);
    let mut out = task.clone();
    for b in &mut out.poses {
        for p in b.iter_mut().flatten() {
            let w = Vector3::new(g(), g(), g()) * sigma_rad;
            let t = Vector3::new(g(), g(), g()) * sigma_mm;
            *p = *p * DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(w), &t);
        }
    }
    out
}
