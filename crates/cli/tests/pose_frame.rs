//! `solve --pose-frame auto` (the default): the same poses moved into random rigid frames,
//! given as thesis folders (which declare the model's frame) and as task JSON declaring the
//! model's frame, fit the same hand moved by the same transform.
#![allow(clippy::unwrap_used)] // tests may panic on a broken invariant

use std::path::Path;
use std::process::Command;

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{io, PoseFrame, TreeModel};
use nalgebra::{UnitQuaternion, Vector3};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "handsynth {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn fitted(dir: &Path) -> TreeModel {
    serde_json::from_str(&std::fs::read_to_string(dir.join("model.json")).unwrap()).unwrap()
}

/// The `k`-th of a fixed list of rigid transforms spread over rotations up to ~170 degrees
/// about varied axes and translations of a few hundred mm (a camera's frame).
fn frame(k: usize) -> DualQuat {
    let x = k as f64 + 1.0;
    let axis = Vector3::new((1.3 * x).sin(), (2.1 * x).cos(), (0.7 * x).sin() + 0.3).normalize();
    let angle = 0.3 + 2.7 * ((0.37 * x).sin() * 0.5 + 0.5);
    let t = Vector3::new(
        300.0 * (0.9 * x).sin(),
        300.0 * (1.7 * x).cos(),
        400.0 + 200.0 * (0.5 * x).sin(),
    );
    DualQuat::from_rotation_translation(&UnitQuaternion::from_scaled_axis(axis * angle), &t)
}

#[test]
fn ten_random_frames_from_thesis_folders_and_json_give_the_same_fit() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("t.json");
    ok(&[
        "gen-data",
        "--subject",
        "--seed",
        "4",
        "--poses",
        "40",
        "-o",
        s(&data),
    ]);
    let task = io::read_task(&data).unwrap();
    let base = dir.path().join("fit0");
    ok(&["solve", s(&data), "-o", s(&base)]);
    let reference = fitted(&base);
    let names = reference.qualified_joint_names();
    for k in 0..10 {
        let b = frame(k);
        let mut moved = task.clone();
        moved.truth = None;
        moved.pose_frame = PoseFrame::Model;
        for p in moved.poses.iter_mut().flatten().flatten() {
            *p = b * *p;
        }
        let input = if k % 2 == 0 {
            let d = dir.path().join(format!("thesis{k}"));
            io::thesis::write_thesis_dir(&d, &moved).unwrap();
            d
        } else {
            let f = dir.path().join(format!("moved{k}.json"));
            io::write_task_json(&f, &moved).unwrap();
            f
        };
        let out = dir.path().join(format!("fit{}", k + 1));
        ok(&["solve", s(&input), "-o", s(&out)]);
        let fit = fitted(&out);
        let back: Vec<_> = reference
            .axes()
            .iter()
            .map(|l| b.transform_line(l))
            .collect();
        let near: Vec<_> = fit.axes().iter().map(|l| l.point()).collect();
        let errs = handsynth_synth::quality::axis_errors(&names, &fit.axes(), &near, &back);
        for e in errs {
            assert!(
                e.direction < 1e-5 && e.position < 1e-3,
                "frame {k} ({}): {} off by {:.2e} rad, {:.2e} mm",
                if k % 2 == 0 { "thesis folder" } else { "JSON" },
                e.joint,
                e.direction,
                e.position
            );
        }
    }
}
