//! A DAISY-style local descriptor (Tola, Lepetit, Fua, thesis §3.5.4 \[85\]): gradient
//! orientation maps, each smoothed by a Gaussian, sampled at a centre and on rings of points
//! around it; every sampled 8-bin histogram is normalised to unit length.
//!
//! What is implemented: 8 orientations, the centre plus 2 rings of 8 points (17 histograms,
//! 136 values), ring radii proportional to the given scale, the outer ring sampled from a
//! more smoothed map, as in DAISY. Not implemented: DAISY's dense computation over the whole
//! image (each descriptor is computed on its own patch) and rotation normalisation (frames
//! are close in time, so the orientation changes little between them).

use nalgebra::Point2;

use crate::GrayImage;

/// Orientation bins.
pub const ORIENTATIONS: usize = 8;
/// Rings of sample points around the centre.
pub const RINGS: usize = 2;
/// Sample points per ring.
pub const RING_POINTS: usize = 8;
/// Length of a descriptor.
pub const DESCRIPTOR_LEN: usize = ORIENTATIONS * (1 + RINGS * RING_POINTS);

/// A descriptor: [`DESCRIPTOR_LEN`] values, 17 unit-length histograms.
#[derive(Clone, Debug, PartialEq)]
pub struct Descriptor(pub Vec<f32>);

impl Descriptor {
    /// Mean Euclidean distance per histogram (0 = identical, at most 2).
    pub fn distance(&self, other: &Self) -> f32 {
        let d2: f32 = self
            .0
            .iter()
            .zip(&other.0)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        d2.sqrt() / ((1 + RINGS * RING_POINTS) as f32).sqrt()
    }
}

/// The descriptor at `p` with outer ring radius `radius` px.
///
/// Each histogram is the Gaussian-weighted sum of the orientation maps around its sample
/// point, evaluated only at the 17 sample points (separable weights; the same value a
/// blurred map would give there, without blurring whole maps).
pub fn describe(img: &GrayImage, p: Point2<f64>, radius: f64) -> Descriptor {
    let radius = radius.max(3.0);
    let sig1 = 0.2 * radius;
    let sig2 = 0.4 * radius;
    let m = (radius + 3.0 * sig2 + 2.0).ceil() as isize;
    let (crop, ox, oy) = img.crop(
        p.x.round() as isize - m,
        p.y.round() as isize - m,
        (2 * m + 1) as usize,
        (2 * m + 1) as usize,
    );
    let (w, h) = (crop.width(), crop.height());
    // Orientation maps, interleaved: maps[(y * w + x) * ORIENTATIONS + o].
    let mut maps = vec![0.0f32; w * h * ORIENTATIONS];
    if w >= 3 && h >= 3 {
        let dirs: [(f32, f32); ORIENTATIONS] = std::array::from_fn(|o| {
            let a = o as f32 * std::f32::consts::TAU / ORIENTATIONS as f32;
            (a.cos(), a.sin())
        });
        for y in 0..h {
            for x in 0..w {
                let (xi, yi) = (x as isize, y as isize);
                let gx = 0.5 * (crop.get_clamped(xi + 1, yi) - crop.get_clamped(xi - 1, yi));
                let gy = 0.5 * (crop.get_clamped(xi, yi + 1) - crop.get_clamped(xi, yi - 1));
                let cell = &mut maps[(y * w + x) * ORIENTATIONS..(y * w + x + 1) * ORIENTATIONS];
                for (v, (c, s)) in cell.iter_mut().zip(dirs) {
                    *v = (gx * c + gy * s).max(0.0);
                }
            }
        }
    }
    let (cx, cy) = (p.x - ox as f64, p.y - oy as f64);
    let mut out = Vec::with_capacity(DESCRIPTOR_LEN);
    let mut wx: Vec<f32> = Vec::new();
    let mut wy: Vec<f32> = Vec::new();
    let mut push = |sigma: f64, x: f64, y: f64| {
        let r = (3.0 * sigma).ceil() as isize;
        let weights = |c: f64, n: usize, out: &mut Vec<f32>| {
            let lo = (c.round() as isize - r).max(0);
            let hi = (c.round() as isize + r).min(n as isize - 1);
            out.clear();
            for i in lo..=hi {
                let d = i as f64 - c;
                out.push((-0.5 * d * d / (sigma * sigma)).exp() as f32);
            }
            lo.max(0) as usize
        };
        let x0 = weights(x, w, &mut wx);
        let y0 = weights(y, h, &mut wy);
        let mut hst = [0.0f32; ORIENTATIONS];
        for (j, &wyj) in wy.iter().enumerate() {
            let row = (y0 + j) * w;
            let mut acc = [0.0f32; ORIENTATIONS];
            for (i, &wxi) in wx.iter().enumerate() {
                let cell = &maps[(row + x0 + i) * ORIENTATIONS..(row + x0 + i + 1) * ORIENTATIONS];
                for (a, v) in acc.iter_mut().zip(cell) {
                    *a += wxi * v;
                }
            }
            for (hv, a) in hst.iter_mut().zip(acc) {
                *hv += wyj * a;
            }
        }
        let n = hst.iter().map(|v| v * v).sum::<f32>().sqrt();
        if n > 1e-9 {
            for v in &mut hst {
                *v /= n;
            }
        }
        out.extend(hst);
    };
    push(sig1, cx, cy);
    for ring in 0..RINGS {
        let r = radius * (ring + 1) as f64 / RINGS as f64;
        let sigma = if ring == 0 { sig1 } else { sig2 };
        for k in 0..RING_POINTS {
            let a = k as f64 * std::f64::consts::TAU / RING_POINTS as f64;
            push(sigma, cx + r * a.cos(), cy + r * a.sin());
        }
    }
    Descriptor(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptor_tells_corners_apart_and_matches_itself() {
        let mut img = GrayImage::filled(80, 80, 0.9);
        for y in 20..60 {
            for x in 20..60 {
                img.set(x, y, 0.1);
            }
        }
        let img = img.gaussian_blur(0.8);
        let tl = describe(&img, Point2::new(19.5, 19.5), 8.0);
        let tl2 = describe(&img, Point2::new(20.0, 19.8), 8.0);
        let br = describe(&img, Point2::new(59.5, 59.5), 8.0);
        assert_eq!(tl.0.len(), DESCRIPTOR_LEN);
        assert!(tl.distance(&tl2) < 0.2, "{}", tl.distance(&tl2));
        assert!(tl.distance(&br) > 2.0 * tl.distance(&tl2));
    }
}
