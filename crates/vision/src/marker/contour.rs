//! The default marker detector: dark regions by adaptive threshold, their outer borders by
//! Moore tracing, a quadrilateral fitted to each border, sides refined to sub-pixel edges.
//! Candidates grow linearly with the number of dark regions, never with p!/(p−4)!
//! (thesis eq. 3.3).

use nalgebra::{Point2, Vector2};

use super::{DetectorOptions, Quad};
use crate::{Camera, GrayImage};

/// Adaptive threshold: `true` where a pixel is darker than the mean of its
/// `(2 half + 1)²` window (clipped at the image border) by more than `offset`. Sliding
/// column sums updated row by row, then a sliding sum along each row: O(1) per pixel and
/// one row buffer (no full-size intermediate image).
pub(crate) fn adaptive_dark_mask(img: &GrayImage, half: usize, offset: f32) -> Vec<bool> {
    let (w, h) = (img.width(), img.height());
    let data = img.data();
    let mut mask = vec![false; w * h];
    if w == 0 || h == 0 {
        return mask;
    }
    let xcount: Vec<f32> = (0..w)
        .map(|x| ((x + half + 1).min(w) - x.saturating_sub(half)) as f32)
        .collect();
    // col[x] = sum of data[r][x] over the rows r of the current window.
    let mut col = vec![0.0f32; w];
    for row in data.chunks_exact(w).take(half.min(h)) {
        for (c, v) in col.iter_mut().zip(row) {
            *c += v;
        }
    }
    for y in 0..h {
        if y + half < h {
            for (c, v) in col
                .iter_mut()
                .zip(&data[(y + half) * w..(y + half + 1) * w])
            {
                *c += v;
            }
        }
        if y > half {
            for (c, v) in col
                .iter_mut()
                .zip(&data[(y - half - 1) * w..(y - half) * w])
            {
                *c -= v;
            }
        }
        let ycount = ((y + half + 1).min(h) - y.saturating_sub(half)) as f32;
        let row = &data[y * w..(y + 1) * w];
        let out = &mut mask[y * w..(y + 1) * w];
        let mut acc: f32 = col[..half.min(w)].iter().sum();
        for x in 0..w {
            if x + half < w {
                acc += col[x + half];
            }
            if x > half {
                acc -= col[x - half - 1];
            }
            let n = xcount[x] * ycount;
            out[x] = row[x] * n < acc - offset * n;
        }
    }
    mask
}

/// The image averaged over `f x f` blocks (the last partial blocks dropped).
fn decimate(img: &GrayImage, f: usize) -> GrayImage {
    match f {
        2 => decimate_by::<2>(img),
        3 => decimate_by::<3>(img),
        4 => decimate_by::<4>(img),
        _ => img.clone(),
    }
}

/// [`decimate`] with the block size known at compile time (the inner sums unrolled: a
/// runtime-sized two-element loop took most of the detector's time).
fn decimate_by<const F: usize>(img: &GrayImage) -> GrayImage {
    let (w, h) = (img.width() / F, img.height() / F);
    let inv = 1.0 / (F * F) as f32;
    let src = img.data();
    let sw = img.width();
    let mut out = vec![0.0f32; w * h];
    if w > 0 {
        for (y, orow) in out.chunks_exact_mut(w).enumerate() {
            for dy in 0..F {
                let start = (y * F + dy) * sw;
                let srow = &src[start..start + w * F];
                for (o, block) in orow.iter_mut().zip(srow.chunks_exact(F)) {
                    let mut acc = 0.0;
                    for v in &block[..F] {
                        acc += v;
                    }
                    *o += acc;
                }
            }
            for o in orow.iter_mut() {
                *o *= inv;
            }
        }
    }
    GrayImage::from_vec(w, h, out).unwrap_or_else(|| GrayImage::filled(w, h, 0.0))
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

/// A horizontal run of set pixels `[x0, x1)` in row `y`.
#[derive(Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

fn find_root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// 8-connected components of `mask` with their raster-first pixel and bounding box, in the
/// order of their raster-first pixels. Labels runs rather than pixels (union-find over the
/// runs of consecutive rows), so the cost is one pass over the mask plus one step per run.
fn components(mask: &[bool], w: usize, h: usize) -> Vec<Component> {
    let mut runs: Vec<Run> = Vec::new();
    let mut parent: Vec<u32> = Vec::new();
    let mut prev = 0..0; // runs of the previous row
    for y in 0..h {
        let row = &mask[y * w..(y + 1) * w];
        let first = runs.len();
        let mut x = 0;
        while x < w {
            if !row[x] {
                x += 1;
                continue;
            }
            let x0 = x;
            while x < w && row[x] {
                x += 1;
            }
            runs.push(Run {
                y: y as u32,
                x0: x0 as u32,
                x1: x as u32,
            });
            parent.push((runs.len() - 1) as u32);
        }
        let cur = first..runs.len();
        // 8-connectivity: runs touch when their x ranges, each grown by one, overlap.
        let mut j = prev.start;
        for i in cur.clone() {
            let r = runs[i];
            while j < prev.end && runs[j].x1 < r.x0 {
                j += 1;
            }
            let mut k = j;
            while k < prev.end && runs[k].x0 <= r.x1 {
                let (a, b) = (
                    find_root(&mut parent, i as u32),
                    find_root(&mut parent, k as u32),
                );
                // The smaller index (the earlier run in raster order) stays the root.
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                parent[hi as usize] = lo;
                k += 1;
            }
        }
        prev = cur;
    }
    let mut comp_of = vec![u32::MAX; runs.len()];
    let mut comps: Vec<Component> = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        let root = find_root(&mut parent, i as u32) as usize;
        let (y, x0, x1) = (r.y as usize, r.x0 as usize, r.x1 as usize - 1);
        if comp_of[root] == u32::MAX {
            // Roots are the first run of their component, so they come first.
            comp_of[root] = comps.len() as u32;
            comps.push(Component {
                start: (x0, y),
                min: (x0, y),
                max: (x1, y),
                count: 0,
            });
        }
        let c = &mut comps[comp_of[root] as usize];
        c.count += x1 + 1 - x0;
        c.min = (c.min.0.min(x0), c.min.1.min(y));
        c.max = (c.max.0.max(x1), c.max.1.max(y));
    }
    comps
}

/// Moore-neighbour tracing of the outer border of the component whose raster-first pixel is
/// `start`; clockwise on screen. Stops on Jacob's criterion or after `limit` steps.
fn trace_border(
    mask: &[bool],
    w: usize,
    h: usize,
    start: (usize, usize),
    limit: usize,
) -> Vec<Point2<f64>> {
    // Every set 8-neighbour of a component's pixel belongs to that component, so the mask
    // alone keeps the trace on it.
    let inside = |x: isize, y: isize| {
        x >= 0 && y >= 0 && x < w as isize && y < h as isize && mask[y as usize * w + x as usize]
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

/// Intensities at `per_side` points along every side of `q` scaled by `scale` about its
/// centre (< 1 inside, > 1 outside), sorted.
fn rim_samples(img: &GrayImage, q: &[Point2<f64>; 4], scale: f64, per_side: usize) -> Vec<f32> {
    let c = q.iter().fold(Vector2::zeros(), |a, p| a + p.coords) / 4.0;
    let mut v: Vec<f32> = Vec::with_capacity(4 * per_side);
    for k in 0..4 {
        let (a, b) = (q[k].coords, q[(k + 1) % 4].coords);
        for s in 0..per_side {
            let t = (s as f64 + 0.5) / per_side as f64;
            let p = c + (a + (b - a) * t - c) * scale;
            v.push(img.sample_bilinear(p.x, p.y));
        }
    }
    v.sort_by(f32::total_cmp);
    v
}

/// Median intensity just inside the square (its black rim) and just outside it (the white
/// border): the contrast check shared by both modes.
pub(crate) fn rim_contrast(img: &GrayImage, q: &[Point2<f64>; 4]) -> f32 {
    let median = |scale: f64| {
        let v = rim_samples(img, q, scale, 8);
        v[v.len() / 2]
    };
    median(super::OUTSIDE_SCALE) - median(super::INSIDE_SCALE)
}

/// A stricter contrast for the thesis mode: the median of the light border (samples just
/// outside the outline) minus the 90th percentile of the samples just inside it (16 per side,
/// at [`super::INSIDE_SCALE`] of the way from the centre). A dark square scores its contrast;
/// a quad that takes in part of the white border (two corners of the black square and two of
/// the white one around it) has light samples inside along two sides and scores about zero,
/// where the median test of [`rim_contrast`] still passes it.
pub fn rim_contrast_strict(img: &GrayImage, q: &[Point2<f64>; 4]) -> f32 {
    let outside = rim_samples(img, q, super::OUTSIDE_SCALE, 16);
    let inside = rim_samples(img, q, super::INSIDE_SCALE, 16);
    outside[outside.len() / 2] - inside[inside.len() * 9 / 10]
}

/// The contour detector.
pub(crate) fn detect(img: &GrayImage, camera: Option<&Camera>, o: &DetectorOptions) -> Vec<Quad> {
    detect_explained(img, camera, o, None, &mut None)
}

/// A pixel rectangle `[x0, x1) x [y0, y1)` of the full image, for [`detect_in_region`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// Left column (inclusive).
    pub x0: usize,
    /// Top row (inclusive).
    pub y0: usize,
    /// Right column (exclusive).
    pub x1: usize,
    /// Bottom row (exclusive).
    pub y1: usize,
}

/// The contour detector on a rectangle of `img` only (the tracker's regions of interest
/// around predicted markers). Thresholding and tracing see only the rectangle, so a marker
/// must lie inside it with a margin of the threshold window; a dark region touching the
/// rectangle's border is rejected like one touching the image border. Corners are refined
/// on the full image and returned in full-image pixels.
pub fn detect_in_region(
    img: &GrayImage,
    camera: Option<&Camera>,
    o: &DetectorOptions,
    region: Region,
) -> Vec<Quad> {
    detect_explained(img, camera, o, Some(region), &mut None)
        .into_iter()
        .map(Quad::canonical)
        .collect()
}

/// Why each dark region larger than the minimum marker size was not accepted: its bounding
/// box centre (px) and the test it failed. A diagnostic for "why was my marker not found".
pub fn rejected_regions(
    img: &GrayImage,
    camera: Option<&Camera>,
    o: &DetectorOptions,
) -> Vec<(Point2<f64>, &'static str)> {
    let mut r = Some(Vec::new());
    detect_explained(img, camera, o, None, &mut r);
    r.unwrap_or_default()
}

fn detect_explained(
    img: &GrayImage,
    camera: Option<&Camera>,
    o: &DetectorOptions,
    region: Option<Region>,
    why: &mut Option<Vec<(Point2<f64>, &'static str)>>,
) -> Vec<Quad> {
    let (fw, fh) = (img.width(), img.height());
    let half_full = o
        .adaptive_half_window_px
        .unwrap_or_else(|| (fw.min(fh) / 40).clamp(5, 40));
    // Threshold and trace on a decimated image (of the region, when one is given); the
    // sides are refined on the full one.
    let f = o.decimation.clamp(1, 4);
    let f = if fw.min(fh) / f < 64 { 1 } else { f };
    let cropped;
    let (src, offset) = match region {
        Some(r) => {
            let (x1, y1) = (r.x1.min(fw), r.y1.min(fh));
            if r.x0 >= x1 || r.y0 >= y1 {
                return Vec::new();
            }
            let (c, ox, oy) = img.crop(r.x0 as isize, r.y0 as isize, x1 - r.x0, y1 - r.y0);
            cropped = c;
            (&cropped, Vector2::new(ox as f64, oy as f64))
        }
        None => (img, Vector2::zeros()),
    };
    let small;
    let work = if f > 1 {
        small = decimate(src, f);
        &small
    } else {
        src
    };
    let (w, h) = (work.width(), work.height());
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let half = (half_full / f).max(2);
    let scale = f as f64;
    let to_full = |p: Vector2<f64>| p * scale + Vector2::repeat(0.5 * (scale - 1.0)) + offset;
    let mask = adaptive_dark_mask(work, half, o.threshold_offset);
    let comps = components(&mask, w, h);
    let max_side = o.max_side_fraction * (fw.min(fh) / f) as f64;
    let mut out = Vec::new();
    for comp in &comps {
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
        // Regions touching the image (or search region) border cannot be whole markers.
        if comp.min.0 == 0 || comp.min.1 == 0 || comp.max.0 + 1 == w || comp.max.1 + 1 == h {
            reject("touches the image or search region border");
            continue;
        }
        let contour = trace_border(&mask, w, h, comp.start, 4 * comp.count + 16);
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

#[cfg(test)]
mod component_tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Pixel flood fill, the obvious reference for the run-based labelling.
    type Comp = ((usize, usize), (usize, usize), usize);

    fn flood(mask: &[bool], w: usize, h: usize) -> Vec<Comp> {
        let mut seen = vec![false; w * h];
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if !mask[y * w + x] || seen[y * w + x] {
                    continue;
                }
                let (mut lo, mut hi, mut n) = ((x, y), (x, y), 0);
                let mut stack = vec![(x, y)];
                seen[y * w + x] = true;
                while let Some((px, py)) = stack.pop() {
                    n += 1;
                    lo = (lo.0.min(px), lo.1.min(py));
                    hi = (hi.0.max(px), hi.1.max(py));
                    for (dx, dy) in DIRS {
                        let (nx, ny) = (px as isize + dx, py as isize + dy);
                        if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                            continue;
                        }
                        let k = ny as usize * w + nx as usize;
                        if mask[k] && !seen[k] {
                            seen[k] = true;
                            stack.push((nx as usize, ny as usize));
                        }
                    }
                }
                out.push((lo, hi, n));
            }
        }
        out
    }

    #[test]
    fn run_labelling_matches_a_flood_fill() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for density in [0.2, 0.45, 0.6] {
            let (w, h) = (37, 23);
            let mask: Vec<bool> = (0..w * h).map(|_| rng.random_bool(density)).collect();
            let runs = components(&mask, w, h);
            let reference = flood(&mask, w, h);
            assert_eq!(runs.len(), reference.len(), "density {density}");
            for (c, (lo, hi, n)) in runs.iter().zip(&reference) {
                assert_eq!((c.min, c.max, c.count), (*lo, *hi, *n));
                // The start is the raster-first pixel: set, and on the bounding box's top row.
                assert!(mask[c.start.1 * w + c.start.0] && c.start.1 == c.min.1);
            }
        }
    }
}
