//! The noise experiment of thesis App. A (`--noise-*`).

use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{bail, Context};
use handsynth_kinematics::Task;
use handsynth_synth::noise::{noise_experiment, NoiseOptions, NoiseRun};
use handsynth_synth::{Control, SolveOptions};

use super::outputs::wrote_line;
use super::progress::PlainProgress;
use super::Args;

/// App. A: the noise experiment (`--noise-*`), writes `noise.csv`, `noise.png`.
pub(super) fn run_noise(
    a: &Args,
    task: &Task,
    opts: &SolveOptions,
    noise: &NoiseOptions,
    stop: &AtomicBool,
    out_dir: crate::cmd::OutDir,
) -> anyhow::Result<()> {
    if task.truth.is_none() && !a.finger.is_empty() {
        bail!(
            "{}: the noise experiments (--noise-rot/--noise-trans/--noise-angle) start from the \
truth of the whole task, which -f does not carry over: run them without -f",
            a.data.display()
        );
    }
    if task.truth.is_none() {
        bail!(
            "{}: the noise experiments (--noise-rot/--noise-trans/--noise-angle) start from the \
truth, and this task has none (write it with `handsynth gen-data`, which embeds the truth)",
            a.data.display()
        );
    }
    let total = (noise.levels * noise.repetitions) as u64;
    let mut progress = PlainProgress::for_stderr();
    let bar = if progress.plain() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    let mut done = 0u64;
    // App. A measures the plain local solver: no inner iterations and no plateau stop
    // unless asked for.
    let mut lm = opts.lm.clone();
    if a.inner.is_none() {
        lm.inner_iterations = 0;
    }
    if a.plateau.is_empty() {
        lm.plateau_window = 0;
    }
    let runs = noise_experiment(task, &lm, opts.rot_scale, noise, &mut |_, _, r| {
        bar.inc(1);
        done += 1;
        progress.tick(|| {
            format!(
                "noise: {done}/{total} runs, level {} run {}: largest error {:.2e} rad {:.2e} mm",
                r.level, r.repetition, r.max_error.0, r.max_error.1
            )
        });
        bar.set_message(format!(
            "level {} run {}: {:.2e} rad {:.2e} mm",
            r.level, r.repetition, r.max_error.0, r.max_error.1
        ));
        if stop.load(Ordering::SeqCst) {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .with_context(|| format!("noise experiment on {}", a.data.display()))?;
    bar.finish_and_clear();
    let stopped = stop.load(Ordering::SeqCst);
    let mut csv = String::from(
        "level,repetition,sigma_rot_rad,sigma_trans_mm,sigma_angle_rad,initial_cost,final_cost,\
initial_max_dir_err_rad,initial_max_pos_err_mm,max_dir_err_rad,max_pos_err_mm,mean_dir_err_rad,\
mean_pos_err_mm,iterations,termination,seconds\n",
    );
    for r in &runs {
        let _ = writeln!(
            csv,
            "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{:?},{:.6}",
            r.level,
            r.repetition,
            r.sigmas.0,
            r.sigmas.1,
            r.sigmas.2,
            r.initial_cost,
            r.final_cost,
            r.initial_error.0,
            r.initial_error.1,
            r.max_error.0,
            r.max_error.1,
            r.mean_error.0,
            r.mean_error.1,
            r.iterations,
            r.termination,
            r.seconds
        );
    }
    crate::cmd::write_atomic(&a.out.join("noise.csv"), csv.as_bytes())?;
    if let Err(e) = plot_noise(&a.out.join("noise.png"), &runs, noise.levels) {
        eprintln!("warning: no noise.png: {e}");
    }
    let mut s = String::new();
    for l in 1..=noise.levels {
        let at: Vec<&NoiseRun> = runs.iter().filter(|r| r.level == l).collect();
        if at.is_empty() {
            continue;
        }
        let n = at.len() as f64;
        let ok = at
            .iter()
            .filter(|r| r.max_error.0 < 1e-6 && r.max_error.1 < 1e-6)
            .count();
        let _ = writeln!(
            s,
            "level {l} (σ {:.3e} rad, {:.3e} mm, {:.3e} rad): back to the truth in {ok}/{}; mean of the largest axis error {:.3e} rad, {:.3e} mm",
            at[0].sigmas.0,
            at[0].sigmas.1,
            at[0].sigmas.2,
            at.len(),
            at.iter().map(|r| r.max_error.0).sum::<f64>() / n,
            at.iter().map(|r| r.max_error.1).sum::<f64>() / n,
        );
    }
    let out = out_dir.target().to_path_buf();
    let replaced = out_dir.commit()?;
    let _ = writeln!(s, "{}", wrote_line(&out, replaced));
    crate::cmd::write_output(None, &s)?;
    if stopped {
        return Err(crate::cmd::Interrupted { out }.into());
    }
    Ok(())
}

fn plot_noise(path: &Path, runs: &[NoiseRun], levels: usize) -> anyhow::Result<()> {
    use plotters::prelude::*;
    type Pick = fn(&NoiseRun) -> f64;
    let mean = |l: usize, f: Pick| {
        let v: Vec<f64> = runs.iter().filter(|r| r.level == l).map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let series: [(&str, Pick, RGBColor); 4] = [
        (
            "start: largest direction error (rad)",
            |r| r.initial_error.0,
            RGBColor(150, 150, 255),
        ),
        (
            "start: largest position error (mm)",
            |r| r.initial_error.1,
            RGBColor(255, 150, 150),
        ),
        (
            "end: largest direction error (rad)",
            |r| r.max_error.0,
            BLUE,
        ),
        ("end: largest position error (mm)", |r| r.max_error.1, RED),
    ];
    let pts: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, f, _)| {
            (1..=levels)
                .filter_map(|l| mean(l, *f).map(|m| (l as f64, m.max(1e-16).log10())))
                .collect()
        })
        .collect();
    let lo = pts
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min);
    let hi = pts
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo - 0.5, hi + 0.5)
    } else {
        (-17.0, 1.0)
    };
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Noise around the solution (thesis App. A)",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..(levels as f64 + 0.5), lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("noise level (sigmas × level / levels)")
        .y_desc("log10 mean of the largest axis error")
        .draw()?;
    for ((name, _, c), p) in series.iter().zip(&pts) {
        let c = *c;
        chart
            .draw_series(LineSeries::new(p.iter().copied(), c))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE)
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
