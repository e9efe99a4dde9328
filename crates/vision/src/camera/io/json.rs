//! The JSON calibration form ([`CameraJson`]), with OpenCV's key names.

use nalgebra::Matrix3;

use super::{camera_from_parts, Lines, ParseResult};
use crate::camera::{Camera, Distortion};
use crate::error::CalibrationIssue;

/// The JSON calibration form, with OpenCV's key names:
///
/// ```json
/// {"image_width": 1288, "image_height": 964,
///  "camera_matrix": [[1210.0, 0.0, 644.0], [0.0, 1210.0, 482.0], [0.0, 0.0, 1.0]],
///  "distortion_coefficients": [-0.2, 0.08, 0.0, 0.0, 0.0]}
/// ```
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraJson {
    /// Image width in pixels.
    pub image_width: u32,
    /// Image height in pixels.
    pub image_height: u32,
    /// The 3x3 intrinsic matrix, rows.
    pub camera_matrix: [[f64; 3]; 3],
    /// `k1, k2, p1, p2[, k3[, k4, k5, k6]]`.
    #[serde(default)]
    pub distortion_coefficients: Vec<f64>,
}

pub(super) fn parse_json(text: &str) -> ParseResult<Camera> {
    let j: CameraJson = serde_json::from_str(text)
        .map_err(|e| (e.line(), CalibrationIssue::Json(e.to_string())))?;
    let k = Matrix3::from_fn(|r, c| j.camera_matrix[r][c]);
    let d = Distortion::from_opencv(&j.distortion_coefficients).ok_or((
        0,
        CalibrationIssue::BadShape {
            key: "distortion_coefficients",
            rows: 1,
            cols: j.distortion_coefficients.len(),
            expected: "4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]])",
        },
    ))?;
    camera_from_parts(&k, d, j.image_width, j.image_height, &Lines::default())
}

pub(crate) fn write_json(c: &Camera) -> String {
    let j = CameraJson {
        image_width: c.width,
        image_height: c.height,
        camera_matrix: [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]],
        distortion_coefficients: c.distortion.to_opencv(),
    };
    serde_json::to_string_pretty(&j).unwrap_or_default()
}
