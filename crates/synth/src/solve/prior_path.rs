//! One attempt: the stages and the relaxed pull toward the initial model (plain, or the
//! variability model's prior).

use handsynth_kinematics::TreeModel;

use crate::init::Initial;
use crate::lm::{levenberg_marquardt, Control, Iteration, LmOptions, LmSummary};
use crate::prior::{variability_covariance, Variability};
use crate::problem::{Prior, Problem, State};
use crate::Error;

use super::{axis_distance, SolveOptions};

/// The variability model's Gaussian prior around the initialisation `initial` of `model`
/// ([`variability_covariance`] at its base and frame-1 angles), for a pose noise of 1 mm
/// ([`Prior::scaled`] gives any other).
pub(super) fn variability_prior(
    model: &TreeModel,
    initial: &Initial,
    var: &Variability,
) -> Result<Prior, Error> {
    let q1 = initial
        .angles
        .first()
        .ok_or_else(|| Error::Numerical("initialisation without frame-1 angles".into()))?;
    let (centre, cov) = variability_covariance(model, &initial.base, q1, var)?;
    Prior::gaussian(centre, &cov, 1.0)
}

/// The prior runs' pull toward the initial model ([`SolveOptions::prior_shape`]).
pub(super) enum PriorPath {
    /// Every axis toward its initial line, all alike.
    Plain(Vec<crate::Axis>),
    /// The variability model's Gaussian prior for a pose noise of 1 mm ([`variability_prior`]).
    Shaped(Prior),
}

impl PriorPath {
    /// The pull for the initialisation `initial` of `model` (the problem's topology, at the
    /// attempt's scale).
    pub(super) fn new(
        model: &TreeModel,
        initial: &Initial,
        shape: Option<&Variability>,
    ) -> Result<Self, Error> {
        Ok(match shape {
            None => Self::Plain(initial.state.axes.clone()),
            Some(var) => Self::Shaped(variability_prior(model, initial, var)?),
        })
    }

    /// The prior at schedule weight `w` (at 0 a prior that weighs nothing).
    fn at(&self, w: f64, sigma: f64) -> Prior {
        match self {
            Self::Plain(axes) => Prior::new(axes.clone(), w),
            Self::Shaped(unit) if w <= 0.0 => Prior::new(unit.axes.clone(), 0.0),
            Self::Shaped(unit) => unit.scaled(sigma * w.sqrt()),
        }
    }

    /// How far the axes of `st` are from the initial model, for the choice among exact fits
    /// ([`SolveOptions::nearest_exact`]): the plain pull's `√Σ (ℓ θ)² + d²`, the shaped
    /// one's Mahalanobis distance (the subject's most probable one under the prior).
    pub(super) fn distance(&self, problem: &Problem, st: &State) -> f64 {
        match self {
            Self::Plain(axes) => {
                let reference: Vec<_> = axes.iter().map(crate::Axis::line).collect();
                let near: Vec<_> = axes.iter().map(|a| a.point).collect();
                axis_distance(problem, st, &reference, &near)
            }
            Self::Shaped(unit) => problem
                .gaussian_rows(st, Some(unit))
                .map_or(0.0, |(r, _)| r.iter().map(|x| x * x).sum::<f64>().sqrt()),
        }
    }
}

/// Runs one attempt (stages, then the whole tree) from `st`.
pub(super) fn attempt(
    problem: &mut Problem,
    st: State,
    pull: &PriorPath,
    opts: &SolveOptions,
    observer: &mut dyn FnMut(usize, &Iteration) -> Control,
) -> Result<(State, Vec<LmSummary>, bool), Error> {
    let r = problem.n_joints();
    let nb = problem.n_branches();
    let mut fixed = vec![false; r];
    let mut st = st;
    let mut runs = Vec::new();
    let mut stages: Vec<Vec<bool>> = Vec::new();
    for s in &opts.stages {
        let mut act = vec![false; nb];
        for name in &s.branches {
            let k = problem.model.branch_index(name).ok_or_else(|| {
                Error::InvalidOptions(format!("stage names unknown branch `{name}`"))
            })?;
            act[k] = true;
        }
        stages.push(act);
    }
    stages.push(vec![true; nb]);
    let n_stages = stages.len();
    let mut run_no = 0;
    for (si, act) in stages.into_iter().enumerate() {
        let last = si + 1 == n_stages;
        let mut free = vec![false; r];
        for k in (0..nb).filter(|&k| act[k]) {
            for &i in &problem.chains[k] {
                free[i] = last || !fixed[i];
            }
        }
        problem.set_active(act.clone());
        problem.set_free(free.clone());
        // After stages, the joint solve starts from their solution: no pull back to the
        // initial model.
        let schedule = if last && n_stages > 1 {
            vec![0.0]
        } else {
            opts.prior_schedule.clone()
        };
        for &w in &schedule {
            let prior = pull.at(w, opts.prior_sigma);
            let rn = run_no;
            // Inner iterations only while the prior holds the axes: without it they hurt
            // the final convergence (measured: from the truth perturbed by 0.003 rad /
            // 0.17 mm, plain LM returned 9/9 runs to the truth, with inner iterations 1/9).
            let lm = LmOptions {
                inner_iterations: if w > 0.0 { opts.lm.inner_iterations } else { 0 },
                tolerance: if w > 0.0 {
                    opts.lm.tolerance.max(opts.prior_tolerance)
                } else {
                    opts.lm.tolerance
                },
                plateau_window: if w > 0.0 {
                    opts.prior_plateau_window
                } else {
                    opts.lm.plateau_window
                },
                plateau_reduction: if w > 0.0 {
                    opts.prior_plateau_reduction
                } else {
                    opts.lm.plateau_reduction
                },
                ..opts.lm.clone()
            };
            let (s2, sum) =
                levenberg_marquardt(problem, st, Some(&prior), &lm, &mut |it| observer(rn, it))?;
            run_no += 1;
            st = s2;
            let stopped = sum.termination == crate::Termination::Stopped;
            runs.push(sum);
            if stopped {
                problem.set_active(vec![true; nb]);
                problem.set_free(vec![true; r]);
                return Ok((st, runs, true));
            }
        }
        for (f, x) in fixed.iter_mut().zip(&free) {
            *f |= *x;
        }
    }
    problem.set_active(vec![true; nb]);
    problem.set_free(vec![true; r]);
    Ok((st, runs, false))
}
