//! `handsynth mocap`: nail poses from optical motion capture (C3D or TRC marker files), with
//! each pose's covariance, as a task for the solver. The method is `handsynth_vision::mocap`'s.

use std::path::PathBuf;

use anyhow::{bail, Context};
use handsynth_kinematics::io::write_task_json;
use handsynth_kinematics::{nominal_hand, PoseFrame, Task, TASK_SCHEMA};
use handsynth_vision::mocap::{
    read_markers, track_clusters, Cluster, Gap, NailTrack, TrackOptions,
};
use serde::Serialize;

/// Turn motion-capture marker clusters on the nails into nail poses.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Reads the marker trajectories of an optical motion-capture recording (C3D, or \
TRC as OpenSim writes it; coordinates in mm, cm or m, converted to mm from the file's units) and \
writes each nail's pose in each frame as a task for `handsynth solve`, with each pose's 6x6 \
covariance.\n\n\
Each --cluster names a finger and the markers fixed on its nail (or on a small rigid plate \
glued to it): at least three, not on one line. The cluster's shape is estimated from all frames \
(the mean shape after rigid alignment, iterated); each frame's pose is the least-squares rigid \
fit (Kabsch) of that shape to the markers seen in the frame.\n\n\
The nail frame is defined by the cluster's first three markers, in the order given: origin at \
the centroid of all the cluster's markers, x along M1 -> M2, z normal to the plane of M1, M2, M3 \
(M1, M2, M3 run anticlockwise seen from +z), y = z x x. Glue the cluster with M1 -> M2 along the \
nail, root to tip, and M3 on the side that makes z point out of the nail.\n\n\
A frame where fewer than three of a cluster's markers are seen (NaN, empty or all-zero \
coordinates, or a C3D residual of -1), or where those seen are on one line, has no pose for \
that finger: gaps are reported per finger and written as null, never interpolated.\n\n\
Covariances (the task's `covariances`, in the nail frame, order wx wy wz vx vy vz, rad and mm) \
are sigma^2 (J'J)^-1 of each frame's fit, with the marker noise sigma pooled over the recording \
from the fit residuals (never below the rounding of the file's numbers).\n\n\
Poses are frame_from_nail in the capture system's frame (pose_frame `camera`: an unknown \
constant transform from the model's base, which the solver estimates). The task's frame names \
are the file's frame numbers. --report writes each cluster's shape (its markers in the nail \
frame, mm), sigma and its gaps as JSON.",
    after_help = "EXAMPLES:\n    \
handsynth mocap trial.c3d --cluster index=I1,I2,I3 --cluster middle=M1,M2,M3,M4 -o task.json\n    \
handsynth mocap trial.trc --cluster thumb=T1,T2,T3 -o task.json --report clusters.json"
)]
pub struct Args {
    /// The marker file: .c3d or .trc.
    pub file: PathBuf,
    /// A finger and its nail's markers: NAME=M1,M2,M3[,...] (repeat for each finger).
    #[arg(long = "cluster", value_name = "NAME=M1,M2,M3", required = true)]
    pub clusters: Vec<String>,
    /// Output task file (JSON).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Also write each cluster's shape, noise and gaps to this JSON file.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

/// One cluster in `--report`.
#[derive(Serialize)]
struct ClusterReport<'a> {
    name: &'a str,
    markers: &'a [String],
    /// The markers' coordinates in the nail frame, mm.
    geometry_mm: Vec<[f64; 3]>,
    frames: usize,
    posed: usize,
    /// Posed with some of the cluster's markers not seen.
    partial: usize,
    /// Without a pose because fewer than three markers were seen.
    missing_too_few_markers: usize,
    /// Without a pose because the markers seen were on one line.
    missing_collinear: usize,
    /// Runs of frames without a pose, as inclusive pairs of the file's frame numbers.
    gaps: Vec<[i64; 2]>,
    /// The pooled marker noise used for the covariances, mm (null: no residual freedom).
    sigma_mm: Option<f64>,
    dof: usize,
    /// The largest RMS marker residual of a frame's fit, mm.
    max_rms_mm: f64,
    iterations: usize,
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    let clusters: Vec<Cluster> = a
        .clusters
        .iter()
        .map(|s| {
            s.parse::<Cluster>()
                .with_context(|| format!("--cluster {s}"))
        })
        .collect::<anyhow::Result<_>>()?;
    let data = read_markers(&a.file)?;
    if data.positions.is_empty() {
        bail!("{}: the file has no frames", a.file.display());
    }
    let tracks = track_clusters(&data, &clusters, &TrackOptions::default())
        .with_context(|| format!("{}", a.file.display()))?;
    let nominal = nominal_hand();
    for t in &tracks {
        if nominal.branch_index(&t.name).is_none() {
            eprintln!(
                "note: `{}` is not a finger of the nominal hand ({}); solve it with a model that has it",
                t.name,
                nominal
                    .branches
                    .iter()
                    .map(|b| b.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let has_cov = tracks
        .iter()
        .any(|t| t.covariances.iter().any(Option::is_some));
    let task = Task {
        schema: TASK_SCHEMA.to_string(),
        branches: tracks.iter().map(|t| t.name.clone()).collect(),
        pose_frame: PoseFrame::Camera,
        frame_names: data.frame_numbers.iter().map(i64::to_string).collect(),
        poses: tracks.iter().map(|t| t.poses.clone()).collect(),
        covariances: if has_cov {
            tracks.iter().map(|t| t.covariances.clone()).collect()
        } else {
            Vec::new()
        },
        truth: None,
    };
    task.validate(&a.output.display().to_string())
        .context("the poses do not make a valid task")?;
    write_task_json(&a.output, &task)?;
    let n = data.positions.len();
    println!(
        "{}: {n} frames at {} Hz, {} markers; wrote {}",
        a.file.display(),
        data.rate_hz,
        data.labels.len(),
        a.output.display()
    );
    for t in &tracks {
        println!("  {}", summary(t, &data.frame_numbers));
    }
    if let Some(r) = &a.report {
        let reports: Vec<ClusterReport> = tracks
            .iter()
            .map(|t| report(t, &data.frame_numbers))
            .collect();
        let text = serde_json::to_string_pretty(&reports)? + "\n";
        super::write_atomic(r, text.as_bytes())?;
    }
    Ok(())
}

fn count_gaps(t: &NailTrack, g: Gap) -> usize {
    t.gaps.iter().filter(|x| **x == Some(g)).count()
}

fn runs(t: &NailTrack, frames: &[i64]) -> Vec<[i64; 2]> {
    t.gap_runs()
        .iter()
        .map(|&(a, b)| [frames[a], frames[b]])
        .collect()
}

/// One line per finger: posed, partial, missing (with its runs of frames), noise.
fn summary(t: &NailTrack, frames: &[i64]) -> String {
    let n = t.poses.len();
    let missing = n - t.posed();
    let mut s = format!(
        "{}: {} of {n} frames posed ({} with markers hidden), {missing} missing",
        t.name,
        t.posed(),
        t.partial()
    );
    if missing > 0 {
        let r = runs(t, frames);
        let shown: Vec<String> = r
            .iter()
            .take(5)
            .map(|[a, b]| {
                if a == b {
                    format!("{a}")
                } else {
                    format!("{a}-{b}")
                }
            })
            .collect();
        s += &format!(
            " (fewer than 3 markers: {}, collinear: {}; frames {}{})",
            count_gaps(t, Gap::TooFewMarkers),
            count_gaps(t, Gap::Collinear),
            shown.join(", "),
            if r.len() > 5 {
                format!(" and {} more runs", r.len() - 5)
            } else {
                String::new()
            }
        );
    }
    match t.sigma_mm {
        Some(sig) => s += &format!("; marker noise {sig:.3e} mm"),
        None => s += "; no residual freedom to estimate the noise: no covariances",
    }
    s
}

fn report<'a>(t: &'a NailTrack, frames: &[i64]) -> ClusterReport<'a> {
    ClusterReport {
        name: &t.name,
        markers: &t.markers,
        geometry_mm: t.geometry.iter().map(|p| [p.x, p.y, p.z]).collect(),
        frames: t.poses.len(),
        posed: t.posed(),
        partial: t.partial(),
        missing_too_few_markers: count_gaps(t, Gap::TooFewMarkers),
        missing_collinear: count_gaps(t, Gap::Collinear),
        gaps: runs(t, frames),
        sigma_mm: t.sigma_mm,
        dof: t.dof,
        max_rms_mm: t.rms_mm.iter().flatten().fold(0.0, |a: f64, &b| a.max(b)),
        iterations: t.iterations,
    }
}
