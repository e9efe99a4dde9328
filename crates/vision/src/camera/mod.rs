//! The camera: pinhole intrinsics (thesis eq. 3.2) and OpenCV's radial-tangential distortion.
//!
//! Coordinates: pixel `(u, v)` with the origin at the centre of the top-left pixel, `u` right,
//! `v` down; camera frame `x` right, `y` down, `z` forward (the optical axis), in mm. The
//! *normalised* image point of a camera-frame point `(X, Y, Z)` is `(X/Z, Y/Z)`.

mod opencv_io;

pub use opencv_io::{CameraJson, MAX_UNDISTORT_ITERATIONS};

use nalgebra::{Matrix3, Point2, Vector3};

use crate::error::{CalibrationIssue, Error, Result};

/// OpenCV's distortion model: radial `k1, k2, k3` (and the rational `k4, k5, k6`, zero unless
/// an 8-coefficient file sets them) and tangential `p1, p2`, applied to normalised coordinates
/// `(x, y)`, `r² = x² + y²`:
///
/// ```text
/// x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
/// y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Distortion {
    /// Radial r² coefficient.
    pub k1: f64,
    /// Radial r⁴ coefficient.
    pub k2: f64,
    /// Tangential coefficient p1.
    pub p1: f64,
    /// Tangential coefficient p2.
    pub p2: f64,
    /// Radial r⁶ coefficient.
    pub k3: f64,
    /// Rational denominator r² coefficient.
    #[serde(default)]
    pub k4: f64,
    /// Rational denominator r⁴ coefficient.
    #[serde(default)]
    pub k5: f64,
    /// Rational denominator r⁶ coefficient.
    #[serde(default)]
    pub k6: f64,
}

impl Distortion {
    /// From OpenCV's coefficient vector `(k1, k2, p1, p2[, k3[, k4, k5, k6]])`: 0, 4, 5 or 8
    /// values. `None` for another length (the thin-prism and tilted models are not supported).
    pub fn from_opencv(c: &[f64]) -> Option<Self> {
        let g = |i: usize| c.get(i).copied().unwrap_or(0.0);
        matches!(c.len(), 0 | 4 | 5 | 8).then(|| Self {
            k1: g(0),
            k2: g(1),
            p1: g(2),
            p2: g(3),
            k3: g(4),
            k4: g(5),
            k5: g(6),
            k6: g(7),
        })
    }

    /// OpenCV's 5-coefficient vector, or 8 when a rational coefficient is non-zero.
    pub fn to_opencv(&self) -> Vec<f64> {
        let mut v = vec![self.k1, self.k2, self.p1, self.p2, self.k3];
        if self.k4 != 0.0 || self.k5 != 0.0 || self.k6 != 0.0 {
            v.extend([self.k4, self.k5, self.k6]);
        }
        v
    }

    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.to_opencv().iter().all(|&c| c == 0.0)
    }

    /// Distorts a normalised point.
    pub fn distort(&self, p: Point2<f64>) -> Point2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let den = 1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6));
        let radial = num / den;
        Point2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Inverts [`Distortion::distort`]: the fixed-point iteration OpenCV's `undistortPoints`
    /// uses, followed by Gauss-Newton steps on the forward model (numeric Jacobian), so the
    /// result reproduces `pd` to ~1e-12 wherever the model is invertible.
    pub fn undistort(&self, pd: Point2<f64>) -> Point2<f64> {
        if self.is_zero() {
            return pd;
        }
        let mut p = pd;
        for _ in 0..MAX_UNDISTORT_ITERATIONS {
            let (x, y) = (p.x, p.y);
            let r2 = x * x + y * y;
            let num = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
            let den = 1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6));
            let icdist = den / num;
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            let next = Point2::new((pd.x - dx) * icdist, (pd.y - dy) * icdist);
            if !next.x.is_finite() || !next.y.is_finite() {
                break;
            }
            let done = (next - p).norm() < 1e-14;
            p = next;
            if done {
                break;
            }
        }
        // Newton polish on the forward model.
        for _ in 0..3 {
            let f = self.distort(p) - pd;
            if f.norm() < 1e-15 {
                break;
            }
            let h = 1e-7;
            let fx = (self.distort(Point2::new(p.x + h, p.y)) - pd - f) / h;
            let fy = (self.distort(Point2::new(p.x, p.y + h)) - pd - f) / h;
            let j = nalgebra::Matrix2::new(fx.x, fy.x, fx.y, fy.y);
            match j.try_inverse() {
                Some(ji) => {
                    let step = ji * f;
                    p -= step;
                }
                None => break,
            }
        }
        p
    }
}

/// A calibrated camera: intrinsics `fx, fy, cx, cy` (thesis eq. 3.2 `α_x, α_y, u_0, v_0`;
/// zero skew), distortion, and the image size the calibration belongs to.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    /// Focal length in pixels along `u` (`α_x = f m_x`).
    pub fx: f64,
    /// Focal length in pixels along `v` (`α_y = f m_y`).
    pub fy: f64,
    /// Principal point `u_0`.
    pub cx: f64,
    /// Principal point `v_0`.
    pub cy: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl Camera {
    /// A distortion-free camera; refused when a parameter is not finite, a focal length is not
    /// positive, or a size is zero.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32) -> Result<Self> {
        let cam = Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
            distortion: Distortion::default(),
        };
        cam.validate()
            .map_err(|(name, value, reason)| Error::InvalidParameter {
                name,
                value,
                reason,
            })?;
        Ok(cam)
    }

    /// The same camera with distortion `d`.
    pub fn with_distortion(mut self, d: Distortion) -> Self {
        self.distortion = d;
        self
    }

    /// Checks the parameters: `(name, value, reason)` of the first bad one.
    pub(crate) fn validate(&self) -> std::result::Result<(), (&'static str, f64, &'static str)> {
        for (n, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err((n, v, "focal length must be finite and positive"));
            }
        }
        for (n, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err((n, v, "principal point must be finite"));
            }
        }
        if self.width == 0 || self.height == 0 {
            return Err((
                "image_width/image_height",
                0.0,
                "image size must be positive",
            ));
        }
        if !self.distortion.to_opencv().iter().all(|c| c.is_finite()) {
            return Err(("distortion_coefficients", f64::NAN, "must be finite"));
        }
        Ok(())
    }

    /// The matrix `[A]` of thesis eq. (3.2).
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Pixel of a normalised (undistorted) point, distortion applied.
    pub fn pixel_from_normalized(&self, n: Point2<f64>) -> Point2<f64> {
        let d = self.distortion.distort(n);
        Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy)
    }

    /// Projects a camera-frame point (mm) to a pixel; `None` behind or on the camera plane.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        (p.z > 0.0).then(|| self.pixel_from_normalized(Point2::new(p.x / p.z, p.y / p.z)))
    }

    /// The normalised, undistorted point of a pixel (the inverse of
    /// [`Camera::pixel_from_normalized`]).
    pub fn normalized_from_pixel(&self, px: Point2<f64>) -> Point2<f64> {
        let d = Point2::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy);
        self.distortion.undistort(d)
    }

    /// The pixel an ideal (distortion-free) camera with the same intrinsics would see: corners
    /// undistorted before pose estimation.
    pub fn undistort_pixel(&self, px: Point2<f64>) -> Point2<f64> {
        let n = self.normalized_from_pixel(px);
        Point2::new(self.fx * n.x + self.cx, self.fy * n.y + self.cy)
    }

    /// Reads a calibration file: OpenCV FileStorage YAML (`%YAML:1.0`) or XML
    /// (`<opencv_storage>`), or the JSON form of [`CameraJson`]. The format is chosen by
    /// the file's content, not its extension.
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        opencv_io::parse_calibration(&text).map_err(|(line, what)| Error::Calibration {
            path: path.to_path_buf(),
            line,
            what,
        })
    }

    /// Parses calibration text (as [`Camera::from_file`]); errors carry `(line, issue)`.
    pub fn from_calibration_str(
        text: &str,
    ) -> std::result::Result<Self, (usize, CalibrationIssue)> {
        opencv_io::parse_calibration(text)
    }

    /// The OpenCV FileStorage YAML text of this camera.
    pub fn to_opencv_yaml(&self) -> String {
        opencv_io::write_yaml(self)
    }

    /// The OpenCV FileStorage XML text of this camera.
    pub fn to_opencv_xml(&self) -> String {
        opencv_io::write_xml(self)
    }

    /// The JSON form ([`CameraJson`]).
    pub fn to_json(&self) -> String {
        opencv_io::write_json(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn cam() -> Camera {
        Camera::new(1210.0, 1205.0, 640.5, 485.2, 1288, 964)
            .expect("valid")
            .with_distortion(Distortion {
                k1: -0.21,
                k2: 0.09,
                p1: 0.0012,
                p2: -0.0008,
                k3: -0.01,
                ..Default::default()
            })
    }

    #[test]
    fn undistort_inverts_distort_over_the_image() {
        let c = cam();
        for v in (0..964).step_by(60) {
            for u in (0..1288).step_by(60) {
                let px = Point2::new(u as f64, v as f64);
                let n = c.normalized_from_pixel(px);
                let back = c.pixel_from_normalized(n);
                assert_relative_eq!(back, px, epsilon = 1e-8);
            }
        }
    }

    #[test]
    fn rational_model_round_trip() {
        let d = Distortion::from_opencv(&[0.1, -0.05, 0.001, 0.002, 0.01, 0.05, -0.01, 0.002])
            .expect("8 coefficients");
        let p = Point2::new(0.3, -0.2);
        assert_relative_eq!(d.undistort(d.distort(p)), p, epsilon = 1e-10);
        assert!(Distortion::from_opencv(&[0.0; 6]).is_none());
    }

    #[test]
    fn project_matches_matrix() {
        let c = Camera::new(1000.0, 1000.0, 640.0, 480.0, 1280, 960).expect("valid");
        let p = Vector3::new(10.0, -5.0, 200.0);
        let h = c.matrix() * p;
        let px = c.project(&p).expect("in front");
        assert_relative_eq!(px.x, h.x / h.z, epsilon = 1e-12);
        assert_relative_eq!(px.y, h.y / h.z, epsilon = 1e-12);
        assert!(c.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
        assert!(Camera::new(-1.0, 1.0, 0.0, 0.0, 10, 10).is_err());
    }
}
