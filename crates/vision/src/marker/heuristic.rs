//! The thesis's marker heuristic (thesis Alg. 1, §3.5.3): Harris points of interest grouped
//! into 4-point sets by angle, perimeter, area and roundness tests, ranked by fitness.
//!
//! Readings of the OCR'd algorithm (docs/THESIS-MAP.md):
//! * `angle_error` compares opposite interior angles, `|∠1 − ∠3| + |∠2 − ∠4|` (zero for a
//!   parallelogram, which a square under weak perspective is).
//! * `fitness = 2 roundness − 1.5 perimeter_error / perimeter_avg − 0.5 angle_error / π`,
//!   higher is better: the printed `+ 1.5` would reward unequal sides, against the text.
//! * Each set is enumerated once (first point the smallest index, clockwise on screen)
//!   instead of its 8 orderings, and pairs farther apart than any accepted side can be
//!   (a side is below half the perimeter, which the area and roundness bounds cap) are
//!   pruned; neither changes which sets pass.
//! * The best [`THESIS_BEST`] sets that share no point are kept, and each must be a dark
//!   square on a light border all round ([`rim_contrast_strict`]; Alg. 1 has no such
//!   test). Without it the white square around each marker competes with the black one,
//!   and a set of two black-square and two white-square corners of one foreshortened marker
//!   is squarer than the black square itself, so it outranks it and uses up its points;
//!   such a set takes in part of the white border, light inside along two sides.
//! * The area bounds (50² and 150² px²) are the thesis's, for its camera and marker size;
//!   [`DetectorOptions::thesis_area_px2`] changes them for other set-ups (a marker of side
//!   `s` px facing the camera has area `s²`, tilted by θ about `s² cos θ`).

use nalgebra::Point2;

use super::{
    contour::{refine_by_edges, rim_contrast, rim_contrast_strict},
    DetectorOptions, Quad,
};
use crate::harris::{detect_corners, refine_subpixel, HarrisOptions};
use crate::{Camera, GrayImage};

/// Largest accepted angle error, rad (thesis Alg. 1: π/3).
pub const MAX_ANGLE_ERROR: f64 = std::f64::consts::FRAC_PI_3;
/// Largest accepted perimeter error, in units of the mean side (thesis Alg. 1: 1.5).
pub const MAX_PERIMETER_ERROR: f64 = 1.5;
/// Smallest accepted area, px² (thesis Alg. 1: 50²).
pub const MIN_AREA_PX2: f64 = 50.0 * 50.0;
/// Largest accepted area, px² (thesis Alg. 1: 150²).
pub const MAX_AREA_PX2: f64 = 150.0 * 150.0;
/// Smallest accepted roundness `4π area / perimeter²` (thesis Alg. 1: 0.436).
pub const MIN_ROUNDNESS: f64 = 0.436;
/// Markers kept (thesis §3.5.3: one per finger, five).
pub const THESIS_BEST: usize = 5;
/// Points of interest kept for the enumeration, strongest first (thesis §3.5.3 uses p = 50
/// as its example).
pub const THESIS_MAX_POINTS: usize = 50;

fn interior_angle(prev: Point2<f64>, at: Point2<f64>, next: Point2<f64>) -> f64 {
    let a = prev - at;
    let b = next - at;
    (a.dot(&b) / (a.norm() * b.norm()).max(1e-12))
        .clamp(-1.0, 1.0)
        .acos()
}

/// Alg. 1's tests and fitness for an ordered 4-point set with the thesis's area bounds;
/// `None` when rejected.
pub fn fitness(m: &[Point2<f64>; 4]) -> Option<f64> {
    fitness_with_area(m, [MIN_AREA_PX2, MAX_AREA_PX2])
}

/// Alg. 1's tests and fitness with the area bounds `area_px2` (`[min, max]`, px²).
pub fn fitness_with_area(m: &[Point2<f64>; 4], area_px2: [f64; 2]) -> Option<f64> {
    let l: Vec<f64> = (0..4).map(|i| (m[(i + 1) % 4] - m[i]).norm()).collect();
    let ang: Vec<f64> = (0..4)
        .map(|i| interior_angle(m[(i + 3) % 4], m[i], m[(i + 1) % 4]))
        .collect();
    let angle_error = (ang[0] - ang[2]).abs() + (ang[1] - ang[3]).abs();
    if angle_error > MAX_ANGLE_ERROR {
        return None;
    }
    let perimeter: f64 = l.iter().sum();
    let avg = 0.25 * perimeter;
    let perimeter_error: f64 = l.iter().map(|x| (x - avg).abs()).sum();
    if perimeter_error > MAX_PERIMETER_ERROR * avg {
        return None;
    }
    let area = 0.5
        * (0..4)
            .map(|i| m[i].x * m[(i + 1) % 4].y - m[(i + 1) % 4].x * m[i].y)
            .sum::<f64>();
    if !(area_px2[0]..=area_px2[1]).contains(&area) {
        return None;
    }
    let roundness = 4.0 * std::f64::consts::PI * area / (perimeter * perimeter);
    if roundness < MIN_ROUNDNESS {
        return None;
    }
    Some(2.0 * roundness - 1.5 * perimeter_error / avg - 0.5 * angle_error / std::f64::consts::PI)
}

fn convex_cw(m: &[Point2<f64>; 4]) -> bool {
    (0..4).all(|i| {
        let a = m[(i + 1) % 4] - m[i];
        let b = m[(i + 2) % 4] - m[(i + 1) % 4];
        a.x * b.y - a.y * b.x > 0.0
    })
}

/// Points of interest for Alg. 1: Harris corners, strongest [`THESIS_MAX_POINTS`].
pub fn points_of_interest(img: &GrayImage) -> Vec<Point2<f64>> {
    let o = HarrisOptions {
        max_corners: THESIS_MAX_POINTS,
        ..HarrisOptions::default()
    };
    detect_corners(img, &o)
        .into_iter()
        .map(|c| c.position)
        .collect()
}

/// Enumerates 4-point sets of `pts` and returns the best [`THESIS_BEST`] disjoint ones that
/// pass Alg. 1 with the area bounds `area_px2` (and the strict rim contrast test), best
/// first, with the number of sets evaluated.
pub fn best_sets(
    img: &GrayImage,
    pts: &[Point2<f64>],
    min_contrast: f32,
    area_px2: [f64; 2],
) -> (Vec<([usize; 4], f64)>, u64) {
    let p = pts.len();
    // A side is shorter than half the perimeter, and perimeter² ≤ 4π·area_max/roundness_min.
    let max_side = 0.5 * (4.0 * std::f64::consts::PI * area_px2[1].max(0.0) / MIN_ROUNDNESS).sqrt();
    let near = |i: usize, j: usize| (pts[i] - pts[j]).norm() <= max_side;
    let mut found: Vec<([usize; 4], f64)> = Vec::new();
    let mut evaluated = 0u64;
    for a in 0..p {
        for b in a + 1..p {
            if !near(a, b) {
                continue;
            }
            for c in a + 1..p {
                if c == b || !near(b, c) {
                    continue;
                }
                for d in a + 1..p {
                    if d == b || d == c || !near(c, d) || !near(d, a) {
                        continue;
                    }
                    let m = [pts[a], pts[b], pts[c], pts[d]];
                    evaluated += 1;
                    if !convex_cw(&m) {
                        continue;
                    }
                    if let Some(f) = fitness_with_area(&m, area_px2) {
                        found.push(([a, b, c, d], f));
                    }
                }
            }
        }
    }
    found.sort_by(|x, y| y.1.total_cmp(&x.1));
    let mut used = vec![false; p];
    let mut best = Vec::new();
    for (idx, f) in found {
        if best.len() == THESIS_BEST {
            break;
        }
        if idx.iter().any(|&i| used[i]) {
            continue;
        }
        let q = idx.map(|i| pts[i]);
        if rim_contrast_strict(img, &q) < min_contrast {
            continue;
        }
        for &i in &idx {
            used[i] = true;
        }
        best.push((idx, f));
    }
    (best, evaluated)
}

/// The thesis-mode detector: Alg. 1 on Harris points, corners refined by
/// [`refine_subpixel`] and then, where every side has a clear edge, to the intersections of
/// lines fitted to the sub-pixel edge points (as the contour mode does; in undistorted
/// pixels when `camera` is given). The Harris refinement alone leaves the corners of steeply
/// tilted markers 2-3 px off (the corner response of an acute corner is not at its tip).
pub(crate) fn detect(img: &GrayImage, camera: Option<&Camera>, o: &DetectorOptions) -> Vec<Quad> {
    let pts = points_of_interest(img);
    let (best, _) = best_sets(img, &pts, o.min_contrast, o.thesis_area_px2);
    best.into_iter()
        .map(|(idx, _)| {
            let rough = idx.map(|i| pts[i]);
            let side = (0..4)
                .map(|k| (rough[(k + 1) % 4] - rough[k]).norm())
                .fold(f64::INFINITY, f64::min);
            let hw = ((0.08 * side) as usize).clamp(2, 6);
            let harris = rough.map(|p| refine_subpixel(img, p, hw));
            let corners = refine_by_edges(img, &harris, camera).unwrap_or(harris);
            Quad {
                contrast: rim_contrast(img, &corners),
                corners_px: corners,
            }
        })
        .collect()
}
