//! Levenberg-Marquardt on the design equations, three ways:
//!
//! * **Schur** (default): the angles of frame `j` touch only frame `j`'s residuals, so the
//!   normal equations are an arrow matrix `[U W; Wᵀ V]` with `V` block diagonal (one
//!   `r × r` block per frame). Each frame's block is factored (Cholesky) and eliminated, as
//!   bundle adjusters do; the reduced system `S = U − Σ_j W_j V_j⁻¹ W_jᵀ` for the `4 r` axis
//!   parameters is solved with faer (Cholesky). Frames are processed in parallel with rayon.
//!   One iteration costs `O(m r³)`: linear in the number of frames.
//! * **Dense**: the same analytic normal equations assembled whole and factored by faer;
//!   for validation.
//! * **Finite differences + dense QR** (`JacobianMode::FiniteDifference`): a forward
//!   difference Jacobian (one residual evaluation per unknown) and a QR factorisation of the
//!   damped least-squares system, as the thesis's MINPACK solver (`lmdif`) does; `O(m²)`
//!   evaluations and `O(m³)` algebra per iteration, for comparison only.
//!
//! Damping is Marquardt's (λ times the diagonal of `JᵀJ`, floored), updated by Nielsen's
//! rule from the gain ratio. The iteration stops on the options of thesis App. D.1.1:
//! tolerance `-t` (relative reduction of the cost and relative step) and iteration limit `-I`.

use std::time::Instant;

use faer::linalg::solvers::{Solve, SolveLstsq};
use faer::{Mat, Side};
use handsynth_dualquat::nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::problem::{Prior, Problem, State};
use crate::Error;

/// How the Jacobian is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum JacobianMode {
    /// Exact derivatives (problem module docs).
    #[default]
    Analytic,
    /// Forward differences, one residual evaluation per unknown (MINPACK `lmdif`).
    #[serde(rename = "fd")]
    FiniteDifference,
}

/// How the damped normal equations are solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LinearSolver {
    /// Eliminate the per-frame angles (Schur complement), solve the reduced axis system.
    #[default]
    Schur,
    /// The whole system at once (Cholesky of `JᵀJ + λD`; with finite differences a QR of the
    /// damped Jacobian, as MINPACK).
    Dense,
    /// The Schur elimination done with orthogonal factorisations instead of normal equations
    /// ("square-root" bundle adjustment): per frame a QR of the damped rows `[J_θ J_a r]`
    /// eliminates the angles, and the stacked reduced rows are solved by QR. The condition
    /// number is that of `J`, not of `JᵀJ`: at the minimal number of frames (a square
    /// system, condition ~1e7) the normal equations cannot resolve the weakest directions in
    /// double precision and LM crawls near the solution; this path does not. About 2-3 times
    /// the work of `Schur` per step.
    #[serde(rename = "schur-qr")]
    SchurQr,
}

/// Options of one Levenberg-Marquardt run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmOptions {
    /// `-t`: stop when the relative reduction of the cost (actual and predicted) or the
    /// relative step is below this.
    pub tolerance: f64,
    /// `-I`: iteration limit.
    pub max_iterations: usize,
    /// Jacobian.
    pub jacobian: JacobianMode,
    /// Linear solver.
    pub linear: LinearSolver,
    /// Initial damping factor λ (relative to the diagonal).
    pub initial_lambda: f64,
    /// Stop when the cost (½ Σ r², mm²) falls below this.
    pub cost_floor: f64,
    /// Inner iterations (as Ceres's `use_inner_iterations`, a nonlinear variable
    /// projection): after every step, each frame's angles are re-optimised with the axes
    /// held, by up to this many damped Gauss-Newton iterations per frame (frames in
    /// parallel). 0: off. This keeps the angles at their optimum for the current axes, so
    /// the outer iteration effectively minimises over the axes alone, whose basin is much
    /// larger than the joint problem's.
    #[serde(default)]
    pub inner_iterations: usize,
    /// Hold the angles: steps move the axes only.
    #[serde(default)]
    pub fix_angles: bool,
    /// Geodesic acceleration (Transtrum & Sethna, 2012): add to every step `v` the
    /// second-order correction `a/2`, `a` solving the same damped system with the residuals'
    /// second directional derivative along `v` (one finite difference, one extra residual
    /// evaluation per step), and reject steps with `2‖a‖/‖v‖ > 0.75`. It lets LM follow
    /// narrow curved valleys and converge where the Jacobian is nearly singular. Schur
    /// solver only.
    #[serde(default)]
    pub geodesic: bool,
    /// Plateau stop: end the run (as [`Termination::SmallReduction`]) when the cost fell by
    /// less than `plateau_reduction` (relative) over the last `plateau_window` iterations.
    /// 0: off. The solve's basin hopping ends runs this way: a run that creeps
    /// along a plateau is better replaced by the next hop (measured: ~40 % of a solve's
    /// iterations were 200-iteration runs that lowered the cost by less than 1 %).
    #[serde(default)]
    pub plateau_window: usize,
    /// See `plateau_window`.
    #[serde(default)]
    pub plateau_reduction: f64,
    /// Smallest factor by which an accepted step lowers the damping λ (Nielsen's rule
    /// `λ ← λ · max(this, 1 − (2ρ − 1)³)`, ρ the ratio of actual to predicted reduction;
    /// the classic value and the default is 1/3). A smaller factor (0.1) shortens the hops
    /// and scaled attempts of a solve, not its prior-free final runs; with the shorter prior
    /// schedule it is faster at 50 frames but recovers fewer subjects near the minimal number
    /// of frames (BENCHMARKS.md, "Synthesis: recovery from the nominal hand").
    #[serde(default = "default_lambda_decrease")]
    pub lambda_decrease: f64,
}

fn default_lambda_decrease() -> f64 {
    1.0 / 3.0
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 200,
            jacobian: JacobianMode::Analytic,
            linear: LinearSolver::Schur,
            initial_lambda: 1e-3,
            cost_floor: 1e-24,
            inner_iterations: 0,
            fix_angles: false,
            geodesic: false,
            plateau_window: 0,
            plateau_reduction: 0.0,
            lambda_decrease: default_lambda_decrease(),
        }
    }
}

impl LmOptions {
    /// The thesis's MINPACK settings: finite differences, dense QR, MINPACK's default
    /// tolerance `sqrt(ε) ≈ 1.49e-8` and `100 (n + 1)` evaluations (here as iterations).
    pub fn thesis() -> Self {
        Self {
            tolerance: 1.49012e-8,
            max_iterations: 100,
            jacobian: JacobianMode::FiniteDifference,
            linear: LinearSolver::Dense,
            ..Self::default()
        }
    }

    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "tolerance must be in (0, 1), got {}",
                self.tolerance
            )));
        }
        if self.max_iterations == 0 {
            return Err(Error::InvalidOptions(
                "the iteration limit must be at least 1".into(),
            ));
        }
        if !(self.initial_lambda > 0.0 && self.initial_lambda.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "initial damping must be positive, got {}",
                self.initial_lambda
            )));
        }
        if !(0.0..1.0).contains(&self.plateau_reduction) {
            return Err(Error::InvalidOptions(format!(
                "the plateau reduction must be in [0, 1), got {}",
                self.plateau_reduction
            )));
        }
        if !(self.lambda_decrease > 0.0 && self.lambda_decrease < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "the damping decrease factor must be in (0, 1), got {}",
                self.lambda_decrease
            )));
        }
        if !(self.cost_floor >= 0.0) {
            return Err(Error::InvalidOptions(format!(
                "cost floor must be non-negative, got {}",
                self.cost_floor
            )));
        }
        Ok(())
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The cost fell below `cost_floor` (an exact solution).
    SmallCost,
    /// Relative reduction of the cost below the tolerance.
    SmallReduction,
    /// Relative step below the tolerance.
    SmallStep,
    /// The iteration limit was reached.
    MaxIterations,
    /// No step reduced the cost even with very large damping.
    Stalled,
    /// The observer asked to stop.
    Stopped,
}

impl Termination {
    /// True for the outcomes that mean "at a minimum".
    pub fn converged(self) -> bool {
        matches!(
            self,
            Termination::SmallCost | Termination::SmallReduction | Termination::SmallStep
        )
    }
}

/// One iteration, as passed to the observer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Iteration {
    /// Iteration number (1-based).
    pub iteration: usize,
    /// Cost `½ Σ r²` after the iteration.
    pub cost: f64,
    /// Damping after the iteration.
    pub lambda: f64,
    /// Norm of the accepted step (0 when rejected).
    pub step_norm: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Seconds since the start of the run.
    pub seconds: f64,
}

/// What the observer tells the solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop now, keeping the best state so far.
    Stop,
}

/// The outcome of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmSummary {
    /// Iterations done.
    pub iterations: usize,
    /// Cost at the start.
    pub initial_cost: f64,
    /// Cost at the end.
    pub final_cost: f64,
    /// Why it stopped.
    pub termination: Termination,
    /// Wall time, s.
    pub seconds: f64,
    /// Every iteration.
    pub history: Vec<Iteration>,
}

/// Per-frame normal equation blocks.
struct FrameSys {
    v: DMatrix<f64>,
    w: DMatrix<f64>,
    gt: DVector<f64>,
}

impl FrameSys {
    /// Cholesky factor of `V` with a 1e-12 relative regularisation of its diagonal, so that
    /// a frame whose angles are not all observed can still be eliminated (the undamped
    /// reduced system and its companions, [`Problem::reduced_matrix`]).
    fn regularised_cholesky(&self) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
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
    frames: Vec<FrameSys>,
    pub(crate) u: DMatrix<f64>,
    gl: DVector<f64>,
}

/// Frames per partial sum of the normal equations' `U` and of the Schur complement: chunks
/// fixed whatever the number of threads, so the sums are too.
const REDUCE_CHUNK: usize = 8;

fn diag_floor(d: f64, max: f64) -> f64 {
    d.max(1e-12 * max.max(1.0))
}

impl Problem {
    /// Frame `f`'s block of the normal equations (`V`, `W`, its angle gradient), its share
    /// of `U` and of the shared unknowns' gradient added to `u` and `gl`.
    fn frame_system(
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

    /// The damped step `(δ_axes, δ_angles per frame)` and the predicted reduction of the
    /// cost, by the Schur complement. `None` when the reduced system is not positive definite.
    fn schur_step(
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
    fn schur_solve(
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

    /// The same step from the whole system (validation path).
    fn dense_step(&self, n: &Normal, lambda: f64) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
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

    fn split_step(&self, x: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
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
    fn qr_step(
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

/// An inner (per-frame angle) iteration that lowers its frame's cost by this relative amount
/// or less ends that frame's iterations. The inner iterations converge only linearly on the
/// non-zero residuals of the runs with the prior on, and are about a third of a solve's work;
/// a looser stop (1e-9) makes a solve faster but loses subjects in the recovery benchmark,
/// most near the minimal number of frames, so the stop is tight.
const INNER_REL_IMPROVEMENT: f64 = 1e-14;

impl Problem {
    /// Adds one frame's angle-prior and joint-range terms of the joints `vars` to its angle
    /// block `v` and gradient `g` (row `l` for joint `vars[l]`) at angles `th`; `active(i, w,
    /// excess)` is called for every joint beyond its range (the caller adds the coupling to
    /// the offsets).
    fn add_angle_terms(
        &self,
        th: &[f64],
        vars: &[usize],
        bounds: &Option<crate::problem::Bounds>,
        v: &mut DMatrix<f64>,
        g: &mut DVector<f64>,
        mut active: impl FnMut(usize, f64, f64),
    ) {
        if let Some((t, w)) = &self.angle_prior {
            for (l, &i) in vars.iter().enumerate() {
                v[(l, l)] += w;
                g[l] += w * (th[i] - t[i]);
            }
        }
        if let Some((lo, hi, w, _)) = bounds {
            for (l, &i) in vars.iter().enumerate() {
                let e = th[i] - th[i].clamp(lo[i], hi[i]);
                if e != 0.0 {
                    v[(l, l)] += w;
                    g[l] += w * e;
                    active(i, *w, e);
                }
            }
        }
    }

    /// Sum of squares of relative frame `f`'s terms (data, angle prior, joint-range penalty)
    /// at angles `th`: the data of `branch` only when given, the angle terms of the joints
    /// `vars`.
    fn frame_sq(
        &self,
        axes: &[crate::Axis],
        th: &[f64],
        f: usize,
        bounds: &Option<crate::problem::Bounds>,
        branch: Option<usize>,
        vars: &[usize],
    ) -> f64 {
        let mut c = 0.0;
        for k in 0..self.n_branches() {
            if branch.is_some_and(|b| b != k) {
                continue;
            }
            if let Some(b) = self.block_at(axes, th, f, k, false, false) {
                c += b.r.iter().map(|x| x * x).sum::<f64>();
            }
        }
        if let Some((t, w)) = &self.angle_prior {
            c += w * vars
                .iter()
                .map(|&i| (th[i] - t[i]) * (th[i] - t[i]))
                .sum::<f64>();
        }
        if let Some((lo, hi, w, _)) = bounds {
            for &i in vars {
                let e = th[i] - th[i].clamp(lo[i], hi[i]);
                c += w * e * e;
            }
        }
        c
    }

    /// Damped Gauss-Newton on relative frame `f`'s angles alone from `th0`, axes held: up
    /// to `iterations` steps, each accepted only when it lowers the frame's cost, ending
    /// after a step that lowers it by a relative [`INNER_REL_IMPROVEMENT`] or less. With
    /// `sub`, only that branch's own joints move and only its terms count (the other angles
    /// held).
    /// Returns the angles and their sum of squares ([`Problem::frame_sq`]).
    fn optimise_frame(
        &self,
        axes: &[crate::Axis],
        th0: &[f64],
        f: usize,
        bounds: &Option<crate::problem::Bounds>,
        iterations: usize,
        sub: Option<&FrameSub>,
    ) -> (Vec<f64>, f64) {
        let r = self.n_joints();
        let all: Vec<usize>;
        let vars: &[usize] = match sub {
            Some(s) => &s.joints,
            None => {
                all = (0..r).collect();
                &all
            }
        };
        let branch = sub.map(|s| s.branch);
        // Global joint index -> row of the step (every joint, or the branch's own).
        let mut loc: Vec<Option<usize>> = vec![None; r];
        for (l, &i) in vars.iter().enumerate() {
            loc[i] = Some(l);
        }
        let n = vars.len();
        let mut th = th0.to_vec();
        let mut c = self.frame_sq(axes, &th, f, bounds, branch, vars);
        let mut mu = 1e-8;
        let mut it = 0;
        while it < iterations && c > 1e-30 {
            it += 1;
            let mut v = DMatrix::<f64>::zeros(n, n);
            let mut g = DVector::<f64>::zeros(n);
            for k in 0..self.n_branches() {
                if branch.is_some_and(|b| b != k) {
                    continue;
                }
                let Some(b) = self.block_at(axes, &th, f, k, true, false) else {
                    continue;
                };
                let chain = &self.chains[k];
                for (ca, &ia) in chain.iter().enumerate() {
                    let Some(la) = loc[ia] else { continue };
                    g[la] += dot6(&b.jt[ca], &b.r);
                    for (cb, &ib) in chain.iter().enumerate() {
                        if let Some(lb) = loc[ib] {
                            v[(la, lb)] += dot6(&b.jt[ca], &b.jt[cb]);
                        }
                    }
                }
            }
            self.add_angle_terms(&th, vars, bounds, &mut v, &mut g, |_, _, _| {});
            let max = (0..n).map(|i| v[(i, i)]).fold(0.0, f64::max);
            let mut improved = false;
            for _ in 0..8 {
                let mut vd = v.clone();
                for i in 0..n {
                    vd[(i, i)] += mu * diag_floor(v[(i, i)], max);
                }
                let Some(ch) = vd.cholesky() else {
                    mu *= 10.0;
                    continue;
                };
                let d = ch.solve(&(-&g));
                let mut cand = th.clone();
                for (l, &i) in vars.iter().enumerate() {
                    cand[i] += d[l];
                }
                let c2 = self.frame_sq(axes, &cand, f, bounds, branch, vars);
                if c2.is_finite() && c2 < c {
                    let rel = (c - c2) / c;
                    th = cand;
                    c = c2;
                    mu = (mu * 0.1).max(1e-12);
                    improved = rel > INNER_REL_IMPROVEMENT;
                    break;
                }
                mu *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (th, c)
    }

    /// Re-optimises every frame's angles with the axes held: up to `iterations` damped
    /// Gauss-Newton steps per frame, each accepted only when it lowers that frame's cost
    /// (so the total cost never rises). Frames in parallel.
    pub fn optimise_angles(&self, st: State, iterations: usize) -> State {
        self.optimise_angles_from(st, &[], iterations)
    }

    /// Every branch with joints of its own (in no other branch's chain), and those joints.
    fn own_joints(&self) -> Vec<FrameSub> {
        let r = self.n_joints();
        let mut uses = vec![0usize; r];
        for (k, ch) in self.chains.iter().enumerate() {
            if self.active[k] {
                for &i in ch {
                    uses[i] += 1;
                }
            }
        }
        (0..self.n_branches())
            .filter(|&k| self.active[k])
            .map(|k| FrameSub {
                branch: k,
                joints: self.chains[k]
                    .iter()
                    .copied()
                    .filter(|&i| uses[i] == 1)
                    .collect(),
            })
            .filter(|s| !s.joints.is_empty())
            .collect()
    }

    /// [`Problem::optimise_angles`] from several starting points per frame: the frame's
    /// current angles and every vector of `starts` (a global search over each frame's
    /// inverse kinematics, whose nearly planar finger chains have several local solutions);
    /// the lowest cost wins, so the total never rises. Whole-frame starts: every joint of
    /// the frame from the same vector ([`Problem::optimise_angles_split`] with
    /// `per_branch` false).
    pub fn optimise_angles_from(&self, st: State, starts: &[Vec<f64>], iterations: usize) -> State {
        self.optimise_angles_split(st, starts, iterations, false)
    }

    /// [`Problem::optimise_angles_from`], with `per_branch`: every branch's own joints (those
    /// in no other branch's chain) are started from each vector of `starts` with the shared
    /// joints held at the frame's locally re-optimised angles. With the shared joints held
    /// the frame's cost separates by branch, so each branch is a small independent problem
    /// (one branch's residual, 4-5 joints for a finger) and the best start of every branch
    /// is kept independently: 16 starts search 16⁵ combinations of the five fingers'
    /// basins. The whole frame is then polished from that combination; the lowest cost
    /// wins, so the total never rises. A wrong basin of the shared joints themselves is not
    /// left this way (whole-frame starts can; in the unit test below one frame of seven).
    /// In the recovery benchmark these starts recover at least as many subjects as
    /// whole-frame starts, in less time; mixing in whole-frame starts (for the wrist's
    /// basins) recovered fewer at the minimal number of frames.
    pub fn optimise_angles_split(
        &self,
        st: State,
        starts: &[Vec<f64>],
        iterations: usize,
        per_branch: bool,
    ) -> State {
        if iterations == 0 {
            return st;
        }
        let axes = &st.axes;
        let bounds = self.limit_bounds(&st);
        let subs = if per_branch {
            self.own_joints()
        } else {
            Vec::new()
        };
        let angles: Vec<Vec<f64>> = st
            .angles
            .par_iter()
            .enumerate()
            .map(|(f, th0)| {
                let mut best = self.optimise_frame(axes, th0, f, &bounds, iterations, None);
                if !per_branch {
                    for s in starts {
                        let cand = self.optimise_frame(axes, s, f, &bounds, iterations, None);
                        if cand.1 < best.1 {
                            best = cand;
                        }
                    }
                    return best.0;
                }
                if starts.is_empty() {
                    return best.0;
                }
                let mut comb = best.0.clone();
                for sub in &subs {
                    let mut kept = (
                        comb.clone(),
                        self.frame_sq(axes, &comb, f, &bounds, Some(sub.branch), &sub.joints),
                    );
                    for s in starts {
                        let mut th = comb.clone();
                        for &i in &sub.joints {
                            th[i] = s[i];
                        }
                        let cand =
                            self.optimise_frame(axes, &th, f, &bounds, iterations, Some(sub));
                        if cand.1 < kept.1 {
                            kept = cand;
                        }
                    }
                    for &i in &sub.joints {
                        comb[i] = kept.0[i];
                    }
                }
                let cand = self.optimise_frame(axes, &comb, f, &bounds, iterations, None);
                if cand.1 < best.1 {
                    best = cand;
                }
                best.0
            })
            .collect();
        State {
            axes: st.axes,
            angles,
            offsets: st.offsets,
        }
    }
}

/// A sub-problem of one frame's angles: one branch's terms and the joints of its own.
struct FrameSub {
    branch: usize,
    joints: Vec<usize>,
}

impl Problem {
    /// The gradient `Jᵀ r''` (shared unknowns, then every frame's angles), `r''` the second
    /// directional derivative of the data residuals along the step `(dl, dt)` by a finite
    /// difference of size `h` (prior and penalty rows: treated as linear).
    fn geodesic_rhs(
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
}

/// One frame after the QR elimination of its angles: `[R_θ R_θa c_θ]` and the reduced rows
/// `[R̂_a ĉ]` on the shared unknowns.
struct FrameQr {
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
    fn schur_qr_step(&self, rows: &Rows, lambda: f64) -> Option<(Vec<f64>, Vec<Vec<f64>>, f64)> {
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

/// One frame's angles eliminated: the damped block `V + λD` in the [`Problem::elimination_order`]
/// (joints of one branch only, branch by branch, then the shared ones), and its Cholesky
/// factor `L`. For a tree whose branches share one common chain that block is an arrowhead
/// (a finger's angles couple only with their own and the common chain's), so `L` has no fill
/// outside it: `Y = L⁻¹ Wᵀ` keeps each finger axis's column to its finger's rows and the
/// shared rows, and `W V⁻¹ Wᵀ = YᵀY` is summed over those rows only.
struct FrameElimination {
    ch: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    order: Vec<usize>,
}

impl FrameElimination {
    /// Factors `v` with `damp(i)` added to joint `i`'s diagonal; `None` when not positive
    /// definite.
    fn new(v: &DMatrix<f64>, order: &[usize], damp: impl Fn(usize) -> f64) -> Option<Self> {
        let r = order.len();
        let mut vp = DMatrix::from_fn(r, r, |a, b| v[(order[a], order[b])]);
        for (a, &i) in order.iter().enumerate() {
            vp[(a, a)] += damp(i);
        }
        Some(Self {
            ch: vp.cholesky()?,
            order: order.to_vec(),
        })
    }

    /// Adds `W V⁻¹ Wᵀ` (its upper triangle, column-major `nl × nl`, into `z`) and `W V⁻¹ g`
    /// (into `zg`); the first `single` rows of the order are the joints of one branch only.
    /// The zeros are skipped, not multiplied: `Y = L⁻¹ Wᵀ` is formed by a forward
    /// substitution that starts at each column's first non-zero row and skips the rows of
    /// `L` that are zero below the diagonal (the other branches' rows, for a common chain),
    /// and `YᵀY` sums each pair of columns over the shared rows and the overlap of their
    /// single-branch rows only. The same sums as the dense `L⁻¹` and `YᵀY` without their
    /// zero terms, added in another order.
    fn reduce_into(
        &self,
        w: &DMatrix<f64>,
        g: &DVector<f64>,
        single: usize,
        z: &mut [f64],
        zg: &mut [f64],
    ) {
        let (r, nl) = (self.order.len(), w.nrows());
        let l = self.ch.l_dirty();
        // Per column `i` of L, the end of its non-zero rows among the single-branch ones.
        let l_end: Vec<usize> = (0..r)
            .map(|i| {
                if i + 1 >= single {
                    return single.max(i + 1);
                }
                (i + 1..single)
                    .rev()
                    .find(|&a| l[(a, i)] != 0.0)
                    .map_or(i + 1, |a| a + 1)
            })
            .collect();
        let forward = |b: &mut [f64]| {
            for i in 0..r {
                if b[i] == 0.0 {
                    continue;
                }
                let x = b[i] / l[(i, i)];
                b[i] = x;
                let lc = &l.as_slice()[i * r..(i + 1) * r];
                for a in i + 1..l_end[i] {
                    b[a] -= lc[a] * x;
                }
                for a in single.max(i + 1)..r {
                    b[a] -= lc[a] * x;
                }
            }
        };
        // `Wᵀ` in the elimination order, read a column of `W` (one joint) at a time.
        let mut ys = vec![0.0; r * nl];
        for (a, &i) in self.order.iter().enumerate() {
            for (q, x) in w.column(i).iter().enumerate() {
                ys[q * r + a] = *x;
            }
        }
        for c in ys.chunks_exact_mut(r) {
            forward(c);
        }
        let mut gp: Vec<f64> = self.order.iter().map(|&i| g[i]).collect();
        forward(&mut gp);
        let col = |q: usize| &ys[q * r..(q + 1) * r];
        // The non-zero columns, and per column the span of its non-zero single-branch rows.
        let nz: Vec<usize> = (0..nl)
            .filter(|&q| col(q).iter().any(|x| *x != 0.0))
            .collect();
        let span: Vec<(usize, usize)> = (0..nl)
            .map(|q| {
                let c = &col(q)[..single];
                match c.iter().position(|x| *x != 0.0) {
                    Some(lo) => (lo, c.iter().rposition(|x| *x != 0.0).map_or(lo, |h| h + 1)),
                    None => (0, 0),
                }
            })
            .collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        // The shared rows (every column may have them): one rank-1 update per row, the
        // row copied contiguous so that the update vectorises.
        let mut row = vec![0.0; nl];
        for a in single..r {
            for (q, x) in row.iter_mut().enumerate() {
                *x = ys[q * r + a];
            }
            for &q in &nz {
                let v = row[q];
                if v != 0.0 {
                    let out = &mut z[q * nl..q * nl + q + 1];
                    for (o, x) in out.iter_mut().zip(&row[..=q]) {
                        *o += x * v;
                    }
                }
            }
        }
        // The single-branch rows: only pairs of columns whose spans overlap.
        for (k, &q) in nz.iter().enumerate() {
            let cq = col(q);
            let (lq, hq) = span[q];
            if lq < hq {
                let out = &mut z[q * nl..(q + 1) * nl];
                for &p in &nz[..=k] {
                    let (lo, hi) = (span[p].0.max(lq), span[p].1.min(hq));
                    if lo < hi {
                        out[p] += dot(&col(p)[lo..hi], &cq[lo..hi]);
                    }
                }
            }
            zg[q] += dot(cq, &gp);
        }
    }

    /// `V⁻¹ rhs` (rhs and result in joint order).
    fn solve(&self, rhs: &DVector<f64>) -> Vec<f64> {
        let r = self.order.len();
        let xp = self
            .ch
            .solve(&DVector::from_fn(r, |a, _| rhs[self.order[a]]));
        let mut x = vec![0.0; r];
        for (a, &i) in self.order.iter().enumerate() {
            x[i] = xp[a];
        }
        x
    }
}

fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

fn state_norm(st: &State) -> f64 {
    let mut s = 0.0;
    for a in &st.axes {
        s += a.point.norm_squared() + 1.0;
    }
    for f in &st.angles {
        s += f.iter().map(|x| x * x).sum::<f64>();
    }
    s.sqrt()
}

/// Runs Levenberg-Marquardt from `st`. `observer` sees every iteration and may stop the run;
/// the best state so far is returned either way.
pub fn levenberg_marquardt(
    problem: &Problem,
    st: State,
    prior: Option<&Prior>,
    opts: &LmOptions,
    observer: &mut dyn FnMut(&Iteration) -> Control,
) -> Result<(State, LmSummary), Error> {
    opts.validate()?;
    let start = Instant::now();
    let mut st = st;
    if problem.n_offsets() > 0 && st.offsets.len() != problem.n_joints() {
        st.offsets = problem.optimal_offsets(&st);
    } else if problem.n_offsets() == 0 {
        st.offsets.clear();
    }
    let mut st = problem.optimise_angles(st, opts.inner_iterations);
    let mut cost = problem.cost(&st, prior);
    if !cost.is_finite() {
        return Err(Error::Numerical(
            "the initial cost is not finite (degenerate poses or axes)".into(),
        ));
    }
    let initial_cost = cost;
    let mut lambda = opts.initial_lambda;
    let mut nu = 2.0;
    let mut history = Vec::new();
    let mut termination = Termination::MaxIterations;
    let mut it = 0;
    let mut need_jac = true;
    let mut normal = None;
    let mut rows: Option<Rows> = None;
    let mut fd: Option<(Vec<f64>, Mat<f64>)> = None;
    while it < opts.max_iterations {
        if cost <= opts.cost_floor {
            termination = Termination::SmallCost;
            break;
        }
        if need_jac {
            match opts.jacobian {
                JacobianMode::Analytic if opts.linear == LinearSolver::SchurQr => {
                    rows = Some(problem.rows(&st, prior));
                }
                JacobianMode::Analytic => normal = Some(problem.normal(&st, prior)),
                JacobianMode::FiniteDifference => fd = Some(problem.fd_jacobian(&st, prior)),
            }
            need_jac = false;
        }
        it += 1;
        let step = match (opts.jacobian, opts.linear) {
            (JacobianMode::Analytic, LinearSolver::Schur) => normal
                .as_ref()
                .and_then(|n| problem.schur_step(n, lambda, opts.fix_angles)),
            (JacobianMode::Analytic, LinearSolver::Dense) => normal
                .as_ref()
                .and_then(|n| problem.dense_step(n, lambda)),
            (JacobianMode::Analytic, LinearSolver::SchurQr) => rows
                .as_ref()
                .and_then(|r| problem.schur_qr_step(r, lambda)),
            (JacobianMode::FiniteDifference, LinearSolver::Dense) => fd
                .as_ref()
                .and_then(|(r0, j)| problem.qr_step(r0, j, lambda)),
            (JacobianMode::FiniteDifference, LinearSolver::Schur | LinearSolver::SchurQr) => {
                return Err(Error::InvalidOptions(
                    "the finite-difference Jacobian is only available with the dense solver (--jacobian fd --linear dense)".into(),
                ))
            }
        };
        let mut rec = Iteration {
            iteration: it,
            cost,
            lambda,
            step_norm: 0.0,
            accepted: false,
            seconds: 0.0,
        };
        let mut stop_reason = None;
        match step {
            Some((dl, dt, pred)) => {
                let mut dl = dl;
                let mut dt = dt;
                let mut too_curved = false;
                if opts.geodesic && opts.linear == LinearSolver::Schur {
                    if let Some(n) = normal.as_ref() {
                        let (gl, gts) = problem.geodesic_rhs(&st, &dl, &dt, 0.1);
                        if let Some((al, at, _)) =
                            problem.schur_solve(n, Some((&gl, &gts)), lambda, opts.fix_angles)
                        {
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
                                too_curved = true;
                            } else {
                                for (x, y) in dl.iter_mut().zip(&al) {
                                    *x += 0.5 * y;
                                }
                                for (fx, fy) in dt.iter_mut().zip(&at) {
                                    for (x, y) in fx.iter_mut().zip(fy) {
                                        *x += 0.5 * y;
                                    }
                                }
                            }
                        }
                    }
                }
                let cand =
                    problem.optimise_angles(problem.retract(&st, &dl, &dt), opts.inner_iterations);
                let c_new = if too_curved {
                    f64::INFINITY
                } else {
                    problem.cost(&cand, prior)
                };
                let rho = if pred > 0.0 {
                    (cost - c_new) / pred
                } else {
                    -1.0
                };
                let step_norm = dl
                    .iter()
                    .chain(dt.iter().flatten())
                    .map(|x| x * x)
                    .sum::<f64>()
                    .sqrt();
                if c_new.is_finite() && c_new < cost && rho > 0.0 {
                    let rel = (cost - c_new) / cost;
                    let rel_pred = pred / cost;
                    st = cand;
                    cost = c_new;
                    lambda *= opts.lambda_decrease.max(1.0 - (2.0 * rho - 1.0).powi(3));
                    lambda = lambda.max(1e-15);
                    nu = 2.0;
                    need_jac = true;
                    rec.accepted = true;
                    rec.step_norm = step_norm;
                    if cost <= opts.cost_floor {
                        stop_reason = Some(Termination::SmallCost);
                    } else if rel <= opts.tolerance && rel_pred <= opts.tolerance {
                        stop_reason = Some(Termination::SmallReduction);
                    } else if step_norm <= opts.tolerance * (1.0 + state_norm(&st)) {
                        if lambda <= 1e-9 {
                            stop_reason = Some(Termination::SmallStep);
                        } else {
                            // A small step under strong damping is not convergence: the
                            // damping may be what holds it back along a sloppy direction.
                            lambda = (lambda * 1e-3).max(1e-15);
                        }
                    }
                } else {
                    lambda *= nu;
                    nu *= 2.0;
                    if step_norm <= opts.tolerance * (1.0 + state_norm(&st)) {
                        stop_reason = Some(Termination::SmallStep);
                    }
                }
            }
            None => {
                lambda *= nu;
                nu *= 2.0;
            }
        }
        if lambda > 1e16 && stop_reason.is_none() {
            stop_reason = Some(Termination::Stalled);
        }
        rec.cost = cost;
        rec.lambda = lambda;
        rec.seconds = start.elapsed().as_secs_f64();
        let ctl = observer(&rec);
        history.push(rec);
        let pw = opts.plateau_window;
        if stop_reason.is_none() && pw > 0 && history.len() > pw {
            let old = history[history.len() - 1 - pw].cost;
            if old - cost <= opts.plateau_reduction * old {
                stop_reason = Some(Termination::SmallReduction);
            }
        }
        if let Some(t) = stop_reason {
            termination = t;
            break;
        }
        if ctl == Control::Stop {
            termination = Termination::Stopped;
            break;
        }
    }
    if it == 0 && cost <= opts.cost_floor {
        termination = Termination::SmallCost;
    }
    Ok((
        st,
        LmSummary {
            iterations: it,
            initial_cost,
            final_cost: cost,
            termination,
            seconds: start.elapsed().as_secs_f64(),
            history,
        },
    ))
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

impl Problem {
    /// The analytic Jacobian as a dense matrix, in the layout of `Problem::fd_jacobian`
    /// (rows: data blocks frame-major, 6 per branch; columns: 4 per free axis, then `r` per
    /// frame). Without priors. For tests and small problems.
    pub fn jacobian_dense(&self, st: &State) -> Mat<f64> {
        let r = self.n_joints();
        let nl = 4 * self.n_free();
        let fc = self.n_frames - 1;
        let nb = self.n_branches();
        let mut j = Mat::<f64>::zeros(6 * nb * fc, nl + r * fc);
        for f in 0..fc {
            for k in 0..nb {
                let Some(b) = self.block(st, f, k, true) else {
                    continue;
                };
                let row = 6 * (f * nb + k);
                for (c, &i) in self.chains[k].iter().enumerate() {
                    for q in 0..6 {
                        j[(row + q, nl + f * r + i)] = b.jt[c][q];
                    }
                    if let Some(ac) = self.axis_col[i] {
                        for a in 0..4 {
                            for q in 0..6 {
                                j[(row + q, 4 * ac + a)] = b.jl[c][a][q];
                            }
                        }
                    }
                }
            }
        }
        j
    }

    /// The central-difference Jacobian of the data residuals (step `h` in the chart), in
    /// the layout of [`Problem::jacobian_dense`]. For tests.
    pub fn central_jacobian(&self, st: &State, h: f64) -> Mat<f64> {
        let nvar = 4 * self.n_free() + self.n_joints() * (self.n_frames - 1);
        let n0 = self.residual_vector(st, None).len();
        let mut j = Mat::<f64>::zeros(n0, nvar);
        for c in 0..nvar {
            let mut x = vec![0.0; nvar];
            x[c] = h;
            let (dl, dt) = self.split_step(&x);
            let rp = self.residual_vector(&self.retract(st, &dl, &dt), None);
            x[c] = -h;
            let (dl, dt) = self.split_step(&x);
            let rm = self.residual_vector(&self.retract(st, &dl, &dt), None);
            for i in 0..n0 {
                j[(i, c)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        j
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use handsynth_kinematics::nominal_hand;
    use rand::{Rng, SeedableRng};

    /// A nominal-hand problem at random angles, with the relative range penalty on and a
    /// state whose angles are perturbed so that some exceed their ranges.
    fn setup() -> (Problem, State) {
        let h = nominal_hand();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (q, task) = crate::test_support::random_task(&h, 8, &mut rng);
        let mut p = Problem::new(&h, &task, 50.0).unwrap();
        let (lo, hi) = p.model.limits();
        p.set_relative_limits(Some((lo, hi, 1e2)));
        let mut st =
            crate::init::state_from_model(&h, &handsynth_dualquat::DualQuat::identity(), &q);
        for f in &mut st.angles {
            for x in f.iter_mut() {
                *x *= 1.3;
                *x += rng.random_range(-0.05..0.05);
            }
        }
        st.offsets = p.optimal_offsets(&st);
        for c in &mut st.offsets {
            *c += 0.01;
        }
        (p, st)
    }

    #[test]
    fn gradient_with_range_penalty_matches_central_differences() {
        let (p, st) = setup();
        assert!(p.n_offsets() > 0);
        let cost = p.cost(&st, None);
        let data = {
            let mut q = p.clone();
            q.set_limits(None);
            q.cost(&st, None)
        };
        assert!(
            cost > data * 1.0001,
            "the perturbed angles must violate some ranges"
        );
        let n = p.normal(&st, None);
        let nl = p.n_global();
        let h = 1e-6;
        let mut worst = 0.0f64;
        // Offsets and a few angles of frame 0.
        let mut check = |dl: Vec<f64>, dt: Vec<Vec<f64>>, analytic: f64| {
            let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<_>>();
            let cp = p.cost(&p.retract(&st, &dl, &dt), None);
            let cm = p.cost(
                &p.retract(
                    &st,
                    &neg(&dl),
                    &dt.iter().map(|d| neg(d)).collect::<Vec<_>>(),
                ),
                None,
            );
            let fd = (cp - cm) / (2.0 * h);
            worst = worst.max((fd - analytic).abs() / (1.0 + analytic.abs()));
        };
        let r = p.n_joints();
        let zeros_t = vec![vec![0.0; r]; p.n_frames - 1];
        for i in 0..r {
            let mut dl = vec![0.0; nl];
            dl[nl - r + i] = h;
            check(dl, zeros_t.clone(), n.gl[nl - r + i]);
        }
        for i in 0..r {
            let mut dt = zeros_t.clone();
            dt[0][i] = h;
            check(vec![0.0; nl], dt, n.frames[0].gt[i]);
        }
        assert!(worst < 1e-5, "relative gradient mismatch {worst:e}");
    }

    #[test]
    fn inner_iterations_never_raise_the_cost_and_lm_with_penalty_descends() {
        let (p, st) = setup();
        let c0 = p.cost(&st, None);
        let st2 = p.optimise_angles(st.clone(), 10);
        let c1 = p.cost(&st2, None);
        assert!(c1 <= c0 && c1 < 0.5 * c0, "{c0:e} -> {c1:e}");
        let opts = LmOptions {
            max_iterations: 30,
            inner_iterations: 5,
            ..LmOptions::default()
        };
        let (st3, sum) =
            levenberg_marquardt(&p, st, None, &opts, &mut |_| Control::Continue).unwrap();
        assert!(sum.final_cost < c1, "{:e} vs {c1:e}", sum.final_cost);
        assert_eq!(st3.offsets.len(), p.n_joints());
    }

    #[test]
    fn per_branch_starts_find_the_fingers_basins_and_never_raise_the_cost() {
        // True axes (the data are the nominal hand's own), every frame's angles scrambled:
        // the exact angles are one minimum of each frame, the starts must find it.
        let (mut p, mut st) = setup();
        p.set_limits(None);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for f in &mut st.angles {
            for x in f.iter_mut() {
                *x = rng.random_range(-1.0..1.0);
            }
        }
        let (lo, hi) = p.model.limits();
        let starts: Vec<Vec<f64>> = (0..16)
            .map(|_| {
                (0..p.n_joints())
                    .map(|i| rng.random_range(lo[i]..=hi[i]) - st.offsets[i])
                    .collect()
            })
            .collect();
        let c0 = p.cost(&st, None);
        let local = p.optimise_angles(st.clone(), 100);
        let split = p.optimise_angles_split(st.clone(), &starts, 100, true);
        let whole = p.optimise_angles_split(st.clone(), &starts, 100, false);
        let (cl, cs, cw) = (
            p.cost(&local, None),
            p.cost(&split, None),
            p.cost(&whole, None),
        );
        assert!(
            cs <= cl && cs < c0,
            "{c0:e} -> local {cl:e}, per branch {cs:e}"
        );
        assert!(cw <= cl, "{cw:e} vs {cl:e}");
        // Measured here: the local solve alone leaves 2 of the 7 frames in another basin;
        // the per-branch starts find one (a finger's), not the other (the wrist's: held),
        // which the whole-frame starts find.
        let exact = |s: &State| {
            p.frame_residuals(s)
                .iter()
                .filter(|(pos, _)| *pos < 1e-9)
                .count()
        };
        let n = p.n_frames - 1;
        assert_eq!(
            exact(&local),
            n - 2,
            "the scramble should leave two frames to find"
        );
        assert_eq!(
            exact(&split),
            n - 1,
            "per-branch starts: the finger's basin"
        );
        assert_eq!(exact(&whole), n, "whole-frame starts: every frame");
    }

    #[test]
    fn plateau_stop_ends_the_run_at_the_first_window_below_the_reduction() {
        let (p, st) = setup();
        let plain = LmOptions {
            max_iterations: 60,
            ..LmOptions::default()
        };
        let (_, full) =
            levenberg_marquardt(&p, st.clone(), None, &plain, &mut |_| Control::Continue).unwrap();
        let opts = LmOptions {
            plateau_window: 3,
            plateau_reduction: 0.5,
            ..plain.clone()
        };
        let (_, sum) =
            levenberg_marquardt(&p, st, None, &opts, &mut |_| Control::Continue).unwrap();
        assert_eq!(sum.termination, Termination::SmallReduction);
        let h: Vec<f64> = sum.history.iter().map(|x| x.cost).collect();
        let n = h.len();
        assert!(n > 3 && n < full.iterations, "{n} vs {}", full.iterations);
        // Stopped at the first window whose reduction is at most half, not before.
        assert!(h[n - 4] - h[n - 1] <= 0.5 * h[n - 4]);
        for e in 3..n - 1 {
            assert!(h[e - 3] - h[e] > 0.5 * h[e - 3], "window ending at {e}");
        }
        // The same path as the plain run up to there.
        assert_eq!(sum.history[n - 1].cost, full.history[n - 1].cost);
        let bad = LmOptions {
            plateau_reduction: 1.0,
            ..opts
        };
        assert!(bad.validate().is_err());
    }
}
