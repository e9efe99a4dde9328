//! The files of a `handsynth solve -S ga` run: the best model, its angles, the fitness
//! history and plot, the distinct solutions and the summary.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use handsynth_kinematics::{io, Task, Truth};
use handsynth_synth::ga::{GaOptions, GaState, HybridOutcome, HybridProblem};
use handsynth_synth::quality::axis_errors;
use serde::Serialize;

use super::GaRun;
use crate::cmd;

#[derive(Serialize)]
struct SolutionReport {
    rank: usize,
    error: f64,
    fitness: f64,
    found_at_generation: u64,
    hits: u64,
    /// RMS over axes of the direction difference from the nominal hand, deg.
    nominal_direction_rms_deg: f64,
    /// RMS over axes of the position difference from the nominal hand near its joints, mm.
    nominal_position_rms_mm: f64,
    /// Max axis errors against the truth, when known.
    truth_max_direction_rad: Option<f64>,
    truth_max_position_mm: Option<f64>,
}

#[derive(Serialize)]
struct Summary {
    data: String,
    frames: usize,
    branches: Vec<String>,
    termination: handsynth_synth::ga::GaTermination,
    generations: u64,
    seconds: f64,
    best_error: f64,
    best_fitness: f64,
    target_fitness: f64,
    distinct_solutions: usize,
    options: GaOptions,
    solutions: Vec<SolutionReport>,
}

/// The best solution of a GA run, in the data's frame at its first frame's configuration.
pub struct GaResult {
    /// Qualified joint names.
    pub names: Vec<String>,
    /// Fitted axes.
    pub lines: Vec<handsynth_dualquat::Line>,
    /// The fitted axes' anchor points (near the joints), mm.
    pub points: Vec<nalgebra::Vector3<f64>>,
    /// Design-equation error of the best individual.
    pub best_error: f64,
    /// Its inverse fitness.
    pub best_fitness: f64,
    /// Generations run.
    pub generations: u64,
    /// Search time, s.
    pub seconds: f64,
    /// Why it stopped.
    pub termination: handsynth_synth::ga::GaTermination,
    /// Distinct exact solutions found.
    pub distinct_solutions: usize,
}

/// Writes every result of a run into `a.out` and returns the summary text.
pub(super) fn write_outputs(
    a: &GaRun,
    task: &Task,
    original: &Task,
    hybrid: &HybridProblem<'_>,
    outcome: &HybridOutcome,
    start: Instant,
) -> anyhow::Result<(GaResult, String)> {
    let (problem, reference) = (hybrid.problem(), hybrid.reference());
    let st = &outcome.state;
    let best = &outcome.best.state;
    let model = outcome.best.model.clone();
    cmd::write_atomic(
        &a.out.join("model.json"),
        io::model_to_json(&model).as_bytes(),
    )?;
    match io::urdf::model_to_urdf(&model) {
        Ok(u) => cmd::write_atomic(&a.out.join("model.urdf"), u.as_bytes())?,
        Err(e) => eprintln!("warning: no model.urdf: {e}"),
    }
    let fitted = Task {
        truth: Some(Truth {
            model: model.clone(),
            angles: outcome.best.angles.clone(),
        }),
        ..task.clone()
    };
    cmd::write_fit_thesis(&a.out, &fitted)?;
    cmd::angles_out::write_fitted(&a.out, &fitted)?;
    // Fitness history (thesis Fig. 5.1).
    let mut csv =
        String::from("generation,best_fitness,mean_fitness,best_error,archived,seconds\n");
    for h in &st.history {
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{:e},{},{:.3}",
            h.generation, h.best_fitness, h.mean_fitness, h.best_error, h.archived, h.elapsed_secs
        );
    }
    cmd::write_atomic(&a.out.join("fitness.csv"), csv.as_bytes())?;
    if let Err(e) = plot_fitness(&a.out.join("fitness.png"), st) {
        eprintln!("warning: no fitness.png: {e}");
    }
    // Distinct solutions, best first.
    let truth = cmd::truth_axes(a.truth.as_deref(), &task.branches, original.truth.as_ref())?;
    let names = problem.model.qualified_joint_names();
    let nominal_lines = reference.state.lines();
    let nominal_points: Vec<_> = reference.state.axes.iter().map(|x| x.point).collect();
    let sols = &outcome.solutions;
    let sol_dir = a.out.join("solutions");
    std::fs::create_dir_all(&sol_dir)
        .with_context(|| format!("cannot create folder {}", sol_dir.display()))?;
    let mut reports = Vec::new();
    for (i, s) in sols.iter().enumerate() {
        let stt = &s.solution.state;
        let lines = stt.lines();
        let points: Vec<_> = stt.axes.iter().map(|x| x.point).collect();
        let e_nom = axis_errors(&names, &nominal_lines, &nominal_points, &lines);
        let rms = |f: &dyn Fn(&handsynth_synth::quality::AxisError) -> f64| {
            (e_nom.iter().map(|e| f(e).powi(2)).sum::<f64>() / e_nom.len().max(1) as f64).sqrt()
        };
        let te = truth
            .as_ref()
            .map(|t| axis_errors(&names, &lines, &points, t));
        reports.push(SolutionReport {
            rank: i + 1,
            error: s.solution.error,
            fitness: s.solution.fitness,
            found_at_generation: s.found_at,
            hits: s.hits,
            nominal_direction_rms_deg: rms(&|e| e.direction).to_degrees(),
            nominal_position_rms_mm: rms(&|e| e.position),
            truth_max_direction_rad: te
                .as_ref()
                .map(|e| e.iter().map(|x| x.direction).fold(0.0, f64::max)),
            truth_max_position_mm: te
                .as_ref()
                .map(|e| e.iter().map(|x| x.position).fold(0.0, f64::max)),
        });
        if i < a.options.solutions {
            let m = &s.solution.model;
            let stem = sol_dir.join(format!("solution_{:02}", i + 1));
            cmd::write_atomic(
                &stem.with_extension("json"),
                io::model_to_json(m).as_bytes(),
            )?;
            if let Ok(u) = io::urdf::model_to_urdf(m) {
                cmd::write_atomic(&stem.with_extension("urdf"), u.as_bytes())?;
            }
            let prefix = format!("solution_{:02}.", i + 1);
            cmd::angles_out::write_angles(&sol_dir, &prefix, m, &s.solution.angles, task)?;
        }
    }
    let summary = Summary {
        data: a.data.display().to_string(),
        frames: task.n_frames(),
        branches: task.branches.clone(),
        termination: outcome.termination,
        generations: st.generation,
        seconds: st.elapsed_secs,
        best_error: st.best.error,
        best_fitness: st.best.inverse_fitness(),
        target_fitness: st.options.target_fitness,
        distinct_solutions: st.archive.len(),
        options: st.options.clone(),
        solutions: reports,
    };
    cmd::write_atomic(
        &a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} frames, fingers {}; {:?} after {} generations in {:.1} s (this call {:.1} s); best fitness {:.3e} (target {:.1e})",
        a.data.display(),
        task.n_frames(),
        task.branches.join(","),
        outcome.termination,
        st.generation,
        st.elapsed_secs,
        start.elapsed().as_secs_f64(),
        st.best.inverse_fitness(),
        st.options.target_fitness
    );
    let _ = writeln!(s, "{} distinct exact solution(s)", st.archive.len());
    for r in summary.solutions.iter().take(a.options.solutions.max(1)) {
        let _ = write!(
            s,
            "  #{}: error {:.2e}; from the nominal hand {:.1} deg / {:.1} mm RMS",
            r.rank, r.error, r.nominal_direction_rms_deg, r.nominal_position_rms_mm
        );
        if let (Some(d), Some(p)) = (r.truth_max_direction_rad, r.truth_max_position_mm) {
            let _ = write!(s, "; from the truth max {d:.2e} rad / {p:.2e} mm");
        }
        let _ = writeln!(s);
    }
    Ok((
        GaResult {
            names,
            lines: best.lines(),
            points: best.axes.iter().map(|x| x.point).collect(),
            best_error: st.best.error,
            best_fitness: st.best.inverse_fitness(),
            generations: st.generation,
            seconds: st.elapsed_secs,
            termination: outcome.termination,
            distinct_solutions: st.archive.len(),
        },
        s,
    ))
}

fn plot_fitness(path: &Path, st: &GaState) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let pts = |f: &dyn Fn(&handsynth_synth::ga::GenerationStats) -> f64| -> Vec<(f64, f64)> {
        st.history
            .iter()
            .map(|h| (h.generation as f64, f(h).max(1e-300).log10().min(300.0)))
            .collect()
    };
    let best = pts(&|h| h.best_fitness);
    let mean = pts(&|h| h.mean_fitness);
    let gmax = (st.generation as f64).max(1.0);
    let all = best.iter().chain(&mean).map(|p| p.1);
    let lo = all.clone().fold(f64::INFINITY, f64::min);
    let hi = all.fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 13.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption("Hybrid GA convergence", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..gmax, lo..hi.max(12.5))?;
    chart
        .configure_mesh()
        .x_desc("generation")
        .y_desc("log10 fitness")
        .draw()?;
    chart
        .draw_series(LineSeries::new(best, &BLUE))?
        .label("best")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(LineSeries::new(mean, &RED))?
        .label("mean")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    let target = st.options.target_fitness.log10();
    chart.draw_series(LineSeries::new(
        vec![(0.0, target), (gmax, target)],
        BLACK.mix(0.4),
    ))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
