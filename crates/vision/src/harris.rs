//! Harris corners (thesis §3.5.2): gradients of a Gaussian-smoothed image, the structure
//! tensor integrated by a second Gaussian, response `det − k tr²`, non-maximum suppression
//! and sub-pixel refinement (a parabola through the response, then the gradient-orthogonality
//! iteration OpenCV's `cornerSubPix` uses).

use nalgebra::{Matrix2, Point2, Vector2};

use crate::GrayImage;

/// Harris's sensitivity `k` (Harris & Stephens use 0.04–0.06).
pub const HARRIS_K: f32 = 0.04;

/// Options of [`detect_corners`].
#[derive(Clone, Debug, PartialEq)]
pub struct HarrisOptions {
    /// Gaussian smoothing before the gradients, px (thesis §3.5.2: against pixel noise).
    pub smooth_sigma_px: f64,
    /// Gaussian window of the structure tensor, px.
    pub window_sigma_px: f64,
    /// Harris `k`.
    pub k: f32,
    /// Keep responses above this fraction of the image's largest response.
    pub relative_threshold: f32,
    /// Non-maximum suppression radius, px.
    pub nms_radius: usize,
    /// Keep at most this many corners (strongest first).
    pub max_corners: usize,
}

impl Default for HarrisOptions {
    fn default() -> Self {
        Self {
            smooth_sigma_px: 1.0,
            window_sigma_px: 1.5,
            k: HARRIS_K,
            relative_threshold: 0.01,
            nms_radius: 4,
            max_corners: 200,
        }
    }
}

/// A corner: sub-pixel position and Harris response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    /// Position, px.
    pub position: Point2<f64>,
    /// Harris response at the integer maximum.
    pub response: f32,
}

/// The Harris response image.
pub fn harris_response(img: &GrayImage, smooth_sigma: f64, window_sigma: f64, k: f32) -> GrayImage {
    let s = img.gaussian_blur(smooth_sigma);
    let (w, h) = (s.width(), s.height());
    let mut ixx = GrayImage::filled(w, h, 0.0);
    let mut iyy = GrayImage::filled(w, h, 0.0);
    let mut ixy = GrayImage::filled(w, h, 0.0);
    for y in 0..h {
        for x in 0..w {
            let (xi, yi) = (x as isize, y as isize);
            let gx = 0.5 * (s.get_clamped(xi + 1, yi) - s.get_clamped(xi - 1, yi));
            let gy = 0.5 * (s.get_clamped(xi, yi + 1) - s.get_clamped(xi, yi - 1));
            ixx.set(x, y, gx * gx);
            iyy.set(x, y, gy * gy);
            ixy.set(x, y, gx * gy);
        }
    }
    let (ixx, iyy, ixy) = (
        ixx.gaussian_blur(window_sigma),
        iyy.gaussian_blur(window_sigma),
        ixy.gaussian_blur(window_sigma),
    );
    let mut r = GrayImage::filled(w, h, 0.0);
    for ((o, (a, b)), c) in r
        .data_mut()
        .iter_mut()
        .zip(ixx.data().iter().zip(iyy.data()))
        .zip(ixy.data())
    {
        let tr = a + b;
        *o = a * b - c * c - k * tr * tr;
    }
    r
}

/// Harris corners of `img`: local maxima of the response within `nms_radius`, above
/// `relative_threshold` of the maximum, strongest first, refined to sub-pixel by a parabola
/// fit of the response.
pub fn detect_corners(img: &GrayImage, opts: &HarrisOptions) -> Vec<Corner> {
    let r = harris_response(img, opts.smooth_sigma_px, opts.window_sigma_px, opts.k);
    let max = r.data().iter().copied().fold(0.0f32, f32::max);
    if max.is_nan() || max <= 0.0 {
        return Vec::new();
    }
    let thr = opts.relative_threshold * max;
    let (w, h) = (r.width(), r.height());
    let rad = opts.nms_radius.max(1) as isize;
    let mut out = Vec::new();
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let v = r.get(x, y);
            if v <= thr {
                continue;
            }
            let mut is_max = true;
            'n: for dy in -rad..=rad {
                for dx in -rad..=rad {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (xx, yy) = (x as isize + dx, y as isize + dy);
                    if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                        continue;
                    }
                    let u = r.get(xx as usize, yy as usize);
                    // Ties broken by raster order so a plateau keeps one maximum.
                    if u > v || (u == v && (dy < 0 || (dy == 0 && dx < 0))) {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if is_max {
                out.push(Corner {
                    position: parabola_peak(&r, x, y),
                    response: v,
                });
            }
        }
    }
    out.sort_by(|a, b| b.response.total_cmp(&a.response));
    out.truncate(opts.max_corners);
    out
}

/// Sub-pixel peak of `r` near integer maximum `(x, y)`: a parabola along each axis.
pub fn parabola_peak(r: &GrayImage, x: usize, y: usize) -> Point2<f64> {
    let (xi, yi) = (x as isize, y as isize);
    let c = r.get_clamped(xi, yi) as f64;
    let off = |a: f64, b: f64| {
        let d = a - 2.0 * c + b;
        if d < 0.0 {
            (0.5 * (a - b) / d).clamp(-0.5, 0.5)
        } else {
            0.0
        }
    };
    let dx = off(
        r.get_clamped(xi - 1, yi) as f64,
        r.get_clamped(xi + 1, yi) as f64,
    );
    let dy = off(
        r.get_clamped(xi, yi - 1) as f64,
        r.get_clamped(xi, yi + 1) as f64,
    );
    Point2::new(x as f64 + dx, y as f64 + dy)
}

/// The strongest Harris corner within `radius` px of `p` (response computed on a crop), or
/// `None` when the crop has no positive response.
pub fn strongest_corner_near(img: &GrayImage, p: Point2<f64>, radius: usize) -> Option<Corner> {
    let m = radius + 8;
    let (crop, ox, oy) = img.crop(
        p.x.round() as isize - m as isize,
        p.y.round() as isize - m as isize,
        2 * m + 1,
        2 * m + 1,
    );
    if crop.width() < 3 || crop.height() < 3 {
        return None;
    }
    let o = HarrisOptions::default();
    let r = harris_response(&crop, o.smooth_sigma_px, o.window_sigma_px, o.k);
    let (cx, cy) = (p.x - ox as f64, p.y - oy as f64);
    let mut best: Option<(usize, usize, f32)> = None;
    for y in 0..r.height() {
        for x in 0..r.width() {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            if dx * dx + dy * dy > (radius * radius) as f64 {
                continue;
            }
            let v = r.get(x, y);
            if v > 0.0 && best.is_none_or(|b| v > b.2) {
                best = Some((x, y, v));
            }
        }
    }
    best.map(|(x, y, v)| {
        let q = parabola_peak(&r, x, y);
        Corner {
            position: Point2::new(q.x + ox as f64, q.y + oy as f64),
            response: v,
        }
    })
}

/// Iterative sub-pixel corner refinement (the gradient-orthogonality condition of
/// Förstner / OpenCV `cornerSubPix`): solves `Σ g gᵀ (q − p) = 0` over a Gaussian-weighted
/// window of half-size `half_window`, up to 20 iterations or 0.01 px. Returns `p` unchanged
/// when the system is singular or the point wanders more than `half_window` away.
pub fn refine_subpixel(img: &GrayImage, p: Point2<f64>, half_window: usize) -> Point2<f64> {
    let hw = half_window.max(1) as isize;
    let sigma = 0.5 * hw as f64 + 0.5;
    let mut q = p;
    for _ in 0..20 {
        let mut a = Matrix2::<f64>::zeros();
        let mut b = Vector2::<f64>::zeros();
        for dy in -hw..=hw {
            for dx in -hw..=hw {
                let x = q.x + dx as f64;
                let y = q.y + dy as f64;
                let gx = 0.5
                    * (img.sample_bilinear(x + 1.0, y) - img.sample_bilinear(x - 1.0, y)) as f64;
                let gy = 0.5
                    * (img.sample_bilinear(x, y + 1.0) - img.sample_bilinear(x, y - 1.0)) as f64;
                let wgt = (-((dx * dx + dy * dy) as f64) / (2.0 * sigma * sigma)).exp();
                let g = Vector2::new(gx, gy);
                let ggt = g * g.transpose() * wgt;
                a += ggt;
                b += ggt * Vector2::new(x, y);
            }
        }
        let Some(ai) = a.try_inverse() else {
            return p;
        };
        let n = ai * b;
        let next = Point2::new(n.x, n.y);
        if !next.x.is_finite() || (next - p).norm() > hw as f64 {
            return p;
        }
        let done = (next - q).norm() < 0.01;
        q = next;
        if done {
            break;
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_image() -> GrayImage {
        // A dark square [20, 40) x [20, 40) on white, exact edges at 19.5 and 39.5.
        let mut img = GrayImage::filled(60, 60, 1.0);
        for y in 20..40 {
            for x in 20..40 {
                img.set(x, y, 0.0);
            }
        }
        img
    }

    #[test]
    fn finds_the_four_corners_of_a_square() {
        let img = square_image();
        let c = detect_corners(&img, &HarrisOptions::default());
        assert!(c.len() >= 4);
        let truth = [(19.5, 19.5), (39.5, 19.5), (39.5, 39.5), (19.5, 39.5)];
        for (tx, ty) in truth {
            let d = c[..4]
                .iter()
                .map(|k| (k.position - Point2::new(tx, ty)).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(d < 2.0, "corner ({tx}, {ty}) off by {d}");
        }
    }

    #[test]
    fn subpixel_refinement_reaches_the_true_corner() {
        let img = square_image().gaussian_blur(1.0);
        let q = refine_subpixel(&img, Point2::new(21.0, 18.7), 4);
        // Blur rounds the corner, which biases the estimate inwards by ~0.2 px at 1 px blur.
        assert!((q - Point2::new(19.5, 19.5)).norm() < 0.3, "{q}");
        let near = strongest_corner_near(&img, Point2::new(22.0, 22.0), 5).expect("corner");
        assert!((near.position - Point2::new(19.5, 19.5)).norm() < 2.0);
    }
}
