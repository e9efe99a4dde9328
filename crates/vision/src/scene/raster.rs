//! A depth-tested ray caster for scenes: capsules (the flesh) and nail markers drawn into a
//! supersampled buffer of depth, shade and owner, each primitive only inside its own pixel
//! bounding box, so that a frame costs in proportion to the hand's area in the image.
//!
//! The markers are the same printed squares as [`crate::render::render`] draws (a
//! [`MarkerSpec`]: black square, white border, optional pattern, invisible from behind),
//! hit here by unit rays so that their depth compares with the flesh's.

use nalgebra::{Point2, Vector3};

use super::body::Capsule;
use crate::render::{outline_bbox, MarkerPlane, MarkerSpec};
use crate::{Camera, GrayImage};

/// Owner of a sample: nothing drawn (the background shows).
pub(crate) const OWNER_NONE: u8 = 0;
/// Owner of a sample: the hand's flesh.
pub(crate) const OWNER_SKIN: u8 = 1;
/// Owner of a sample: marker `k` is `OWNER_MARKER0 + k`.
pub(crate) const OWNER_MARKER0: u8 = 2;

/// Unit viewing rays at the pixel-corner grid of a camera (`(w + 1) × (h + 1)`, corner
/// `(x − ½, y − ½)` of pixel `(x, y)`), undistorted once per camera: the inverse of the lens
/// distortion is iterative and too slow to run per sample.
pub(crate) struct RayGrid {
    w: usize,
    rays: Vec<Vector3<f32>>,
}

impl RayGrid {
    pub(crate) fn new(camera: &Camera) -> Self {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut rays = Vec::with_capacity((w + 1) * (h + 1));
        for y in 0..=h {
            for x in 0..=w {
                let n = camera.normalized_from_pixel(Point2::new(x as f64 - 0.5, y as f64 - 0.5));
                let v = Vector3::new(n.x, n.y, 1.0).normalize();
                rays.push(v.cast::<f32>());
            }
        }
        Self { w, rays }
    }

    /// The unit ray through `(x + fx − ½, y + fy − ½)`, `fx, fy ∈ [0, 1]`, bilinear in the
    /// pixel's corner rays.
    #[inline]
    fn ray(&self, x: usize, y: usize, fx: f32, fy: f32) -> Vector3<f64> {
        let s = self.w + 1;
        let i = y * s + x;
        let top = self.rays[i] * (1.0 - fx) + self.rays[i + 1] * fx;
        let bot = self.rays[i + s] * (1.0 - fx) + self.rays[i + s + 1] * fx;
        let v = top * (1.0 - fy) + bot * fy;
        v.cast::<f64>().normalize()
    }
}

/// A supersampled frame: per sample the depth along the ray (mm), the shade and the owner.
pub(crate) struct Samples {
    w: usize,
    h: usize,
    ss: usize,
    depth: Vec<f32>,
    shade: Vec<f32>,
    owner: Vec<u8>,
}

/// How surfaces are lit: a directional light (unit vector towards it, camera frame) plus
/// ambient light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Light {
    pub(crate) towards: Vector3<f64>,
    pub(crate) ambient: f64,
    pub(crate) diffuse: f64,
}

impl Light {
    #[inline]
    fn shade(&self, normal: &Vector3<f64>) -> f32 {
        (self.ambient + self.diffuse * normal.dot(&self.towards).max(0.0)) as f32
    }
}

impl Samples {
    pub(crate) fn new(w: usize, h: usize, ss: usize) -> Self {
        let n = w * h * ss * ss;
        Self {
            w,
            h,
            ss,
            depth: vec![f32::INFINITY; n],
            shade: vec![0.0; n],
            owner: vec![OWNER_NONE; n],
        }
    }

    /// Samples per pixel along each axis.
    pub(crate) fn supersample(&self) -> usize {
        self.ss
    }

    /// Empties every sample.
    pub(crate) fn clear(&mut self) {
        self.depth.fill(f32::INFINITY);
        self.owner.fill(OWNER_NONE);
    }

    #[inline]
    fn index(&self, x: usize, y: usize, sx: usize, sy: usize) -> usize {
        (y * self.ss + sy) * (self.w * self.ss) + x * self.ss + sx
    }

    #[inline]
    fn offset(&self, s: usize) -> f32 {
        (s as f32 + 0.5) / self.ss as f32
    }

    /// Samples owned by `owner`.
    pub(crate) fn count(&self, owner: u8) -> usize {
        self.owner.iter().filter(|&&o| o == owner).count()
    }

    /// Adds `weight ×` the resolved frame (each pixel the mean of its samples, the
    /// background where none is drawn, all times `gain`) to `acc`.
    pub(crate) fn resolve_into(&self, bg: &GrayImage, gain: f32, weight: f32, acc: &mut [f32]) {
        let ss = self.ss;
        let per = 1.0 / (ss * ss) as f32;
        for y in 0..self.h {
            for x in 0..self.w {
                let b = bg.get(x, y);
                let mut sum = 0.0f32;
                for sy in 0..ss {
                    let row = self.index(x, y, 0, sy);
                    for sx in 0..ss {
                        let i = row + sx;
                        sum += if self.owner[i] == OWNER_NONE {
                            b
                        } else {
                            self.shade[i]
                        };
                    }
                }
                acc[y * self.w + x] += weight * gain * sum * per;
            }
        }
    }

    /// Draws a capsule of grey `albedo`, lit by `light`.
    pub(crate) fn capsule(
        &mut self,
        grid: &RayGrid,
        camera: &Camera,
        c: &Capsule,
        albedo: f64,
        light: &Light,
    ) {
        let Some((x0, y0, x1, y1)) = self.capsule_box(camera, c) else {
            return;
        };
        // A pixel whose centre ray misses the capsule grown by a pixel's footprint (at its
        // far end) has no sample on it.
        let far = c.a.z.max(c.b.z) + c.r;
        let grow = 1.5 * far / camera.fx.min(camera.fy);
        let grown = Capsule {
            r: c.r + grow,
            ..*c
        };
        let ss = self.ss;
        for y in y0..=y1 {
            for x in x0..=x1 {
                if capsule_hit(&grid.ray(x, y, 0.5, 0.5), &grown).is_none() {
                    continue;
                }
                for sy in 0..ss {
                    let fy = self.offset(sy);
                    for sx in 0..ss {
                        let fx = self.offset(sx);
                        let d = grid.ray(x, y, fx, fy);
                        let Some(t) = capsule_hit(&d, c) else {
                            continue;
                        };
                        let i = self.index(x, y, sx, sy);
                        if (t as f32) < self.depth[i] {
                            let p = d * t;
                            let ba = c.b - c.a;
                            let bb = ba.norm_squared();
                            let h = if bb > 0.0 {
                                ((p - c.a).dot(&ba) / bb).clamp(0.0, 1.0)
                            } else {
                                0.0
                            };
                            let n = (p - c.a - ba * h) / c.r;
                            self.depth[i] = t as f32;
                            self.shade[i] = albedo as f32 * light.shade(&n);
                            self.owner[i] = OWNER_SKIN;
                        }
                    }
                }
            }
        }
    }

    /// Draws marker `spec` as owner `owner`, its white and black lit by `light`.
    pub(crate) fn marker(
        &mut self,
        grid: &RayGrid,
        camera: &Camera,
        spec: &MarkerSpec,
        owner: u8,
        (white, black): (f32, f32),
        light: &Light,
    ) {
        let plane = MarkerPlane::new(spec);
        let Some((x0, y0, x1, y1)) = outline_bbox(camera, &spec.camera_from_marker, plane.outer())
            .and_then(|b| self.clip(b, 2.0))
        else {
            return;
        };
        let lit = light.shade(plane.normal());
        let ss = self.ss;
        for y in y0..=y1 {
            for x in x0..=x1 {
                for sy in 0..ss {
                    let fy = self.offset(sy);
                    for sx in 0..ss {
                        let fx = self.offset(sx);
                        let d = grid.ray(x, y, fx, fy);
                        let Some((t, is_white)) = plane.hit(&d) else {
                            continue;
                        };
                        let i = self.index(x, y, sx, sy);
                        if (t as f32) < self.depth[i] {
                            self.depth[i] = t as f32;
                            self.shade[i] = lit * if is_white { white } else { black };
                            self.owner[i] = owner;
                        }
                    }
                }
            }
        }
    }

    /// The pixel box of capsule `c`: the bounding box of the projected corners of the cubes
    /// around its two end spheres, grown by 2 px; the whole image when part of it is near or
    /// behind the camera.
    fn capsule_box(&self, camera: &Camera, c: &Capsule) -> Option<(usize, usize, usize, usize)> {
        let mut bb = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for e in [c.a, c.b] {
            for k in 0..8 {
                let s = |bit: usize| if k & bit == 0 { -c.r } else { c.r };
                let p = e + Vector3::new(s(1), s(2), s(4));
                if p.z < 1.0 {
                    return self.clip((0.0, 0.0, self.w as f64, self.h as f64), 0.0);
                }
                let q = camera.project(&p)?;
                bb = (bb.0.min(q.x), bb.1.min(q.y), bb.2.max(q.x), bb.3.max(q.y));
            }
        }
        self.clip(bb, 2.0)
    }

    fn clip(&self, bb: (f64, f64, f64, f64), grow: f64) -> Option<(usize, usize, usize, usize)> {
        let (w, h) = (self.w as f64, self.h as f64);
        let x0 = (bb.0 - grow).floor().max(0.0);
        let y0 = (bb.1 - grow).floor().max(0.0);
        let x1 = (bb.2 + grow).ceil().min(w - 1.0);
        let y1 = (bb.3 + grow).ceil().min(h - 1.0);
        (x0 <= x1 && y0 <= y1 && x1 >= 0.0 && y1 >= 0.0).then_some((
            x0 as usize,
            y0 as usize,
            x1 as usize,
            y1 as usize,
        ))
    }
}

/// The ray–capsule intersection (rays from the camera centre along unit `d`): the distance
/// to the nearest hit in front of the camera.
#[inline]
pub(crate) fn capsule_hit(d: &Vector3<f64>, c: &Capsule) -> Option<f64> {
    let ba = c.b - c.a;
    let oa = -c.a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(&oa);
    let rdoa = d.dot(&oa);
    let oaoa = oa.dot(&oa);
    let r2 = c.r * c.r;
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let cc = baba * oaoa - baoa * baoa - r2 * baba;
    let h = b * b - a * cc;
    if h >= 0.0 && a > 1e-12 {
        let t = (-b - h.sqrt()) / a;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba {
            return (t > 0.0).then_some(t);
        }
    }
    // Otherwise the nearer end sphere (the entry into the infinite cylinder lay beyond the
    // segment, so nothing nearer is inside the capsule).
    let oc = [oa, -c.b];
    let mut best: Option<f64> = None;
    for o in oc {
        let b = d.dot(&o);
        let c2 = o.dot(&o) - r2;
        let h = b * b - c2;
        if h > 0.0 {
            let t = -b - h.sqrt();
            if t > 0.0 && best.is_none_or(|x| t < x) {
                best = Some(t);
            }
        }
    }
    best
}

/// The area of a polygon, px² (shoelace).
pub(crate) fn polygon_area(pts: &[Point2<f64>]) -> f64 {
    let n = pts.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        .abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_hits_body_and_caps() {
        let c = Capsule {
            a: Vector3::new(-10.0, 0.0, 100.0),
            b: Vector3::new(10.0, 0.0, 100.0),
            r: 5.0,
        };
        // Straight ahead: the cylinder's front at z = 95.
        let t = capsule_hit(&Vector3::z(), &c).expect("hit");
        assert!((t - 95.0).abs() < 1e-9, "{t}");
        // Through the right cap's centre.
        let d = Vector3::new(12.0, 0.0, 100.0).normalize();
        let t = capsule_hit(&d, &c).expect("cap");
        let p = d * t;
        assert!(((p - c.b).norm() - 5.0).abs() < 1e-9);
        // Past the end and above: misses.
        assert!(capsule_hit(&Vector3::new(16.0, 0.0, 100.0).normalize(), &c).is_none());
        assert!(capsule_hit(&Vector3::new(0.0, 6.0, 100.0).normalize(), &c).is_none());
        // Behind the camera: no hit.
        assert!(capsule_hit(&-Vector3::z(), &c).is_none());
    }
}
