//! `handsynth render-sequence`: a short realistic sequence, its files read back (images of
//! the camera's size, the scene truth, the true task in the camera frame, the calibration),
//! `handsynth track` run on it, and bad options refused naming the option.
#![allow(clippy::unwrap_used)] // tests may panic on a broken invariant

use std::path::Path;
use std::process::{Command, Output};

use handsynth_kinematics::{io, nominal_hand, PoseFrame};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn handsynth(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) {
    let o = handsynth(args);
    assert!(
        o.status.success(),
        "handsynth {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs `args`, expects a failure (exit 1, an error of ours rather than clap's) and
/// returns its stderr.
fn fails(args: &[&str]) -> String {
    let o = handsynth(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "handsynth {args:?}: {err}");
    err
}

#[test]
fn renders_a_short_sequence_with_its_truth_and_task() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seq");
    ok(&[
        "render-sequence",
        "-o",
        s(&out),
        "--frames",
        "6",
        "--supersample",
        "1",
    ]);
    let camera = handsynth_vision::testing::flea2_camera();
    for f in 0..6 {
        let png = out.join(format!("frame_{f:04}.png"));
        let (w, h) = image::image_dimensions(&png).unwrap();
        assert_eq!((w, h), (camera.width, camera.height), "{}", png.display());
        let img = image::open(&png).unwrap();
        assert_eq!(img.color(), image::ColorType::L8, "{}", png.display());
    }
    assert!(!out.join("frame_0006.png").exists());

    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("truth.json")).unwrap()).unwrap();
    assert_eq!(truth["schema"], "handsynth.scene-truth/1");
    let frames = truth["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 6);
    for (f, fr) in frames.iter().enumerate() {
        assert_eq!(fr["frame"], f);
        assert_eq!(fr["image"], format!("frame_{f:04}.png"));
        assert_eq!(fr["nails"].as_array().unwrap().len(), 5);
    }

    let task = io::read_task(&out.join("task.json")).unwrap();
    let hand = nominal_hand();
    let names: Vec<String> = hand.branches.iter().map(|b| b.name.clone()).collect();
    assert_eq!(task.n_frames(), 6);
    assert_eq!(task.branches, names);
    assert_eq!(task.pose_frame, PoseFrame::Camera);
    assert_eq!(task.frame_names[5], "frame_0005.png");
    // The task's poses are the truth's nails.
    for (b, poses) in task.poses.iter().enumerate() {
        for (f, p) in poses.iter().enumerate() {
            let t = p.unwrap().translation();
            let want = &frames[f]["nails"][b]["position_mm"];
            for k in 0..3 {
                let w = want[k].as_f64().unwrap();
                assert!(
                    (t[k] - w).abs() < 1e-9,
                    "branch {b} frame {f}: {t} vs {want}"
                );
            }
        }
    }

    let cam = handsynth_vision::Camera::from_file(out.join("camera.yml")).unwrap();
    assert_eq!((cam.width, cam.height), (camera.width, camera.height));
    assert!((cam.fx - camera.fx).abs() < 1e-9);

    // The tracker runs on the sequence (how well it labels and measures the fingers on
    // realistic frames is not asserted here).
    let tracked = dir.path().join("tracked.json");
    ok(&[
        "track",
        s(&out),
        "--camera",
        s(&out.join("camera.yml")),
        "--marker-size",
        "8",
        "-o",
        s(&tracked),
    ]);
    let t = io::read_task(&tracked).unwrap();
    assert_eq!(t.n_frames(), 6);
    assert_eq!(t.pose_frame, PoseFrame::Camera);

    // A second run replaces the folder as a whole.
    ok(&[
        "render-sequence",
        "-o",
        s(&out),
        "--frames",
        "2",
        "--supersample",
        "1",
        "--no-blur",
        "--no-occlusion",
        "--no-lighting-changes",
        "--no-opposition",
        "--no-excursions",
        "--clutter",
        "0",
        "--noise",
        "0",
    ]);
    assert!(out.join("frame_0001.png").exists());
    assert!(!out.join("frame_0002.png").exists());
    assert_eq!(io::read_task(&out.join("task.json")).unwrap().n_frames(), 2);
}

#[test]
fn bad_options_are_refused_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seq");
    let o = s(&out);
    for (args, option) in [
        (&["--frames", "0"][..], "--frames 0"),
        (&["--marker-size", "-1"][..], "--marker-size -1"),
        (&["--marker-size", "50"][..], "--marker-size 50"),
        (&["--speed", "0"][..], "--speed 0"),
        (&["--noise", "-0.1"][..], "--noise -0.1"),
        (&["--supersample", "9"][..], "--supersample 9"),
        (&["--clutter", "20000"][..], "--clutter 20000"),
    ] {
        let mut all = vec!["render-sequence", "-o", o];
        all.extend_from_slice(args);
        let err = fails(&all);
        assert!(err.contains(option), "{args:?}: {err}");
    }
    let missing = dir.path().join("missing.yml");
    let err = fails(&["render-sequence", "-o", o, "--camera", s(&missing)]);
    assert!(err.contains("missing.yml"), "{err}");
    let missing = dir.path().join("missing.json");
    let err = fails(&["render-sequence", "-o", o, "--model", s(&missing)]);
    assert!(err.contains("missing.json"), "{err}");
    // Nothing was written.
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
