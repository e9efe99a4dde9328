//! Writes demo files for the viewer into a folder (default `out/viewer-demo`):
//! `hand.json` (the nominal hand), `perturbed.json` (the hand with every axis moved by a few
//! mm and degrees, standing in for a fitted model) and `grasp-task.json` (40 frames of the
//! nominal hand closing and opening, nail poses from forward kinematics with the ground
//! truth attached).
//!
//! `cargo run -p handsynth-viewer --example demo_files -- DIR`, then
//! `handsynth-viewer-native DIR/hand.json DIR/perturbed.json DIR/grasp-task.json`.

use std::path::PathBuf;

use handsynth_dualquat::Line;
use handsynth_kinematics::{fk_all, nominal_hand, Task, Truth};
use nalgebra::{UnitQuaternion, Vector3};

fn main() -> anyhow::Result<()> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "out/viewer-demo".into()),
    );
    std::fs::create_dir_all(&dir)?;
    let hand = nominal_hand();

    // A deterministic perturbation: each axis rotated by ~3° and moved by ~2 mm.
    let mut perturbed = hand.clone();
    perturbed.name = "perturbed hand".into();
    for (i, j) in perturbed.joints_mut().enumerate() {
        let t = i as f64;
        let rot = UnitQuaternion::from_scaled_axis(
            Vector3::new(t.sin(), t.cos(), (2.0 * t).sin()) * 0.05,
        );
        let shift = Vector3::new((1.3 * t).cos(), (0.7 * t).sin(), (1.9 * t).cos()) * 2.0;
        j.axis = Line::from_point_dir(&(j.axis.point() + shift), &(rot * j.axis.direction()));
    }

    let frames = 40;
    let angles: Vec<Vec<f64>> = (0..frames)
        .map(|f| {
            let s = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * f as f64 / frames as f64).cos();
            hand.joints()
                .map(|j| j.mid_range() + s * 0.8 * (j.upper - j.mid_range()))
                .collect()
        })
        .collect();
    let poses: Vec<_> = angles.iter().map(|q| fk_all(&hand, q)).collect();
    let mut task = Task::from_poses(
        hand.branches.iter().map(|b| b.name.clone()).collect(),
        (0..hand.n_branches())
            .map(|k| poses.iter().map(|p| p[k]).collect())
            .collect(),
    );
    task.truth = Some(Truth {
        model: hand.clone(),
        angles,
    });

    for (name, text) in [
        ("hand.json", serde_json::to_string_pretty(&hand)?),
        ("perturbed.json", serde_json::to_string_pretty(&perturbed)?),
        ("grasp-task.json", serde_json::to_string_pretty(&task)?),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
