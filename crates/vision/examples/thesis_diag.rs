//! Why thesis Alg. 1 misses markers on the bench frames (the eight frames of
//! `benches/bench_detect.rs`): per true marker, are its black square's corners among the
//! Harris points, does its true quad pass Alg. 1's tests; per quad the thesis mode returns
//! that is not a marker, what its corners are.
//!
//! `cargo run --release -p handsynth-vision --example thesis_diag`

use handsynth_vision::harris::{detect_corners, HarrisOptions};
use handsynth_vision::marker::heuristic::{fitness, points_of_interest, MIN_AREA_PX2};
use handsynth_vision::marker::{detect_quads, DetectorOptions, MarkerMode};
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene};
use nalgebra::Point2;

fn main() {
    let cam = flea2_camera();
    let frame = |f: usize, clutter: usize| {
        let specs = hand_scene(1, f * 5, 50.0);
        let o = RenderOptions {
            blur_sigma_px: 0.8,
            noise_sigma: 0.01,
            clutter,
            seed: f as u64,
            ..RenderOptions::default()
        };
        let img = render(&cam, &specs, &o);
        let black: Vec<[Point2<f64>; 4]> = specs
            .iter()
            .map(|s| s.corners_px(&cam).expect("in view"))
            .collect();
        let white: Vec<[Point2<f64>; 4]> = specs
            .iter()
            .map(|s| {
                MarkerSpec::plain(s.camera_from_marker, 1.5 * s.side_mm)
                    .corners_px(&cam)
                    .expect("in view")
            })
            .collect();
        (img, black, white)
    };
    let (mut total, mut in_top, mut in_all, mut passes, mut small) = (0, 0, 0, 0, 0);
    for f in 0..8 {
        let (img, black, _) = frame(f, 25);
        let top = points_of_interest(&img);
        let all: Vec<Point2<f64>> = detect_corners(
            &img,
            &HarrisOptions {
                max_corners: usize::MAX,
                ..HarrisOptions::default()
            },
        )
        .into_iter()
        .map(|c| c.position)
        .collect();
        for c in &black {
            total += 1;
            let has =
                |set: &[Point2<f64>]| c.iter().all(|q| set.iter().any(|p| (p - q).norm() < 3.0));
            in_top += usize::from(has(&top));
            in_all += usize::from(has(&all));
            passes += usize::from(fitness(c).is_some());
            let area = 0.5
                * (0..4)
                    .map(|i| c[i].x * c[(i + 1) % 4].y - c[(i + 1) % 4].x * c[i].y)
                    .sum::<f64>();
            small += usize::from(area < MIN_AREA_PX2);
        }
    }
    println!(
        "markers {total}: black corners among Alg. 1's Harris points {in_top}, among all \
         Harris points {in_all}; true quad passes Alg. 1's tests {passes}; area below 50^2 {small}"
    );
    let opts = DetectorOptions {
        mode: MarkerMode::Thesis,
        ..DetectorOptions::default()
    };
    for clutter in [0usize, 25] {
        let (mut found, mut mixed, mut other) = (0, 0, 0);
        for f in 0..8 {
            let (img, black, white) = frame(f, clutter);
            for quad in detect_quads(&img, Some(&cam), &opts) {
                let is_marker = black.iter().any(|c| {
                    (0..4)
                        .any(|k| (0..4).all(|i| (quad.corners_px[i] - c[(i + k) % 4]).norm() < 1.5))
                });
                let near = |set: &[[Point2<f64>; 4]], p: &Point2<f64>| {
                    set.iter().flatten().any(|q| (p - q).norm() < 3.0)
                };
                let b = quad.corners_px.iter().filter(|p| near(&black, p)).count();
                let w = quad.corners_px.iter().filter(|p| near(&white, p)).count();
                if is_marker {
                    found += 1;
                } else if b > 0 && w > 0 && b + w == 4 {
                    mixed += 1;
                } else {
                    other += 1;
                }
            }
        }
        println!(
            "clutter {clutter}: thesis mode found {found}/40 markers; {mixed} quads mixing a \
             marker's black-square and white-square corners; {other} other quads"
        );
    }
}
