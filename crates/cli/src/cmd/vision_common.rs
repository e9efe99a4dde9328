//! Shared pieces of the vision commands (`detect`, `track`, `render`): option enums mapped to
//! the library's, calibration loading, overlay drawing.

use std::path::Path;

use anyhow::Context;
use clap::ValueEnum;
use handsynth_vision::marker::{heuristic, DetectorOptions, MarkerMode};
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

/// Marker formation options shared by `detect` and `track`.
#[derive(clap::Args, Clone, Debug)]
pub struct MarkerArgs {
    /// Marker formation mode.
    #[arg(long, value_enum, default_value_t = Mode::Contour)]
    pub mode: Mode,
    /// Thesis mode only: the accepted marker area MIN,MAX in px² (Alg. 1's bounds, 50² and
    /// 150², are for the thesis's camera and markers). Set it for yours: a marker of side s px
    /// facing the camera has area s², tilted by t about s² cos t.
    #[arg(
        long,
        value_name = "MIN,MAX",
        value_delimiter = ',',
        num_args = 1,
        default_values_t = [heuristic::MIN_AREA_PX2, heuristic::MAX_AREA_PX2]
    )]
    pub thesis_area: Vec<f64>,
}

impl MarkerArgs {
    /// The detector options these arguments select (the library's defaults otherwise).
    pub fn detector(&self) -> anyhow::Result<DetectorOptions> {
        let [lo, hi] = self.thesis_area[..] else {
            anyhow::bail!(
                "--thesis-area takes two numbers MIN,MAX (px²), got {} value(s)",
                self.thesis_area.len()
            );
        };
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
            anyhow::bail!("--thesis-area MIN,MAX needs 0 <= MIN < MAX (px²), got {lo},{hi}");
        }
        Ok(DetectorOptions {
            mode: self.mode.into(),
            thesis_area_px2: [lo, hi],
            ..DetectorOptions::default()
        })
    }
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

/// Accepted marker sides, mm (inclusive): a fingernail marker is about 9 mm; below 0.1 mm or
/// above 1 m the poses are meaningless (a side of 1e308 mm overflows every translation).
pub const MARKER_SIZE_RANGE_MM: (f64, f64) = (0.1, 1000.0);

/// Accepted `--max-reprojection` thresholds, px (inclusive): corner noise is never below
/// 0.001 px, and beyond 100 px any quadrilateral would pass.
pub const MAX_REPROJECTION_RANGE_PX: (f64, f64) = (0.001, 100.0);

/// Parses a number in `[lo, hi]` (NaN and infinities refused), naming the range and unit.
fn parse_in_range(s: &str, (lo, hi): (f64, f64), unit: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number (expected {lo} to {hi} {unit})"))?;
    if !(lo..=hi).contains(&v) {
        return Err(format!(
            "{v} is out of range (expected {lo} to {hi} {unit})"
        ));
    }
    Ok(v)
}

/// Checks a marker size that did not come through [`parse_marker_size`] (the demo's).
pub fn check_marker_size(mm: f64) -> anyhow::Result<()> {
    parse_marker_size(&mm.to_string()).map_err(|e| anyhow::anyhow!("marker size: {e}"))?;
    Ok(())
}

/// clap value parser of `--marker-size`: [`MARKER_SIZE_RANGE_MM`].
pub fn parse_marker_size(s: &str) -> Result<f64, String> {
    parse_in_range(s, MARKER_SIZE_RANGE_MM, "mm")
}

/// clap value parser of `--max-reprojection`: [`MAX_REPROJECTION_RANGE_PX`].
pub fn parse_max_reprojection(s: &str) -> Result<f64, String> {
    parse_in_range(s, MAX_REPROJECTION_RANGE_PX, "px")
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
