//! `handsynth track`: nail poses through an image sequence, as a task for the solver.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::ValueEnum;
use handsynth_kinematics::io::{thesis, write_task_json};
use handsynth_vision::select::{select_frames, SelectOptions};
use handsynth_vision::sequence::ImageSequence;
use handsynth_vision::track::{
    task_from_frames, Finger, FingerLabels, FrameObservation, Quality, Repair, TrackOptions,
    Tracker, LAYOUT_ORDER,
};
use serde::Serialize;

use super::vision_common::{
    load_camera, parse_marker_size, parse_max_reprojection, MarkerArgs, Method,
};

/// Output formats of `handsynth track`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One `handsynth.task/1` JSON file (poses in the camera frame; null where not observed).
    Json,
    /// A folder of the thesis's <finger>FK.txt files (frames with every finger observed).
    Thesis,
}

/// Track the nail markers through an image sequence and write their poses as a task.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Tracks the five nail markers through an image sequence (thesis §3.5) and writes \
the pose of every finger's nail in every frame as a task for `handsynth solve`.\n\n\
IMAGES is a folder, a glob pattern (quote it) or one file; frames are read in natural order \
(frame2 before frame10). The fingers are labelled in the first frame with five markers from the \
hand's layout, at any rotation in the image (sorted by angle around their centroid the nails \
run along an open arc; the thumb is the end of the arc farther from its neighbour), or, when \
the layout is undecidable (the command then says so), from a labelling file given with \
--labels: JSON `{\"thumb\": [u, v], \"index\": [u, v], ...}` with approximate pixel positions \
in the first frame showing them, any subset of thumb, index, middle, third, fourth (only the \
named fingers are tracked). Identities are kept by constant-velocity prediction of each corner \
and a minimum-cost (Hungarian) assignment with DAISY-style corner descriptors; a marker lost \
for some frames is searched for in a growing window. When \
both planar pose minima fit the corners, each is followed through the frames as a branch and \
the branch with the lower accumulated reprojection error gives the pose.\n\n\
Identities are guarded: a track that may hold another track's marker (it lost its own next \
to one, or it was matched farther from its prediction than a marker side, half a side after \
being lost) is in doubt, with the tracks it may have exchanged markers with, until the hand's \
layout settles them for 3 frames in a row: the nails' order along the arc with all five seen, \
or the trusted markers seen beside them (of two nails, the one whose finger is nearer a third \
nail's along the hand is nearer it in the image). They then take the fingers found (a repair \
where that differs).\n\n\
Every observation gets a quality flag (good, ambiguous, high_error, identity_doubtful); only \
good ones become poses in the task, the others are null (kept with --keep-flagged). After the \
run a table gives per finger the good, flagged (by reason) and missing frames and the \
repairs. --observations writes \
every observation with its flag, errors and corners as JSON. --select N keeps at most N \
well-conditioned, mutually distinct frames (thesis §3.7).\n\n\
Poses are camera_from_nail in mm (pose_frame `camera`): the marker frame is taken as the nail \
frame. The task's branches are index, middle, third, fourth, thumb.",
    after_help = "EXAMPLES:\n    \
handsynth track frames/ --camera calib.yml --marker-size 9 -o task.json\n    \
handsynth track 'frames/*.png' --camera calib.xml --marker-size 9 --labels first.json -o task.json\n    \
handsynth track frames/ --camera calib.yml --marker-size 9 --select 60 --format thesis -o thesis_dir\n    \
handsynth track frames/ --camera calib.yml --marker-size 9 -o task.json --observations obs.json"
)]
pub struct Args {
    /// Folder, glob pattern or single image.
    pub images: PathBuf,
    /// Calibration file (OpenCV YAML/XML or JSON).
    #[arg(long, value_name = "CALIB")]
    pub camera: PathBuf,
    /// Side of the marker's black square, mm (0.1 to 1000).
    #[arg(long, value_name = "MM", value_parser = parse_marker_size)]
    pub marker_size: f64,
    /// Output file (json) or folder (thesis).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Finger labelling file (JSON, approximate pixel positions in the first frame).
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Keep at most N frames chosen for conditioning and diversity (thesis §3.7).
    #[arg(long, value_name = "N", value_parser = parse_select)]
    pub select: Option<usize>,
    /// Also write flagged (ambiguous, high-error) observations as poses.
    #[arg(long)]
    pub keep_flagged: bool,
    /// Write every observation with its quality flag to this JSON file.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<PathBuf>,
    /// Marker formation.
    #[command(flatten)]
    pub marker: MarkerArgs,
    /// P4P solver.
    #[arg(long, value_enum, default_value_t = Method::Ippe)]
    pub method: Method,
    /// Largest RMS reprojection error of a good observation, px (0.001 to 100).
    #[arg(long, default_value_t = 1.0, value_name = "PX", value_parser = parse_max_reprojection)]
    pub max_reprojection: f64,
}

#[derive(Serialize)]
struct ObsJson {
    frame: usize,
    name: String,
    finger: Finger,
    quality: Quality,
    corners_px: [[f64; 2]; 4],
    camera_from_nail: handsynth_dualquat::DualQuat,
    reprojection_px: f64,
    ambiguity: f64,
    chosen_by_prior: bool,
    redetected: bool,
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    match a.format {
        Format::Json => super::check_output_file(&a.output)?,
        Format::Thesis => super::check_output_dir(&a.output)?,
    }
    let camera = load_camera(&a.camera)?;
    let seq = ImageSequence::open(&a.images)
        .with_context(|| format!("cannot open {}", a.images.display()))?;
    let opts = TrackOptions {
        detector: a.marker.detector()?,
        method: a.method.into(),
        max_reprojection_px: a.max_reprojection,
        use_descriptors: true,
        guard_identities: true,
    };
    let mut tracker = Tracker::new(camera, a.marker_size, opts)?;
    if let Some(l) = &a.labels {
        tracker = tracker.with_labels(FingerLabels::from_file(l)?);
    }
    let mut frames: Vec<FrameObservation> = Vec::with_capacity(seq.len());
    for i in 0..seq.len() {
        let img = seq.load(i)?;
        let obs = tracker
            .process(&img)
            .with_context(|| format!("frame {i} ({})", seq.paths()[i].display()))?;
        frames.push(obs);
    }
    if !tracker.is_initialised() {
        bail!(
            "no frame of {} shows all five markers (or those of --labels): fingers could not be labelled",
            a.images.display()
        );
    }
    let names = seq.file_names();
    if let Some(path) = &a.observations {
        let all: Vec<ObsJson> = frames
            .iter()
            .flat_map(|f| {
                f.markers.iter().map(|m| ObsJson {
                    frame: f.index,
                    name: names[f.index].clone(),
                    finger: m.finger,
                    quality: m.quality,
                    corners_px: m.corners_px.map(|p| [p.x, p.y]),
                    camera_from_nail: m.camera_from_marker,
                    reprojection_px: m.reprojection_px,
                    ambiguity: m.ambiguity,
                    chosen_by_prior: m.chosen_by_prior,
                    redetected: m.redetected,
                })
            })
            .collect();
        super::write_output(Some(path), &(serde_json::to_string_pretty(&all)? + "\n"))?;
    }
    let mut keep: Vec<usize> = (0..frames.len()).collect();
    if let Some(n) = a.select {
        let so = SelectOptions {
            max_frames: n,
            max_reprojection_px: a.max_reprojection,
            ..SelectOptions::default()
        };
        keep = select_frames(&frames, &so);
    }
    if a.format == Format::Thesis {
        // The thesis format cannot mark a missing pose: frames with every finger usable only.
        keep.retain(|&i| {
            Finger::ALL
                .iter()
                .all(|f| usable(&frames[i], *f, a.keep_flagged))
        });
    }
    let total = frames.len();
    let task = task_from_frames(
        &frames,
        &names,
        &keep,
        a.keep_flagged,
        &camera,
        a.marker_size,
    );
    let observed: usize = task.poses.iter().flatten().filter(|p| p.is_some()).count();
    // An empty task is a failed run, not a result: say why instead of writing it.
    if keep.is_empty() && a.select.is_some() {
        bail!(
            "--select kept no frame of {total}: none has every finger observed with good \
             quality, reprojection error <= {} px (--max-reprojection) and ambiguity <= {}",
            a.max_reprojection,
            SelectOptions::default().max_ambiguity
        );
    }
    if keep.is_empty() && a.format == Format::Thesis {
        bail!("no frame has all five fingers observed with good quality; the thesis format needs them");
    }
    if observed == 0 {
        bail!(
            "no good pose in any of the {total} frames ({} observations, none good with \
             reprojection error <= {} px (--max-reprojection)); check --marker-size and the \
             calibration, or use --keep-flagged",
            frames.iter().map(|f| f.markers.len()).sum::<usize>(),
            a.max_reprojection
        );
    }
    match a.format {
        Format::Json => write_task_json(&a.output, &task)?,
        Format::Thesis => {
            thesis::write_thesis_dir(&a.output, &task)?;
        }
    }
    let flagged = frames
        .iter()
        .flat_map(|f| &f.markers)
        .filter(|m| m.quality != Quality::Good)
        .count();
    eprintln!(
        "{total} frames read, {} kept, {observed} of {} poses observed ({flagged} observations flagged) -> {}",
        keep.len(),
        5 * keep.len(),
        a.output.display()
    );
    eprint!("{}", finger_report(&frames, tracker.repairs()));
    Ok(())
}

/// Per finger: frames with a good pose, flagged observations (by reason), frames without an
/// observation, and the identity repairs the hand's layout made.
fn finger_report(frames: &[FrameObservation], repairs: &[Repair]) -> String {
    let mut out = String::from(
        "finger   good  doubtful_identity  high_error  ambiguous  missing  repaired\n",
    );
    for f in LAYOUT_ORDER {
        let count = |q: Quality| {
            frames
                .iter()
                .filter(|o| o.finger(f).is_some_and(|m| m.quality == q))
                .count()
        };
        let missing = frames.iter().filter(|o| o.finger(f).is_none()).count();
        let repaired = repairs.iter().filter(|r| r.to == f).count();
        out += &format!(
            "{:<7} {:>5}  {:>17}  {:>10}  {:>9}  {:>7}  {:>8}\n",
            f.name(),
            count(Quality::Good),
            count(Quality::IdentityDoubtful),
            count(Quality::HighError),
            count(Quality::Ambiguous),
            missing,
            repaired
        );
    }
    for r in repairs {
        out += &format!(
            "frame {}: the {} track is the {} from here on (the hand's layout)\n",
            r.frame,
            r.from.name(),
            r.to.name()
        );
    }
    out
}

/// clap value parser of `--select`: a frame count of at least 1.
fn parse_select(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!(
            "`{s}` is not a frame count (expected 1 to {})",
            usize::MAX
        )),
    }
}

fn usable(f: &FrameObservation, finger: Finger, keep_flagged: bool) -> bool {
    f.finger(finger)
        .is_some_and(|m| keep_flagged || m.quality == Quality::Good)
}
