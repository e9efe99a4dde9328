//! Why thesis Alg. 1 misses markers on the bench frames (the eight frames of
//! `benches/bench_detect.rs`): per true marker, are its black square's corners among the
//! Harris points, does its true quad pass Alg. 1's tests; per quad the thesis mode returns
//! that is not a marker, what its corners are.
//!
//! `cargo run --release -p handsynth-vision --example thesis_diag [MIN_AREA_PX2]`: the thesis
//! mode is run with Alg. 1's area bounds (50², 150² px²) and, second, with the smallest area
//! `MIN_AREA_PX2` (default 30² = 900: these frames' ~60 px markers tilted up to 50°, about
//! half the side of the smallest), as `DetectorOptions::thesis_area_px2` lets a user set it.
//! With `DEBUG=1` it also prints every returned quad that is not a marker and every marker
//! missed (its Alg. 1 fitness, strict contrast and nearest returned quad).

use handsynth_vision::harris::{detect_corners, HarrisOptions};
use handsynth_vision::marker::heuristic::{
    fitness, fitness_with_area, points_of_interest, MAX_AREA_PX2, MIN_AREA_PX2,
};
use handsynth_vision::marker::{detect_quads, DetectorOptions, MarkerMode};
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene};
use nalgebra::Point2;

fn main() {
    let min_area: f64 = match std::env::args().nth(1) {
        Some(a) => a.parse().expect("MIN_AREA_PX2 must be a number"),
        None => 900.0,
    };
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
    let mut passes_relaxed = 0;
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
            passes_relaxed += usize::from(fitness_with_area(c, [min_area, MAX_AREA_PX2]).is_some());
            let area = 0.5
                * (0..4)
                    .map(|i| c[i].x * c[(i + 1) % 4].y - c[(i + 1) % 4].x * c[i].y)
                    .sum::<f64>();
            small += usize::from(area < MIN_AREA_PX2);
        }
    }
    println!(
        "markers {total}: black corners among Alg. 1's Harris points {in_top}, among all \
         Harris points {in_all}; true quad passes Alg. 1's tests {passes}; area below 50^2 {small}; \
         true quad passes with the smallest area {min_area:.0} px^2 {passes_relaxed}"
    );
    for area in [[MIN_AREA_PX2, MAX_AREA_PX2], [min_area, MAX_AREA_PX2]] {
        println!("area bounds {:.0}..{:.0} px^2:", area[0], area[1]);
        let opts = DetectorOptions {
            mode: MarkerMode::Thesis,
            thesis_area_px2: area,
            ..DetectorOptions::default()
        };
        for clutter in [0usize, 25] {
            let (mut found, mut mixed, mut other) = (0, 0, 0);
            for f in 0..8 {
                let (img, black, white) = frame(f, clutter);
                for quad in detect_quads(&img, Some(&cam), &opts) {
                    let is_marker = black.iter().any(|c| {
                        (0..4).any(|k| {
                            (0..4).all(|i| (quad.corners_px[i] - c[(i + k) % 4]).norm() < 1.5)
                        })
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
                        if std::env::var("DEBUG").is_ok() {
                            println!(
                                "mixed b{b} w{w} {:?} side contrast {}",
                                quad.corners_px,
                                handsynth_vision::marker::contour::rim_contrast_strict(
                                    &img,
                                    &quad.corners_px
                                )
                            );
                        }
                    } else {
                        other += 1;
                        if std::env::var("DEBUG").is_ok() {
                            println!("other b{b} w{w} {:?}", quad.corners_px);
                        }
                    }
                }
                if std::env::var("DEBUG").is_ok() {
                    let quads = detect_quads(&img, Some(&cam), &opts);
                    for c in &black {
                        let hit = quads.iter().any(|quad| {
                            (0..4).any(|k| {
                                (0..4).all(|i| (quad.corners_px[i] - c[(i + k) % 4]).norm() < 1.5)
                            })
                        });
                        if !hit {
                            let near: Vec<f64> = quads
                                .iter()
                                .map(|quad| {
                                    (0..4)
                                        .map(|k| {
                                            (0..4)
                                                .map(|i| {
                                                    (quad.corners_px[i] - c[(i + k) % 4]).norm()
                                                })
                                                .fold(0.0, f64::max)
                                        })
                                        .fold(f64::INFINITY, f64::min)
                                })
                                .collect();
                            println!("frame {f} missed {:?}: fitness {:?} strict contrast {} ; best corner match among returned {:?}", c, fitness_with_area(c, area), handsynth_vision::marker::contour::rim_contrast_strict(&img, c), near.iter().cloned().fold(f64::INFINITY, f64::min));
                        }
                    }
                }
            }
            println!(
                "clutter {clutter}: thesis mode found {found}/40 markers; {mixed} quads mixing a \
             marker's black-square and white-square corners; {other} other quads"
            );
        }
    }
}
