//! Marker detection: quadrilaterals that are a dark square on a light border (thesis §3.3),
//! by one of two modes ([`MarkerMode`]), then their poses (thesis §3.5.5).
//!
//! A square with a pattern inside its black area (an ArUco or AprilTag border) is still a
//! black square on white: its outer corners are the ones found.

pub mod contour;
pub mod heuristic;

use nalgebra::Point2;

use crate::error::{Error, Result};
use crate::pnp::{solve_square_px, PoseEstimate, PoseMethod};
use crate::{Camera, GrayImage};

/// Where the inside samples of the contrast test lie, as a fraction of the way from the
/// centre to the outline (inside the black rim of a patterned marker with up to 13 cells).
pub const INSIDE_SCALE: f64 = 0.85;
/// Where the outside samples lie (in a white border at least 6 % of the side wide).
pub const OUTSIDE_SCALE: f64 = 1.12;

/// How marker candidates are formed.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum MarkerMode {
    /// Dark regions by adaptive threshold, outer borders traced, quads fitted and refined to
    /// sub-pixel edges. Linear in the number of regions.
    #[default]
    Contour,
    /// The thesis heuristic over Harris points (thesis Alg. 1), O(p⁴).
    Thesis,
}

/// Detector options; the defaults suit 8-bit images with markers of 15 px and up.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectorOptions {
    /// Candidate formation.
    pub mode: MarkerMode,
    /// Half-size of the adaptive threshold window; `None` = `min(w, h) / 40` in `[5, 40]`.
    pub adaptive_half_window_px: Option<usize>,
    /// A pixel is dark when it is this much below its window's mean (intensity, 0..1).
    pub threshold_offset: f32,
    /// Smallest side of a marker, px.
    pub min_side_px: f64,
    /// Largest bounding box side as a fraction of the image's smaller side.
    pub max_side_fraction: f64,
    /// Smallest ratio of shortest to longest side (0.1 admits tilts up to ~84°).
    pub min_side_ratio: f64,
    /// Largest deviation of the traced border from a side, as a fraction of the side.
    pub max_side_deviation: f64,
    /// Smallest median light-outside minus dark-inside difference (intensity).
    pub min_contrast: f32,
    /// The contour mode thresholds and traces an image averaged over `n x n` blocks (1..=4;
    /// the sides are then refined on the full image). 1 = full resolution.
    pub decimation: usize,
    /// The thesis mode's area bounds `[min, max]`, px² (thesis Alg. 1: 50² and 150², for its
    /// camera and markers).
    pub thesis_area_px2: [f64; 2],
}

impl Default for DetectorOptions {
    fn default() -> Self {
        Self {
            mode: MarkerMode::Contour,
            adaptive_half_window_px: None,
            threshold_offset: 0.05,
            min_side_px: 12.0,
            max_side_fraction: 0.9,
            min_side_ratio: 0.1,
            max_side_deviation: 0.06,
            min_contrast: 0.12,
            decimation: 2,
            thesis_area_px2: [heuristic::MIN_AREA_PX2, heuristic::MAX_AREA_PX2],
        }
    }
}

/// A detected dark square: its outer corners, clockwise on screen, corner 0 chosen so that
/// side 0→1 points most nearly along `+u` (the marker's `x` axis ≈ image right).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad {
    /// Corners in pixels (raw, distorted image), [`crate::pnp::square_corners`] order.
    pub corners_px: [Point2<f64>; 4],
    /// Median light-minus-dark contrast across the outline.
    pub contrast: f32,
}

/// The centre of four corners (their mean), px.
pub fn corner_centre(c: &[Point2<f64>; 4]) -> Point2<f64> {
    Point2::from(c.iter().map(|p| p.coords).sum::<nalgebra::Vector2<f64>>() / 4.0)
}

impl Quad {
    /// The centre (mean of the corners), px.
    pub fn centre(&self) -> Point2<f64> {
        corner_centre(&self.corners_px)
    }

    /// Mean side length, px.
    pub fn mean_side(&self) -> f64 {
        (0..4)
            .map(|k| (self.corners_px[(k + 1) % 4] - self.corners_px[k]).norm())
            .sum::<f64>()
            / 4.0
    }

    /// The corners cyclically shifted by `k` (corner `k` first).
    pub fn rotated(&self, k: usize) -> Self {
        let mut q = *self;
        for i in 0..4 {
            q.corners_px[i] = self.corners_px[(i + k) % 4];
        }
        q
    }

    pub(crate) fn canonical(self) -> Self {
        let k = (0..4)
            .max_by(|&a, &b| {
                let da = self.corners_px[(a + 1) % 4] - self.corners_px[a];
                let db = self.corners_px[(b + 1) % 4] - self.corners_px[b];
                (da.x / da.norm()).total_cmp(&(db.x / db.norm()))
            })
            .unwrap_or(0);
        self.rotated(k)
    }
}

/// A marker found in an image: its quad and pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerDetection {
    /// The outline.
    pub quad: Quad,
    /// Both pose minima and their errors.
    pub pose: PoseEstimate,
}

/// Finds the dark squares of `img`. `camera` (optional) lets the contour mode fit the sides
/// in undistorted coordinates.
pub fn detect_quads(img: &GrayImage, camera: Option<&Camera>, opts: &DetectorOptions) -> Vec<Quad> {
    let quads = match opts.mode {
        MarkerMode::Contour => contour::detect(img, camera, opts),
        MarkerMode::Thesis => heuristic::detect(img, camera, opts),
    };
    let mut q: Vec<Quad> = quads.into_iter().map(Quad::canonical).collect();
    // Deterministic order: top to bottom, then left to right, by centre.
    q.sort_by(|a, b| {
        let (ca, cb) = (a.centre(), b.centre());
        ca.y.total_cmp(&cb.y).then(ca.x.total_cmp(&cb.x))
    });
    q
}

/// Checks that `img` has the camera's size.
pub fn check_size(img: &GrayImage, camera: &Camera) -> Result<()> {
    if img.width() != camera.width as usize || img.height() != camera.height as usize {
        return Err(Error::ImageSize {
            width: img.width() as u32,
            height: img.height() as u32,
            expected_width: camera.width,
            expected_height: camera.height,
        });
    }
    Ok(())
}

/// Finds the markers of side `side_mm` in `img` and their poses. Quads whose pose cannot be
/// computed (degenerate corners) are left out. Refused when the image size differs from the
/// calibration's.
pub fn detect_markers(
    img: &GrayImage,
    camera: &Camera,
    side_mm: f64,
    opts: &DetectorOptions,
    method: PoseMethod,
) -> Result<Vec<MarkerDetection>> {
    check_size(img, camera)?;
    if !(side_mm > 0.0 && side_mm.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "marker_size_mm",
            value: side_mm,
            reason: "must be finite and positive",
        });
    }
    Ok(detect_quads(img, Some(camera), opts)
        .into_iter()
        .filter_map(|quad| {
            solve_square_px(camera, &quad.corners_px, side_mm, method)
                .ok()
                .map(|pose| MarkerDetection { quad, pose })
        })
        .collect())
}

#[cfg(test)]
mod tests;
