//! Planar-pose flips in a tracked sequence: small, moderately tilted markers whose two pose
//! minima explain the corners almost equally well, with corner noise. A tracker that takes
//! the first frame's lower-error minimum and then follows the one nearer the previous pose
//! keeps a wrong first choice for the whole sequence (measured: 26 % of the poses here); the
//! tracked poses must instead settle on the true minimum in at least 90 % of the frames.

use handsynth_dualquat::{pose_distance, DualQuat};
use handsynth_vision::pnp::{solve_square_px, PoseMethod};
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use handsynth_vision::testing::flea2_camera;
use handsynth_vision::track::{TrackOptions, Tracker, LAYOUT_ORDER};
use nalgebra::{Point2, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

const SIDE_MM: f64 = 7.0;

/// Five small markers (~40 px) in a hand-like layout at 250 mm, each tilted by 12-20° about
/// a slowly turning in-plane axis.
fn scene(frame: usize) -> Vec<MarkerSpec> {
    let base = [
        Vector3::new(-60.0, 35.0, 250.0),
        Vector3::new(-28.0, -40.0, 250.0),
        Vector3::new(3.0, -50.0, 250.0),
        Vector3::new(32.0, -42.0, 250.0),
        Vector3::new(58.0, -24.0, 250.0),
    ];
    let face = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let f = frame as f64;
    base.iter()
        .enumerate()
        .map(|(k, b)| {
            let tilt = (16.0 + 4.0 * (0.2 * f + k as f64).sin()).to_radians();
            let a = 0.7 * k as f64 + 0.05 * f;
            let axis = nalgebra::Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0));
            let r = face * UnitQuaternion::from_axis_angle(&axis, tilt);
            let p = b + Vector3::new(3.0 * (0.1 * f).sin(), 2.0 * (0.13 * f).cos(), 0.0);
            MarkerSpec::plain(DualQuat::from_rotation_translation(&r, &p), SIDE_MM)
        })
        .collect()
}

#[test]
fn tracked_poses_settle_on_the_true_planar_minimum() {
    let cam = flea2_camera();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let nd = Normal::new(0.0, 0.3).expect("sigma");
    let (mut total, mut flipped, mut late_flipped, mut late_total) = (0, 0, 0, 0);
    for seq in 0..3 {
        let mut tracker = Tracker::new(cam, SIDE_MM, TrackOptions::default()).expect("tracker");
        for frame in 0..40 {
            let truth = scene(frame + 100 * seq);
            // Each marker drawn at the pose its noisy corners give (the image carries the
            // corner noise), when that pose is the true minimum's.
            let specs: Vec<MarkerSpec> = truth
                .iter()
                .map(|s| {
                    let c = s.corners_px(&cam).expect("in view");
                    let noisy = c
                        .map(|p| Point2::new(p.x + nd.sample(&mut rng), p.y + nd.sample(&mut rng)));
                    match solve_square_px(&cam, &noisy, SIDE_MM, PoseMethod::Ippe) {
                        Ok(e) => {
                            let near = |q: &DualQuat| pose_distance(q, &s.camera_from_marker).0;
                            let cands = std::iter::once(e.best).chain(e.alternative);
                            let p = cands
                                .map(|c| c.camera_from_marker())
                                .min_by(|a, b| near(a).total_cmp(&near(b)))
                                .unwrap_or(s.camera_from_marker);
                            MarkerSpec::plain(p, SIDE_MM)
                        }
                        Err(_) => s.clone(),
                    }
                })
                .collect();
            let o = RenderOptions {
                blur_sigma_px: 0.7,
                noise_sigma: 0.01,
                clutter: 0,
                seed: 1000 * seq as u64 + frame as u64,
                ..RenderOptions::default()
            };
            let obs = tracker.process(&render(&cam, &specs, &o)).expect("frame");
            for m in &obs.markers {
                let k = LAYOUT_ORDER
                    .iter()
                    .position(|f| *f == m.finger)
                    .unwrap_or(0);
                // Against the pose drawn (the image's truth): a flip is the other minimum,
                // ~2x the tilt away; noise alone moves the pose a few degrees.
                let (ang, _) = pose_distance(&m.camera_from_marker, &specs[k].camera_from_marker);
                total += 1;
                let bad = ang > 6f64.to_radians();
                flipped += usize::from(bad);
                if frame >= 10 {
                    late_total += 1;
                    late_flipped += usize::from(bad);
                }
            }
        }
    }
    eprintln!("poses more than 6 deg off: {flipped}/{total}; from frame 10 on: {late_flipped}/{late_total}");
    assert!(total >= 550, "{total}");
    // Measured (3 x 40 frames x 5 markers, from frame 10 on): each frame's lower-error
    // minimum alone 102/450 wrong; following the minimum nearer the previous pose (the
    // tracker before the branch evidence) 118/450; the branch evidence 28/450. At most
    // 10 % (the end-to-end tests' bound for poses more than 5 deg off).
    assert!(
        late_flipped * 10 <= late_total,
        "{late_flipped}/{late_total} flipped from frame 10 on"
    );
}
