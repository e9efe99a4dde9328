//! Orthogonal Iteration (Lu, Hager, Mjolsness [2]) and the Schweighofer-Pinz second-minimum
//! search [3] (module docs), written from the papers.
//!
//! Divergence from [3]: the paper finds the minima of the error along the ambiguity direction
//! by the roots of a quartic; here the 1-D error is sampled at [`RPP_SCAN_STEPS`] angles and
//! each local minimum is polished by golden-section search before OI refines it. The result
//! is the same set of minima (to the polish tolerance) without the algebra of the quartic.

use nalgebra::{Matrix3, Point2, Rotation3, Vector3};

use super::nearest_rotation;

/// OI stops after this many iterations (Lu et al. report convergence in tens).
pub const OI_MAX_ITERATIONS: usize = 200;
/// OI stops when the object-space error changes by less than this fraction.
pub const OI_TOLERANCE: f64 = 1e-12;
/// Samples of the ambiguity angle over a full turn in the RPP search.
pub const RPP_SCAN_STEPS: usize = 72;

/// Line-of-sight projectors `V_i = v vᵀ / vᵀv`, `v = (x, y, 1)`.
fn projectors(img: &[Point2<f64>]) -> Vec<Matrix3<f64>> {
    img.iter()
        .map(|u| {
            let v = Vector3::new(u.x, u.y, 1.0);
            v * v.transpose() / v.norm_squared()
        })
        .collect()
}

struct OiProblem<'a> {
    model: &'a [Vector3<f64>],
    v: Vec<Matrix3<f64>>,
    /// `(I − mean V)⁻¹ / n`.
    f: Matrix3<f64>,
}

impl<'a> OiProblem<'a> {
    fn new(model: &'a [Vector3<f64>], img: &[Point2<f64>]) -> Option<Self> {
        let v = projectors(img);
        let n = model.len() as f64;
        let mean = v.iter().fold(Matrix3::zeros(), |a, b| a + b) / n;
        let f = (Matrix3::identity() - mean).try_inverse()? / n;
        Some(Self { model, v, f })
    }

    /// The optimal translation for rotation `r` (Lu et al. eq. 20).
    fn t_of(&self, r: &Matrix3<f64>) -> Vector3<f64> {
        let mut s = Vector3::zeros();
        for (vi, p) in self.v.iter().zip(self.model) {
            s += (vi - Matrix3::identity()) * (r * p);
        }
        self.f * s
    }

    /// The object-space error `Σ |(I − V_i)(R p_i + t)|²`.
    fn error(&self, r: &Matrix3<f64>, t: &Vector3<f64>) -> f64 {
        self.v
            .iter()
            .zip(self.model)
            .map(|(vi, p)| ((Matrix3::identity() - vi) * (r * p + t)).norm_squared())
            .sum()
    }
}

/// Absolute orientation: the proper rotation best aligning centred `p` onto centred `q`.
fn absolute_orientation(p: &[Vector3<f64>], q: &[Vector3<f64>]) -> Option<Matrix3<f64>> {
    let n = p.len() as f64;
    let pc = p.iter().sum::<Vector3<f64>>() / n;
    let qc = q.iter().sum::<Vector3<f64>>() / n;
    let mut m = Matrix3::zeros();
    for (a, b) in p.iter().zip(q) {
        m += (b - qc) * (a - pc).transpose();
    }
    // Forced proper: det(U Vᵀ) folded into the last singular direction (the guard against
    // the improper rotations a planar target otherwise allows).
    nearest_rotation(&m)
}

/// Runs OI from rotation `r0`; returns `(R, t, iterations)`. Every iterate is a proper
/// rotation.
pub fn orthogonal_iteration(
    model: &[Vector3<f64>],
    img: &[Point2<f64>],
    r0: &Matrix3<f64>,
) -> (Matrix3<f64>, Vector3<f64>, usize) {
    let Some(pr) = OiProblem::new(model, img) else {
        return (*r0, Vector3::zeros(), 0);
    };
    oi_run(&pr, r0)
}

fn oi_run(pr: &OiProblem<'_>, r0: &Matrix3<f64>) -> (Matrix3<f64>, Vector3<f64>, usize) {
    let mut r = *r0;
    let mut t = pr.t_of(&r);
    let mut err = pr.error(&r, &t);
    for it in 0..OI_MAX_ITERATIONS {
        let q: Vec<Vector3<f64>> =
            pr.v.iter()
                .zip(pr.model)
                .map(|(vi, p)| vi * (r * p + t))
                .collect();
        let Some(r_new) = absolute_orientation(pr.model, &q) else {
            return (r, t, it);
        };
        let t_new = pr.t_of(&r_new);
        let e_new = pr.error(&r_new, &t_new);
        let done = (err - e_new).abs() <= OI_TOLERANCE * err.max(1e-300);
        r = r_new;
        t = t_new;
        err = e_new;
        if done {
            return (r, t, it + 1);
        }
    }
    (r, t, OI_MAX_ITERATIONS)
}

/// The classic OI start (Lu et al. §4): absolute orientation of the model onto the image
/// points placed at unit depth (a weak-perspective guess).
pub(crate) fn weak_perspective_start(
    model: &[Vector3<f64>],
    img: &[Point2<f64>],
) -> Option<Matrix3<f64>> {
    let q: Vec<Vector3<f64>> = img.iter().map(|u| Vector3::new(u.x, u.y, 1.0)).collect();
    absolute_orientation(model, &q)
}

/// ZYZ Euler angles `(γ, β, α)` with `R = Rz(γ) Ry(β) Rz(α)`.
fn zyz(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let beta = r[(2, 2)].clamp(-1.0, 1.0).acos();
    if beta.sin().abs() < 1e-12 {
        // Gimbal: only γ + α is defined.
        let s = r[(1, 0)].atan2(r[(0, 0)]);
        return (s, beta, 0.0);
    }
    let gamma = r[(1, 2)].atan2(r[(0, 2)]);
    let alpha = r[(2, 1)].atan2(-r[(2, 0)]);
    (gamma, beta, alpha)
}

fn rz(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
}
fn ry(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::y_axis(), a).matrix()
}

/// RPP: OI from the classic start, then the other minimum of the error along the tilt
/// angle `β` of `R' = Rt R = Rz(γ) Ry(β) Rz(α)` (`Rt` turns the line of sight to the target
/// onto `z`), OI from there. Returns the minima found (one or two), unsorted.
pub(crate) fn rpp(
    model: &[Vector3<f64>],
    img: &[Point2<f64>],
) -> Option<Vec<(Matrix3<f64>, Vector3<f64>)>> {
    let pr = OiProblem::new(model, img)?;
    let r0 = weak_perspective_start(model, img)?;
    let (r1, t1, _) = oi_run(&pr, &r0);
    let mut out = vec![(r1, t1)];
    let dir = t1.try_normalize(1e-12)?;
    let rt = nalgebra::UnitQuaternion::rotation_between(&dir, &Vector3::z())
        .map(|q| q.to_rotation_matrix().into_inner())
        .unwrap_or_else(Matrix3::identity);
    let (g, b1, a) = zyz(&(rt * r1));
    let family = |b: f64| rt.transpose() * rz(g) * ry(b) * rz(a);
    let e_of = |b: f64| {
        let r = family(b);
        pr.error(&r, &pr.t_of(&r))
    };
    let step = std::f64::consts::TAU / RPP_SCAN_STEPS as f64;
    let samples: Vec<(f64, f64)> = (0..RPP_SCAN_STEPS)
        .map(|i| {
            let b = -std::f64::consts::PI + i as f64 * step;
            (b, e_of(b))
        })
        .collect();
    let mut minima = Vec::new();
    for i in 0..RPP_SCAN_STEPS {
        let prev = samples[(i + RPP_SCAN_STEPS - 1) % RPP_SCAN_STEPS].1;
        let next = samples[(i + 1) % RPP_SCAN_STEPS].1;
        let (b, e) = samples[i];
        if e <= prev && e < next {
            minima.push(golden_min(&e_of, b - step, b + step));
        }
    }
    // The minimum farthest (in angle) from OI's own β, among those with a plausible error.
    let wrap = |d: f64| {
        (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let second = minima
        .into_iter()
        .filter(|b| wrap(b - b1).abs() > 2.0 * step)
        .map(|b| (b, e_of(b)))
        .filter(|(_, e)| e.is_finite())
        .min_by(|x, y| x.1.total_cmp(&y.1));
    if let Some((b2, _)) = second {
        let (r2, t2, _) = oi_run(&pr, &family(b2));
        if (r2.transpose() * r1).trace() < 3.0 - 1e-6 {
            out.push((r2, t2));
        }
    }
    Some(out)
}

fn golden_min(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..40 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    0.5 * (lo + hi)
}
