use super::*;
use crate::error::Error;
use crate::render::{render, RenderOptions};
use crate::testing::{flea2_camera, hand_scene, SCENE_MARKER_MM};

#[test]
fn layout_labels_a_right_and_a_left_hand() {
    let right = [
        Point2::new(100.0, 400.0),
        Point2::new(200.0, 200.0),
        Point2::new(300.0, 170.0),
        Point2::new(400.0, 190.0),
        Point2::new(480.0, 250.0),
    ];
    assert_eq!(label_by_layout(&right), Ok(LAYOUT_ORDER));
    // Mirrored and shuffled.
    let left = [right[3], right[0], right[4], right[1], right[2]].map(|p| Point2::new(-p.x, p.y));
    assert_eq!(
        label_by_layout(&left),
        Ok([
            Finger::Third,
            Finger::Thumb,
            Finger::Fourth,
            Finger::Index,
            Finger::Middle
        ])
    );
}

#[test]
fn layout_labels_survive_any_image_rotation_and_curled_fingers() {
    let right = [
        Point2::new(100.0, 400.0),
        Point2::new(200.0, 200.0),
        Point2::new(300.0, 170.0),
        Point2::new(400.0, 190.0),
        Point2::new(480.0, 250.0),
    ];
    // Curled: the four fingers' nails on a tight arc, not a row.
    let curled = [
        Point2::new(120.0, 420.0),
        Point2::new(230.0, 260.0),
        Point2::new(300.0, 200.0),
        Point2::new(380.0, 215.0),
        Point2::new(420.0, 290.0),
    ];
    for layout in [right, curled] {
        for k in 0..24 {
            let a = k as f64 * std::f64::consts::TAU / 24.0;
            let (s, c) = a.sin_cos();
            let turned = layout.map(|p| Point2::new(c * p.x - s * p.y + 900.0, s * p.x + c * p.y));
            // Shuffled so that input order says nothing.
            let order = [2, 4, 0, 3, 1];
            let shuffled = order.map(|i| turned[i]);
            let want = order.map(|i| LAYOUT_ORDER[i]);
            assert_eq!(label_by_layout(&shuffled), Ok(want), "turned {a:.2} rad");
        }
    }
}

#[test]
fn undecidable_layouts_are_refused_with_a_reason() {
    // A regular pentagon: no open end.
    let pentagon: [Point2<f64>; 5] = std::array::from_fn(|k| {
        let a = k as f64 * std::f64::consts::TAU / 5.0;
        Point2::new(100.0 * a.cos(), 100.0 * a.sin())
    });
    let e = label_by_layout(&pentagon).expect_err("pentagon");
    assert!(e.contains("gap"), "{e}");
    // Evenly spaced on an arc: the thumb cannot be told from the fourth finger.
    let arc: [Point2<f64>; 5] = std::array::from_fn(|k| {
        let a = 0.4 * k as f64;
        Point2::new(300.0 * a.cos(), 300.0 * a.sin())
    });
    let e = label_by_layout(&arc).expect_err("even arc");
    assert!(e.contains("thumb"), "{e}");
    // Through the tracker: five facing markers evenly spaced on an arc, a clear error
    // naming the frame.
    let cam = flea2_camera();
    let face = nalgebra::UnitQuaternion::from_axis_angle(
        &nalgebra::Vector3::x_axis(),
        std::f64::consts::PI,
    );
    let specs: Vec<_> = (0..5)
        .map(|k| {
            let a = -1.0 + 0.5 * k as f64;
            let p = nalgebra::Vector3::new(45.0 * a.sin(), -45.0 * a.cos() + 20.0, 200.0);
            crate::render::MarkerSpec::plain(
                handsynth_dualquat::DualQuat::from_rotation_translation(&face, &p),
                SCENE_MARKER_MM,
            )
        })
        .collect();
    let img = render(&cam, &specs, &RenderOptions::default());
    let mut tr = Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
    let e = tr.process(&img).expect_err("undecidable layout");
    let msg = e.to_string();
    assert!(
        matches!(e, Error::Layout { frame: 0, .. }) && msg.contains("labelling file"),
        "{msg}"
    );
}

#[test]
fn tracks_identities_and_poses_through_a_sequence() {
    let cam = flea2_camera();
    let mut tr = Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
    let mut worst_rot: f64 = 0.0;
    for f in 0..12 {
        let specs = hand_scene(21, f * 2, 45.0);
        let img = render(
            &cam,
            &specs,
            &RenderOptions {
                blur_sigma_px: 0.7,
                noise_sigma: 0.01,
                clutter: 20,
                seed: f as u64,
                ..RenderOptions::default()
            },
        );
        let obs = tr.process(&img).expect("frame");
        assert_eq!(obs.markers.len(), 5, "frame {f}");
        for m in &obs.markers {
            let truth = &specs[LAYOUT_ORDER
                .iter()
                .position(|x| *x == m.finger)
                .unwrap_or(0)];
            let (ang, dist) =
                handsynth_dualquat::pose_distance(&m.camera_from_marker, &truth.camera_from_marker);
            // Corner 0 stays corner 0: the pose matches the truth, not a 90-degree turn of it.
            assert!(
                ang < 0.15 && dist < 3.0,
                "frame {f} {:?}: {ang} rad {dist} mm",
                m.finger
            );
            worst_rot = worst_rot.max(ang);
        }
    }
    assert!(worst_rot < 0.15);
}

#[test]
fn a_lost_marker_is_redetected_and_keeps_its_finger() {
    let cam = flea2_camera();
    let mut tr = Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
    let o = RenderOptions::default();
    for f in 0..8 {
        let mut specs = hand_scene(4, f, 20.0);
        let hidden = (3..5).contains(&f);
        if hidden {
            specs.remove(2); // the middle finger leaves the view
        }
        let obs = tr.process(&render(&cam, &specs, &o)).expect("frame");
        if hidden {
            assert!(obs.finger(Finger::Middle).is_none());
            assert_eq!(obs.markers.len(), 4);
        } else {
            let m = obs.finger(Finger::Middle).expect("middle seen");
            assert_eq!(m.redetected, f == 5);
            let truth = &hand_scene(4, f, 20.0)[2];
            let (ang, _) =
                handsynth_dualquat::pose_distance(&m.camera_from_marker, &truth.camera_from_marker);
            assert!(ang < 0.1);
        }
    }
}

#[test]
fn labelling_file_errors_name_the_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("labels.json");
    std::fs::write(&p, "{\"thumb\": [1, 2],\n \"pinky\": [3, 4]}").expect("write");
    let e = FingerLabels::from_file(&p).expect_err("unknown finger");
    assert!(
        e.to_string().contains("labels.json") && e.to_string().contains("line 2"),
        "{e}"
    );
    std::fs::write(&p, "{}").expect("write");
    assert!(FingerLabels::from_file(&p).is_err());
    std::fs::write(&p, "{\"index\": [10, 20]}").expect("write");
    assert_eq!(FingerLabels::from_file(&p).expect("ok").entries().len(), 1);
}
