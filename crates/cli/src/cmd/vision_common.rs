//! Shared pieces of the vision commands (`detect`, `track`, `render`): option enums mapped to
//! the library's, calibration loading, overlay drawing.

use std::path::Path;

use anyhow::Context;
use clap::ValueEnum;
use handsynth_vision::marker::MarkerMode;
use handsynth_vision::pnp::PoseMethod;
use handsynth_vision::{Camera, GrayImage};
use nalgebra::{Point2, Vector3};

/// Marker formation mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Dark regions, traced borders, fitted quads (fast, the default).
    Contour,
    /// The thesis heuristic over Harris points (thesis Alg. 1; markers of 50..150 px).
    Thesis,
}

impl From<Mode> for MarkerMode {
    fn from(m: Mode) -> Self {
        match m {
            Mode::Contour => MarkerMode::Contour,
            Mode::Thesis => MarkerMode::Thesis,
        }
    }
}

/// P4P solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// IPPE with Gauss-Newton polish (both minima; the default).
    Ippe,
    /// Orthogonal Iteration followed by the Schweighofer-Pinz second-minimum search.
    Rpp,
    /// Orthogonal Iteration alone (one minimum; may be the mirror pose).
    Oi,
}

impl From<Method> for PoseMethod {
    fn from(m: Method) -> Self {
        match m {
            Method::Ippe => PoseMethod::Ippe,
            Method::Rpp => PoseMethod::Rpp,
            Method::Oi => PoseMethod::OrthogonalIteration,
        }
    }
}

/// Reads a calibration file (OpenCV YAML/XML or JSON).
pub fn load_camera(path: &Path) -> anyhow::Result<Camera> {
    Camera::from_file(path).with_context(|| format!("cannot read calibration {}", path.display()))
}

/// Checks the marker size given on the command line.
pub fn check_marker_size(mm: f64) -> anyhow::Result<()> {
    if !(mm.is_finite() && mm > 0.0) {
        anyhow::bail!("--marker-size must be a positive number of millimetres, got {mm}");
    }
    Ok(())
}

/// An RGB overlay of a grey image.
pub struct Overlay {
    img: image::RgbImage,
}

impl Overlay {
    /// From a grey frame.
    pub fn new(g: &GrayImage) -> Self {
        let l = g.to_luma8();
        Self {
            img: image::DynamicImage::ImageLuma8(l).to_rgb8(),
        }
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    }

    /// A 2-px line.
    pub fn line(&mut self, a: Point2<f64>, b: Point2<f64>, c: [u8; 3]) {
        let n = ((b - a).norm().ceil() as usize).clamp(1, 20_000);
        for i in 0..=n {
            let p = a + (b - a) * (i as f64 / n as f64);
            let (x, y) = (p.x.round() as i64, p.y.round() as i64);
            self.put(x, y, c);
            self.put(x + 1, y, c);
            self.put(x, y + 1, c);
        }
    }

    /// A filled dot.
    pub fn dot(&mut self, p: Point2<f64>, r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(p.x.round() as i64 + dx, p.y.round() as i64 + dy, c);
                }
            }
        }
    }

    /// Outline (green), corner 0 (red dot) and the marker axes projected (x red, y green,
    /// z blue, each one side long).
    pub fn marker(
        &mut self,
        camera: &Camera,
        corners: &[Point2<f64>; 4],
        r: &nalgebra::Matrix3<f64>,
        t: &Vector3<f64>,
        side_mm: f64,
    ) {
        for k in 0..4 {
            self.line(corners[k], corners[(k + 1) % 4], [0, 220, 0]);
        }
        self.dot(corners[0], 3, [255, 0, 0]);
        if let Some(o) = camera.project(t) {
            for (axis, col) in [(0, [255, 0, 0]), (1, [0, 255, 0]), (2, [40, 80, 255])] {
                let tip = t + r.column(axis) * side_mm;
                if let Some(p) = camera.project(&tip) {
                    self.line(o, p, col);
                }
            }
        }
    }

    /// Writes a PNG.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create folder {}", dir.display()))?;
        }
        self.img
            .save(path)
            .with_context(|| format!("cannot write {}", path.display()))
    }
}
