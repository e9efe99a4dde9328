//! The optional GA stage (`--ga`).

use super::*;

/// The GA search of `handsynth solve -S ga` on the tracked poses (its own defaults, except
/// the demo's seed, time limit and the nominal start), with its axes compared to the truth.
pub(super) fn run_ga(
    a: &Args,
    data: &Path,
    out: &Path,
    truth_axes: &[Line],
) -> anyhow::Result<(Vec<AxisRow>, crate::cmd::solve_ga::GaResult)> {
    use crate::cmd::solve_ga::{execute_run, GaRun};
    use handsynth_synth::ga::HybridOptions;
    let d = HybridOptions::default();
    let run = GaRun {
        data: data.to_path_buf(),
        out: out.to_path_buf(),
        finger: Vec::new(),
        init: "nominal".into(),
        common: None,
        checkpoint: None,
        // A rerun of the demo starts the search afresh over the last one's checkpoint.
        overwrite: true,
        truth: None,
        options: HybridOptions {
            ga: handsynth_synth::ga::GaOptions {
                seed: a.seed,
                time_limit: Some(a.ga_time),
                generations: a.ga_generations.unwrap_or(d.ga.generations),
                population: a.ga_population.unwrap_or(d.ga.population),
                islands: a.ga_islands.unwrap_or(d.ga.islands),
                ..d.ga
            },
            solutions: 1,
            ..d
        },
    };
    run.options
        .validate()
        .context("invalid GA options (--ga-*)")?;
    let g = execute_run(&run).context("the GA search failed")?;
    if g.names.len() != truth_axes.len() {
        bail!(
            "the GA's model has {} joints, the subject {}",
            g.names.len(),
            truth_axes.len()
        );
    }
    let rows = axis_errors(&g.names, &g.lines, &g.points, truth_axes)
        .into_iter()
        .map(|e| AxisRow {
            joint: e.joint,
            direction: e.direction,
            position: e.position,
            direction_std: None,
            position_std: None,
        })
        .collect();
    Ok((rows, g))
}
