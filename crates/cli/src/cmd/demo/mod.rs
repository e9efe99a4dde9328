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

mod ga;
mod outcome;
mod plots;
mod report;
mod scene;

use ga::*;
use plots::*;
use report::*;
use scene::*;

pub use outcome::*;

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
    #[arg(
        long,
        value_name = "T",
        default_value = "60s",
        requires = "ga",
        value_parser = crate::cmd::solve_ga::parse_duration
    )]
    pub ga_time: std::time::Duration,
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
    // Without the identity guard: with it only about 20 of the 160 frames keep all five
    // fingers good, and the frame selection below needs all five in a frame (at least 27
    // such frames for the solver); solving from frames with some fingers flagged is the
    // next step.
    let track_opts = TrackOptions {
        guard_identities: false,
        ..TrackOptions::default()
    };
    let mut tracker = Tracker::new(told, a.marker_mm, track_opts.clone())?;
    let mut obs: Vec<FrameObservation> = Vec::with_capacity(images.len());
    for (f, img) in images.iter().enumerate() {
        if !tracker.is_initialised() {
            tracker =
                Tracker::new(told, a.marker_mm, track_opts.clone())?.with_labels(labels_at(f));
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
