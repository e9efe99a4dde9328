//! The damped step by the Schur complement over the per-frame angles, and the undamped
//! reduced matrix of the shared unknowns.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::elimination::FrameElimination;
use super::normal::{diag_floor, Normal, REDUCE_CHUNK};
use crate::problem::{Problem, State};

impl Problem {
    /// The damped step `(δ_axes, δ_angles per frame)` and the predicted reduction of the
    /// cost, by the Schur complement. `None` when the reduced system is not positive definite.
    pub(super) fn schur_step(
        &self,
        n: &Normal,
        lambda: f64,
        fix_angles: bool,
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
        self.schur_solve(n, None, lambda, fix_angles)
    }

    /// [`Problem::schur_step`] with the gradient (`Jᵀr` of the shared unknowns, then of every
    /// frame's angles) replaced by `grad` when given: the same damped matrix, another
    /// right-hand side (geodesic acceleration).
    pub(super) fn schur_solve(
        &self,
        n: &Normal,
        grad: Option<(&DVector<f64>, &[DVector<f64>])>,
        lambda: f64,
        fix_angles: bool,
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
        let gl = grad.map_or(&n.gl, |g| g.0);
        let gt = |f: usize| grad.map_or(&n.frames[f].gt, |g| &g.1[f]);
        let nl = n.u.nrows();
        let r = self.n_joints();
        let (order, single) = self.elimination_order();
        let elim: Vec<FrameElimination> = n
            .frames
            .par_iter()
            .map(|fs| {
                let max = (0..r).map(|i| fs.v[(i, i)]).fold(0.0, f64::max);
                FrameElimination::new(&fs.v, &order, |i| lambda * diag_floor(fs.v[(i, i)], max))
            })
            .collect::<Option<Vec<_>>>()?;
        // `Σ_j W_j V_j⁻¹ W_jᵀ` and `Σ_j W_j V_j⁻¹ g_j`, summed in chunks of frames fixed
        // independently of the number of threads, the chunks then in order: the same sums,
        // to the last bit, on any number of threads.
        let (z, zg) = if fix_angles {
            (vec![0.0; nl * nl], vec![0.0; nl])
        } else {
            let parts: Vec<(Vec<f64>, Vec<f64>)> = elim
                .par_chunks(REDUCE_CHUNK)
                .enumerate()
                .map(|(c, els)| {
                    let mut z = vec![0.0; nl * nl];
                    let mut zg = vec![0.0; nl];
                    for (k, el) in els.iter().enumerate() {
                        let f = c * REDUCE_CHUNK + k;
                        el.reduce_into(&n.frames[f].w, gt(f), single, &mut z, &mut zg);
                    }
                    (z, zg)
                })
                .collect();
            let mut it = parts.into_iter();
            let (mut z, mut zg) = it.next().unwrap_or((vec![0.0; nl * nl], vec![0.0; nl]));
            for (pz, pg) in it {
                z.iter_mut().zip(&pz).for_each(|(a, b)| *a += b);
                zg.iter_mut().zip(&pg).for_each(|(a, b)| *a += b);
            }
            (z, zg)
        };
        let umax = (0..nl).map(|i| n.u[(i, i)]).fold(0.0, f64::max);
        let s = Mat::<f64>::from_fn(nl, nl, |i, j| {
            let zij = if i <= j { z[i + j * nl] } else { z[j + i * nl] };
            let d = if i == j {
                lambda * diag_floor(n.u[(i, i)], umax)
            } else {
                0.0
            };
            n.u[(i, j)] + d - zij
        });
        let b = Mat::<f64>::from_fn(nl, 1, |i, _| zg[i] - gl[i]);
        let dl: Vec<f64> = if nl > 0 {
            let llt = s.llt(Side::Lower).ok()?;
            let x = llt.solve(&b);
            (0..nl).map(|i| x[(i, 0)]).collect()
        } else {
            Vec::new()
        };
        let dlv = DVector::from_column_slice(&dl);
        let dt: Vec<Vec<f64>> = elim
            .par_iter()
            .zip(&n.frames)
            .enumerate()
            .map(|(f, (el, fs))| {
                if fix_angles {
                    return vec![0.0; r];
                }
                let rhs = -(gt(f) + fs.w.transpose() * &dlv);
                el.solve(&rhs)
            })
            .collect();
        if !dl.iter().chain(dt.iter().flatten()).all(|x| x.is_finite()) {
            return None;
        }
        // Predicted reduction ½ δᵀ(λ D δ − g).
        let mut pred = 0.0;
        for i in 0..nl {
            pred += dl[i] * (lambda * diag_floor(n.u[(i, i)], umax) * dl[i] - gl[i]);
        }
        for (f, (fs, d)) in n.frames.iter().zip(&dt).enumerate() {
            let max = (0..r).map(|i| fs.v[(i, i)]).fold(0.0, f64::max);
            let g = gt(f);
            for i in 0..r {
                pred += d[i] * (lambda * diag_floor(fs.v[(i, i)], max) * d[i] - g[i]);
            }
        }
        Some((dl, dt, 0.5 * pred))
    }
}

impl Problem {
    /// The order in which a frame's angles are eliminated ([`FrameElimination`]): for each
    /// branch in turn the joints used by that branch only, then the joints shared by several
    /// branches (the common chain); and how many come before the shared ones.
    pub(crate) fn elimination_order(&self) -> (Vec<usize>, usize) {
        let r = self.n_joints();
        let uses: Vec<usize> = (0..r)
            .map(|j| self.chains.iter().filter(|c| c.contains(&j)).count())
            .collect();
        let mut order: Vec<usize> = (0..r).filter(|&j| uses[j] == 0).collect();
        for chain in &self.chains {
            order.extend(chain.iter().copied().filter(|&j| uses[j] == 1));
        }
        let single = order.len();
        order.extend((0..r).filter(|&j| uses[j] > 1));
        (order, single)
    }

    /// The reduced (Schur) matrix `U − Σ_j W_j V_j⁻¹ W_jᵀ` without damping (the per-frame
    /// blocks get a 1e-12 relative regularisation so that a frame whose angles are not all
    /// observed can still be eliminated).
    pub(crate) fn reduced_matrix(&self, n: &Normal) -> DMatrix<f64> {
        let mut s = n.u.clone();
        for fs in &n.frames {
            if let Some(ch) = fs.regularised_cholesky() {
                let y = ch.solve(&fs.w.transpose());
                s -= &fs.w * y;
            }
        }
        s
    }

    /// The terms of the noise shared through the first frame's nail poses
    /// ([`crate::quality`]): a pose error `ξ` (rotation vector ·ℓ, translation) of branch
    /// `k`'s frame-1 nail moves every residual block of that branch by `ξ` (to first order at
    /// a fit, where `E ≈ 1`), so the residual noise has the extra columns `u_kc` (1 in
    /// component `c` of every observed block of branch `k`). For each `(k, c)`, branch-major,
    /// with `b = Jᵀ u_kc`: the reduced right-hand side `b_l − Σ_j W_j V_j⁻¹ b_θj` (axis and
    /// offset unknowns) and `Σ_j b_θjᵀ V_j⁻¹ b_θj`. The Gauss-Newton response of the axes to
    /// that column is then `S⁺` times the first, and `u_kcᵀ H u_kc` (`H` the hat matrix) is
    /// the first's `S⁺`-norm plus the second.
    pub(crate) fn shared_first_pose_terms(
        &self,
        st: &State,
        n: &Normal,
    ) -> Vec<(DVector<f64>, f64)> {
        let r = self.n_joints();
        let nl = n.u.nrows();
        let nb = self.n_branches();
        let zero = || vec![(DVector::<f64>::zeros(nl), 0.0); 6 * nb];
        n.frames
            .par_iter()
            .enumerate()
            .map(|(f, fs)| {
                let mut out = zero();
                let Some(ch) = fs.regularised_cholesky() else {
                    return out;
                };
                for k in 0..nb {
                    let Some(b) = self.block(st, f, k, true) else {
                        continue;
                    };
                    let chain = &self.chains[k];
                    for c in 0..6 {
                        let mut bt = DVector::<f64>::zeros(r);
                        let mut bl = DVector::<f64>::zeros(nl);
                        for (ca, &i) in chain.iter().enumerate() {
                            bt[i] += b.jt[ca][c];
                            if let Some(ac) = self.axis_col[i] {
                                for a in 0..4 {
                                    bl[4 * ac + a] += b.jl[ca][a][c];
                                }
                            }
                        }
                        let y = ch.solve(&bt);
                        let (rhs, q) = &mut out[6 * k + c];
                        *rhs += bl - &fs.w * &y;
                        *q += bt.dot(&y);
                    }
                }
                out
            })
            .reduce(zero, |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    x.0 += y.0;
                    x.1 += y.1;
                }
                a
            })
    }
}
