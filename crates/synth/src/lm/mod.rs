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

use faer::Mat;

use crate::problem::{Prior, Problem, State};
use crate::Error;

mod angles;
mod dense_fd;
mod elimination;
mod geodesic;
mod jacobian;
mod normal;
mod options;
mod schur;
mod schur_qr;
#[cfg(test)]
mod tests;

pub use options::{
    Control, Iteration, JacobianMode, LinearSolver, LmOptions, LmSummary, Termination,
};
use schur_qr::Rows;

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
    let mut nu = opts.lambda_increase;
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
                        too_curved = problem.geodesic_correct(
                            n,
                            &st,
                            &mut dl,
                            &mut dt,
                            lambda,
                            opts.fix_angles,
                        );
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
                    nu = opts.lambda_increase;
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
