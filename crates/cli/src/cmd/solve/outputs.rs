//! The files of OUT (model.json and its URDF and MJCF, the thesis files, angles,
//! summary.json, convergence.csv and .png, alternative fits) and the report on stdout.

use std::fmt::Write as _;
use std::path::Path;

use handsynth_dualquat::Line;
use handsynth_kinematics::{io, Task, Truth};
use handsynth_synth::prior::Variability;
use handsynth_synth::quality::{axis_errors, ParamKind};
use handsynth_synth::{Solution, SolveOptions, Termination};
use serde::Serialize;

use super::plot::{plot, run_weights};
use super::progress::Recorder;
use super::Args;

#[derive(Serialize)]
struct AxisReport {
    joint: String,
    direction_std_rad: Option<f64>,
    position_std_mm: Option<f64>,
    direction_error_rad: Option<f64>,
    position_error_mm: Option<f64>,
}

#[derive(Serialize)]
struct Summary {
    data: String,
    frames: usize,
    branches: Vec<String>,
    cost: f64,
    rms_position_mm: f64,
    rms_rotation_rad: f64,
    termination: Termination,
    iterations: usize,
    attempts: usize,
    exact_fits: usize,
    seconds: f64,
    stopped: bool,
    initial_rms_position_mm: f64,
    rank: usize,
    parameters: usize,
    condition: f64,
    residual_variance: f64,
    undetermined: Vec<handsynth_synth::quality::Undetermined>,
    axes: Vec<AxisReport>,
    frame_residuals_mm_rad: Vec<(f64, f64)>,
    /// The variability model that shaped the prior runs; null: the plain pull
    /// (`--plain-prior`).
    prior_variability: Option<Variability>,
    /// The other distinct exact fits (square data), written as `alternative_K.json`.
    alternatives: Vec<String>,
    /// "least squares" or "maximum a posteriori" (`--posterior`).
    estimate: &'static str,
    posterior: Option<PosteriorReport>,
    /// Why `--posterior` gave no fit (the least-squares one is written).
    #[serde(skip_serializing_if = "Option::is_none")]
    posterior_unavailable: Option<String>,
    /// The poses judged outliers and left out of the fit (`--robust-loss`), each with its
    /// branch, 0-based `frame_index` and residual.
    outliers: Vec<handsynth_synth::Outlier>,
    /// The robust estimation: the noise level, the covariances' chi-square check, how
    /// many poses were tested (none with `--robust-loss none`, the default: `skipped` says
    /// so).
    robust: Option<RobustSummary>,
    /// The held-out validation (`--holdout-folds`): each candidate's RMS prediction error
    /// on frames it was not fitted to, and the best; null when off or too few frames.
    holdout: Option<handsynth_synth::Holdout>,
    /// The options the solve ran with (`handsynth_synth::SolveOptions`: the defaults and
    /// every option given), so that a fit can be reproduced from its summary.
    options: SolveOptions,
}

/// [`handsynth_synth::RobustReport`] without the outlier list (written beside it).
#[derive(Serialize)]
struct RobustSummary {
    loss: &'static str,
    scale: f64,
    outlier_level: f64,
    tested: usize,
    outlier_count: usize,
    noise_mm: f64,
    noise_from_covariances: bool,
    chi_square: Option<handsynth_synth::robust::ChiSquare>,
    rounds: usize,
    skipped: Option<String>,
}

#[derive(Serialize)]
struct PosteriorReport {
    pose_noise_mm: f64,
    noise_given: bool,
    variability: Variability,
    iterations: usize,
    from_initial: bool,
    least_squares_cost: f64,
    least_squares_rms_position_mm: f64,
}

/// Writes the fit of `sol` and everything about it into `a.out` (the staging folder);
/// returns the report for stdout (all but the last line, which names OUT).
pub(super) fn write_outputs(
    a: &Args,
    task: &Task,
    sol: &Solution,
    opts: &SolveOptions,
    truth_axes: Option<&[Line]>,
    rec: &Recorder,
) -> anyhow::Result<String> {
    let names = sol.problem.model.qualified_joint_names();
    // The answer (the maximum a posteriori fit with --posterior, where made) is the library's
    // choice.
    let fit = sol.fit();
    let map = fit.posterior;
    let lines = fit.state.lines();
    let points: Vec<_> = fit.state.axes.iter().map(|x| x.point).collect();
    let errs = truth_axes.map(|t| axis_errors(&names, &lines, &points, t));
    let id = fit.identifiability;
    let axes = names
        .iter()
        .enumerate()
        .map(|(i, n)| AxisReport {
            joint: n.clone(),
            direction_std_rad: id.std_devs.get(i).and_then(|s| s.direction),
            position_std_mm: id.std_devs.get(i).and_then(|s| s.position),
            direction_error_rad: errs.as_ref().map(|e| e[i].direction),
            position_error_mm: errs.as_ref().map(|e| e[i].position),
        })
        .collect();
    let last = sol.runs.last();
    let alternatives: Vec<String> = (1..=sol.alternatives.len())
        .map(|k| format!("alternative_{k}.json"))
        .collect();
    let summary = Summary {
        prior_variability: opts.prior_shape,
        alternatives: alternatives.clone(),
        data: a.data.display().to_string(),
        frames: task.n_frames(),
        branches: task.branches.clone(),
        cost: fit.cost,
        rms_position_mm: fit.rms.0,
        rms_rotation_rad: fit.rms.1,
        termination: last.map_or(Termination::MaxIterations, |r| r.termination),
        iterations: sol.runs.iter().map(|r| r.iterations).sum(),
        attempts: sol.attempts,
        exact_fits: sol.exact_fits,
        seconds: sol.seconds,
        stopped: sol.stopped,
        initial_rms_position_mm: sol.initial.rms_position,
        rank: id.rank,
        parameters: id.parameters,
        condition: id.condition,
        residual_variance: id.residual_variance,
        undetermined: id.undetermined.clone(),
        axes,
        frame_residuals_mm_rad: sol.problem.frame_residuals(fit.state),
        estimate: fit.estimate.name(),
        posterior: map.map(|p| PosteriorReport {
            pose_noise_mm: p.pose_noise,
            noise_given: p.noise_given,
            variability: p.variability,
            iterations: p.run.iterations,
            from_initial: p.from_initial,
            least_squares_cost: sol.cost,
            least_squares_rms_position_mm: sol.rms.0,
        }),
        posterior_unavailable: sol.posterior_unavailable().map(str::to_string),
        outliers: sol
            .robust
            .as_ref()
            .map_or_else(Vec::new, |r| r.outliers.clone()),
        robust: sol.robust.as_ref().map(|r| RobustSummary {
            loss: r.options.loss.name(),
            scale: r.options.scale,
            outlier_level: r.options.outlier_level,
            tested: r.tested,
            outlier_count: r.outliers.len(),
            noise_mm: r.noise_mm,
            noise_from_covariances: r.from_covariances,
            chi_square: r.chi_square,
            rounds: r.rounds,
            skipped: r.skipped.clone(),
        }),
        holdout: sol.holdout.clone(),
        options: opts.clone(),
    };
    crate::cmd::write_atomic(
        &a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    crate::cmd::write_atomic(
        &a.out.join("model.json"),
        io::model_to_json(fit.model).as_bytes(),
    )?;
    match io::urdf::model_to_urdf(fit.model) {
        Ok(u) => crate::cmd::write_atomic(&a.out.join("model.urdf"), u.as_bytes())?,
        Err(e) => eprintln!("warning: no model.urdf: {e}"),
    }
    match io::mjcf::model_to_mjcf(fit.model) {
        Ok(x) => crate::cmd::write_atomic(&a.out.join("model.mjcf.xml"), x.as_bytes())?,
        Err(e) => eprintln!("warning: no model.mjcf.xml: {e}"),
    }
    for (name, alt) in alternatives.iter().zip(&sol.alternatives) {
        let m = handsynth_synth::fitted_model(&sol.problem, alt, &sol.initial);
        crate::cmd::write_atomic(&a.out.join(name), io::model_to_json(&m).as_bytes())?;
    }
    // Outliers are left out: their angles are unknown.
    let mut fitted = Task {
        truth: Some(Truth {
            model: fit.model.clone(),
            angles: fit.angles.to_vec(),
        }),
        ..task.clone()
    };
    if let Some(r) = &sol.robust {
        for o in &r.outliers {
            if let Some(k) = fitted.branches.iter().position(|b| *b == o.branch) {
                fitted.poses[k][o.frame_index] = None;
                if let Some(c) = fitted
                    .covariances
                    .get_mut(k)
                    .and_then(|b| b.get_mut(o.frame_index))
                {
                    *c = None;
                }
            }
        }
    }
    crate::cmd::write_fit_thesis(&a.out, &fitted)?;
    crate::cmd::angles_out::write_fitted(&a.out, &fitted)?;
    crate::cmd::write_atomic(&a.out.join("convergence.csv"), rec.log.as_bytes())?;
    let weights = run_weights(opts);
    if let Err(e) = plot(
        &a.out.join("convergence.png"),
        &rec.curve,
        &rec.marks,
        &weights,
    ) {
        eprintln!("warning: no convergence.png: {e}");
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} frames, fingers {}; cost {:.3e}, RMS nail error {:.3e} mm / {:.3e} rad; {:?} after {} iterations ({} attempt(s)) in {:.2} s{}",
        a.data.display(), task.n_frames(), task.branches.join(","), fit.cost, fit.rms.0, fit.rms.1,
        summary.termination, summary.iterations, sol.attempts, sol.seconds,
        if sol.stopped { " (stopped by Ctrl-C or SIGTERM: best so far written)" } else { "" }
    );
    if sol.exact_fits > 1 {
        let _ = writeln!(
            s,
            "the data admit at least {} distinct hands that fit them exactly (the minimal number of frames: the design equations are square); returned the one nearest the initial model{} (--first-exact: the first one found); the others: alternative_K.json",
            sol.exact_fits,
            if opts.prior_shape.is_some() {
                ", the most probable under the variability model"
            } else {
                " in axis distance (--plain-prior)"
            }
        );
    }
    if let Some(r) = &sol.robust {
        let _ = writeln!(s, "{}", robust_line(r));
    }
    if id.undetermined.is_empty() {
        let _ = writeln!(
            s,
            "all {} axis parameters are determined by the data (condition {:.2e})",
            id.parameters, id.condition
        );
    } else {
        let _ = writeln!(
            s,
            "the data does NOT determine {} of {} axis parameters (rank {}); their values below are the solver's choice (kept near the initial model), not measurements:",
            id.undetermined.len(), id.parameters, id.rank
        );
        for u in &id.undetermined {
            let what = match u.kind {
                ParamKind::Direction => "direction",
                ParamKind::Position => "position",
            };
            let _ = writeln!(s, "  {} {what}", u.joint);
        }
    }
    match (&sol.posterior, map) {
        (_, Some(p)) => {
            let _ = writeln!(
                s,
                "written: the maximum a posteriori fit under the variability prior (pose noise {:.3} mm, {}; {} iterations from the {}): RMS nail error {:.3e} mm (least squares: {:.3e} mm); the standard deviations in summary.json are posterior ones",
                p.pose_noise,
                if p.noise_given { "given" } else { "estimated from the residual" },
                p.run.iterations,
                if p.from_initial { "initial model" } else { "least-squares fit" },
                p.rms.0,
                sol.rms.0
            );
        }
        (Some(Ok(_)), None) => {
            let _ = writeln!(
                s,
                "written: the least-squares fit, which predicts the held-out frames better than the maximum a posteriori fit (summary.json holdout)"
            );
        }
        (Some(Err(why)), None) => {
            let _ = writeln!(
                s,
                "--posterior: no such fit ({why}); the least-squares fit is written"
            );
        }
        _ => {}
    }
    if let Some(h) = &sol.holdout {
        let _ = writeln!(s, "{}", holdout_line(h));
    }
    if let Some(e) = &errs {
        let md = e.iter().map(|x| x.direction).fold(0.0, f64::max);
        let mp = e.iter().map(|x| x.position).fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "against the truth: max direction error {md:.3e} rad, max position error {mp:.3e} mm"
        );
    }
    Ok(s)
}

/// The printed line of the robust estimation: outliers left out, the noise level, the
/// covariances' check.
fn robust_line(r: &handsynth_synth::RobustReport) -> String {
    let mut s = if let Some(why) = &r.skipped {
        format!("outlier test: not run ({why}); {} poses kept", r.tested)
    } else {
        format!(
        "outliers: {} of {} poses left out ({} loss, level {}; summary.json lists them); noise {:.3} mm ({})",
        r.outliers.len(),
        r.tested,
        r.options.loss.name(),
        r.options.outlier_level,
        r.noise_mm,
        if r.from_covariances {
            "the covariances'"
        } else {
            "estimated with the residual's degrees of freedom"
        }
    )
    };
    if let Some(c) = &r.chi_square {
        let _ = write!(
            s,
            "; covariances vs residual: chi-square {:.1} on {:.1} dof (scale {:.2}, p {:.2e}){}",
            c.statistic,
            c.dof,
            c.scale,
            c.p_value,
            if c.p_value < 0.01 && c.scale > 1.0 {
                ": the covariances understate the errors, the standard deviations are scaled up"
            } else {
                ""
            }
        );
    }
    s
}

/// The printed line of the held-out validation: every candidate's prediction error.
fn holdout_line(h: &handsynth_synth::Holdout) -> String {
    let figures: Vec<String> = h
        .scores
        .iter()
        .map(|c| {
            format!(
                "{} {:.3} mm / {:.4} rad",
                c.fit, c.rms_position_mm, c.rms_rotation_rad
            )
        })
        .collect();
    let mut s = format!(
        "held-out prediction ({} folds over {} frames, RMS nail error): {}; best: {}",
        h.folds,
        h.frames,
        figures.join(", "),
        h.best
    );
    if h.best == "initial model" {
        s.push_str(" (the data did not improve on the initial model's predictions)");
    }
    s
}

/// "wrote OUT", saying when a previous OUT was replaced (as a whole).
pub(crate) fn wrote_line(out: &Path, replaced: bool) -> String {
    if replaced {
        format!(
            "wrote {} (replacing its previous content as a whole)",
            out.display()
        )
    } else {
        format!("wrote {}", out.display())
    }
}
