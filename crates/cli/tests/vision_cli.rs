//! Runs the `handsynth` binary's vision commands: render, track, detect, simulate-pose, and
//! their refusals of bad input.

use std::path::Path;
use std::process::{Command, Output};

use handsynth_dualquat::pose_distance;
use handsynth_kinematics::io::{read_task, write_task_json};
use handsynth_kinematics::{PoseFrame, Task};
use handsynth_vision::render::MarkerSpec;
use handsynth_vision::testing::{hand_scene, SCENE_MARKER_MM};
use handsynth_vision::Camera;

/// The 1288x964 camera of `handsynth_vision::testing::flea2_camera`, as cv::FileStorage
/// writes it.
const CAMERA_YML: &str = "%YAML:1.0
---
image_width: 1288
image_height: 964
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1400., 0., 643.7, 0., 1398., 481.2, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.12, 0.05, 0.0006, -0.0004, 0. ]
";

/// The task's branch order; `hand_scene` lists thumb, index, middle, third, fourth.
const BRANCHES: [&str; 5] = ["index", "middle", "third", "fourth", "thumb"];
const SCENE_INDEX: [usize; 5] = [1, 2, 3, 4, 0];

fn hs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn ok(args: &[&str]) -> String {
    let o = hs(args);
    assert!(
        o.status.success(),
        "handsynth {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs a command that must fail; returns stderr.
fn fails(args: &[&str]) -> String {
    let o = hs(args);
    assert_eq!(o.status.code(), Some(1), "handsynth {args:?} should exit 1");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A camera-frame task of `n` frames of the synthetic hand.
fn camera_task(n: usize) -> Task {
    let poses = BRANCHES
        .iter()
        .enumerate()
        .map(|(b, _)| {
            (0..n)
                .map(|f| hand_scene(11, f, 40.0)[SCENE_INDEX[b]].camera_from_marker)
                .collect()
        })
        .collect();
    let mut t = Task::from_poses(BRANCHES.map(String::from).to_vec(), poses);
    t.pose_frame = PoseFrame::Camera;
    t
}

/// Every tracked pose against the truth: (poses present, worst angle rad, worst mm).
fn compare(tracked: &Task, truth: &Task) -> (usize, f64, f64) {
    let (mut n, mut ang, mut dist) = (0, 0.0f64, 0.0f64);
    for (b, name) in tracked.branches.iter().enumerate() {
        let tb = truth
            .branches
            .iter()
            .position(|x| x == name)
            .expect("branch in truth");
        for (f, p) in tracked.poses[b].iter().enumerate() {
            if let (Some(p), Some(t)) = (p, truth.poses[tb][f]) {
                let (a, d) = pose_distance(p, &t);
                n += 1;
                ang = ang.max(a);
                dist = dist.max(d);
            }
        }
    }
    (n, ang, dist)
}

#[test]
fn render_then_track_recovers_the_poses_in_both_formats_and_with_labels() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let cam = d.join("cam.yml");
    std::fs::write(&cam, CAMERA_YML).expect("write");
    let task = d.join("task.json");
    write_task_json(&task, &camera_task(8)).expect("task");
    let frames = d.join("frames");
    ok(&[
        "render",
        s(&task),
        "--camera",
        s(&cam),
        "-o",
        s(&frames),
        "--supersample",
        "2",
    ]);
    for name in [
        "frame_0000.png",
        "frame_0007.png",
        "truth.json",
        "camera.yml",
    ] {
        assert!(frames.join(name).is_file(), "{name} missing");
    }
    let truth = read_task(&frames.join("truth.json")).expect("truth");

    let tracked = d.join("tracked.json");
    let common = ["--camera", s(&cam), "--marker-size", "9", "--observations"];
    let obs = d.join("obs.json");
    let mut args = vec!["track", s(&frames)];
    args.extend(common);
    args.extend([s(&obs), "-o", s(&tracked)]);
    ok(&args);
    let t = read_task(&tracked).expect("tracked task");
    assert_eq!(t.pose_frame, PoseFrame::Camera);
    assert_eq!(t.n_frames(), 8);
    let (n, ang, dist) = compare(&t, &truth);
    assert!(n >= 38, "only {n}/40 poses tracked");
    assert!(
        ang < 2f64.to_radians() && dist < 2.0,
        "{ang} rad, {dist} mm"
    );
    let o: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&obs).expect("obs")).expect("json");
    assert!(o.to_string().contains("\"quality\""), "{o}");

    // The thesis's FK files.
    let thesis = d.join("thesis");
    let mut args = vec!["track", s(&frames)];
    args.extend(common);
    args.extend([s(&obs), "--format", "thesis", "-o", s(&thesis)]);
    ok(&args);
    for f in ["index", "middle", "third", "fourth", "thumb"] {
        let p = thesis.join(format!("{f}FK.txt"));
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(text.lines().count() >= 7, "{}", p.display());
    }

    // A labelling file, here with only three fingers named: only those are tracked, each
    // with the right identity.
    let camera = Camera::from_file(&cam).expect("camera");
    let at = |k: usize| {
        let c = MarkerSpec::plain(
            hand_scene(11, 0, 40.0)[k].camera_from_marker,
            SCENE_MARKER_MM,
        )
        .corners_px(&camera)
        .expect("in view");
        let m = (c[0].coords + c[1].coords + c[2].coords + c[3].coords) / 4.0;
        format!("[{:.0}, {:.0}]", m.x + 8.0, m.y - 5.0)
    };
    let labels = d.join("labels.json");
    std::fs::write(
        &labels,
        format!(
            "{{\"thumb\": {}, \"middle\": {}, \"fourth\": {}}}",
            at(0),
            at(2),
            at(4)
        ),
    )
    .expect("labels");
    let labelled = d.join("labelled.json");
    let mut args = vec!["track", s(&frames)];
    args.extend(common);
    args.extend([s(&obs), "--labels", s(&labels), "-o", s(&labelled)]);
    ok(&args);
    let t = read_task(&labelled).expect("labelled task");
    let (n, ang, dist) = compare(&t, &truth);
    let present: Vec<&str> = t
        .branches
        .iter()
        .zip(&t.poses)
        .filter(|(_, p)| p.iter().any(Option::is_some))
        .map(|(b, _)| b.as_str())
        .collect();
    assert_eq!(present, ["middle", "fourth", "thumb"]);
    assert!(n >= 22, "only {n}/24 poses tracked");
    assert!(
        ang < 2f64.to_radians() && dist < 2.0,
        "{ang} rad, {dist} mm"
    );

    // detect --json on one frame: five markers with corners, pose and reprojection error.
    let frame3 = frames.join("frame_0003.png");
    let detect = |extra: &[&str]| {
        let mut args = vec![
            "detect",
            s(&frame3),
            "--camera",
            s(&cam),
            "--marker-size",
            "9",
            "--json",
        ];
        args.extend_from_slice(extra);
        hs(&args)
    };
    let o = detect(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let v: serde_json::Value = serde_json::from_str(&out).expect("detect json");
    let markers = v["markers"].as_array().expect("markers");
    // Five nails (dark clutter squares on lighter ground may add candidates).
    assert!(markers.len() >= 5, "{out}");
    for m in markers {
        assert_eq!(m["corners_px"].as_array().map(Vec::len), Some(4));
        assert_eq!(m["R_camera_from_marker"].as_array().map(Vec::len), Some(3));
        assert!(m["reprojection_px"].as_f64().is_some());
    }
    // Each nail's true centre has a detected marker within a pixel.
    for k in 0..5 {
        let c = MarkerSpec::plain(
            hand_scene(11, 3, 40.0)[k].camera_from_marker,
            SCENE_MARKER_MM,
        )
        .corners_px(&camera)
        .expect("in view");
        let m = (c[0].coords + c[1].coords + c[2].coords + c[3].coords) / 4.0;
        let near = markers.iter().any(|d| {
            let cs = d["corners_px"].as_array().expect("corners");
            let (mut x, mut y) = (0.0, 0.0);
            for p in cs {
                x += p[0].as_f64().unwrap_or(f64::NAN) / 4.0;
                y += p[1].as_f64().unwrap_or(f64::NAN) / 4.0;
            }
            (x - m.x).hypot(y - m.y) < 1.0
        });
        assert!(near, "nail {k} not detected");
    }

    // The thesis heuristic on the same frame, its area bounds set for these ~60 px markers.
    let thesis = |area: &str| detect(&["--mode", "thesis", "--thesis-area", area]);
    let out = thesis("900,22500");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("detect json");
    let n = v["markers"].as_array().map_or(0, Vec::len);
    assert!((4..=5).contains(&n), "thesis mode: {n} markers");
    let out = thesis("900");
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--thesis-area takes two numbers"), "{e}");
}

#[test]
fn render_of_a_model_frame_task_keeps_every_frame_in_view() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let cam = d.join("cam.yml");
    std::fs::write(&cam, CAMERA_YML).expect("write");
    let sweep = d.join("sweep.json");
    ok(&[
        "gen-data",
        "--poses",
        "12",
        "--smooth",
        "--seed",
        "3",
        "-o",
        s(&sweep),
    ]);
    let frames = d.join("frames");
    ok(&[
        "render",
        s(&sweep),
        "--camera",
        s(&cam),
        "-o",
        s(&frames),
        "--supersample",
        "1",
        "--clutter",
        "0",
    ]);
    let truth = read_task(&frames.join("truth.json")).expect("truth");
    assert_eq!(truth.pose_frame, PoseFrame::Camera);
    let camera = Camera::from_file(&cam).expect("camera");
    let mut seen = 0;
    for (b, poses) in truth.poses.iter().enumerate() {
        for (f, p) in poses.iter().enumerate() {
            let Some(p) = p else { continue };
            let c = MarkerSpec::plain(*p, 9.0)
                .corners_px(&camera)
                .unwrap_or_else(|| panic!("{} frame {f}: behind the camera", truth.branches[b]));
            for q in c {
                assert!(
                    q.x >= 0.0 && q.y >= 0.0 && q.x <= 1287.0 && q.y <= 963.0,
                    "{} frame {f}: corner {q} outside the image",
                    truth.branches[b]
                );
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 60);
}

#[test]
fn simulate_pose_writes_tables_and_plots() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("sim");
    ok(&[
        "simulate-pose",
        "-o",
        s(&out),
        "--trials",
        "20",
        "--tilts",
        "0,40",
        "--sigmas",
        "0,1",
    ]);
    for f in [
        "summary.csv",
        "trials.csv",
        "translation_error.png",
        "rotation_error.png",
        "rotation_error_ippe.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).expect("summary");
    // A header plus one row per tilt, sigma and method.
    assert!(summary.lines().count() > 4, "{summary}");
}

#[test]
fn bad_vision_input_exits_1_naming_the_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let cam = d.join("cam.yml");
    std::fs::write(&cam, CAMERA_YML).expect("write");
    let track = |images: &Path, camera: &Path| {
        fails(&[
            "track",
            s(images),
            "--camera",
            s(camera),
            "--marker-size",
            "9",
            "-o",
            s(&d.join("out.json")),
        ])
    };
    // A missing folder.
    let missing = d.join("no_such_frames");
    let e = track(&missing, &cam);
    assert!(e.contains("no_such_frames"), "{e}");
    // An empty folder.
    let empty = d.join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    let e = track(&empty, &cam);
    assert!(e.contains("empty"), "{e}");
    // An unreadable (truncated) frame among good ones.
    let frames = d.join("frames");
    let task = d.join("task.json");
    write_task_json(&task, &camera_task(2)).expect("task");
    ok(&[
        "render",
        s(&task),
        "--camera",
        s(&cam),
        "-o",
        s(&frames),
        "--supersample",
        "1",
    ]);
    let good = std::fs::read(frames.join("frame_0001.png")).expect("png");
    std::fs::write(frames.join("frame_0002.png"), &good[..good.len() / 3]).expect("truncate");
    let e = track(&frames, &cam);
    assert!(e.contains("frame_0002.png"), "{e}");
    // A malformed calibration file: named, with the line (`file:line:`).
    let bad = d.join("bad_calib.yml");
    std::fs::write(
        &bad,
        CAMERA_YML.replace("data: [ 1400., 0., 643.7", "data: [ 1400., zero, 643.7"),
    )
    .expect("write");
    let e = track(&frames, &bad);
    assert!(e.contains("bad_calib.yml:9:") && e.contains("zero"), "{e}");
    let e = fails(&[
        "detect",
        s(&frames.join("frame_0000.png")),
        "--camera",
        s(&bad),
        "--marker-size",
        "9",
    ]);
    assert!(e.contains("bad_calib.yml"), "{e}");
    // A missing image for detect, and a task file that is not a task for render.
    let e = fails(&[
        "detect",
        s(&d.join("nothing.png")),
        "--camera",
        s(&cam),
        "--marker-size",
        "9",
    ]);
    assert!(e.contains("nothing.png"), "{e}");
    std::fs::write(d.join("broken.json"), "{\"schema\": ").expect("write");
    let e = fails(&[
        "render",
        s(&d.join("broken.json")),
        "--camera",
        s(&cam),
        "-o",
        s(&d.join("r")),
    ]);
    assert!(e.contains("broken.json"), "{e}");
}
