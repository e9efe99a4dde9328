//! The square-root Schur step: each frame's angles eliminated by a QR factorisation of its
//! rows ([`LinearSolver::SchurQr`](super::LinearSolver::SchurQr)).

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::normal::diag_floor;
use crate::problem::{Prior, Problem, State};

/// One frame after the QR elimination of its angles: `[R_θ R_θa c_θ]` and the reduced rows
/// `[R̂_a ĉ]` on the shared unknowns.
pub(super) struct FrameQr {
    rt: DMatrix<f64>,
    rta: DMatrix<f64>,
    ct: DVector<f64>,
    red: DMatrix<f64>,
}

/// The Jacobian and residual rows, per frame (`J_θ`, `J_a`, `r`) and global (prior and
/// frame-1 penalty rows on the shared unknowns), for [`LinearSolver::SchurQr`].
pub(crate) struct Rows {
    frames: Vec<(DMatrix<f64>, DMatrix<f64>, DVector<f64>)>,
    global: (DMatrix<f64>, DVector<f64>),
}

impl Problem {
    /// All residual rows and their Jacobian at `st`, grouped for the square-root Schur step.
    pub(crate) fn rows(&self, st: &State, prior: Option<&Prior>) -> Rows {
        let r = self.n_joints();
        let nf = 4 * self.n_free();
        let nl = self.n_global();
        let off = self.n_offsets() > 0;
        let bounds = self.limit_bounds(st);
        let frames = (0..self.n_frames - 1)
            .into_par_iter()
            .map(|f| {
                let mut jt: Vec<Vec<f64>> = Vec::new();
                let mut ja: Vec<Vec<f64>> = Vec::new();
                let mut rr: Vec<f64> = Vec::new();
                for k in 0..self.n_branches() {
                    let Some(b) = self.block(st, f, k, true) else {
                        continue;
                    };
                    for q in 0..6 {
                        let mut t = vec![0.0; r];
                        let mut a = vec![0.0; nl];
                        for (c, &i) in self.chains[k].iter().enumerate() {
                            t[i] = b.jt[c][q];
                            if let Some(ac) = self.axis_col[i] {
                                for x in 0..4 {
                                    a[4 * ac + x] = b.jl[c][x][q];
                                }
                            }
                        }
                        jt.push(t);
                        ja.push(a);
                        rr.push(b.r[q]);
                    }
                }
                if let Some((t0, w)) = &self.angle_prior {
                    for i in 0..r {
                        let mut t = vec![0.0; r];
                        t[i] = w.sqrt();
                        jt.push(t);
                        ja.push(vec![0.0; nl]);
                        rr.push(w.sqrt() * (st.angles[f][i] - t0[i]));
                    }
                }
                if let Some((lo, hi, w, _)) = &bounds {
                    for i in 0..r {
                        let a = st.angles[f][i];
                        let e = a - a.clamp(lo[i], hi[i]);
                        if e != 0.0 {
                            let mut t = vec![0.0; r];
                            t[i] = w.sqrt();
                            let mut g = vec![0.0; nl];
                            if off {
                                g[nf + i] = w.sqrt();
                            }
                            jt.push(t);
                            ja.push(g);
                            rr.push(w.sqrt() * e);
                        }
                    }
                }
                let n = rr.len();
                (
                    DMatrix::from_fn(n, r, |i, j| jt[i][j]),
                    DMatrix::from_fn(n, nl, |i, j| ja[i][j]),
                    DVector::from_vec(rr),
                )
            })
            .collect();
        let mut gj: Vec<Vec<f64>> = Vec::new();
        let mut gr: Vec<f64> = Vec::new();
        if let Some((res, jac)) = self.gaussian_rows(st, prior) {
            gr.extend(res);
            gj.extend(jac);
        } else if let Some(p) = prior.filter(|p| p.weight > 0.0) {
            for i in 0..r {
                let Some(ac) = self.axis_col[i] else { continue };
                let (res, j) = self.prior_block(st, p, i);
                for q in 0..6 {
                    let mut a = vec![0.0; nl];
                    for x in 0..4 {
                        a[4 * ac + x] = j[x][q];
                    }
                    gj.push(a);
                    gr.push(res[q]);
                }
            }
        }
        if let (true, Some((_, _, w, first))) = (off, &bounds) {
            for (i, e) in first.iter().enumerate() {
                if *e != 0.0 {
                    let mut a = vec![0.0; nl];
                    a[nf + i] = w.sqrt();
                    gj.push(a);
                    gr.push(w.sqrt() * e);
                }
            }
        }
        let n = gr.len();
        Rows {
            frames,
            global: (
                DMatrix::from_fn(n, nl, |i, j| gj[i][j]),
                DVector::from_vec(gr),
            ),
        }
    }

    /// The damped step by orthogonal factorisations ([`LinearSolver::SchurQr`]), with the
    /// same Marquardt scaling as [`Problem::schur_step`]; predicted reduction from the linear
    /// model `½(‖r‖² − ‖r + J δ‖²)`.
    pub(super) fn schur_qr_step(
        &self,
        rows: &Rows,
        lambda: f64,
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
        let r = self.n_joints();
        let nl = self.n_global();
        // Column scaling: the diagonal of JᵀJ.
        let mut da = vec![0.0; nl];
        for (_, ja, _) in &rows.frames {
            for c in 0..nl {
                da[c] += ja.column(c).norm_squared();
            }
        }
        for c in 0..nl {
            da[c] += rows.global.0.column(c).norm_squared();
        }
        let amax = da.iter().copied().fold(0.0, f64::max);
        // Per frame: QR of [J_θ J_a r; √(λD) 0 0].
        let elim: Vec<FrameQr> = rows
            .frames
            .par_iter()
            .map(|(jt, ja, rf)| {
                let n = rf.len();
                let dt: Vec<f64> = (0..r).map(|c| jt.column(c).norm_squared()).collect();
                let tmax = dt.iter().copied().fold(0.0, f64::max);
                let cols = r + nl + 1;
                let mut m = DMatrix::<f64>::zeros(n + r, cols);
                m.view_mut((0, 0), (n, r)).copy_from(jt);
                m.view_mut((0, r), (n, nl)).copy_from(ja);
                m.view_mut((0, r + nl), (n, 1)).copy_from(rf);
                for c in 0..r {
                    m[(n + c, c)] = (lambda * diag_floor(dt[c], tmax)).sqrt();
                }
                let rm = m.qr().r();
                let k = rm.nrows();
                let rt = rm.view((0, 0), (r, r)).into_owned();
                let rta = rm.view((0, r), (r, nl)).into_owned();
                let ct = rm.view((0, r + nl), (r, 1)).column(0).into_owned();
                let red = rm.view((r, r), (k - r, nl + 1)).into_owned();
                FrameQr { rt, rta, ct, red }
            })
            .collect();
        let nred: usize = elim.iter().map(|e| e.red.nrows()).sum();
        let ng = rows.global.1.len();
        let total = nred + ng + nl;
        let mut a = Mat::<f64>::zeros(total, nl);
        let mut b = Mat::<f64>::zeros(total, 1);
        let mut o = 0;
        for FrameQr { red, .. } in &elim {
            for i in 0..red.nrows() {
                for j in 0..nl {
                    a[(o + i, j)] = red[(i, j)];
                }
                b[(o + i, 0)] = -red[(i, nl)];
            }
            o += red.nrows();
        }
        for i in 0..ng {
            for j in 0..nl {
                a[(o + i, j)] = rows.global.0[(i, j)];
            }
            b[(o + i, 0)] = -rows.global.1[i];
        }
        o += ng;
        for c in 0..nl {
            a[(o + c, c)] = (lambda * diag_floor(da[c], amax)).sqrt();
        }
        let x = if nl > 0 {
            a.qr().solve_lstsq(&b)
        } else {
            Mat::<f64>::zeros(0, 1)
        };
        let dl: Vec<f64> = (0..nl).map(|i| x[(i, 0)]).collect();
        let dlv = DVector::from_column_slice(&dl);
        let mut dt = Vec::with_capacity(elim.len());
        for FrameQr { rt, rta, ct, .. } in &elim {
            let rhs = -(ct + rta * &dlv);
            let d = rt.solve_upper_triangular(&rhs)?;
            dt.push(d.as_slice().to_vec());
        }
        if !dl.iter().chain(dt.iter().flatten()).all(|v| v.is_finite()) {
            return None;
        }
        let mut before = 0.0;
        let mut after = 0.0;
        for ((jt, ja, rf), d) in rows.frames.iter().zip(&dt) {
            let lin = rf + jt * DVector::from_column_slice(d) + ja * &dlv;
            before += rf.norm_squared();
            after += lin.norm_squared();
        }
        let lin = &rows.global.1 + &rows.global.0 * &dlv;
        before += rows.global.1.norm_squared();
        after += lin.norm_squared();
        Some((dl, dt, 0.5 * (before - after)))
    }
}
