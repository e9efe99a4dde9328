//! Geodesic acceleration: the second-order correction of a Schur step.

use handsynth_dualquat::nalgebra::DVector;
use rayon::prelude::*;

use super::normal::{dot6, Normal};
use crate::problem::{Problem, State};

impl Problem {
    /// The gradient `Jᵀ r''` (shared unknowns, then every frame's angles), `r''` the second
    /// directional derivative of the data residuals along the step `(dl, dt)` by a finite
    /// difference of size `h` (prior and penalty rows: treated as linear).
    pub(super) fn geodesic_rhs(
        &self,
        st: &State,
        dl: &[f64],
        dt: &[Vec<f64>],
        h: f64,
    ) -> (DVector<f64>, Vec<DVector<f64>>) {
        let r = self.n_joints();
        let nl = self.n_global();
        let sl: Vec<f64> = dl.iter().map(|x| x * h).collect();
        let stv: Vec<Vec<f64>> = dt
            .iter()
            .map(|d| d.iter().map(|x| x * h).collect())
            .collect();
        let moved = self.retract(st, &sl, &stv);
        let per: Vec<(DVector<f64>, DVector<f64>)> = (0..self.n_frames - 1)
            .into_par_iter()
            .map(|f| {
                let mut gt = DVector::zeros(r);
                let mut gl = DVector::zeros(nl);
                for k in 0..self.n_branches() {
                    let (Some(b0), Some(b1)) =
                        (self.block(st, f, k, true), self.block(&moved, f, k, false))
                    else {
                        continue;
                    };
                    let chain = &self.chains[k];
                    let mut jv = [0.0; 6];
                    for (c, &i) in chain.iter().enumerate() {
                        for q in 0..6 {
                            jv[q] += b0.jt[c][q] * dt[f][i];
                        }
                        if let Some(ac) = self.axis_col[i] {
                            for a in 0..4 {
                                for q in 0..6 {
                                    jv[q] += b0.jl[c][a][q] * dl[4 * ac + a];
                                }
                            }
                        }
                    }
                    let mut rdd = [0.0; 6];
                    for q in 0..6 {
                        rdd[q] = 2.0 / h * ((b1.r[q] - b0.r[q]) / h - jv[q]);
                    }
                    for (c, &i) in chain.iter().enumerate() {
                        gt[i] += dot6(&b0.jt[c], &rdd);
                        if let Some(ac) = self.axis_col[i] {
                            for a in 0..4 {
                                gl[4 * ac + a] += dot6(&b0.jl[c][a], &rdd);
                            }
                        }
                    }
                }
                (gt, gl)
            })
            .collect();
        let mut gl = DVector::zeros(nl);
        let mut gts = Vec::with_capacity(per.len());
        for (gt, g) in per {
            gl += g;
            gts.push(gt);
        }
        (gl, gts)
    }
    /// Adds half the geodesic acceleration (the Schur solve of [`Problem::geodesic_rhs`]'s
    /// right-hand side, same damping) to the step `(dl, dt)`; `true`, and the step left as
    /// it is, when the acceleration is too large against the velocity (`2‖a‖ > 0.75‖v‖`):
    /// the step is then rejected as too curved.
    pub(super) fn geodesic_correct(
        &self,
        n: &Normal,
        st: &State,
        dl: &mut [f64],
        dt: &mut [Vec<f64>],
        lambda: f64,
        fix_angles: bool,
    ) -> bool {
        let (gl, gts) = self.geodesic_rhs(st, dl, dt, 0.1);
        if let Some((al, at, _)) = self.schur_solve(n, Some((&gl, &gts)), lambda, fix_angles) {
            let vn = dl
                .iter()
                .chain(dt.iter().flatten())
                .map(|x| x * x)
                .sum::<f64>();
            let an = al
                .iter()
                .chain(at.iter().flatten())
                .map(|x| x * x)
                .sum::<f64>();
            if 2.0 * an.sqrt() > 0.75 * vn.sqrt() {
                return true;
            }
            for (x, y) in dl.iter_mut().zip(&al) {
                *x += 0.5 * y;
            }
            for (fx, fy) in dt.iter_mut().zip(&at) {
                for (x, y) in fx.iter_mut().zip(fy) {
                    *x += 0.5 * y;
                }
            }
        }
        false
    }
}
