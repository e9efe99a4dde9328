//! The default marker detector: dark regions by adaptive threshold, their outer borders by
//! Moore tracing, a quadrilateral fitted to each border, sides refined to sub-pixel edges.
//! Candidates grow linearly with the number of dark regions, never with p!/(p−4)!
//! (thesis eq. 3.3).

use nalgebra::{Point2, Vector2};

use super::{DetectorOptions, Quad};
use crate::{Camera, GrayImage};

/// Adaptive threshold: `true` where a pixel is darker than the mean of its
/// `(2 half + 1)²` window (clipped at the image border) by more than `offset`. Separable
/// sliding sums, O(1) per pixel.
pub(crate) fn adaptive_dark_mask(img: &GrayImage, half: usize, offset: f32) -> Vec<bool> {
    let (w, h) = (img.width(), img.height());
    let data = img.data();
    // Horizontal window sums, row by row.
    let mut hsum = vec![0.0f32; w * h];
    for y in 0..h {
        let row = &data[y * w..(y + 1) * w];
        let out = &mut hsum[y * w..(y + 1) * w];
        let mut acc = 0.0f32;
        for v in row.iter().take(half.min(w)) {
            acc += v;
        }
        for x in 0..w {
            if x + half < w {
                acc += row[x + half];
            }
            if x > half {
                acc -= row[x - half - 1];
            }
            out[x] = acc;
        }
    }
    let xcount: Vec<f32> = (0..w)
        .map(|x| ((x + half + 1).min(w) - x.saturating_sub(half)) as f32)
        .collect();
    let mut mask = vec![false; w * h];
    let mut col = vec![0.0f32; w];
    for row in hsum.chunks_exact(w).take(half.min(h)) {
        for (c, v) in col.iter_mut().zip(row) {
            *c += v;
        }
    }
    for y in 0..h {
        if y + half < h {
            for (c, v) in col
                .iter_mut()
                .zip(&hsum[(y + half) * w..(y + half + 1) * w])
            {
                *c += v;
            }
        }
        if y > half {
            for (c, v) in col
                .iter_mut()
                .zip(&hsum[(y - half - 1) * w..(y - half) * w])
            {
                *c -= v;
            }
        }
        let ycount = ((y + half + 1).min(h) - y.saturating_sub(half)) as f32;
        let row = &data[y * w..(y + 1) * w];
        let out = &mut mask[y * w..(y + 1) * w];
        for x in 0..w {
            out[x] = row[x] * xcount[x] * ycount < col[x] - offset * xcount[x] * ycount;
        }
    }
    mask
}

/// The image averaged over `f x f` blocks (the last partial blocks dropped).
fn decimate(img: &GrayImage, f: usize) -> GrayImage {
    let (w, h) = (img.width() / f, img.height() / f);
    let mut out = GrayImage::filled(w, h, 0.0);
    let inv = 1.0 / (f * f) as f32;
    let src = img.data();
    let sw = img.width();
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for dy in 0..f {
                let base = (y * f + dy) * sw + x * f;
                for v in &src[base..base + f] {
                    acc += v;
                }
            }
            out.set(x, y, acc * inv);
        }
    }
    out
}

struct Component {
    start: (usize, usize),
    min: (usize, usize),
    max: (usize, usize),
    count: usize,
}

const DIRS: [(isize, isize); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// 8-connected components of `mask` with their raster-first pixel and bounding box.
fn components(mask: &[bool], w: usize, h: usize, labels: &mut Vec<u32>) -> Vec<Component> {
    labels.clear();
    labels.resize(w * h, 0);
    let mut comps = Vec::new();
    let mut stack = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !mask[i] || labels[i] != 0 {
                continue;
            }
            let id = comps.len() as u32 + 1;
            let mut c = Component {
                start: (x, y),
                min: (x, y),
                max: (x, y),
                count: 0,
            };
            labels[i] = id;
            stack.push(i);
            while let Some(j) = stack.pop() {
                let (px, py) = (j % w, j / w);
                c.count += 1;
                c.min = (c.min.0.min(px), c.min.1.min(py));
                c.max = (c.max.0.max(px), c.max.1.max(py));
                for (dx, dy) in DIRS {
                    let (nx, ny) = (px as isize + dx, py as isize + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let k = ny as usize * w + nx as usize;
                    if mask[k] && labels[k] == 0 {
                        labels[k] = id;
                        stack.push(k);
                    }
                }
            }
            comps.push(c);
        }
    }
    comps
}

/// Moore-neighbour tracing of the outer border of component `id` from its raster-first
/// pixel; clockwise on screen. Stops on Jacob's criterion or after `limit` steps.
fn trace_border(
    labels: &[u32],
    w: usize,
    h: usize,
    id: u32,
    start: (usize, usize),
    limit: usize,
) -> Vec<Point2<f64>> {
    let inside = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && x < w as isize
            && y < h as isize
            && labels[y as usize * w + x as usize] == id
    };
    let s = (start.0 as isize, start.1 as isize);
    let mut out = vec![Point2::new(s.0 as f64, s.1 as f64)];
    let mut p = s;
    let mut d = 0usize;
    let mut first_move: Option<usize> = None;
    for _ in 0..limit {
        let mut moved = None;
        for k in 0..8 {
            let nd = (d + 6 + k) % 8;
            let (dx, dy) = DIRS[nd];
            if inside(p.0 + dx, p.1 + dy) {
                moved = Some(nd);
                break;
            }
        }
        let Some(nd) = moved else {
            return out; // an isolated pixel
        };
        if p == s {
            match first_move {
                None => first_move = Some(nd),
                Some(f) if f == nd => {
                    out.pop();
                    return out;
                }
                Some(_) => {}
            }
        }
        let (dx, dy) = DIRS[nd];
        p = (p.0 + dx, p.1 + dy);
        d = nd;
        out.push(Point2::new(p.0 as f64, p.1 as f64));
    }
    out
}

fn dist_to_line(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let e = b - a;
    let n = e.norm();
    if n < 1e-12 {
        return (p - a).norm();
    }
    (e.x * (p.y - a.y) - e.y * (p.x - a.x)).abs() / n
}

/// Indices of four corners of a closed contour, or `None` when it is not a quadrilateral
/// within `straightness` (max deviation from a side, as a fraction of the side, at least
/// 1.5 px).
fn fit_quad(c: &[Point2<f64>], straightness: f64) -> Option<[usize; 4]> {
    let n = c.len();
    if n < 8 {
        return None;
    }
    let centroid = c.iter().fold(Vector2::zeros(), |a, p| a + p.coords) / n as f64;
    let far = |from: Vector2<f64>| {
        (0..n).max_by(|&i, &j| {
            (c[i].coords - from)
                .norm_squared()
                .total_cmp(&(c[j].coords - from).norm_squared())
        })
    };
    let i0 = far(centroid)?;
    let i2 = far(c[i0].coords)?;
    let arc = |a: usize, b: usize| {
        let len = (b + n - a) % n;
        (1..len).map(move |k| (a + k) % n)
    };
    let farthest_in = |a: usize, b: usize| {
        arc(a, b).max_by(|&i, &j| {
            dist_to_line(&c[i], &c[a], &c[b]).total_cmp(&dist_to_line(&c[j], &c[a], &c[b]))
        })
    };
    let i1 = farthest_in(i0, i2)?;
    let i3 = farthest_in(i2, i0)?;
    let idx = [i0, i1, i2, i3];
    for k in 0..4 {
        let (a, b) = (idx[k], idx[(k + 1) % 4]);
        let len = (c[b] - c[a]).norm();
        let tol = (straightness * len).max(1.5);
        // Pixel steps at the corners themselves say nothing about straightness: test the
        // middle 70 % of each side.
        let n_arc = (b + n - a) % n;
        let skip = (n_arc as f64 * 0.15).ceil() as usize;
        if arc(a, b)
            .enumerate()
            .filter(|(j, _)| *j + 1 >= skip && *j + 1 + skip <= n_arc)
            .any(|(_, i)| dist_to_line(&c[i], &c[a], &c[b]) > tol)
        {
            return None;
        }
    }
    Some(idx)
}

fn shoelace(p: &[Point2<f64>; 4]) -> f64 {
    0.5 * (0..4)
        .map(|i| p[i].x * p[(i + 1) % 4].y - p[(i + 1) % 4].x * p[i].y)
        .sum::<f64>()
}

fn is_convex(p: &[Point2<f64>; 4]) -> bool {
    (0..4).all(|i| {
        let a = p[(i + 1) % 4] - p[i];
        let b = p[(i + 2) % 4] - p[(i + 1) % 4];
        a.x * b.y - a.y * b.x > 0.0
    })
}

/// Refines a quadrilateral's corners: along each side, the sub-pixel position of the
/// strongest dark-to-light step across it; a total-least-squares line through those points
/// (in undistorted pixels when a camera is given, so lens distortion does not bend the
/// sides); corners at the lines' intersections. `None` when a side finds too few edge points.
pub(crate) fn refine_by_edges(
    img: &GrayImage,
    quad: &[Point2<f64>; 4],
    camera: Option<&Camera>,
) -> Option<[Point2<f64>; 4]> {
    let to_ideal = |p: Point2<f64>| camera.map_or(p, |c| c.undistort_pixel(p));
    let from_ideal = |p: Point2<f64>| {
        camera.map_or(p, |c| {
            c.pixel_from_normalized(Point2::new((p.x - c.cx) / c.fx, (p.y - c.cy) / c.fy))
        })
    };
    let mut lines = [(Vector2::zeros(), Vector2::zeros()); 4];
    for k in 0..4 {
        let (a, b) = (quad[k], quad[(k + 1) % 4]);
        let e = b - a;
        let len = e.norm();
        if len < 4.0 {
            return None;
        }
        let dir = e / len;
        let normal = Vector2::new(dir.y, -dir.x); // outward for clockwise-on-screen order
        let samples = ((len / 2.0) as usize).clamp(6, 48);
        let mut pts: Vec<Vector2<f64>> = Vec::with_capacity(samples);
        let reach = 3.5f64.min(0.2 * len).max(1.5);
        let steps = (2.0 * reach / 0.5) as usize;
        for s in 0..samples {
            let t = 0.15 + 0.7 * (s as f64 + 0.5) / samples as f64;
            let base = a + e * t;
            // Intensity profile across the edge, from inside (dark) to outside (light).
            let prof: Vec<f64> = (0..=steps)
                .map(|i| {
                    let o = -reach + i as f64 * 0.5;
                    let q = base + normal * o;
                    f64::from(img.sample_bilinear(q.x, q.y))
                })
                .collect();
            let grad: Vec<f64> = (1..steps).map(|i| prof[i + 1] - prof[i - 1]).collect();
            let Some((gi, &gmax)) = grad.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1))
            else {
                continue;
            };
            if gmax.is_nan() || gmax <= 0.02 || gi == 0 || gi + 1 >= grad.len() {
                continue;
            }
            let (l, r) = (grad[gi - 1], grad[gi + 1]);
            let den = l - 2.0 * gmax + r;
            let off = if den < 0.0 {
                (0.5 * (l - r) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let o = -reach + (gi as f64 + 1.0 + off) * 0.5;
            let q = base + normal * o;
            pts.push(to_ideal(Point2::from(q)).coords);
        }
        if pts.len() < 4 {
            return None;
        }
        let m = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
        let mut cov = nalgebra::Matrix2::<f64>::zeros();
        for p in &pts {
            let d = p - m;
            cov += d * d.transpose();
        }
        let eig = cov.symmetric_eigen();
        let imax = if eig.eigenvalues[0] > eig.eigenvalues[1] {
            0
        } else {
            1
        };
        let ld = eig.eigenvectors.column(imax).into_owned();
        lines[k] = (m, ld);
    }
    let mut out = [Point2::origin(); 4];
    for k in 0..4 {
        // Corner k joins side k−1 and side k.
        let (p1, d1) = lines[(k + 3) % 4];
        let (p2, d2) = lines[k];
        let den = d1.x * d2.y - d1.y * d2.x;
        if den.abs() < 1e-6 {
            return None;
        }
        let dp = p2 - p1;
        let s = (dp.x * d2.y - dp.y * d2.x) / den;
        let x = p1 + d1 * s;
        out[k] = from_ideal(Point2::from(x));
        if !out[k].x.is_finite() || (out[k] - quad[k]).norm() > 6.0 {
            return None;
        }
    }
    Some(out)
}

/// Median intensity just inside the square (its black rim) and just outside it (the white
/// border): the contrast check shared by both modes.
pub(crate) fn rim_contrast(img: &GrayImage, q: &[Point2<f64>; 4]) -> f32 {
    let c = q.iter().fold(Vector2::zeros(), |a, p| a + p.coords) / 4.0;
    let sample = |scale: f64| {
        let mut v: Vec<f32> = Vec::with_capacity(32);
        for k in 0..4 {
            let (a, b) = (q[k].coords, q[(k + 1) % 4].coords);
            for s in 0..8 {
                let t = (s as f64 + 0.5) / 8.0;
                let p = c + (a + (b - a) * t - c) * scale;
                v.push(img.sample_bilinear(p.x, p.y));
            }
        }
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    sample(super::OUTSIDE_SCALE) - sample(super::INSIDE_SCALE)
}

/// The contour detector.
pub(crate) fn detect(img: &GrayImage, camera: Option<&Camera>, o: &DetectorOptions) -> Vec<Quad> {
    detect_explained(img, camera, o, &mut None)
}

/// Why each dark region larger than the minimum marker size was not accepted: its bounding
/// box centre (px) and the test it failed. A diagnostic for "why was my marker not found".
pub fn rejected_regions(
    img: &GrayImage,
    camera: Option<&Camera>,
    o: &DetectorOptions,
) -> Vec<(Point2<f64>, &'static str)> {
    let mut r = Some(Vec::new());
    detect_explained(img, camera, o, &mut r);
    r.unwrap_or_default()
}

fn detect_explained(
    img: &GrayImage,
    camera: Option<&Camera>,
    o: &DetectorOptions,
    why: &mut Option<Vec<(Point2<f64>, &'static str)>>,
) -> Vec<Quad> {
    let (fw, fh) = (img.width(), img.height());
    let half_full = o
        .adaptive_half_window_px
        .unwrap_or_else(|| (fw.min(fh) / 40).clamp(5, 40));
    // Threshold and trace on a decimated image; the sides are refined on the full one.
    let f = o.decimation.clamp(1, 4);
    let f = if fw.min(fh) / f < 64 { 1 } else { f };
    let small;
    let work = if f > 1 {
        small = decimate(img, f);
        &small
    } else {
        img
    };
    let (w, h) = (work.width(), work.height());
    let half = (half_full / f).max(2);
    let scale = f as f64;
    let to_full = |p: Vector2<f64>| p * scale + Vector2::repeat(0.5 * (scale - 1.0));
    let mask = adaptive_dark_mask(work, half, o.threshold_offset);
    let mut labels = Vec::new();
    let comps = components(&mask, w, h, &mut labels);
    let max_side = o.max_side_fraction * w.min(h) as f64;
    let mut out = Vec::new();
    for (ci, comp) in comps.iter().enumerate() {
        let bw = (comp.max.0 - comp.min.0 + 1) as f64;
        let bh = (comp.max.1 - comp.min.1 + 1) as f64;
        if bw.max(bh) * scale < o.min_side_px || bw.max(bh) * scale > max_side || comp.count < 8 {
            continue;
        }
        let centre = Point2::from(to_full(Vector2::new(
            0.5 * (comp.min.0 + comp.max.0) as f64,
            0.5 * (comp.min.1 + comp.max.1) as f64,
        )));
        let mut reject = |r: &'static str| {
            if let Some(v) = why.as_mut() {
                v.push((centre, r));
            }
        };
        // Regions touching the image border cannot be whole markers.
        if comp.min.0 == 0 || comp.min.1 == 0 || comp.max.0 + 1 == w || comp.max.1 + 1 == h {
            reject("touches the image border");
            continue;
        }
        let contour = trace_border(
            &labels,
            w,
            h,
            ci as u32 + 1,
            comp.start,
            4 * comp.count + 16,
        );
        let Some(idx) = fit_quad(&contour, o.max_side_deviation) else {
            reject("border is not a quadrilateral");
            continue;
        };
        // The traced pixels are the dark pixels on the border: move each corner half a pixel
        // outwards, towards the true boundary, before refinement.
        let cen = idx
            .iter()
            .fold(Vector2::zeros(), |a, &i| a + contour[i].coords)
            / 4.0;
        let rough = idx.map(|i| {
            let p = contour[i].coords;
            let d = (p - cen).try_normalize(1e-9).unwrap_or_else(Vector2::zeros);
            Point2::from(to_full(p + d * 0.7))
        });
        if !is_convex(&rough) || shoelace(&rough) <= 0.0 {
            reject("quadrilateral not convex or not clockwise");
            continue;
        }
        let sides: Vec<f64> = (0..4)
            .map(|k| (rough[(k + 1) % 4] - rough[k]).norm())
            .collect();
        let (smin, smax) = sides
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
        if smin < o.min_side_px * 0.5 || smin < o.min_side_ratio * smax {
            reject("a side too short");
            continue;
        }
        let Some(corners) = refine_by_edges(img, &rough, camera) else {
            reject("sub-pixel edge refinement failed");
            continue;
        };
        if !is_convex(&corners) {
            reject("refined quadrilateral not convex");
            continue;
        }
        let contrast = rim_contrast(img, &corners);
        if contrast < o.min_contrast {
            reject("too little contrast between inside and border");
            continue;
        }
        out.push(Quad {
            corners_px: corners,
            contrast,
        });
    }
    out
}
