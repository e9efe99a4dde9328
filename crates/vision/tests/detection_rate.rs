//! Issue "must show" 1: rendered sequences, five markers, 1288x964, tilts up to 60 degrees,
//! corner noise up to 1 px, mild blur: at least 99 % of markers found with the right
//! identity (finger) and corner order.
//!
//! "Corner noise" is realised in the image: each frame's markers are drawn at poses whose
//! projected corners are displaced by Gaussian noise of sigma up to 1 px (the pose is
//! re-solved from the displaced corners, so the image itself carries the corner error),
//! plus pixel noise, blur and clutter.

use handsynth_dualquat::pose_distance;
use handsynth_vision::pnp::{solve_square_px, PoseMethod};
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene, SCENE_MARKER_MM};
use handsynth_vision::track::{TrackOptions, Tracker, LAYOUT_ORDER};
use nalgebra::Point2;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

#[test]
fn at_least_99_percent_found_with_the_right_identity() {
    let cam = flea2_camera();
    let (mut total, mut right) = (0usize, 0usize);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    for seq in 0..4u64 {
        let sigma = [0.25, 0.5, 0.75, 1.0][seq as usize];
        let nd = Normal::new(0.0, sigma).expect("sigma");
        let mut tracker =
            Tracker::new(cam, SCENE_MARKER_MM, TrackOptions::default()).expect("tracker");
        for f in 0..25 {
            // Ground truth, then each marker perturbed so its corners move by N(0, sigma).
            let specs: Vec<MarkerSpec> = hand_scene(100 + seq, f, 60.0)
                .into_iter()
                .map(|s| {
                    let c = s.corners_px(&cam).expect("in view");
                    let noisy = c
                        .map(|p| Point2::new(p.x + nd.sample(&mut rng), p.y + nd.sample(&mut rng)));
                    match solve_square_px(&cam, &noisy, s.side_mm, PoseMethod::Ippe) {
                        Ok(e) => {
                            let (a, _) =
                                pose_distance(&e.best.camera_from_marker(), &s.camera_from_marker);
                            let pose = if a < 0.5 {
                                e.best.camera_from_marker()
                            } else {
                                s.camera_from_marker
                            };
                            MarkerSpec::plain(pose, s.side_mm)
                        }
                        Err(_) => s,
                    }
                })
                .collect();
            let o = RenderOptions {
                blur_sigma_px: 0.9,
                noise_sigma: 0.01,
                clutter: 25,
                seed: seq * 1000 + f as u64,
                ..RenderOptions::default()
            };
            let img = render(&cam, &specs, &o);
            let obs = tracker.process(&img).expect("frame");
            for (k, finger) in LAYOUT_ORDER.iter().enumerate() {
                total += 1;
                let tilt = specs[k]
                    .camera_from_marker
                    .transform_vector(&nalgebra::Vector3::z())
                    .z
                    .abs()
                    .acos()
                    .to_degrees();
                let Some(m) = obs.finger(*finger) else {
                    let c = specs[k].corners_px(&cam).expect("in view");
                    let centre = nalgebra::Point2::from(
                        (c[0].coords + c[1].coords + c[2].coords + c[3].coords) / 4.0,
                    );
                    let why: Vec<_> = handsynth_vision::marker::contour::rejected_regions(
                        &img,
                        Some(&cam),
                        &Default::default(),
                    )
                    .into_iter()
                    .filter(|(p, _)| (p - centre).norm() < 40.0)
                    .map(|(_, r)| r)
                    .collect();
                    eprintln!("seq {seq} frame {f} {finger:?}: not found (tilt {tilt:.0} deg, {} candidates; rejected: {why:?})", obs.candidates);
                    continue;
                };
                let truth = specs[k].corners_px(&cam).expect("in view");
                let err = (0..4)
                    .map(|i| (m.corners_px[i] - truth[i]).norm())
                    .fold(0.0, f64::max);
                if err < 1.5 {
                    right += 1;
                } else {
                    eprintln!("seq {seq} frame {f} {finger:?}: corner error {err:.2} px (tilt {tilt:.0} deg)");
                }
            }
        }
    }
    let rate = right as f64 / total as f64;
    eprintln!(
        "found with the right identity and corner order: {right}/{total} = {:.2} %",
        100.0 * rate
    );
    assert!(rate >= 0.99, "{right}/{total}");
}
