//! The dense paths: the whole damped normal equations (validation), and the
//! finite-difference Jacobian with a dense QR step, as the thesis's MINPACK solver.

use faer::linalg::solvers::{Solve, SolveLstsq};
use faer::{Mat, Side};
use rayon::prelude::*;

use super::normal::{diag_floor, Normal};
use crate::problem::{Prior, Problem, State};

impl Problem {
    /// The same step from the whole system (validation path).
    pub(super) fn dense_step(
        &self,
        n: &Normal,
        lambda: f64,
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
        let nl = n.u.nrows();
        let r = self.n_joints();
        let fc = n.frames.len();
        let dim = nl + fc * r;
        let mut a = Mat::<f64>::zeros(dim, dim);
        let mut g = vec![0.0; dim];
        let mut dg = vec![0.0; dim];
        let umax = (0..nl).map(|i| n.u[(i, i)]).fold(0.0, f64::max);
        for i in 0..nl {
            for j in 0..nl {
                a[(i, j)] = n.u[(i, j)];
            }
            dg[i] = diag_floor(n.u[(i, i)], umax);
            g[i] = n.gl[i];
        }
        for (f, fs) in n.frames.iter().enumerate() {
            let o = nl + f * r;
            let max = (0..r).map(|i| fs.v[(i, i)]).fold(0.0, f64::max);
            for i in 0..r {
                for j in 0..r {
                    a[(o + i, o + j)] = fs.v[(i, j)];
                }
                for l in 0..nl {
                    a[(l, o + i)] = fs.w[(l, i)];
                    a[(o + i, l)] = fs.w[(l, i)];
                }
                dg[o + i] = diag_floor(fs.v[(i, i)], max);
                g[o + i] = fs.gt[i];
            }
        }
        let mut b = Mat::<f64>::zeros(dim, 1);
        for i in 0..dim {
            a[(i, i)] += lambda * dg[i];
            b[(i, 0)] = -g[i];
        }
        let x = a.llt(Side::Lower).ok()?.solve(&b);
        let d: Vec<f64> = (0..dim).map(|i| x[(i, 0)]).collect();
        if !d.iter().all(|v| v.is_finite()) {
            return None;
        }
        let pred: f64 = 0.5
            * (0..dim)
                .map(|i| d[i] * (lambda * dg[i] * d[i] - g[i]))
                .sum::<f64>();
        let dl = d[..nl].to_vec();
        let dt = (0..fc)
            .map(|f| d[nl + f * r..nl + (f + 1) * r].to_vec())
            .collect();
        Some((dl, dt, pred))
    }

    /// All residuals as one vector (data blocks in frame-major order, missing blocks as
    /// zeros, then the prior rows).
    pub(crate) fn residual_vector(&self, st: &State, prior: Option<&Prior>) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.rows_per_frame() * (self.n_frames - 1));
        for f in 0..self.n_frames - 1 {
            for k in 0..self.n_branches() {
                match self.block(st, f, k, false) {
                    Some(b) => out.extend_from_slice(&b.r),
                    None => out.extend_from_slice(&[0.0; 6]),
                }
            }
        }
        if let Some((res, _)) = self.gaussian_rows(st, prior) {
            out.extend(res);
        } else if let Some(p) = prior.filter(|p| p.weight > 0.0) {
            for i in 0..self.n_joints() {
                if self.free[i] {
                    out.extend_from_slice(&self.prior_block(st, p, i).0);
                }
            }
        }
        if let Some((t, w)) = &self.angle_prior {
            for a in &st.angles {
                out.extend(a.iter().zip(t).map(|(x, y)| w.sqrt() * (x - y)));
            }
        }
        if let Some((lo, hi, w, first)) = &self.limit_bounds(st) {
            out.extend(first.iter().map(|e| w.sqrt() * e));
            for a in &st.angles {
                out.extend((0..a.len()).map(|i| w.sqrt() * (a[i] - a[i].clamp(lo[i], hi[i]))));
            }
        }
        out
    }

    pub(super) fn split_step(&self, x: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
        let nl = self.n_global();
        let r = self.n_joints();
        let dl = x[..nl].to_vec();
        let dt = (0..self.n_frames - 1)
            .map(|f| x[nl + f * r..nl + (f + 1) * r].to_vec())
            .collect();
        (dl, dt)
    }

    /// The forward-difference Jacobian (rows: [`Problem::residual_vector`], columns: 4 per
    /// free axis then `r` per frame), as MINPACK's `fdjac2`.
    pub(crate) fn fd_jacobian(&self, st: &State, prior: Option<&Prior>) -> (Vec<f64>, Mat<f64>) {
        let r0 = self.residual_vector(st, prior);
        let nvar = self.n_global() + self.n_joints() * (self.n_frames - 1);
        let h = f64::EPSILON.sqrt();
        let cols: Vec<Vec<f64>> = (0..nvar)
            .into_par_iter()
            .map(|c| {
                let mut x = vec![0.0; nvar];
                x[c] = h;
                let (dl, dt) = self.split_step(&x);
                let s = self.retract(st, &dl, &dt);
                let r1 = self.residual_vector(&s, prior);
                r1.iter().zip(&r0).map(|(a, b)| (a - b) / h).collect()
            })
            .collect();
        let mut j = Mat::<f64>::zeros(r0.len(), nvar);
        for (c, col) in cols.iter().enumerate() {
            for (i, v) in col.iter().enumerate() {
                j[(i, c)] = *v;
            }
        }
        (r0, j)
    }

    /// The MINPACK-style step: least squares on `[J; √λ D] δ = [−r; 0]` by QR.
    pub(super) fn qr_step(
        &self,
        r0: &[f64],
        j: &Mat<f64>,
        lambda: f64,
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
        let (nr, nv) = (j.nrows(), j.ncols());
        let mut a = Mat::<f64>::zeros(nr + nv, nv);
        let mut b = Mat::<f64>::zeros(nr + nv, 1);
        let mut dg = vec![0.0; nv];
        for c in 0..nv {
            let mut s = 0.0;
            for i in 0..nr {
                a[(i, c)] = j[(i, c)];
                s += j[(i, c)] * j[(i, c)];
            }
            dg[c] = s;
        }
        let max = dg.iter().copied().fold(0.0, f64::max);
        for c in 0..nv {
            a[(nr + c, c)] = (lambda * diag_floor(dg[c], max)).sqrt();
        }
        for i in 0..nr {
            b[(i, 0)] = -r0[i];
        }
        let x = a.qr().solve_lstsq(&b);
        let d: Vec<f64> = (0..nv).map(|i| x[(i, 0)]).collect();
        if !d.iter().all(|v| v.is_finite()) {
            return None;
        }
        // Predicted reduction from the linear model: ½(‖r‖² − ‖r + J δ‖²).
        let mut lin = 0.0;
        for i in 0..nr {
            let mut v = r0[i];
            for c in 0..nv {
                v += j[(i, c)] * d[c];
            }
            lin += v * v;
        }
        let r2: f64 = r0.iter().map(|v| v * v).sum();
        let (dl, dt) = self.split_step(&d);
        Some((dl, dt, 0.5 * (r2 - lin)))
    }
}
