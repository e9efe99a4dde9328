//! convergence.png and the prior weight of each run.

use std::path::Path;

use handsynth_synth::SolveOptions;

/// Where an LM run starts in the convergence curve.
pub(super) struct RunStart {
    /// Seconds since the solve started.
    pub(super) seconds: f64,
    pub(super) attempt: usize,
    pub(super) run: usize,
}

/// The prior weight of each run of an attempt, in order, as the solver schedules them
/// (`handsynth_synth::solve`): every stage runs the whole prior schedule, the joint solve
/// after stages one run without the prior; runs after these are basin-hopping runs (no
/// prior).
pub(super) fn run_weights(opts: &SolveOptions) -> Vec<f64> {
    let mut w = Vec::new();
    for _ in &opts.stages {
        w.extend_from_slice(&opts.prior_schedule);
    }
    if opts.stages.is_empty() {
        w.extend_from_slice(&opts.prior_schedule);
    } else {
        w.push(0.0);
    }
    w
}

/// convergence.png: log10 cost against time, a vertical dashed line where each run starts
/// (the prior schedule's runs jump in cost where the prior weakens, which is not a
/// divergence) and a legend entry per run of the schedule with its prior weight.
pub(super) fn plot(
    path: &Path,
    curve: &[(f64, f64)],
    marks: &[RunStart],
    weights: &[f64],
) -> anyhow::Result<()> {
    use plotters::element::DashedPathElement;
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let tmax = curve.last().map_or(1.0, |c| c.0).max(1e-3);
    let lo = curve
        .iter()
        .map(|c| c.1.log10())
        .fold(f64::INFINITY, f64::min)
        .max(-30.0);
    let hi = curve
        .iter()
        .map(|c| c.1.log10())
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let attempts = marks.iter().map(|m| m.attempt + 1).max().unwrap_or(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            if attempts > 1 {
                format!("LM convergence ({attempts} attempts, runs in order)")
            } else {
                "LM convergence (runs in order)".to_string()
            },
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("log10 cost (mm²)")
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            curve.iter().map(|c| (c.0, c.1.log10().max(lo))),
            &BLUE,
        ))?
        .label("cost of each LM iteration")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    // One colour per run of the schedule; the basin-hopping runs after it share grey.
    let colour = |run: usize| -> RGBColor {
        if run >= weights.len() {
            return RGBColor(120, 120, 120);
        }
        let t = if weights.len() > 1 {
            run as f64 / (weights.len() - 1) as f64
        } else {
            0.0
        };
        // Red (strong prior) through orange to green (no prior).
        RGBColor(
            (220.0 - 180.0 * t) as u8,
            (40.0 + 120.0 * t) as u8,
            (40.0 + 20.0 * t) as u8,
        )
    };
    let mut labelled: Vec<usize> = Vec::new();
    for m in marks {
        let c = colour(m.run);
        let width = if m.run == 0 && m.attempt > 0 { 3 } else { 2 };
        let line = DashedPathElement::new(
            vec![(m.seconds, lo), (m.seconds, hi)],
            6,
            4,
            c.stroke_width(width),
        );
        let s = chart.draw_series(std::iter::once(line))?;
        let key = m.run.min(weights.len());
        if !labelled.contains(&key) {
            labelled.push(key);
            let label = match weights.get(m.run) {
                Some(w) => format!("run {} starts: prior weight {w}", m.run + 1),
                None => "basin-hopping run starts: no prior".to_string(),
            };
            s.label(label).legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 20, y)], 4, 3, c.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use handsynth_synth::Stage;

    #[test]
    fn run_weights_follow_the_schedule_and_stages() {
        let mut o = SolveOptions {
            prior_schedule: vec![1.0, 0.1, 0.0],
            ..SolveOptions::default()
        };
        assert_eq!(run_weights(&o), vec![1.0, 0.1, 0.0]);
        o.stages = vec![
            Stage {
                branches: vec!["index".into()],
            },
            Stage {
                branches: vec!["middle".into()],
            },
        ];
        assert_eq!(run_weights(&o), vec![1.0, 0.1, 0.0, 1.0, 0.1, 0.0, 0.0]);
    }

    #[test]
    fn convergence_plot_marks_every_run() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("c.png");
        let curve: Vec<(f64, f64)> = (0..30)
            .map(|i| (i as f64 * 0.1, 10f64.powi(-(i % 10))))
            .collect();
        let marks: Vec<RunStart> = (0..4)
            .map(|k| RunStart {
                seconds: k as f64 * 1.0,
                attempt: 0,
                run: k,
            })
            .collect();
        plot(&p, &curve, &marks, &[1.0, 0.01, 0.0]).expect("plot");
        let img = image::open(&p).expect("png").to_rgb8();
        // The dashed line of the second run (prior weight 0.01) at 1 s is drawn in its colour,
        // with gaps: some pixels of its column are, some are not.
        let (w, h) = img.dimensions();
        let coloured = |x: u32| {
            (0..h)
                .filter(|&y| {
                    let [r, g, b] = img.get_pixel(x, y).0.map(i32::from);
                    r > b + 40 && g > 40 && r > 60
                })
                .count()
        };
        let best = (0..w).map(coloured).max().unwrap_or(0);
        assert!(best > 50 && best < h as usize - 20, "{best}");
    }
}
