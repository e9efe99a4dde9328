//! A DAISY-style local descriptor (Tola, Lepetit, Fua, thesis §3.5.4 [85]): gradient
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
    let mut maps: Vec<GrayImage> = (0..ORIENTATIONS)
        .map(|_| GrayImage::filled(w, h, 0.0))
        .collect();
    if w >= 3 && h >= 3 {
        for y in 0..h {
            for x in 0..w {
                let (xi, yi) = (x as isize, y as isize);
                let gx = 0.5 * (crop.get_clamped(xi + 1, yi) - crop.get_clamped(xi - 1, yi));
                let gy = 0.5 * (crop.get_clamped(xi, yi + 1) - crop.get_clamped(xi, yi - 1));
                for (o, map) in maps.iter_mut().enumerate() {
                    let a = o as f32 * std::f32::consts::TAU / ORIENTATIONS as f32;
                    map.set(x, y, (gx * a.cos() + gy * a.sin()).max(0.0));
                }
            }
        }
    }
    let level1: Vec<GrayImage> = maps.iter().map(|m| m.gaussian_blur(sig1)).collect();
    let level2: Vec<GrayImage> = maps.iter().map(|m| m.gaussian_blur(sig2)).collect();
    let (cx, cy) = (p.x - ox as f64, p.y - oy as f64);
    let mut out = Vec::with_capacity(DESCRIPTOR_LEN);
    let mut push = |levels: &[GrayImage], x: f64, y: f64| {
        let mut hst: Vec<f32> = levels.iter().map(|l| l.sample_bilinear(x, y)).collect();
        let n = hst.iter().map(|v| v * v).sum::<f32>().sqrt();
        if n > 1e-9 {
            for v in &mut hst {
                *v /= n;
            }
        }
        out.extend(hst);
    };
    push(&level1, cx, cy);
    for ring in 0..RINGS {
        let r = radius * (ring + 1) as f64 / RINGS as f64;
        let levels = if ring == 0 { &level1 } else { &level2 };
        for k in 0..RING_POINTS {
            let a = k as f64 * std::f64::consts::TAU / RING_POINTS as f64;
            push(levels, cx + r * a.cos(), cy + r * a.sin());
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
