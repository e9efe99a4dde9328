//! `handsynth demo`: the whole pipeline on a synthetic subject, from rendered images to a
//! fitted model, compared with the truth, with a one-page report.
//!
//! Steps: a seeded random subject hand around the nominal one; a smooth motion through random
//! key configurations (inside a fraction of the joint ranges, so that the nails stay turned
//! toward the camera and frame-to-frame motion stays within the tracker's gate); one rendered
//! marker image per frame; tracking back to nail poses in the camera frame; frame selection
//! (thesis §3.7); LM synthesis from the nominal hand (the initialisation estimates the base
//! transform camera ← model); axis errors against the truth measured at the fitted anchor
//! points (near the joints, not at the camera origin); plots and `report.html` (the PNGs
//! inlined as data URIs, so the page opens on its own). With `--ga`, the GA search of
//! `handsynth solve -S ga` ([`super::solve_ga::execute`], not a copy of it) runs on the tracked
//! poses after LM and its result joins the report. `axes.json` and `summary.json` carry the
//! numbers the end-to-end tests (tests/) check.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use handsynth_dualquat::{pose_distance, DualQuat, Line};
use handsynth_kinematics::io;
use handsynth_kinematics::{
    axes_at, fk_all, generate_angles, nominal_hand, random_subject, rng_for, GenOptions, PoseFrame,
    SubjectOptions, Task, TreeModel, Truth, TASK_SCHEMA,
};
use handsynth_synth::init::anchors;
use handsynth_synth::quality::axis_errors;
use handsynth_synth::{solve, Control, SolveOptions};
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use handsynth_vision::select::{select_frames, SelectOptions};
use handsynth_vision::track::{
    Finger, FingerLabels, FrameObservation, Quality, TrackOptions, Tracker,
};
use handsynth_vision::Camera;
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Run the whole pipeline on a synthetic subject and write a report.
#[derive(clap::Args, Debug, Clone)]
#[command(
    long_about = "Runs the whole pipeline on a synthetic subject: a seeded random subject hand \
(segment lengths, axis tilts and offsets drawn around the nominal hand), a smooth motion \
through random key configurations, one rendered image per frame of the square nail markers as \
a calibrated camera sees them (blur, pixel noise, background clutter), tracking of the markers \
back to nail poses in the camera frame, frame selection (thesis §3.7), Levenberg-Marquardt \
synthesis from the nominal hand, and a comparison with the truth: every axis's direction and \
position error (measured at the fitted anchor point near the joint) next to the solver's \
predicted standard deviation.\n\n\
DIR receives model.json, model.urdf, model.mjcf.xml (MuJoCo), axes.txt and anglesTest.txt \
(thesis format), angles.csv and angles.npz (joint angles per frame), truth.json, \
tracked.json, camera.yml, errors.csv, dimensions.csv (link lengths of the nominal, true and \
fitted hands), hand.png (the three hands drawn), convergence.png, axis_errors.png, \
pose_errors.png and report.html (one self-contained page, the plots inlined, with what accuracy \
to expect), axes.json (fitted and true axes in the camera \
frame with their anchor points) and summary.json (the numbers of the summary), plus frames/ \
with the rendered images, their truth.json (every frame's true nail poses in the camera frame), \
camera.yml and labels.json (the first frame's finger positions, for `handsynth track \
--labels`) when --keep-frames is given.\n\n\
With --ga, the hybrid GA search (`handsynth solve -S ga --init nominal`) runs on the tracked \
poses after LM; its files go to DIR/ga and the report shows its fitness curve and its axis \
errors next to LM's.",
    after_help = "(-h shows the common options, --help all of them.)",
    after_long_help = "EXAMPLES:\n    \
handsynth demo\n    \
handsynth demo --seed 3 --frames 200 -o demo3\n    \
handsynth demo --width 640 --height 480 --frames 80 --select 30\n    \
handsynth demo --ga --ga-time 5m -o demo_ga\n    \
handsynth demo --assumed-focal 1120 -o miscalibrated"
)]
pub struct Args {
    /// Output folder.
    #[arg(short, long, default_value = "demo_out")]
    pub output: PathBuf,
    /// Seed of the subject, the motion, and the image noise.
    #[arg(long, default_value_t = 2)]
    pub seed: u64,
    /// Number of rendered frames.
    #[arg(long, default_value_t = 160)]
    pub frames: usize,
    /// Frames kept by the selection for the solve.
    #[arg(long, default_value_t = 60)]
    pub select: usize,
    /// Pixel intensity noise of the images (standard deviation, intensity 0..1; 0.01 shifts a
    /// sub-pixel corner by about 0.02 px).
    #[arg(long, default_value_t = 0.008)]
    pub noise: f64,
    /// Image width, px.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Image height, px.
    #[arg(long, default_value_t = 960)]
    pub height: u32,
    /// Focal length, px.
    #[arg(long, default_value_t = 1400.0)]
    pub focal: f64,
    /// Side of the markers' black square, mm (sized to the nails).
    #[arg(long, default_value_t = 9.0)]
    pub marker_mm: f64,
    /// Fraction of each joint's range the motion uses (around the range's middle).
    #[arg(long, default_value_t = 0.3, hide_short_help = true)]
    pub range: f64,
    /// Focal length the tracker is TOLD, px (default: the true one). A wrong value shows how a
    /// miscalibrated camera corrupts the result.
    #[arg(long)]
    pub assumed_focal: Option<f64>,
    /// Keep the rendered frames in DIR/frames.
    #[arg(long)]
    pub keep_frames: bool,
    /// LM restarts from perturbed angles when the fit is not exact (as `solve --restarts`; default:
    /// the solver's).
    #[arg(long, value_name = "N", hide_short_help = true)]
    pub restarts: Option<usize>,
    /// After LM, also run the hybrid GA search (`handsynth solve -S ga --init nominal`) on the
    /// tracked poses; its outputs go to DIR/ga.
    #[arg(long)]
    pub ga: bool,
    /// GA time limit, as `solve -S ga -T`: `90s`, `10m`, `2h`, or hours.
    #[arg(long, value_name = "T", default_value = "60s", requires = "ga")]
    pub ga_time: String,
    /// GA generation limit (default: that of `solve -S ga`).
    #[arg(long, value_name = "N", requires = "ga", hide_short_help = true)]
    pub ga_generations: Option<u64>,
    /// GA population per island (default: that of `solve -S ga`).
    #[arg(long, value_name = "N", requires = "ga", hide_short_help = true)]
    pub ga_population: Option<usize>,
    /// GA islands (default: that of `solve -S ga`).
    #[arg(long, value_name = "N", requires = "ga", hide_short_help = true)]
    pub ga_islands: Option<usize>,
}

/// Joint order of the task's branches = the model's branch order.
const FINGERS: [Finger; 5] = [
    Finger::Index,
    Finger::Middle,
    Finger::Third,
    Finger::Fourth,
    Finger::Thumb,
];

/// Everything the pipeline produced (also written to DIR/summary.json, which the e2e tests
/// in tests/ read).
pub struct Outcome {
    /// Per-axis rows.
    pub axes: Vec<AxisRow>,
    /// Frames rendered, tracked with all five fingers good, kept.
    pub frames: (usize, usize, usize),
    /// Wall time, s.
    pub seconds: f64,
    /// RMS nail residual of the fit (mm, rad).
    pub rms: (f64, f64),
    /// Median tracked pose error against the truth (deg, mm).
    pub median_pose_error: (f64, f64),
    /// The GA's result (with --ga): its per-axis errors (no predicted std devs) and summary.
    pub ga: Option<(Vec<AxisRow>, super::solve_ga::GaResult)>,
    /// The nominal hand's per-axis errors, placed as the solver's initialisation placed it
    /// (the reference a fit should beat; no std devs).
    pub nominal_axes: Vec<AxisRow>,
    /// Link lengths of the nominal, true and fitted hands.
    pub dimensions: Dimensions,
}

/// Link lengths (mm) of the three hands, segment by segment (see [`link_lengths`]).
pub struct Dimensions {
    /// The nominal hand's.
    pub nominal: Vec<(String, f64)>,
    /// The subject's (truth).
    pub truth: Vec<(String, f64)>,
    /// The fitted model's.
    pub fitted: Vec<(String, f64)>,
}

impl Dimensions {
    /// `(segment, nominal, truth, fitted)` for every segment of the truth (NaN where a hand
    /// lacks it).
    pub fn rows(&self) -> Vec<(String, f64, f64, f64)> {
        let get = |v: &[(String, f64)], l: &str| {
            v.iter().find(|(x, _)| x == l).map_or(f64::NAN, |(_, d)| *d)
        };
        self.truth
            .iter()
            .map(|(l, t)| (l.clone(), get(&self.nominal, l), *t, get(&self.fitted, l)))
            .collect()
    }
}

/// Where an LM run starts in the convergence curve.
struct RunMark {
    /// Index into the curve.
    at: usize,
    attempt: usize,
    run: usize,
}

/// One axis's error and predicted standard deviation.
pub struct AxisRow {
    /// Qualified joint name.
    pub joint: String,
    /// Direction error, rad.
    pub direction: f64,
    /// Position error near the joint, mm.
    pub position: f64,
    /// Predicted direction standard deviation, rad (None: undetermined).
    pub direction_std: Option<f64>,
    /// Predicted position standard deviation, mm.
    pub position_std: Option<f64>,
}

impl Outcome {
    /// Largest direction error, rad.
    pub fn max_direction(&self) -> f64 {
        self.axes.iter().map(|a| a.direction).fold(0.0, f64::max)
    }
    /// Largest position error, mm.
    pub fn max_position(&self) -> f64 {
        self.axes.iter().map(|a| a.position).fold(0.0, f64::max)
    }
    /// The nominal hand's largest direction (rad) and position (mm) errors.
    pub fn nominal_max(&self) -> (f64, f64) {
        let a = &self.nominal_axes;
        (
            a.iter().map(|r| r.direction).fold(0.0, f64::max),
            a.iter().map(|r| r.position).fold(0.0, f64::max),
        )
    }
}

/// One hand drawn in the camera frame at the task's first frame: per branch the polyline
/// through its joints' points ([`chain_points`]) to the nail, and a 20 mm segment along each
/// joint axis at its point.
struct HandDrawing {
    label: &'static str,
    rgb: (u8, u8, u8),
    chains: Vec<Vec<Vector3<f64>>>,
    axes: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl HandDrawing {
    fn new(
        label: &'static str,
        model: &TreeModel,
        q: &[f64],
        base: &DualQuat,
        rgb: (u8, u8, u8),
    ) -> Self {
        let lines = axes_at(model, q);
        let mut chains = Vec::new();
        let mut axes = Vec::new();
        for (k, pts) in chain_points(model, q).into_iter().enumerate() {
            for (c, &i) in model.chain_indices(k).iter().enumerate() {
                // The common joints once (from the first branch).
                if k == 0 || c >= model.common.len() {
                    let d = base.transform_vector(lines[i].direction()) * 10.0;
                    let p = base.transform_point(&pts[c]);
                    axes.push((p - d, p + d));
                }
            }
            chains.push(pts.iter().map(|p| base.transform_point(p)).collect());
        }
        Self {
            label,
            rgb,
            chains,
            axes,
        }
    }
}

/// Per branch, the points of its chain's joints then its nail, at configuration `q`: from the
/// nail inwards, each joint's point is the foot of the perpendicular from the next point to
/// the joint's axis. Unlike the common normal of two consecutive axes (which runs off to
/// infinity as they become parallel, as flexion axes nearly are), this is well defined for
/// any axes, and the distances between consecutive points do not depend on `q` (a joint's
/// point stays put when the chain turns about its axis, and the next point turns with it).
fn chain_points(model: &TreeModel, q: &[f64]) -> Vec<Vec<Vector3<f64>>> {
    let axes = axes_at(model, q);
    let nails = fk_all(model, q);
    (0..model.n_branches())
        .map(|k| {
            let chain = model.chain_indices(k);
            let mut pts = vec![nails[k].translation(); chain.len() + 1];
            for c in (0..chain.len()).rev() {
                pts[c] = axes[chain[c]].closest_point(&pts[c + 1]);
            }
            pts
        })
        .collect()
}

/// A model's link lengths, mm: for every branch, the distance between consecutive points of
/// [`chain_points`] (joint to joint, the last joint to the nail). The common chain's (the
/// wrist's) segments are listed once, from the first branch; each label is `FROM -> TO` with
/// qualified joint names.
pub fn link_lengths(model: &TreeModel, q: &[f64]) -> Vec<(String, f64)> {
    let names = model.qualified_joint_names();
    let mut out: Vec<(String, f64)> = Vec::new();
    for (k, pts) in chain_points(model, q).into_iter().enumerate() {
        let b = &model.branches[k];
        let chain = model.chain_indices(k);
        for (c, &i) in chain.iter().enumerate() {
            let to = match chain.get(c + 1) {
                Some(&j) => names[j].clone(),
                None => format!("{}/nail", b.name),
            };
            let label = format!("{} -> {}", names[i], to);
            if !out.iter().any(|(l, _)| *l == label) {
                out.push((label, (pts[c + 1] - pts[c]).norm()));
            }
        }
    }
    out
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    let out = run_pipeline(&a, true)?;
    let dir = &a.output;
    if let Some((rows, g)) = &out.ga {
        let md = rows.iter().map(|r| r.direction).fold(0.0, f64::max);
        let mp = rows.iter().map(|r| r.position).fold(0.0, f64::max);
        println!(
            "GA: {} generations in {:.1} s ({:?}), best error {:.3e}; max direction error {:.3} deg, max position error {:.3} mm",
            g.generations,
            g.seconds,
            g.termination,
            g.best_error,
            md.to_degrees(),
            mp
        );
    }
    println!(
        "demo: {} frames rendered, {} tracked with all five nails, {} used; {:.1} s",
        out.frames.0, out.frames.1, out.frames.2, out.seconds
    );
    println!(
        "tracked nail poses vs truth (median): {:.3} deg, {:.3} mm",
        out.median_pose_error.0, out.median_pose_error.1
    );
    println!(
        "recovered axes vs truth: max direction error {:.3} deg, max position error {:.3} mm (target 1 deg, 1 mm)",
        out.max_direction().to_degrees(),
        out.max_position()
    );
    println!("report: {}", dir.join("report.html").display());
    Ok(())
}

fn camera_placement(model: &TreeModel, q: &[f64], camera: &Camera) -> DualQuat {
    // Look at the hand from the dorsal side, turned toward the thumb so that its nail (which
    // faces sideways at rest) is seen too: the viewing direction halves the angle between the
    // mean dorsal nail normal and the thumb nail normal.
    let poses = fk_all(model, q);
    let n = |p: &DualQuat| p.transform_vector(&Vector3::z());
    let thumb = model.branch_index("thumb");
    let mut dorsal = Vector3::zeros();
    let mut centre = Vector3::zeros();
    for (k, p) in poses.iter().enumerate() {
        centre += p.translation();
        if Some(k) != thumb {
            dorsal += n(p);
        }
    }
    centre /= poses.len().max(1) as f64;
    let dorsal = dorsal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    let normal = match thumb {
        Some(t) => (dorsal + n(&poses[t]))
            .try_normalize(1e-9)
            .unwrap_or(dorsal),
        None => dorsal,
    };
    let extent = poses
        .iter()
        .map(|p| (p.translation() - centre).norm())
        .fold(10.0, f64::max);
    // The nails span about 55 % of the shorter image side.
    let span_px = 0.275 * f64::from(camera.width.min(camera.height));
    let dist = camera.fx.min(camera.fy) * (extent + 15.0) / span_px;
    let rot = UnitQuaternion::rotation_between(&(-normal), &Vector3::z()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let eye = centre + normal * dist;
    DualQuat::from_rotation_translation(&rot, &(-(rot * eye)))
}

/// A smooth path through key configurations (linear in the angles, eased at the keys).
fn motion(model: &TreeModel, a: &Args) -> Vec<Vec<f64>> {
    let n_keys = (a.frames / 20).max(2) + 1;
    let keys = generate_angles(
        model,
        &GenOptions {
            poses: n_keys,
            zero: false,
            nolimits: false,
            smooth: false,
        },
        &mut rng_for(a.seed, 0),
    );
    let mid: Vec<f64> = model.joints().map(|j| j.mid_range()).collect();
    let keys: Vec<Vec<f64>> = keys
        .iter()
        .map(|q| {
            q.iter()
                .zip(&mid)
                .map(|(x, m)| m + a.range * (x - m))
                .collect()
        })
        .collect();
    let segs = n_keys - 1;
    (0..a.frames)
        .map(|f| {
            let s = if a.frames > 1 {
                f as f64 * segs as f64 / (a.frames - 1) as f64
            } else {
                0.0
            };
            let k = (s.floor() as usize).min(segs - 1);
            let t = s - k as f64;
            let t = t * t * (3.0 - 2.0 * t);
            keys[k]
                .iter()
                .zip(&keys[k + 1])
                .map(|(x, y)| x + t * (y - x))
                .collect()
        })
        .collect()
}

/// The pipeline; `write` = write the output folder.
pub fn run_pipeline(a: &Args, write: bool) -> anyhow::Result<Outcome> {
    if a.frames < 10 {
        bail!("--frames {}: at least 10 frames are needed", a.frames);
    }
    if a.select < 5 {
        bail!("--select {}: at least 5 frames are needed", a.select);
    }
    super::vision_common::check_marker_size(a.marker_mm)?;
    if write {
        super::check_output_dir(&a.output)?;
    }
    if !(a.noise >= 0.0 && a.noise.is_finite()) {
        bail!("--noise {} must be >= 0", a.noise);
    }
    if !(a.range > 0.0 && a.range <= 1.0) {
        bail!("--range {} must be in (0, 1]", a.range);
    }
    if let Some(f) = a.assumed_focal {
        if !(f > 0.0 && f.is_finite()) {
            bail!("--assumed-focal {f} must be positive");
        }
    }
    let start = Instant::now();
    let nominal = nominal_hand();
    let mut subject = random_subject(
        &nominal,
        &SubjectOptions {
            scale_min: 0.85,
            scale_max: 1.15,
            tilt_deg: 5.0,
            offset_mm: 2.0,
        },
        &mut rng_for(a.seed, 1),
    )?;
    subject.name = format!("demo subject seed {}", a.seed);
    let camera = Camera::new(
        a.focal,
        a.focal,
        f64::from(a.width) / 2.0 - 0.5,
        f64::from(a.height) / 2.0 - 0.5,
        a.width,
        a.height,
    )?;
    let angles = motion(&subject, a);
    let mid: Vec<f64> = subject.joints().map(|j| j.mid_range()).collect();
    let cam_from_model = camera_placement(&subject, &mid, &camera);
    // Truth: nail poses in the camera; a nail turned away from the camera (its marker seen
    // from behind or nearly edge-on) is not drawn.
    let truth_poses: Vec<Vec<DualQuat>> = angles
        .iter()
        .map(|q| {
            fk_all(&subject, q)
                .into_iter()
                .map(|p| cam_from_model * p)
                .collect()
        })
        .collect();
    let visible = |p: &DualQuat| {
        let n = p.transform_vector(&Vector3::z());
        let t = p.translation();
        t.z > 0.0 && n.dot(&(-t.normalize())) > 0.25
    };
    // The sequence starts at the first frame that shows all five nails (the tracker labels
    // the fingers on its first frame with enough markers).
    let f0 = truth_poses
        .iter()
        .position(|ps| ps.iter().all(&visible))
        .context("no frame shows all five nails: try another --seed or a smaller --range")?;
    let angles: Vec<Vec<f64>> = angles[f0..].to_vec();
    let truth_poses: Vec<Vec<DualQuat>> = truth_poses[f0..].to_vec();
    let opts = RenderOptions {
        supersample: 3,
        blur_sigma_px: 0.6,
        noise_sigma: a.noise,
        clutter: 20,
        ..RenderOptions::default()
    };
    let images: Vec<handsynth_vision::GrayImage> = truth_poses
        .par_iter()
        .enumerate()
        .map(|(f, ps)| {
            let specs: Vec<MarkerSpec> = ps
                .iter()
                .filter(|p| visible(p))
                .map(|p| MarkerSpec::plain(*p, a.marker_mm))
                .collect();
            let o = RenderOptions {
                seed: a.seed.wrapping_mul(1_000_003).wrapping_add(f as u64),
                ..opts.clone()
            };
            render(&camera, &specs, &o)
        })
        .collect();
    let t_render = start.elapsed().as_secs_f64();
    if write {
        std::fs::create_dir_all(&a.output)
            .with_context(|| format!("cannot create {}", a.output.display()))?;
        if a.keep_frames {
            let fd = a.output.join("frames");
            std::fs::create_dir_all(&fd)
                .with_context(|| format!("cannot create {}", fd.display()))?;
            for (f, img) in images.iter().enumerate() {
                let p = fd.join(format!("frame_{f:04}.png"));
                img.to_luma8()
                    .save(&p)
                    .with_context(|| format!("cannot write {}", p.display()))?;
            }
            // The ground truth of every rendered frame, in the camera frame: null where the
            // nail was not drawn (turned away from the camera).
            let all = Task {
                schema: TASK_SCHEMA.to_string(),
                branches: subject.branches.iter().map(|b| b.name.clone()).collect(),
                pose_frame: PoseFrame::Camera,
                frame_names: (0..images.len())
                    .map(|f| format!("frame_{f:04}.png"))
                    .collect(),
                poses: (0..subject.branches.len())
                    .map(|k| {
                        truth_poses
                            .iter()
                            .map(|ps| Some(ps[k]).filter(|p| visible(p)))
                            .collect()
                    })
                    .collect(),
                covariances: Vec::new(),
                truth: None,
            };
            io::write_task_json(&fd.join("truth.json"), &all)?;
            super::write_output(Some(&fd.join("camera.yml")), &camera.to_opencv_yaml())?;
        }
    }
    // Track with the camera the user believes in.
    let mut told = camera;
    if let Some(f) = a.assumed_focal {
        told.fx = f;
        told.fy = f;
    }
    // Finger labels, as a user gives them with `handsynth track --labels` (approximate pixel
    // positions in the frame the tracker labels on): here the projected true nail centres.
    // The tracker's automatic labelling from the hand's layout assumes a flat, open hand (the
    // four nails in a row), which a random configuration need not be. Until the tracker has
    // labelled (it needs a frame with all five markers detected) it holds no state, so it is
    // re-created with the labels of the frame at hand.
    let labels_at = |f: usize| {
        let mut labels = FingerLabels::default();
        for (k, b) in subject.branches.iter().enumerate() {
            let p = truth_poses[f][k];
            if !visible(&p) {
                continue;
            }
            let uv = camera.project(&p.translation()).map(|c| [c.x, c.y]);
            match b.name.as_str() {
                "index" => labels.index = uv,
                "middle" => labels.middle = uv,
                "third" => labels.third = uv,
                "fourth" => labels.fourth = uv,
                "thumb" => labels.thumb = uv,
                _ => {}
            }
        }
        labels
    };
    if write && a.keep_frames {
        // The first frame's labels, for `handsynth track --labels` on the kept frames.
        let text = serde_json::to_string_pretty(&labels_at(0))? + "\n";
        super::write_output(Some(&a.output.join("frames").join("labels.json")), &text)?;
    }
    let mut tracker = Tracker::new(told, a.marker_mm, TrackOptions::default())?;
    let mut obs: Vec<FrameObservation> = Vec::with_capacity(images.len());
    for (f, img) in images.iter().enumerate() {
        if !tracker.is_initialised() {
            tracker =
                Tracker::new(told, a.marker_mm, TrackOptions::default())?.with_labels(labels_at(f));
        }
        obs.push(
            tracker
                .process(img)
                .with_context(|| format!("tracking frame {f}"))?,
        );
    }
    drop(images);
    if !tracker.is_initialised() {
        bail!("no rendered frame shows all five markers: the tracker could not label the fingers");
    }
    let t_track = start.elapsed().as_secs_f64();
    let complete = obs
        .iter()
        .filter(|o| {
            FINGERS
                .iter()
                .all(|f| o.finger(*f).is_some_and(|m| m.quality == Quality::Good))
        })
        .count();
    if write {
        let per: Vec<String> = FINGERS
            .iter()
            .map(|f| {
                let seen = obs.iter().filter(|o| o.finger(*f).is_some()).count();
                let good = obs
                    .iter()
                    .filter(|o| o.finger(*f).is_some_and(|m| m.quality == Quality::Good))
                    .count();
                format!("{f:?} {good}/{seen}")
            })
            .collect();
        eprintln!(
            "tracked {} frames in {:.1} s (rendering {:.1} s): good/seen per finger {}; {} frames with all five good",
            obs.len(),
            t_track - t_render,
            t_render,
            per.join(", "),
            complete
        );
    }
    let so = SelectOptions {
        max_frames: a.select,
        // Keep up to --select frames: the diversity order still decides which.
        min_distance: 0.0,
        ..SelectOptions::default()
    };
    let mut keep = select_frames(&obs, &so);
    keep.sort_unstable();
    // With min_distance 0, select_frames can return a frame twice once every usable frame is
    // kept; a frame is one measurement.
    keep.dedup();
    if keep.len() < 5 {
        bail!(
            "frame selection kept {} frames (of {} rendered, {} with all five nails tracked): too few to solve",
            keep.len(),
            obs.len(),
            complete
        );
    }
    let branch_names: Vec<String> = subject.branches.iter().map(|b| b.name.clone()).collect();
    let finger_of = |name: &str| match name {
        "index" => Some(Finger::Index),
        "middle" => Some(Finger::Middle),
        "third" => Some(Finger::Third),
        "fourth" => Some(Finger::Fourth),
        "thumb" => Some(Finger::Thumb),
        _ => None,
    };
    let mut poses: Vec<Vec<Option<DualQuat>>> = Vec::new();
    let mut pose_err: Vec<(f64, f64)> = Vec::new(); // per kept frame: mean (deg, mm)
    let mut all_err: Vec<(f64, f64)> = Vec::new();
    for (k, name) in branch_names.iter().enumerate() {
        let fi = finger_of(name).with_context(|| format!("unknown branch {name}"))?;
        poses.push(
            keep.iter()
                .map(|&i| {
                    obs[i]
                        .finger(fi)
                        .filter(|m| m.quality == Quality::Good)
                        .map(|m| m.camera_from_marker)
                })
                .collect(),
        );
        let _ = k;
    }
    for (j, &i) in keep.iter().enumerate() {
        let mut s = (0.0, 0.0, 0usize);
        for (k, b) in poses.iter().enumerate() {
            if let Some(p) = b[j] {
                // A plain square marker does not fix its in-plane orientation (the solver fits
                // each marker's mounting): compare modulo quarter turns about the nail normal.
                let (ang, d) = (0..4)
                    .map(|q| {
                        let turn = DualQuat::from_rotation_translation(
                            &UnitQuaternion::from_axis_angle(
                                &Vector3::z_axis(),
                                f64::from(q) * std::f64::consts::FRAC_PI_2,
                            ),
                            &Vector3::zeros(),
                        );
                        pose_distance(&(p * turn), &truth_poses[i][k])
                    })
                    .fold((f64::INFINITY, f64::INFINITY), |m, x| {
                        if x.0 < m.0 {
                            x
                        } else {
                            m
                        }
                    });
                all_err.push((ang.to_degrees(), d));
                s = (s.0 + ang.to_degrees(), s.1 + d, s.2 + 1);
            }
        }
        let n = s.2.max(1) as f64;
        pose_err.push((s.0 / n, s.1 / n));
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let median_pose_error = (
        median(all_err.iter().map(|e| e.0).collect()),
        median(all_err.iter().map(|e| e.1).collect()),
    );
    let names_frames: Vec<String> = keep.iter().map(|i| format!("frame_{i:04}.png")).collect();
    let task = Task {
        schema: TASK_SCHEMA.to_string(),
        branches: branch_names.clone(),
        pose_frame: PoseFrame::Camera,
        frame_names: names_frames.clone(),
        poses,
        covariances: Vec::new(),
        truth: None,
    };
    // Solve from the nominal hand.
    let solve_start = Instant::now();
    let mut curve: Vec<(f64, f64)> = Vec::new();
    // Where each LM run of the prior schedule (and each attempt) starts in the curve: the
    // cost jumps up there because the prior is relaxed or the attempt restarts, not because
    // the solver diverges.
    let mut marks: Vec<RunMark> = Vec::new();
    // Tracked poses carry the tracker's noise (about 0.5 mm here): hopping between axis
    // minima only refits that noise (measured on this demo: 9.4 s -> 60 s, RMS 0.051 ->
    // 0.032 mm, the axes no closer to the truth). The angle hops stay on. Noisy poses never
    // fit to `accept_rms`, so the attempts from a scaled hand would always run: off too.
    let mut solve_opts = SolveOptions {
        axis_hops: 0,
        restart_scales: Vec::new(),
        ..SolveOptions::default()
    };
    if let Some(r) = a.restarts {
        solve_opts.restarts = r;
    }
    let sol = solve(&task, &nominal, &solve_opts, &mut |p| {
        if marks
            .last()
            .is_none_or(|m| (m.attempt, m.run) != (p.attempt, p.run))
        {
            marks.push(RunMark {
                at: curve.len(),
                attempt: p.attempt,
                run: p.run,
            });
        }
        curve.push((
            solve_start.elapsed().as_secs_f64(),
            p.iteration.cost.max(1e-300),
        ));
        Control::Continue
    })
    .context("the solver failed on the tracked poses")?;
    // Truth axes in the data frame (camera) at the task's frame 1.
    let truth_axes: Vec<Line> = axes_at(&subject, &angles[keep[0]])
        .iter()
        .map(|l| cam_from_model.transform_line(l))
        .collect();
    let names = sol.problem.model.qualified_joint_names();
    let lines = sol.state.lines();
    let points: Vec<Vector3<f64>> = sol.state.axes.iter().map(|x| x.point).collect();
    if names != subject.qualified_joint_names() {
        bail!("the fitted model's joints differ from the subject's");
    }
    let errs = axis_errors(&names, &lines, &points, &truth_axes);
    // The nominal hand as the solver started from it (its base and frame-1 angles from the
    // initialisation): the reference the fit should beat.
    let nom_model = &sol.problem.model;
    let nom_q = sol
        .initial
        .angles
        .first()
        .cloned()
        .unwrap_or_else(|| vec![0.0; nom_model.dof()]);
    let nom_base = sol.initial.base;
    let nom_lines: Vec<Line> = axes_at(nom_model, &nom_q)
        .iter()
        .map(|l| nom_base.transform_line(l))
        .collect();
    let nom_points: Vec<Vector3<f64>> = anchors(nom_model, &nom_q)
        .iter()
        .map(|p| nom_base.transform_point(p))
        .collect();
    let nominal_axes: Vec<AxisRow> = axis_errors(&names, &nom_lines, &nom_points, &truth_axes)
        .into_iter()
        .map(|e| AxisRow {
            joint: e.joint,
            direction: e.direction,
            position: e.position,
            direction_std: None,
            position_std: None,
        })
        .collect();
    let zeros = vec![0.0; sol.model.dof()];
    let drawings = [
        HandDrawing::new(
            "nominal (the solver's start)",
            nom_model,
            &nom_q,
            &nom_base,
            (150, 150, 150),
        ),
        HandDrawing::new(
            "truth",
            &subject,
            &angles[keep[0]],
            &cam_from_model,
            (0, 150, 0),
        ),
        HandDrawing::new(
            "fitted",
            &sol.model,
            &zeros,
            &DualQuat::identity(),
            (30, 60, 220),
        ),
    ];
    let dimensions = Dimensions {
        nominal: link_lengths(&nominal, &nominal.joints().map(|_| 0.0).collect::<Vec<_>>()),
        truth: link_lengths(&subject, &angles[keep[0]]),
        fitted: link_lengths(&sol.model, &zeros),
    };
    let id = &sol.identifiability;
    let axes: Vec<AxisRow> = errs
        .iter()
        .enumerate()
        .map(|(i, e)| AxisRow {
            joint: e.joint.clone(),
            direction: e.direction,
            position: e.position,
            direction_std: id.std_devs.get(i).and_then(|s| s.direction),
            position_std: id.std_devs.get(i).and_then(|s| s.position),
        })
        .collect();
    let mut outcome = Outcome {
        axes,
        frames: (obs.len(), complete, keep.len()),
        seconds: start.elapsed().as_secs_f64(),
        rms: sol.rms,
        median_pose_error,
        ga: None,
        nominal_axes,
        dimensions,
    };
    if write {
        let d = &a.output;
        let w = |name: &str, text: &str| super::write_output(Some(&d.join(name)), text);
        w("model.json", &io::model_to_json(&sol.model))?;
        match io::urdf::model_to_urdf(&sol.model) {
            Ok(u) => w("model.urdf", &u)?,
            Err(e) => eprintln!("warning: no model.urdf: {e}"),
        }
        match io::mjcf::model_to_mjcf(&sol.model) {
            Ok(x) => w("model.mjcf.xml", &x)?,
            Err(e) => eprintln!("warning: no model.mjcf.xml: {e}"),
        }
        let fitted = Task {
            truth: Some(Truth {
                model: sol.model.clone(),
                angles: sol.angles.clone(),
            }),
            ..task.clone()
        };
        super::write_fit_thesis(d, &fitted)?;
        super::angles_out::write_fitted(d, &fitted)?;
        io::write_task_json(&d.join("tracked.json"), &task)?;
        // Where each true axis passes the hand: the anchors of the true model (the foot of
        // the common normal with the next axis of its chain), in the camera frame.
        let truth_anchors: Vec<Vector3<f64>> = anchors(&subject, &angles[keep[0]])
            .iter()
            .map(|p| cam_from_model.transform_point(p))
            .collect();
        let axes_json: Vec<serde_json::Value> = (0..names.len())
            .map(|i| {
                serde_json::json!({
                    "joint": names[i],
                    "truth": truth_axes[i],
                    "truth_anchor": [truth_anchors[i].x, truth_anchors[i].y, truth_anchors[i].z],
                    "fitted": lines[i],
                    "fitted_anchor": [points[i].x, points[i].y, points[i].z],
                })
            })
            .collect();
        w(
            "axes.json",
            &(serde_json::to_string_pretty(&axes_json)? + "\n"),
        )?;
        let truth_task = Task {
            frame_names: names_frames,
            poses: (0..branch_names.len())
                .map(|k| keep.iter().map(|&i| Some(truth_poses[i][k])).collect())
                .collect(),
            ..task.clone()
        };
        io::write_task_json(&d.join("truth.json"), &truth_task)?;
        w("truth_model.json", &io::model_to_json(&subject))?;
        w("camera.yml", &camera.to_opencv_yaml())?;
        let mut csv = String::from(
            "joint,direction_error_deg,direction_std_deg,position_error_mm,position_std_mm\n",
        );
        for r in &outcome.axes {
            let _ = writeln!(
                csv,
                "{},{:.6},{},{:.6},{}",
                r.joint,
                r.direction.to_degrees(),
                r.direction_std
                    .map_or("undetermined".into(), |s| format!("{:.6}", s.to_degrees())),
                r.position,
                r.position_std
                    .map_or("undetermined".into(), |s| format!("{s:.6}")),
            );
        }
        w("errors.csv", &csv)?;
        let mut warn = Vec::new();
        let mut dims_csv = String::from("segment,nominal_mm,truth_mm,fitted_mm\n");
        for (label, n, t, f) in outcome.dimensions.rows() {
            let _ = writeln!(dims_csv, "{label},{n:.4},{t:.4},{f:.4}");
        }
        w("dimensions.csv", &dims_csv)?;
        if let Err(e) = plot_hand(&d.join("hand.png"), &drawings) {
            warn.push(format!("hand.png: {e}"));
        }
        if let Err(e) = plot_convergence(&d.join("convergence.png"), &curve, &marks) {
            warn.push(format!("convergence.png: {e}"));
        }
        if let Err(e) = plot_axes(&d.join("axis_errors.png"), &outcome.axes) {
            warn.push(format!("axis_errors.png: {e}"));
        }
        if let Err(e) = plot_pose_errors(&d.join("pose_errors.png"), &keep, &pose_err) {
            warn.push(format!("pose_errors.png: {e}"));
        }
        if a.ga {
            outcome.ga = Some(run_ga(
                a,
                &d.join("tracked.json"),
                &d.join("ga"),
                &truth_axes,
            )?);
        }
        outcome.seconds = start.elapsed().as_secs_f64();
        let summary = serde_json::json!({
            "seed": a.seed,
            "frames_rendered": outcome.frames.0,
            "frames_tracked_all_five": outcome.frames.1,
            "frames_used": outcome.frames.2,
            "median_pose_error_deg": outcome.median_pose_error.0,
            "median_pose_error_mm": outcome.median_pose_error.1,
            "rms_residual_mm": outcome.rms.0,
            "rms_residual_rad": outcome.rms.1,
            "max_direction_error_deg": outcome.max_direction().to_degrees(),
            "max_position_error_mm": outcome.max_position(),
            "seconds": outcome.seconds,
            "ga": outcome.ga.as_ref().map(|(rows, g)| serde_json::json!({
                "generations": g.generations,
                "seconds": g.seconds,
                "termination": g.termination,
                "best_error": g.best_error,
                "best_fitness": g.best_fitness,
                "distinct_solutions": g.distinct_solutions,
                "max_direction_error_deg":
                    rows.iter().map(|r| r.direction).fold(0.0, f64::max).to_degrees(),
                "max_position_error_mm": rows.iter().map(|r| r.position).fold(0.0, f64::max),
            })),
        });
        w(
            "summary.json",
            &(serde_json::to_string_pretty(&summary)? + "\n"),
        )?;
        if let Some((rows, _)) = &outcome.ga {
            if let Err(e) = plot_axes(&d.join("ga_axis_errors.png"), rows) {
                warn.push(format!("ga_axis_errors.png: {e}"));
            }
        }
        for x in &warn {
            eprintln!("warning: no {x}");
        }
        let times = (t_render, t_track - t_render, sol.seconds);
        w(
            "report.html",
            &report_html(a, d, &outcome, times, id.condition),
        )?;
    }
    Ok(outcome)
}

/// The GA search of `handsynth solve -S ga` on the tracked poses (its own defaults, except
/// the demo's seed, time limit and the nominal start), with its axes compared to the truth.
fn run_ga(
    a: &Args,
    data: &Path,
    out: &Path,
    truth_axes: &[Line],
) -> anyhow::Result<(Vec<AxisRow>, super::solve_ga::GaResult)> {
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
    let ga_args = super::solve_ga::Args::try_parse_from(&argv)
        .map_err(|e| anyhow::anyhow!("invalid GA options (--ga-*): {e}"))?;
    let g = super::solve_ga::execute(&ga_args).context("the GA search failed")?;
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

/// The three hands in two orthographic views of the camera frame: as the camera sees them
/// (x right, y down) and from above (x right, depth z up), each with a legend. The views
/// frame the first two hands (nominal and truth); what the last (the fit) has outside them is
/// cut at the border, and the caption says how many of its points are.
fn plot_hand(path: &Path, hands: &[HandDrawing]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1100, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (l, r) = root.split_horizontally(550);
    let framed: Vec<Vector3<f64>> = hands
        .iter()
        .take(hands.len().saturating_sub(1).max(1))
        .flat_map(|h| h.chains.iter().flatten().copied())
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .collect();
    if framed.is_empty() {
        bail!("no finite point to draw");
    }
    type Proj = fn(&Vector3<f64>) -> (f64, f64);
    let views: [(&DrawingArea<_, _>, &str, Proj, &str, &str); 2] = [
        (
            &l,
            "as the camera sees it (frame 1)",
            |p| (p.x, -p.y),
            "x, mm",
            "-y (up), mm",
        ),
        (&r, "from above", |p| (p.x, p.z), "x, mm", "z (depth), mm"),
    ];
    for (area, title, proj, xd, yd) in views {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &framed {
            let (x, y) = proj(p);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        // Equal scales on both axes, with a margin.
        let half = 0.5 * (x1 - x0).max(y1 - y0) + 25.0;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let outside = hands.last().map_or(0, |h| {
            h.chains
                .iter()
                .flatten()
                .filter(|p| {
                    let (x, y) = proj(p);
                    !((x - cx).abs() <= half && (y - cy).abs() <= half)
                })
                .count()
        });
        let title = if outside > 0 {
            format!("{title}; {outside} fitted points outside, cut")
        } else {
            title.to_string()
        };
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)?;
        chart.configure_mesh().x_desc(xd).y_desc(yd).draw()?;
        for h in hands {
            let c = RGBColor(h.rgb.0, h.rgb.1, h.rgb.2);
            let mut first = true;
            for chain in &h.chains {
                let s = chart
                    .draw_series(LineSeries::new(chain.iter().map(proj), c.stroke_width(2)))?;
                if first {
                    s.label(format!("{}: links to the nail (dot)", h.label))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                        });
                    first = false;
                }
                if let Some(n) = chain.last() {
                    chart.draw_series(std::iter::once(Circle::new(proj(n), 4, c.filled())))?;
                }
            }
            chart.draw_series(
                h.axes
                    .iter()
                    .map(|(a, b)| PathElement::new(vec![proj(a), proj(b)], c.stroke_width(1))),
            )?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                Vec::<(f64, f64)>::new(),
                BLACK.stroke_width(1),
            )))?
            .label("thin segments: rotation axes (20 mm)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn plot_convergence(path: &Path, curve: &[(f64, f64)], marks: &[RunMark]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (800, 400)).into_drawing_area();
    root.fill(&WHITE)?;
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .enumerate()
        .map(|(i, c)| (i as f64, c.1.log10().max(-30.0)))
        .collect();
    let n = pts.len().max(2) as f64;
    let lo = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption("LM convergence (all runs in order)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("iteration (all runs in order)")
        .y_desc("log10 cost")
        .draw()?;
    // The prior schedule's runs and each new attempt start with a jump of the cost (a weaker
    // prior, other start angles): marked so that the jumps do not read as divergence.
    let orange = RGBColor(230, 140, 0);
    let mut labelled = (false, false);
    for m in marks.iter().filter(|m| m.at > 0) {
        let x = m.at as f64;
        let new_attempt = marks
            .iter()
            .take_while(|o| o.at < m.at)
            .last()
            .is_some_and(|o| o.attempt != m.attempt);
        let style = if new_attempt {
            RED.stroke_width(2)
        } else {
            orange.stroke_width(2)
        };
        let s = chart.draw_series(std::iter::once(PathElement::new(
            vec![(x, lo), (x, hi)],
            style,
        )))?;
        if new_attempt && !labelled.1 {
            s.label("start of a new attempt (restart)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            labelled.1 = true;
        } else if !new_attempt && !labelled.0 {
            s.label("start of the next run of the prior schedule")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            labelled.0 = true;
        }
    }
    chart
        .draw_series(LineSeries::new(pts, &BLUE))?
        .label(format!(
            "cost of each LM iteration ({} runs in {} attempt(s))",
            marks.len(),
            marks.iter().map(|m| m.attempt).max().map_or(0, |a| a + 1)
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

fn plot_axes(path: &Path, axes: &[AxisRow]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(350);
    let n = axes.len() as f64;
    for (area, title, unit, get) in [
        (
            &top,
            "direction error (dots) and predicted std dev (crosses), deg",
            "deg",
            Box::new(|r: &AxisRow| {
                (
                    r.direction.to_degrees(),
                    r.direction_std.map(f64::to_degrees),
                )
            }) as Box<dyn Fn(&AxisRow) -> (f64, Option<f64>)>,
        ),
        (
            &bottom,
            "position error near the joint (dots) and predicted std dev (crosses), mm",
            "mm",
            Box::new(|r: &AxisRow| (r.position, r.position_std)),
        ),
    ] {
        let vals: Vec<(f64, Option<f64>)> = axes.iter().map(&get).collect();
        let hi = vals
            .iter()
            .flat_map(|(e, s)| [*e, s.unwrap_or(0.0)])
            .fold(1.0_f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.5..n - 0.5, 0.0..hi)?;
        chart
            .configure_mesh()
            .x_desc("joint (wrist FE, AA, PS, then index, middle, third, fourth, thumb)")
            .y_desc(unit)
            .draw()?;
        chart
            .draw_series(LineSeries::new([(-0.5, 1.0), (n - 0.5, 1.0)], &RED))?
            .label(format!("target: 1 {unit}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .draw_series(
                vals.iter()
                    .enumerate()
                    .map(|(i, (e, _))| Circle::new((i as f64, *e), 4, BLUE.filled())),
            )?
            .label("error against the truth")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE.filled()));
        chart
            .draw_series(
                vals.iter()
                    .enumerate()
                    .filter_map(|(i, (_, s))| s.map(|s| Cross::new((i as f64, s), 5, BLACK))),
            )?
            .label("predicted standard deviation")
            .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn plot_pose_errors(path: &Path, keep: &[usize], err: &[(f64, f64)]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1000, 400)).into_drawing_area();
    root.fill(&WHITE)?;
    let (l, r) = root.split_horizontally(500);
    let xmax = keep.last().map_or(1.0, |&k| k as f64 + 1.0);
    for (area, title, idx) in [
        (&l, "tracked nail pose error, deg (mean of fingers)", 0usize),
        (&r, "tracked nail pose error, mm (mean of fingers)", 1usize),
    ] {
        let v: Vec<(f64, f64)> = keep
            .iter()
            .zip(err)
            .map(|(&k, e)| (k as f64, if idx == 0 { e.0 } else { e.1 }))
            .collect();
        let hi = v.iter().map(|p| p.1).fold(1e-3, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..xmax, 0.0..hi)?;
        chart.configure_mesh().x_desc("frame").draw()?;
        chart
            .draw_series(v.iter().map(|p| Circle::new(*p, 3, BLUE.filled())))?
            .label("a selected frame: mean over its tracked nails")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// An `<img>` with the PNG inlined as a data URI, so that report.html opens on its own (copied
/// elsewhere, mailed); a plot that could not be drawn is named instead.
fn img(dir: &Path, file: &str, alt: &str) -> String {
    use base64::Engine as _;
    match std::fs::read(dir.join(file)) {
        Ok(bytes) if bytes.starts_with(b"\x89PNG") => format!(
            "<img src=\"data:image/png;base64,{}\" alt=\"{}\" title=\"{}\">",
            base64::engine::general_purpose::STANDARD.encode(bytes),
            esc(alt),
            esc(file)
        ),
        _ => format!("<p><i>({} could not be drawn)</i></p>", esc(file)),
    }
}

fn report_html(
    a: &Args,
    dir: &Path,
    o: &Outcome,
    times: (f64, f64, f64),
    condition: f64,
) -> String {
    let mut h = String::new();
    let md = o.max_direction().to_degrees();
    let mp = o.max_position();
    let ok = md <= 1.0 && mp <= 1.0;
    let _ = write!(
        h,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>handsynth demo</title>\
<style>body{{font-family:sans-serif;max-width:1050px;margin:auto}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #aaa;padding:2px 8px;text-align:right}}td:first-child{{text-align:left}}\
.bad{{background:#fcc}}</style></head><body>\n<h1>handsynth demo (seed {seed})</h1>\n\
<p>Synthetic subject, {w}×{hh} px camera (f = {f} px), {mm} mm markers, pixel noise σ = {noise}; \
{n0} frames rendered, {n1} with all five nails tracked, {n2} selected for the solve. \
Rendering {tr:.1} s, tracking {tt:.1} s, solve {ts:.1} s; total {tot:.1} s.</p>\n\
<p>Tracked nail poses against the truth (median over nails and frames): {pe0:.3} deg, {pe1:.3} mm. \
Fit RMS nail residual {r0:.3} mm / {r1:.4} rad; condition of the reduced system {cond:.2e}.</p>\n\
<p><b>Recovered axes: max direction error {md:.3} deg, max position error {mp:.3} mm \
(target 1 deg, 1 mm: {verdict}).</b> Errors are measured at each fitted axis's anchor point, \
near the joint, against the true axis in the camera frame at the task's first frame.</p>\n",
        seed = a.seed,
        w = a.width,
        hh = a.height,
        f = a.focal,
        mm = a.marker_mm,
        noise = a.noise,
        n0 = o.frames.0,
        n1 = o.frames.1,
        n2 = o.frames.2,
        tr = times.0,
        tt = times.1,
        ts = times.2,
        tot = o.seconds,
        pe0 = o.median_pose_error.0,
        pe1 = o.median_pose_error.1,
        r0 = o.rms.0,
        r1 = o.rms.1,
        cond = condition,
        verdict = if ok { "reached" } else { "NOT reached" },
    );
    let (nd, np) = o.nominal_max();
    let nd = nd.to_degrees();
    let worse = md > nd || mp > np;
    let _ = write!(
        h,
        "<h2>What accuracy to expect</h2>\n\
<p>This run: the fitted axes are off the truth by up to <b>{md:.2} deg and {mp:.1} mm</b>; the \
un-personalised nominal hand, placed where the solver's initialisation put it, is off by up to \
<b>{nd:.2} deg and {np:.1} mm</b>. {verdict}</p>\n\
<p>What the solver achieves on measured poses depends on how good the poses are. On exact nail \
poses it recovers a subject's axes exactly (40 of 40 generic subjects at 50 frames, \
BENCHMARKS.md). On poses with independent noise of 0.2 mm and 0.2 deg the least-squares fit's \
RMS axis errors are 0.455 rad and 63 mm at 50 frames, and the maximum a posteriori fit of \
<code>handsynth solve --posterior</code> 0.047 rad and 3.2 mm (BENCHMARKS.md). The tracked \
poses here are off the truth by a median {pe0:.2} deg and {pe1:.2} mm, with shared, systematic \
errors (and, in this rendering, nails that overlap and get swapped: the renderer draws no \
occlusion), and the demo's least-squares fit bends the hand to them. <b>At present the demo's \
fit from tracked poses is not a reliable personalised model: expect it to be worse than the \
nominal hand.</b> Robust synthesis that is never worse than the nominal hand is issue 22's \
work; tracking that does not swap nails, issue 21's.</p>\n",
        verdict = if worse {
            "The fit is WORSE than the nominal hand it started from."
        } else {
            "The fit is closer to the truth than the nominal hand."
        },
        pe0 = o.median_pose_error.0,
        pe1 = o.median_pose_error.1,
    );
    let _ = write!(
        h,
        "<h2>The fitted hand</h2>\n<p>The nominal (grey), true (green) and fitted (blue) hands at \
the task's first frame, in the camera frame: each finger as the polyline through its joints' \
points (those of the dimensions below) to the nail (dot), each joint axis as a short \
segment. Left: as the camera sees them; right: from above.</p>\n{}\n\
<h2>Dimensions</h2>\n<p>Link lengths, mm, finger by finger from the wrist out: the distance \
between consecutive joint points of a chain and from the last to the nail, where each joint's \
point is the foot of the perpendicular from the next point (from the nail inwards) to its \
axis, so that the lengths do not depend on the pose (the wrist's segments once, along the \
index finger's chain). Also in <code>dimensions.csv</code>.</p>\n<table><tr><th>segment</th><th>nominal</th><th>truth</th>\
<th>fitted</th><th>fitted &minus; truth</th></tr>\n",
        img(dir, "hand.png", "nominal, true and fitted hands"),
    );
    for (label, n, t, f) in o.dimensions.rows() {
        let bad = (f - t).abs() > 1.0;
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{n:.1}</td><td>{t:.1}</td><td>{f:.1}</td><td{}>{:+.1}</td></tr>",
            esc(&label),
            if bad { " class=\"bad\"" } else { "" },
            f - t
        );
    }
    h.push_str("</table>\n");
    let _ = write!(
        h,
        "<h2>Per-axis error and predicted standard deviation</h2>\n{}\n\
<h2>Convergence</h2>\n{}\n\
<h2>Per-frame pose error of the tracker</h2>\n{}\n\
<h2>Table</h2>\n<table><tr><th>joint</th><th>direction error, deg</th><th>predicted std, deg</th>\
<th>ratio</th><th>position error, mm</th><th>predicted std, mm</th><th>ratio</th></tr>\n",
        img(dir, "axis_errors.png", "axis errors"),
        img(dir, "convergence.png", "convergence"),
        img(dir, "pose_errors.png", "pose errors"),
    );
    let f = |x: Option<f64>| x.map_or("undetermined".to_string(), |v| format!("{v:.3}"));
    for r in &o.axes {
        let ds = r.direction_std.map(f64::to_degrees);
        let rd = ds.map(|s| r.direction.to_degrees() / s.max(1e-12));
        let rp = r.position_std.map(|s| r.position / s.max(1e-12));
        let cls = |bad: bool| if bad { " class=\"bad\"" } else { "" };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td{}>{:.3}</td><td>{}</td><td>{}</td><td{}>{:.3}</td><td>{}</td><td>{}</td></tr>",
            esc(&r.joint),
            cls(r.direction.to_degrees() > 1.0),
            r.direction.to_degrees(),
            f(ds),
            f(rd),
            cls(r.position > 1.0),
            r.position,
            f(r.position_std),
            f(rp),
        );
    }
    h.push_str(
        "</table>\n<p>ratio = error / predicted std dev: for an unbiased fit it is of order 1 \
(a 2-D error with the std dev as root sum of two variances: mostly below 2).</p>\n",
    );
    if let Some((rows, g)) = &o.ga {
        let gd = rows
            .iter()
            .map(|r| r.direction)
            .fold(0.0, f64::max)
            .to_degrees();
        let gp = rows.iter().map(|r| r.position).fold(0.0, f64::max);
        let _ = write!(
            h,
            "<h2>GA search (<code>handsynth solve -S ga --init nominal</code>, files in ga/)</h2>\n\
<p>{gen} generations in {secs:.1} s ({term:?}); best design-equation error {err:.3e} (fitness {fit:.3e}), \
{nd} distinct exact solution(s). <b>Max direction error {gd:.3} deg, max position error {gp:.3} mm</b> \
(LM: {md:.3} deg, {mp:.3} mm).</p>\n\
{}\n{}\n",
            img(dir, "ga/fitness.png", "GA fitness"),
            img(dir, "ga_axis_errors.png", "GA axis errors"),
            gen = g.generations,
            secs = g.seconds,
            term = g.termination,
            err = g.best_error,
            fit = g.best_fitness,
            nd = g.distinct_solutions,
        );
    }
    h.push_str("</body></html>\n");
    h
}
