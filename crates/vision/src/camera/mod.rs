//! The camera: pinhole intrinsics (thesis eq. 3.2) and OpenCV's radial-tangential distortion.
//!
//! Coordinates: pixel `(u, v)` with the origin at the centre of the top-left pixel, `u` right,
//! `v` down; camera frame `x` right, `y` down, `z` forward (the optical axis), in mm. The
//! *normalised* image point of a camera-frame point `(X, Y, Z)` is `(X/Z, Y/Z)`.

mod io;

pub use io::{CameraJson, MAX_XML_DEPTH};

use nalgebra::{Matrix3, Point2, Vector3};

use crate::error::{CalibrationIssue, Error, Result};

/// Iterations of the fixed-point undistortion before the Newton polish (OpenCV uses 5 by
/// default; more costs little and helps strong distortion).
pub const MAX_UNDISTORT_ITERATIONS: usize = 20;

/// Largest calibration file read, bytes: a calibration with per-view extrinsics and corner
/// lists of a hundred views is well under 1 MiB. Checked before the file is read.
pub const MAX_CALIBRATION_BYTES: u64 = 16 * 1024 * 1024;

/// Accepted focal lengths `fx`, `fy`, px (inclusive): a 1-px focal length is a field of view
/// of almost 180 degrees across a few pixels, 1e6 px a super-telephoto on a fine sensor.
pub const FOCAL_RANGE_PX: (f64, f64) = (1.0, 1.0e6);

/// Largest ratio `fx / fy` (and `fy / fx`): square pixels give 1, anamorphic optics about 2.
pub const MAX_FOCAL_ASPECT: f64 = 4.0;

/// How far outside the image the principal point may lie, in image widths (`cx`) and
/// heights (`cy`): `-w <= cx <= 2 w`, `-h <= cy <= 2 h`. A crop of a larger sensor moves it
/// off centre, never by more than a whole image.
pub const PRINCIPAL_POINT_MARGIN: f64 = 1.0;

/// Largest `|k1|..|k6|`: OpenCV's rational model fits values of tens; beyond 1000 the
/// calibration is broken.
pub const MAX_RADIAL_COEFFICIENT: f64 = 1.0e3;

/// Largest `|p1|`, `|p2|`: real lenses have about 1e-3; 1 is a sensor tilted by tens of
/// degrees.
pub const MAX_TANGENTIAL_COEFFICIENT: f64 = 1.0;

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
    /// A distortion-free camera; refused when a parameter is outside its plausible range (see
    /// the constants of this module; the error names the parameter and the range).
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

    /// Checks the parameters against the plausible ranges ([`FOCAL_RANGE_PX`],
    /// [`MAX_FOCAL_ASPECT`], [`PRINCIPAL_POINT_MARGIN`], [`MAX_RADIAL_COEFFICIENT`],
    /// [`MAX_TANGENTIAL_COEFFICIENT`], and the image limits of [`crate::sequence`]):
    /// `(name, value, reason)` of the first bad one, the reason naming the range.
    pub(crate) fn validate(&self) -> std::result::Result<(), (&'static str, f64, &'static str)> {
        use crate::sequence::{MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE_PX};
        for (n, v) in [("image_width", self.width), ("image_height", self.height)] {
            if v == 0 || v > MAX_IMAGE_SIDE_PX {
                return Err((n, f64::from(v), "image size must be 1 to 16384 px"));
            }
        }
        if u64::from(self.width) * u64::from(self.height) > MAX_IMAGE_PIXELS {
            return Err((
                "image_width*image_height",
                f64::from(self.width) * f64::from(self.height),
                "an image may have at most 40000000 pixels",
            ));
        }
        for (n, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && (FOCAL_RANGE_PX.0..=FOCAL_RANGE_PX.1).contains(&v)) {
                return Err((n, v, "focal length must be finite, 1 to 1e6 px"));
            }
        }
        let aspect = self.fx / self.fy;
        if !(1.0 / MAX_FOCAL_ASPECT..=MAX_FOCAL_ASPECT).contains(&aspect) {
            return Err((
                "fx/fy",
                aspect,
                "the focal lengths' ratio must be 0.25 to 4",
            ));
        }
        let m = PRINCIPAL_POINT_MARGIN;
        for (n, v, size) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            let size = f64::from(size);
            if !(v.is_finite() && (-m * size..=(1.0 + m) * size).contains(&v)) {
                return Err((
                    n,
                    v,
                    "principal point must be finite and at most one image width (cx) or height \
                     (cy) outside the image",
                ));
            }
        }
        let d = &self.distortion;
        for (n, v) in [
            ("k1", d.k1),
            ("k2", d.k2),
            ("k3", d.k3),
            ("k4", d.k4),
            ("k5", d.k5),
            ("k6", d.k6),
        ] {
            if !(v.is_finite() && v.abs() <= MAX_RADIAL_COEFFICIENT) {
                return Err((
                    n,
                    v,
                    "radial distortion coefficient must be finite, -1000 to 1000",
                ));
            }
        }
        for (n, v) in [("p1", d.p1), ("p2", d.p2)] {
            if !(v.is_finite() && v.abs() <= MAX_TANGENTIAL_COEFFICIENT) {
                return Err((
                    n,
                    v,
                    "tangential distortion coefficient must be finite, -1 to 1",
                ));
            }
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
    /// the file's content, not its extension. A file over [`MAX_CALIBRATION_BYTES`] is
    /// refused before it is read (and a stream is read no further than that).
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Self> {
        use std::io::Read;
        let path = path.as_ref();
        let io_err = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let too_large = |size| Error::FileTooLarge {
            path: path.to_path_buf(),
            size,
            limit: MAX_CALIBRATION_BYTES,
            what: "a calibration file",
        };
        let meta = std::fs::metadata(path).map_err(io_err)?;
        if meta.is_dir() {
            return Err(io_err(std::io::Error::other(
                "is a folder, not a calibration file",
            )));
        }
        if meta.is_file() && meta.len() > MAX_CALIBRATION_BYTES {
            return Err(too_large(meta.len()));
        }
        let mut text = String::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_CALIBRATION_BYTES + 1).read_to_string(&mut text))
            .map_err(io_err)?;
        if text.len() as u64 > MAX_CALIBRATION_BYTES {
            return Err(too_large(text.len() as u64));
        }
        io::parse_calibration(&text).map_err(|(line, what)| Error::Calibration {
            path: path.to_path_buf(),
            line,
            what,
        })
    }

    /// Parses calibration text (as [`Camera::from_file`]); errors carry `(line, issue)`.
    pub fn from_calibration_str(
        text: &str,
    ) -> std::result::Result<Self, (usize, CalibrationIssue)> {
        io::parse_calibration(text)
    }

    /// The OpenCV FileStorage YAML text of this camera.
    pub fn to_opencv_yaml(&self) -> String {
        io::write_yaml(self)
    }

    /// The OpenCV FileStorage XML text of this camera.
    pub fn to_opencv_xml(&self) -> String {
        io::write_xml(self)
    }

    /// The JSON form ([`CameraJson`]).
    pub fn to_json(&self) -> String {
        io::write_json(self)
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

    #[test]
    fn implausible_parameters_are_refused_naming_the_range() {
        let bad = |c: Camera| c.validate().expect_err("implausible");
        let base = cam();
        for (fx, name) in [(1e-300, "fx"), (1e308, "fx"), (f64::NAN, "fx"), (0.5, "fx")] {
            let (n, _, reason) = bad(Camera { fx, fy: fx, ..base });
            assert_eq!(n, name);
            assert!(reason.contains("1 to 1e6 px"), "{reason}");
        }
        assert_eq!(bad(Camera { fx: 5000.0, ..base }).0, "fx/fy");
        for (cx, ok) in [
            (-1288.0, true),
            (2.0 * 1288.0, true),
            (-1289.0, false),
            (1e9, false),
        ] {
            assert_eq!(Camera { cx, ..base }.validate().is_ok(), ok, "cx = {cx}");
        }
        let d = base.distortion;
        let (n, _, reason) = bad(base.with_distortion(Distortion { k1: 1e300, ..d }));
        assert_eq!(n, "k1");
        assert!(reason.contains("-1000 to 1000"));
        assert_eq!(
            bad(base.with_distortion(Distortion {
                k6: f64::INFINITY,
                ..d
            }))
            .0,
            "k6"
        );
        assert_eq!(
            bad(base.with_distortion(Distortion { p2: 2.0, ..d })).0,
            "p2"
        );
        assert_eq!(
            bad(Camera {
                width: 20_000,
                ..base
            })
            .0,
            "image_width"
        );
        assert_eq!(
            bad(Camera {
                width: 10_000,
                height: 10_000,
                cx: 5000.0,
                cy: 5000.0,
                ..base
            })
            .0,
            "image_width*image_height"
        );
        // The reasons state the constants' values.
        assert_eq!(FOCAL_RANGE_PX, (1.0, 1.0e6));
        assert_eq!((MAX_FOCAL_ASPECT, PRINCIPAL_POINT_MARGIN), (4.0, 1.0));
        assert_eq!(
            (MAX_RADIAL_COEFFICIENT, MAX_TANGENTIAL_COEFFICIENT),
            (1e3, 1.0)
        );
        assert_eq!(
            (
                crate::sequence::MAX_IMAGE_SIDE_PX,
                crate::sequence::MAX_IMAGE_PIXELS
            ),
            (16_384, 40_000_000)
        );
    }

    #[test]
    fn oversized_calibration_file_is_refused_before_reading() {
        let d = tempfile::tempdir().expect("tempdir");
        let p = d.path().join("big.yml");
        let f = std::fs::File::create(&p).expect("create");
        f.set_len(MAX_CALIBRATION_BYTES + 1).expect("sparse file");
        match Camera::from_file(&p) {
            Err(Error::FileTooLarge { size, limit, .. }) => {
                assert_eq!(
                    (size, limit),
                    (MAX_CALIBRATION_BYTES + 1, MAX_CALIBRATION_BYTES)
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(Camera::from_file(d.path()), Err(Error::Io { .. })));
    }
}
