//! Identities under large motion: the whole hand turns in the image plane and sweeps across
//! it by up to ~1.2 marker sides (76 px) per frame, starting at full speed in the first
//! tracked frame (before any track has a velocity), so a nearest-neighbour match without motion prediction would swap adjacent
//! fingers. Every observation must keep its finger.

use handsynth_dualquat::DualQuat;
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene, SCENE_MARKER_MM};
use handsynth_vision::track::{TrackOptions, Tracker, LAYOUT_ORDER};
use nalgebra::{Point2, UnitQuaternion, Vector3};

/// `hand_scene` moved as one rigid body: turned about the optical axis through the palm by
/// up to 0.5 rad and translated by up to 22 mm across and 22 mm down, smoothly with `frame`.
fn swinging_hand(seed: u64, frame: usize) -> Vec<MarkerSpec> {
    let f = frame as f64;
    let angle = 0.5 * (0.22 * f).sin();
    let shift = Vector3::new(22.0 * (0.3 * f).sin(), 10.0 + 12.0 * (0.21 * f).cos(), 0.0);
    let pivot = Vector3::new(0.0, -10.0, 203.0);
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle);
    let g = DualQuat::from_rotation_translation(&UnitQuaternion::identity(), &(pivot + shift))
        * DualQuat::from_rotation_translation(&turn, &Vector3::zeros())
        * DualQuat::from_rotation_translation(&UnitQuaternion::identity(), &-pivot);
    hand_scene(seed, frame, 45.0)
        .into_iter()
        .map(|s| MarkerSpec::plain(g * s.camera_from_marker, s.side_mm))
        .collect()
}

fn centre(c: &[Point2<f64>; 4]) -> Point2<f64> {
    Point2::from((c[0].coords + c[1].coords + c[2].coords + c[3].coords) / 4.0)
}

#[test]
fn no_identity_swaps_under_large_motion() {
    let cam = flea2_camera();
    let (mut seen, mut total, mut max_step) = (0usize, 0usize, 0.0f64);
    for seed in [7u64, 8] {
        let mut tracker =
            Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
        let mut last: Option<Vec<Point2<f64>>> = None;
        for frame in 0..40 {
            let specs = swinging_hand(seed, frame);
            let truth: Vec<Point2<f64>> = specs
                .iter()
                .map(|s| centre(&s.corners_px(&cam).expect("marker in view")))
                .collect();
            for p in &truth {
                assert!(
                    p.x > 40.0 && p.y > 40.0 && p.x < 1248.0 && p.y < 924.0,
                    "{p}"
                );
            }
            if let Some(l) = &last {
                for (a, b) in l.iter().zip(&truth) {
                    max_step = max_step.max((a - b).norm());
                }
            }
            last = Some(truth.clone());
            let o = RenderOptions {
                blur_sigma_px: 0.8,
                noise_sigma: 0.01,
                clutter: 20,
                seed: seed * 100 + frame as u64,
                ..RenderOptions::default()
            };
            let obs = tracker.process(&render(&cam, &specs, &o)).expect("frame");
            total += 5;
            for m in &obs.markers {
                seen += 1;
                let c = centre(&m.corners_px);
                let nearest = (0..5)
                    .min_by(|&a, &b| (truth[a] - c).norm().total_cmp(&(truth[b] - c).norm()))
                    .unwrap_or(0);
                assert_eq!(
                    m.finger, LAYOUT_ORDER[nearest],
                    "seed {seed} frame {frame}: identity swapped"
                );
                assert!(
                    (truth[nearest] - c).norm() < 2.0,
                    "seed {seed} frame {frame}"
                );
            }
        }
    }
    eprintln!("largest per-frame marker displacement {max_step:.0} px; seen {seen}/{total}");
    // The motion is large enough that the test means something: more than half the marker
    // side (~63 px) per frame at its fastest.
    assert!(max_step > 50.0, "{max_step}");
    assert!(seen as f64 >= 0.98 * total as f64, "{seen}/{total}");
}
