//! The analytic normal equations `JᵀJ`, `Jᵀr` in arrow form (one angle block per frame).

use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::problem::{Prior, Problem, State};

/// Per-frame normal equation blocks.
pub(super) struct FrameSys {
    pub(super) v: DMatrix<f64>,
    pub(super) w: DMatrix<f64>,
    pub(super) gt: DVector<f64>,
}

impl FrameSys {
    /// Cholesky factor of `V` with a 1e-12 relative regularisation of its diagonal, so that
    /// a frame whose angles are not all observed can still be eliminated (the undamped
    /// reduced system and its companions, [`Problem::reduced_matrix`]).
    pub(super) fn regularised_cholesky(&self) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
        let r = self.v.nrows();
        let max = (0..r).map(|i| self.v[(i, i)]).fold(0.0, f64::max);
        let mut vd = self.v.clone();
        for i in 0..r {
            vd[(i, i)] += 1e-12 * diag_floor(self.v[(i, i)], max);
        }
        vd.cholesky()
    }
}

/// The normal equations `JᵀJ`, `Jᵀr` in arrow form.
pub(crate) struct Normal {
    pub(super) frames: Vec<FrameSys>,
    pub(crate) u: DMatrix<f64>,
    pub(super) gl: DVector<f64>,
}

/// Frames per partial sum of the normal equations' `U` and of the Schur complement: chunks
/// fixed whatever the number of threads, so the sums are too.
pub(super) const REDUCE_CHUNK: usize = 8;

pub(super) fn diag_floor(d: f64, max: f64) -> f64 {
    d.max(1e-12 * max.max(1.0))
}

pub(super) fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

impl Problem {
    /// Frame `f`'s block of the normal equations (`V`, `W`, its angle gradient), its share
    /// of `U` and of the shared unknowns' gradient added to `u` and `gl`.
    pub(super) fn frame_system(
        &self,
        st: &State,
        f: usize,
        bounds: &Option<crate::problem::Bounds>,
        u: &mut DMatrix<f64>,
        gl: &mut DVector<f64>,
    ) -> FrameSys {
        let r = self.n_joints();
        let nf = 4 * self.n_free();
        let off = self.n_offsets() > 0;
        let nl = self.n_global();
        let all: Vec<usize> = (0..r).collect();
        let mut v = DMatrix::zeros(r, r);
        let mut w = DMatrix::zeros(nl, r);
        let mut gt = DVector::zeros(r);
        for k in 0..self.n_branches() {
            let Some(b) = self.block(st, f, k, true) else {
                continue;
            };
            let chain = &self.chains[k];
            // Column lists for this block.
            let cols: Vec<(usize, usize, usize)> = chain
                .iter()
                .enumerate()
                .filter_map(|(c, &i)| self.axis_col[i].map(|ac| (c, i, ac)))
                .collect();
            for (ca, &ia) in chain.iter().enumerate() {
                let ja = &b.jt[ca];
                gt[ia] += dot6(ja, &b.r);
                for (cb, &ib) in chain.iter().enumerate() {
                    v[(ia, ib)] += dot6(ja, &b.jt[cb]);
                }
                for &(c, _, ac) in &cols {
                    for a in 0..4 {
                        w[(4 * ac + a, ia)] += dot6(&b.jl[c][a], ja);
                    }
                }
            }
            for &(c, _, ac) in &cols {
                for a in 0..4 {
                    let x = &b.jl[c][a];
                    gl[4 * ac + a] += dot6(x, &b.r);
                    for &(c2, _, ac2) in &cols {
                        for a2 in 0..4 {
                            u[(4 * ac + a, 4 * ac2 + a2)] += dot6(x, &b.jl[c2][a2]);
                        }
                    }
                }
            }
        }
        self.add_angle_terms(&st.angles[f], &all, bounds, &mut v, &mut gt, |i, wt, e| {
            if off {
                // ∂/∂c_i of the same residual √w (c_i + Δθ − bound).
                w[(nf + i, i)] += wt;
                u[(nf + i, nf + i)] += wt;
                gl[nf + i] += wt * e;
            }
        });
        FrameSys { v, w, gt }
    }

    /// Assembles the normal equations (analytic Jacobian) at `st`.
    pub(crate) fn normal(&self, st: &State, prior: Option<&Prior>) -> Normal {
        let r = self.n_joints();
        let nf = 4 * self.n_free();
        let off = self.n_offsets() > 0;
        let nl = self.n_global();
        let f_count = self.n_frames - 1;
        let bounds = self.limit_bounds(st);
        // The frames' shares of `U` and `g` are summed in chunks of frames fixed
        // independently of the number of threads (the same sums on any number of threads),
        // one `nl × nl` accumulator per chunk rather than per frame.
        let frame_ids: Vec<usize> = (0..f_count).collect();
        let per_chunk: Vec<(Vec<FrameSys>, DMatrix<f64>, DVector<f64>)> = frame_ids
            .par_chunks(REDUCE_CHUNK)
            .map(|ids| {
                let mut u = DMatrix::zeros(nl, nl);
                let mut gl = DVector::zeros(nl);
                let mut sys = Vec::with_capacity(ids.len());
                for &f in ids {
                    sys.push(self.frame_system(st, f, &bounds, &mut u, &mut gl));
                }
                (sys, u, gl)
            })
            .collect();
        let mut u = DMatrix::zeros(nl, nl);
        let mut gl = DVector::zeros(nl);
        let mut frames = Vec::with_capacity(f_count);
        for (sys, uc, gc) in per_chunk {
            u += uc;
            gl += gc;
            frames.extend(sys);
        }
        if let (true, Some((_, _, wt, first))) = (off, &bounds) {
            for (i, e) in first.iter().enumerate() {
                if *e != 0.0 {
                    u[(nf + i, nf + i)] += wt;
                    gl[nf + i] += wt * e;
                }
            }
        }
        if let Some((res, jac)) = self.gaussian_rows(st, prior) {
            for (e, g) in res.iter().zip(&jac) {
                let nz: Vec<usize> = (0..g.len()).filter(|&c| g[c] != 0.0).collect();
                for &c in &nz {
                    gl[c] += g[c] * e;
                    for &c2 in &nz {
                        u[(c, c2)] += g[c] * g[c2];
                    }
                }
            }
        } else if let Some(p) = prior.filter(|p| p.weight > 0.0) {
            for i in 0..r {
                let Some(ac) = self.axis_col[i] else { continue };
                let (res, j) = self.prior_block(st, p, i);
                for a in 0..4 {
                    gl[4 * ac + a] += dot6(&j[a], &res);
                    for a2 in 0..4 {
                        u[(4 * ac + a, 4 * ac + a2)] += dot6(&j[a], &j[a2]);
                    }
                }
            }
        }
        Normal { frames, u, gl }
    }
}
