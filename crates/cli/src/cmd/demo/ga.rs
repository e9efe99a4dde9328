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
    use clap::Parser as _;
    let path = |p: &Path| p.to_string_lossy().into_owned();
    let mut argv: Vec<String> = [
        "solve",
        "-S",
        "ga",
        &path(data),
        "-o",
        &path(out),
        "--init",
        "nominal",
        "--solutions",
        "1",
        "--seed",
        &a.seed.to_string(),
        "-T",
        &a.ga_time,
        // A rerun of the demo starts the search afresh over the last one's checkpoint.
        "--overwrite",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for (flag, v) in [
        ("-g", a.ga_generations.map(|v| v.to_string())),
        ("-p", a.ga_population.map(|v| v.to_string())),
        ("-A", a.ga_islands.map(|v| v.to_string())),
    ] {
        if let Some(v) = v {
            argv.push(flag.to_string());
            argv.push(v);
        }
    }
    let ga_args = crate::cmd::solve_ga::Args::try_parse_from(&argv)
        .map_err(|e| anyhow::anyhow!("invalid GA options (--ga-*): {e}"))?;
    let g = crate::cmd::solve_ga::execute(&ga_args).context("the GA search failed")?;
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
