//! `handsynth simulate-pose`: the pose-error simulation of thesis §3.6.1 (Figs. 3.10, 3.11).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use handsynth_vision::pnp::PoseMethod;
use handsynth_vision::simulate::{
    simulate, summarize, summarize_mahalanobis, SimOptions, SIM_DEPTH_MM, SIM_FOCAL_PX, SIM_SIDE_MM,
};
use plotters::prelude::*;

/// Simulate how corner noise propagates into the pose of a marker.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "The marker simulation of thesis §3.6.1: a square marker whose image at zero \
tilt is 100x100 px (10 mm at 100 mm from a 1000 px camera), tilted by the same angle about its \
x, y and z axes, its four corner projections perturbed by Gaussian noise of growing standard \
deviation; the pose is estimated from the noisy corners and compared with the truth. The \
translation error is that of the marker centre, the rotation error that of the marker normal. \
Every solver (IPPE, OI followed by RPP as in the thesis, OI alone) runs on the same noisy \
corners.\n\n\
Writes to DIR: summary.csv (per tilt, sigma and method: median and mean errors), \
mahalanobis.csv (per cell, the mean and median squared Mahalanobis distance of the 6-DoF pose \
error under the pose's estimated covariance; 6 and 5.35 when the covariance is right), trials.csv \
(every trial's noisy corners and errors, the input of bench/vision_peer.py), and the plots \
translation_error.png and rotation_error.png (Figs. 3.10 and 3.11, OI+RPP) and \
rotation_error_ippe.png.",
    after_help = "EXAMPLES:\n    \
handsynth simulate-pose -o out/sim\n    \
handsynth simulate-pose -o out/sim --trials 2000 --tilts 0,15,30,45,60,75 --sigmas 0,0.5,1,2,3"
)]
pub struct Args {
    /// Output folder.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Trials per (tilt, sigma) cell.
    #[arg(long, default_value_t = 500)]
    pub trials: usize,
    /// Tilt angles, degrees, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0])]
    pub tilts: Vec<f64>,
    /// Noise sigmas, px, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])]
    pub sigmas: Vec<f64>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

fn method_name(m: PoseMethod) -> &'static str {
    match m {
        PoseMethod::Ippe => "ippe",
        PoseMethod::Rpp => "oi_rpp",
        PoseMethod::OrthogonalIteration => "oi",
    }
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    if a.trials == 0 || a.tilts.is_empty() || a.sigmas.is_empty() {
        bail!("need at least one trial, one tilt and one sigma");
    }
    if a.tilts.iter().any(|t| !t.is_finite() || t.abs() >= 90.0)
        || a.sigmas.iter().any(|s| !(s.is_finite() && *s >= 0.0))
    {
        bail!("tilts must be in (-90, 90) degrees and sigmas finite and >= 0");
    }
    let o = SimOptions {
        tilts_deg: a.tilts.clone(),
        sigmas_px: a.sigmas.clone(),
        trials: a.trials,
        seed: a.seed,
        ..SimOptions::default()
    };
    let trials = simulate(&o);
    let summary = summarize(&trials);
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    let mut s = format!(
        "# thesis §3.6.1 simulation: focal {SIM_FOCAL_PX} px, marker {SIM_SIDE_MM} mm at {SIM_DEPTH_MM} mm, {} trials per cell, seed {}\n",
        a.trials, a.seed
    );
    s += "tilt_deg,sigma_px,method,median_rotation_deg,median_translation_mm,mean_rotation_deg,mean_translation_mm\n";
    for (t, sg, m, mr, mt, ar, at) in &summary {
        let _ = writeln!(
            s,
            "{t},{sg},{},{:.6},{:.6},{:.6},{:.6}",
            method_name(*m),
            mr.to_degrees(),
            mt,
            ar.to_degrees(),
            at
        );
    }
    super::write_output(Some(&a.output.join("summary.csv")), &s)?;
    let mut mh = String::from(
        "# squared Mahalanobis distance of the 6-DoF pose error under the estimated covariance (chi-square 6: mean 6, median 5.35)\n\
tilt_deg,sigma_px,method,mean,median,trials\n",
    );
    for (t, sg, m, mean, med, n) in summarize_mahalanobis(&trials) {
        let _ = writeln!(mh, "{t},{sg},{},{mean:.4},{med:.4},{n}", method_name(m));
    }
    super::write_output(Some(&a.output.join("mahalanobis.csv")), &mh)?;
    let mut tr = String::from("tilt_deg,sigma_px,trial,u0,v0,u1,v1,u2,v2,u3,v3");
    for m in &o.methods {
        let n = method_name(*m);
        let _ = write!(tr, ",{n}_rotation_deg,{n}_translation_mm");
    }
    tr.push('\n');
    for t in &trials {
        let _ = write!(tr, "{},{},{}", t.tilt_deg, t.sigma_px, t.trial);
        for c in &t.corners_px {
            let _ = write!(tr, ",{:.10},{:.10}", c.x, c.y);
        }
        for (_, r, d) in &t.errors {
            let _ = write!(tr, ",{:.10},{:.10}", r.to_degrees(), d);
        }
        tr.push('\n');
    }
    super::write_output(Some(&a.output.join("trials.csv")), &tr)?;
    let series = |m: PoseMethod, rot: bool| -> Vec<(f64, Vec<(f64, f64)>)> {
        a.tilts
            .iter()
            .map(|&t| {
                let pts = summary
                    .iter()
                    .filter(|c| c.0 == t && c.2 == m)
                    .map(|c| (c.1, if rot { c.3.to_degrees() } else { c.4 }))
                    .collect();
                (t, pts)
            })
            .collect()
    };
    plot(
        &a.output.join("translation_error.png"),
        "Translation error of the centre (OI + RPP), median",
        "translation error [mm]",
        &series(PoseMethod::Rpp, false),
    )?;
    plot(
        &a.output.join("rotation_error.png"),
        "Rotation error of the normal (OI + RPP), median",
        "rotation error [deg]",
        &series(PoseMethod::Rpp, true),
    )?;
    plot(
        &a.output.join("rotation_error_ippe.png"),
        "Rotation error of the normal (IPPE), median",
        "rotation error [deg]",
        &series(PoseMethod::Ippe, true),
    )?;
    eprintln!("{} trials -> {}", trials.len(), a.output.display());
    Ok(())
}

fn plot(
    path: &Path,
    title: &str,
    ylabel: &str,
    series: &[(f64, Vec<(f64, f64)>)],
) -> anyhow::Result<()> {
    let xmax = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.0))
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let ymax = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-6)
        * 1.05;
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..xmax, 0.0..ymax)?;
        chart
            .configure_mesh()
            .x_desc("corner noise sigma [px]")
            .y_desc(ylabel)
            .draw()?;
        for (i, (tilt, pts)) in series.iter().enumerate() {
            let col = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    pts.iter().copied().filter(|p| p.1.is_finite()),
                    col.stroke_width(2),
                ))?
                .label(format!("tilt {tilt} deg"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            chart.draw_series(
                pts.iter()
                    .filter(|p| p.1.is_finite())
                    .map(|p| Circle::new(*p, 3, col.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| anyhow::anyhow!("cannot draw {}: {e}", path.display()))
}
