//! A renderer of synthetic marker images (thesis §3.3 markers: a white square with a black
//! square inside), seen through a [`Camera`] with its distortion, anti-aliased by
//! supersampling, with optional Gaussian blur, pixel noise, background clutter and 8-bit
//! quantisation. Deterministic for a given seed. The tests, benches and the demo use it.

use handsynth_dualquat::DualQuat;
use nalgebra::{Matrix3, Point2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::pnp::square_corners;
use crate::{Camera, GrayImage};

/// One marker to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerSpec {
    /// Pose of the marker frame (centred on the square, `z` out of its face) in the camera.
    pub camera_from_marker: DualQuat,
    /// Side of the black square, mm.
    pub side_mm: f64,
    /// Width of the white border around it, mm.
    pub border_mm: f64,
    /// Optional ArUco/AprilTag-like pattern inside the black square: `cells x cells` cells,
    /// row-major from the corner 0 edge, `true` = white. The outer ring of cells should be
    /// black so the square's outline stays intact.
    pub pattern: Option<(usize, Vec<bool>)>,
}

impl MarkerSpec {
    /// A plain marker with a border of a quarter of the side.
    pub fn plain(camera_from_marker: DualQuat, side_mm: f64) -> Self {
        Self {
            camera_from_marker,
            side_mm,
            border_mm: 0.25 * side_mm,
            pattern: None,
        }
    }

    /// The black square's corners in pixels (distortion applied), in
    /// [`crate::pnp::square_corners`] order; `None` when a corner is behind the camera.
    pub fn corners_px(&self, camera: &Camera) -> Option<[Point2<f64>; 4]> {
        let c = square_corners(self.side_mm);
        let mut out = [Point2::origin(); 4];
        for (o, p) in out.iter_mut().zip(&c) {
            *o = camera.project(&self.camera_from_marker.transform_point(p))?;
        }
        Some(out)
    }
}

/// Rendering options. `Default` gives a clean, sharp, noise-free image.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel along each axis (anti-aliasing); 1 disables it.
    pub supersample: usize,
    /// Gaussian blur sigma in px applied after drawing (0 = none).
    pub blur_sigma_px: f64,
    /// Standard deviation of additive Gaussian pixel noise (intensity units, 0..1).
    pub noise_sigma: f64,
    /// Number of random clutter shapes in the background.
    pub clutter: usize,
    /// Background grey level.
    pub background: f32,
    /// The markers' white.
    pub white: f32,
    /// The markers' black.
    pub black: f32,
    /// Quantise to 8 bits at the end, as a camera would.
    pub quantize: bool,
    /// Seed of the clutter and noise.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            supersample: 4,
            blur_sigma_px: 0.0,
            noise_sigma: 0.0,
            clutter: 0,
            background: 0.45,
            white: 0.92,
            black: 0.06,
            quantize: true,
            seed: 0,
        }
    }
}

/// A marker's plane, prepared for rays through the camera centre (shared with the scene
/// renderer).
pub(crate) struct MarkerPlane {
    r_t: Matrix3<f64>,
    t: Vector3<f64>,
    n: Vector3<f64>,
    nt: f64,
    half: f64,
    outer: f64,
    pattern: Option<(usize, Vec<bool>)>,
}

impl MarkerPlane {
    pub(crate) fn new(spec: &MarkerSpec) -> Self {
        let r = spec
            .camera_from_marker
            .rotation()
            .to_rotation_matrix()
            .into_inner();
        let t = spec.camera_from_marker.translation();
        let n = r.column(2).into_owned();
        Self {
            r_t: r.transpose(),
            t,
            n,
            nt: n.dot(&t),
            half: 0.5 * spec.side_mm,
            outer: 0.5 * spec.side_mm + spec.border_mm.max(0.0),
            pattern: spec
                .pattern
                .clone()
                .filter(|(c, b)| *c > 0 && b.len() == c * c),
        }
    }

    /// Half the side of the white border's outline, mm.
    pub(crate) fn outer(&self) -> f64 {
        self.outer
    }

    /// The printed face's normal in the camera frame.
    pub(crate) fn normal(&self) -> &Vector3<f64> {
        &self.n
    }

    /// Distance along ray `d` (through the camera centre) and whether the hit is white;
    /// `None` off the marker or from behind it.
    #[inline]
    pub(crate) fn hit(&self, d: &Vector3<f64>) -> Option<(f64, bool)> {
        // Only the printed face is drawn: seen from behind (n·d ≥ 0) the marker is invisible.
        let nd = self.n.dot(d);
        if nd > -1e-12 {
            return None;
        }
        let lambda = self.nt / nd;
        if lambda <= 0.0 {
            return None;
        }
        let m = self.r_t * (d * lambda - self.t);
        if m.x.abs() > self.outer || m.y.abs() > self.outer {
            return None;
        }
        if m.x.abs() > self.half || m.y.abs() > self.half {
            return Some((lambda, true));
        }
        if let Some((cells, bits)) = &self.pattern {
            let c = *cells as f64;
            // Row 0 along the edge from corner 0 (−h, +h) to corner 1 (+h, +h).
            let col = (((m.x + self.half) / (2.0 * self.half)) * c).floor() as usize;
            let row = (((self.half - m.y) / (2.0 * self.half)) * c).floor() as usize;
            let idx = row.min(cells - 1) * cells + col.min(cells - 1);
            if bits.get(idx).copied().unwrap_or(false) {
                return Some((lambda, true));
            }
        }
        Some((lambda, false))
    }
}

/// Renders `markers` as `camera` sees them.
pub fn render(camera: &Camera, markers: &[MarkerSpec], opts: &RenderOptions) -> GrayImage {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut img = background(w, h, opts, &mut rng);
    let ss = opts.supersample.max(1);
    for spec in markers {
        let prep = MarkerPlane::new(spec);
        // Pixel bounding box of the white square (sampled along its outline, distortion bends
        // edges), grown by 2 px.
        let Some((x0, y0, x1, y1)) = outline_bbox(camera, &spec.camera_from_marker, prep.outer())
        else {
            continue;
        };
        let (x0, y0) = (
            (x0 - 2.0).floor().max(0.0) as usize,
            (y0 - 2.0).floor().max(0.0) as usize,
        );
        let x1 = ((x1 + 2.0).ceil().max(0.0) as usize).min(w.saturating_sub(1));
        let y1 = ((y1 + 2.0).ceil().max(0.0) as usize).min(h.saturating_sub(1));
        if x0 > x1 || y0 > y1 {
            continue;
        }
        // Undistorted rays at the pixel-corner grid of the box, interpolated inside pixels.
        let gw = x1 - x0 + 2;
        let gh = y1 - y0 + 2;
        let mut grid = Vec::with_capacity(gw * gh);
        for gy in 0..gh {
            for gx in 0..gw {
                let px = Point2::new((x0 + gx) as f64 - 0.5, (y0 + gy) as f64 - 0.5);
                grid.push(camera.normalized_from_pixel(px));
            }
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (gx, gy) = (x - x0, y - y0);
                let a = grid[gy * gw + gx];
                let b = grid[gy * gw + gx + 1];
                let c = grid[(gy + 1) * gw + gx];
                let d = grid[(gy + 1) * gw + gx + 1];
                let mut acc = 0.0f32;
                let mut hits = 0usize;
                for sy in 0..ss {
                    let fy = (sy as f64 + 0.5) / ss as f64;
                    for sx in 0..ss {
                        let fx = (sx as f64 + 0.5) / ss as f64;
                        let top = a.coords * (1.0 - fx) + b.coords * fx;
                        let bot = c.coords * (1.0 - fx) + d.coords * fx;
                        let p = top * (1.0 - fy) + bot * fy;
                        if let Some((_, v)) = prep
                            .hit(&Vector3::new(p.x, p.y, 1.0))
                            .map(|(l, white)| (l, if white { opts.white } else { opts.black }))
                        {
                            acc += v;
                            hits += 1;
                        }
                    }
                }
                if hits > 0 {
                    let total = (ss * ss) as f32;
                    let old = img.get(x, y);
                    img.set(x, y, (acc + old * (total - hits as f32)) / total);
                }
            }
        }
    }
    if opts.blur_sigma_px > 0.0 {
        img = img.gaussian_blur(opts.blur_sigma_px);
    }
    if opts.noise_sigma > 0.0 {
        if let Ok(nd) = Normal::new(0.0f32, opts.noise_sigma as f32) {
            for v in img.data_mut() {
                *v += nd.sample(&mut rng);
            }
        }
    }
    for v in img.data_mut() {
        *v = v.clamp(0.0, 1.0);
        if opts.quantize {
            *v = (*v * 255.0).round() / 255.0;
        }
    }
    img
}

/// The outline of a square of half-side `half` (mm) at `pose` in pixels, 16 points per side
/// (distortion bends the edges); `None` when part of it is behind the camera. Shared with
/// the scene renderer.
pub(crate) fn outline_px(camera: &Camera, pose: &DualQuat, half: f64) -> Option<Vec<Point2<f64>>> {
    let k = 16;
    let mut out = Vec::with_capacity(4 * k);
    for side in 0..4 {
        for i in 0..k {
            let s = -half + 2.0 * half * i as f64 / k as f64;
            let m = match side {
                0 => Vector3::new(s, half, 0.0),
                1 => Vector3::new(half, -s, 0.0),
                2 => Vector3::new(-s, -half, 0.0),
                _ => Vector3::new(-half, s, 0.0),
            };
            out.push(camera.project(&pose.transform_point(&m))?);
        }
    }
    Some(out)
}

/// The pixel bounding box `(x0, y0, x1, y1)` of [`outline_px`].
pub(crate) fn outline_bbox(
    camera: &Camera,
    pose: &DualQuat,
    half: f64,
) -> Option<(f64, f64, f64, f64)> {
    let bb = outline_px(camera, pose, half)?.iter().fold(
        (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ),
        |b, p| (b.0.min(p.x), b.1.min(p.y), b.2.max(p.x), b.3.max(p.y)),
    );
    bb.0.is_finite().then_some(bb)
}

/// A lit background: a smooth illumination gradient plus `clutter` random rectangles,
/// discs and bars, some of them dark (clutter the detector must reject: no white border).
fn background(w: usize, h: usize, opts: &RenderOptions, rng: &mut ChaCha8Rng) -> GrayImage {
    cluttered_background(w, h, opts.background, opts.clutter, rng)
}

/// Grey `base` lit by a random gradient, with `clutter` random shapes (also the scene
/// renderer's background); `rng` is not drawn from without clutter.
pub(crate) fn cluttered_background(
    w: usize,
    h: usize,
    base: f32,
    clutter: usize,
    rng: &mut ChaCha8Rng,
) -> GrayImage {
    let mut img = GrayImage::filled(w, h, base);
    if clutter == 0 {
        return img;
    }
    let (gx, gy) = (
        rng.random_range(-0.15..0.15f32),
        rng.random_range(-0.15..0.15f32),
    );
    for y in 0..h {
        for x in 0..w {
            let v = base + gx * (x as f32 / w as f32 - 0.5) + gy * (y as f32 / h as f32 - 0.5);
            img.set(x, y, v);
        }
    }
    let scale = w.min(h) as f64;
    for _ in 0..clutter {
        let kind = rng.random_range(0..3);
        let cx = rng.random_range(0.0..w as f64);
        let cy = rng.random_range(0.0..h as f64);
        let size = rng.random_range(0.02..0.15) * scale;
        let grey = if rng.random_bool(0.3) {
            rng.random_range(0.05..0.25f32)
        } else {
            rng.random_range(0.25..0.75f32)
        };
        let ang = rng.random_range(0.0..std::f64::consts::PI);
        let aspect = rng.random_range(0.3..1.0);
        let (s, c) = ang.sin_cos();
        let r = size * 1.5;
        let xa = (cx - r).max(0.0) as usize;
        let xb = ((cx + r) as usize).min(w - 1);
        let ya = (cy - r).max(0.0) as usize;
        let yb = ((cy + r) as usize).min(h - 1);
        for y in ya..=yb {
            for x in xa..=xb {
                let dx = x as f64 - cx;
                let dy = y as f64 - cy;
                let u = c * dx + s * dy;
                let v = -s * dx + c * dy;
                let inside = match kind {
                    0 => u.abs() < size && v.abs() < size * aspect,
                    1 => (u / size).powi(2) + (v / (size * aspect)).powi(2) < 1.0,
                    _ => u.abs() < size * 1.5 && v.abs() < size * 0.08,
                };
                if inside {
                    img.set(x, y, grey);
                }
            }
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn facing(z: f64) -> DualQuat {
        DualQuat::from_rotation_translation(
            &UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            &Vector3::new(0.0, 0.0, z),
        )
    }

    #[test]
    fn facing_marker_area_matches_projection() {
        let cam = Camera::new(1000.0, 1000.0, 319.5, 239.5, 640, 480).expect("camera");
        let spec = MarkerSpec::plain(facing(100.0), 10.0);
        let opts = RenderOptions {
            quantize: false,
            background: 0.92,
            ..Default::default()
        };
        let img = render(&cam, std::slice::from_ref(&spec), &opts);
        // 100 px black square: the dark mass equals its area.
        let dark: f32 = img
            .data()
            .iter()
            .map(|v| ((opts.white - v) / (opts.white - opts.black)).clamp(0.0, 1.0))
            .filter(|d| *d > 0.0)
            .sum();
        assert!((dark - 10000.0).abs() < 150.0, "dark area {dark}");
        let c = spec.corners_px(&cam).expect("in front");
        assert!((c[0].x - 269.5).abs() < 1e-9 && (c[0].y - 189.5).abs() < 1e-9);
        assert!(img.get(320, 240) < 0.1 && img.get(270 - 10, 240) > 0.9);
        let img = render(&cam, &[spec], &RenderOptions::default());
        assert!((img.get(5, 5) - 0.45).abs() < 0.5 / 255.0);
    }

    #[test]
    fn deterministic_with_seed_and_noise_changes_with_it() {
        let cam = Camera::new(500.0, 500.0, 80.0, 60.0, 160, 120).expect("camera");
        let spec = [MarkerSpec::plain(facing(150.0), 10.0)];
        let o = RenderOptions {
            noise_sigma: 0.02,
            clutter: 5,
            blur_sigma_px: 0.8,
            seed: 3,
            ..Default::default()
        };
        assert_eq!(render(&cam, &spec, &o), render(&cam, &spec, &o));
        let o2 = RenderOptions { seed: 4, ..o };
        assert_ne!(
            render(&cam, &spec, &o2),
            render(
                &cam,
                &spec,
                &RenderOptions {
                    seed: 3,
                    ..o2.clone()
                }
            )
        );
    }
}
