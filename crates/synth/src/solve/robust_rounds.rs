//! Outlier rejection around the strategy ([`SolveOptions::robust`]).
//!
//! 1. The strategy's fit (every pose kept) is refined by iteratively reweighted least
//!    squares: LM runs without prior, each with the robust weights of the previous state
//!    held ([`crate::robust::robust_weights`]), until the weights settle. A pose that the
//!    least-squares fit bent the hand toward is then weighed down and shows its residual.
//! 2. The outlier test ([`crate::robust::outliers`]) at the refined fit, against the noise
//!    level of the covariances when the task gives them, else the degrees-of-freedom
//!    estimate over the poses that pass (iterated from the median-based one).
//! 3. When poses fail, they are left out of the task and the whole strategy runs again on
//!    the rest (its initialisation too: a swapped nail misleads the base and mountings);
//!    then steps 1-2 again, at most [`MAX_ROUNDS`] times. A pose left out stays out.
//!
//! Data fitted exactly (RMS nail error at most [`EXACT_MM`]) have no outliers: the
//! rejection is skipped, and a solve of clean data is the plain strategy's.

use handsynth_kinematics::{Task, TreeModel};
use serde::Serialize;

use crate::lm::{levenberg_marquardt, Control, LmOptions};
use crate::problem::{Prior, Problem, State};
use crate::quality::identifiability_with;
use crate::robust::{
    block_stats, chi_square_of, dof_noise, outliers, robust_noise, robust_weights, BlockStat,
    ChiSquare, RobustOptions, Whitening,
};
use crate::Error;

use super::{solve_plain, Progress, Solution, SolveOptions};

/// Rounds of leave-out-and-solve-again.
pub const MAX_ROUNDS: usize = 3;

/// RMS nail error (mm) at or below which a fit is exact and no pose is an outlier.
pub const EXACT_MM: f64 = 1e-6;

/// A pose judged an outlier and left out of the fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outlier {
    /// Branch name.
    pub branch: String,
    /// Frame index in the task (0-based; frame 1 is index 0, never tested: it is the
    /// reference).
    pub frame_index: usize,
    /// Its standardised residual `e / σ²` at the fit where it was found.
    pub statistic: f64,
    /// The degrees of freedom it was tested with.
    pub dof: f64,
    /// The `1 − level` quantile it exceeded.
    pub threshold: f64,
    /// Its nail position (mm) and rotation (rad) error at the returned fit.
    pub position_error_mm: f64,
    /// See `position_error_mm`.
    pub rotation_error_rad: f64,
}

/// What the robust estimation found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobustReport {
    /// The options it ran with.
    pub options: RobustOptions,
    /// The poses left out.
    pub outliers: Vec<Outlier>,
    /// Poses tested (observed, outside frame 1).
    pub tested: usize,
    /// The pose noise, mm per component (the whitening's scale): the covariances' own,
    /// scaled up when their check says they understate the residual; else a given pose
    /// noise, else the degrees-of-freedom estimate.
    pub noise_mm: f64,
    /// Whether `noise_mm` comes from the task's covariances.
    pub from_covariances: bool,
    /// The covariances' check against the residual of the poses kept (with covariances):
    /// the residual's noise estimate on the degrees of freedom of the standard deviations.
    pub chi_square: Option<ChiSquare>,
    /// Rounds of the strategy run (1: no outlier found).
    pub rounds: usize,
    /// Why no pose was tested, when none was (an exact fit, a stopped solve).
    pub skipped: Option<String>,
}

/// Runs the rejection on `sol` (the strategy's fit of `task`), replacing it by the fit
/// without the outliers and filling [`Solution::robust`].
pub(super) fn reject_outliers(
    task: &Task,
    init: &TreeModel,
    opts: &SolveOptions,
    w: &Whitening,
    sol: &mut Solution,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<(), Error> {
    let Some(ro) = opts.robust.clone() else {
        return Ok(());
    };
    ro.validate()?;
    let full = {
        let mut p = Problem::new(init, task, opts.rot_scale)?;
        p.set_weights(w.matrices.clone());
        p
    };
    let mut report = RobustReport {
        options: ro.clone(),
        outliers: Vec::new(),
        tested: 0,
        noise_mm: w.noise.unwrap_or(0.0),
        from_covariances: w.noise.is_some(),
        chi_square: None,
        rounds: 1,
        skipped: None,
    };
    let skip = if ro.loss == crate::robust::Loss::None {
        Some("no robust loss (robust_loss none)")
    } else if sol.stopped {
        Some("the solve was stopped")
    } else if sol.rms.0 <= EXACT_MM {
        Some("the data are fitted exactly")
    } else {
        None
    };
    if let Some(why) = skip {
        let stats = block_stats(&full, &sol.state, w);
        report.tested = stats.len();
        report.skipped = Some(why.to_string());
        if !sol.stopped && sol.rms.0 > EXACT_MM {
            let given = opts.pose_noise;
            let (noise, chi) = test_noise(&stats, w, given, &ro, &sol.identifiability);
            report.noise_mm = noise;
            report.chi_square = chi;
            scale_up_deviations(opts, sol, chi, noise);
        }
        sol.robust = Some(report);
        return Ok(());
    }
    let given_noise = opts.pose_noise;
    let mut dropped: Vec<(usize, usize, BlockStat, f64, f64)> = Vec::new();
    let mut current_task = task.clone();
    loop {
        let refined = reweight(
            &sol.problem,
            sol.state.clone(),
            w,
            &ro,
            opts,
            sol.attempts,
            observer,
        )?;
        let stats = block_stats(&sol.problem, &refined, w);
        report.tested = report.tested.max(stats.len());
        let (noise, _) = test_noise(&stats, w, given_noise, &ro, &sol.identifiability);
        let found = outliers(&stats, noise, ro.outlier_level);
        if found.is_empty() || report.rounds > MAX_ROUNDS {
            break;
        }
        for (s, t) in &found {
            let q = crate::robust::chi2_quantile(s.dof, 1.0 - ro.outlier_level);
            dropped.push((s.branch, s.frame, *s, *t, q));
            // Relative frame f is task frame f + 1.
            current_task.poses[s.branch][s.frame + 1] = None;
            if let Some(c) = current_task
                .covariances
                .get_mut(s.branch)
                .and_then(|b| b.get_mut(s.frame + 1))
            {
                *c = None;
            }
        }
        let again = solve_plain(&current_task, init, opts, w, observer)?;
        let stopped = again.stopped;
        *sol = Solution {
            attempts: sol.attempts + again.attempts,
            ..again
        };
        report.rounds += 1;
        if stopped {
            report.skipped = Some("the solve was stopped".into());
            break;
        }
    }
    // The noise level and the check over the poses kept, at the returned fit.
    let kept = block_stats(&sol.problem, &sol.state, w);
    let (noise, chi) = test_noise(&kept, w, given_noise, &ro, &sol.identifiability);
    report.chi_square = chi;
    report.noise_mm = noise;
    scale_up_deviations(opts, sol, chi, noise);
    let at_fit = block_stats(&full, &sol.state, w);
    for (k, f, s, t, q) in dropped {
        let now = at_fit.iter().find(|x| x.branch == k && x.frame == f);
        report.outliers.push(Outlier {
            branch: task.branches[k].clone(),
            frame_index: f + 1,
            statistic: t,
            dof: s.dof,
            threshold: q,
            position_error_mm: now.map_or(s.position_mm, |x| x.position_mm),
            rotation_error_rad: now.map_or(s.rotation_rad, |x| x.rotation_rad),
        });
    }
    report
        .outliers
        .sort_by(|a, b| (a.frame_index, &a.branch).cmp(&(b.frame_index, &b.branch)));
    sol.robust = Some(report);
    Ok(())
}

/// The standard deviations at the noise level the covariances' check supports, where it
/// says they understate the residual (and no pose noise is given).
fn scale_up_deviations(
    opts: &SolveOptions,
    sol: &mut Solution,
    chi: Option<ChiSquare>,
    noise: f64,
) {
    if opts.pose_noise.is_none() && chi.is_some_and(|c| c.scale > 1.0 && c.p_value < 0.01) {
        sol.identifiability =
            identifiability_with(&sol.problem, &sol.state, opts.rank_tolerance, Some(noise));
    }
}

/// The noise level of the test: with covariances, theirs scaled up by the chi-square check
/// where it rejects them as too small (`p < 0.01`); without, the degrees-of-freedom estimate
/// over the poses that pass, iterated from the median-based one.
fn test_noise(
    stats: &[BlockStat],
    w: &Whitening,
    given: Option<f64>,
    ro: &RobustOptions,
    ident: &crate::quality::Identifiability,
) -> (f64, Option<ChiSquare>) {
    if let (Some(n), None) = (given, w.noise) {
        return (n, None);
    }
    let mut noise = robust_noise(stats);
    for _ in 0..5 {
        let pass: Vec<BlockStat> = inliers(stats, noise, ro);
        match dof_noise(&pass) {
            Some(n) if n > 0.0 => noise = n,
            _ => break,
        }
    }
    match w.noise {
        Some(c0) => {
            // The covariances are trusted unless the residual's own estimate (with the
            // degrees of freedom of the standard deviations) rejects them as too small.
            let chi = chi_square_of(ident, c0);
            let scale = chi
                .filter(|c| c.p_value < 0.01)
                .map_or(1.0, |c| c.scale.max(1.0));
            (c0 * scale, chi)
        }
        None => (noise, None),
    }
}

/// The blocks of `stats` that pass the outlier test at `noise`.
fn inliers(stats: &[BlockStat], noise: f64, ro: &RobustOptions) -> Vec<BlockStat> {
    let bad = outliers(stats, noise, ro.outlier_level);
    stats
        .iter()
        .filter(|s| {
            !bad.iter()
                .any(|(b, _)| b.branch == s.branch && b.frame == s.frame)
        })
        .copied()
        .collect()
}

/// Iteratively reweighted least squares from `st`: up to `ro.iterations` LM runs without
/// prior, each with the robust weights of the state before it, until the weights change by
/// less than 1 %. Leaves the problem's weights as they were; the runs are reported as
/// attempt `attempt`.
fn reweight(
    problem: &Problem,
    st: State,
    w: &Whitening,
    ro: &RobustOptions,
    opts: &SolveOptions,
    attempt: usize,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<State, Error> {
    let mut p = problem.clone();
    let mut st = st;
    let mut last: Option<Vec<f64>> = None;
    let lm = LmOptions {
        inner_iterations: 0,
        ..opts.lm.clone()
    };
    let none = Prior::new(st.axes.clone(), 0.0);
    for it in 0..ro.iterations {
        let stats = block_stats(&p, &st, w);
        let noise = robust_noise(&stats)
            .max(w.noise.unwrap_or(0.0))
            .max(EXACT_MM);
        let weights = robust_weights(&p, &stats, w, noise, ro);
        let now: Vec<f64> = stats
            .iter()
            .map(|s| ro.loss.weight(s.e / (noise * noise), ro.scale))
            .collect();
        if let Some(prev) = &last {
            let change = prev
                .iter()
                .zip(&now)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if change < 0.01 {
                break;
            }
        }
        last = Some(now);
        p.set_weights(weights);
        let mut obs = |i: &crate::lm::Iteration| {
            observer(&Progress {
                attempt,
                run: it,
                iteration: i,
            })
        };
        let (s2, sum) = levenberg_marquardt(&p, st, Some(&none), &lm, &mut obs)?;
        st = s2;
        if sum.termination == crate::Termination::Stopped {
            break;
        }
    }
    Ok(st)
}
