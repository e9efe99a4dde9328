use super::*;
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
    assert_eq!(label_by_layout(&right), Finger::ALL);
    // Mirrored and shuffled.
    let left = [right[3], right[0], right[4], right[1], right[2]].map(|p| Point2::new(-p.x, p.y));
    assert_eq!(
        label_by_layout(&left),
        [
            Finger::Third,
            Finger::Thumb,
            Finger::Fourth,
            Finger::Index,
            Finger::Middle
        ]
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
            let truth = &specs[Finger::ALL.iter().position(|x| *x == m.finger).unwrap_or(0)];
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
