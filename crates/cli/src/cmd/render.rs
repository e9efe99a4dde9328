//! `handsynth render`: synthetic marker images of a task's nail poses.

use std::path::PathBuf;

use anyhow::{bail, Context};
use handsynth_dualquat::DualQuat;
use handsynth_kinematics::io::{read_task, write_task_json};
use handsynth_kinematics::PoseFrame;
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use nalgebra::{UnitQuaternion, Vector3};

use super::vision_common::{load_camera, parse_marker_size};

/// Render the nail markers of a task as a camera would see them.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Renders one image per frame of a task: a marker (white square with a black \
square inside, thesis §3.3) on every observed nail, seen by the calibrated camera with its lens \
distortion, anti-aliased, with optional blur, pixel noise and background clutter. The marker \
frame is the nail frame (z out of the nail).\n\n\
Tasks in the camera frame (from `handsynth track`) are drawn as they are (a warning names \
every frame with a marker outside the image). Tasks in the model frame (from `handsynth \
gen-data`) are first placed in front of the camera: looking along the mean nail normal of all \
frames at the centre of the nails' bounding box, from the nearest distance at which every \
marker of every frame lies inside the image with a 5 % margin (an error names the frame when \
none does); that placement is written with the images. The output folder gets frame_NNNN.png, \
truth.json (the task with its poses in the camera frame, ready to compare with what \
`handsynth track` recovers from the images) and camera.yml.",
    after_help = "EXAMPLES:\n    \
handsynth gen-data --poses 30 --smooth -o sweep.json\n    \
handsynth render sweep.json --camera calib.yml -o frames/\n    \
handsynth render sweep.json --camera calib.yml -o frames/ --blur 0.8 --noise 0.01 --clutter 30\n    \
handsynth track frames/ --camera calib.yml --marker-size 9 -o tracked.json"
)]
pub struct Args {
    /// The task (handsynth.task/1 JSON or a thesis folder).
    pub task: PathBuf,
    /// Calibration file (OpenCV YAML/XML or JSON).
    #[arg(long, value_name = "CALIB")]
    pub camera: PathBuf,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Side of the markers' black square, mm (0.1 to 1000).
    #[arg(long, value_name = "MM", default_value_t = 9.0, value_parser = parse_marker_size)]
    pub marker_size: f64,
    /// Gaussian blur, px.
    #[arg(long, default_value_t = 0.6, value_name = "PX")]
    pub blur: f64,
    /// Pixel noise standard deviation (intensity 0..1).
    #[arg(long, default_value_t = 0.008)]
    pub noise: f64,
    /// Random background shapes per frame.
    #[arg(long, default_value_t = 20)]
    pub clutter: usize,
    /// Supersampling per axis.
    #[arg(long, default_value_t = 4)]
    pub supersample: usize,
    /// Seed of noise and clutter (frame i uses seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    // Bounded so that the supersampled canvas and the blur kernel stay small.
    if !(0.0..=100.0).contains(&a.blur) {
        bail!("--blur must be 0 to 100 px, got {}", a.blur);
    }
    if !(0.0..=1.0).contains(&a.noise) {
        bail!("--noise must be 0 to 1 (intensity), got {}", a.noise);
    }
    if !(1..=16).contains(&a.supersample) {
        bail!("--supersample must be 1 to 16, got {}", a.supersample);
    }
    super::check_output_dir(&a.output)?;
    let camera = load_camera(&a.camera)?;
    let mut task =
        read_task(&a.task).with_context(|| format!("cannot read task {}", a.task.display()))?;
    if task.n_frames() == 0 {
        bail!("{}: the task has no frames", a.task.display());
    }
    let camera_from_frame = match task.pose_frame {
        PoseFrame::Camera => DualQuat::identity(),
        PoseFrame::Model => place_in_view(&task.poses, &task.branches, &camera, a.marker_size)
            .with_context(|| format!("{}: cannot place the hand in view", a.task.display()))?,
    };
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    for b in task.poses.iter_mut() {
        for p in b.iter_mut().flatten() {
            *p = camera_from_frame * *p;
        }
    }
    task.pose_frame = PoseFrame::Camera;
    task.truth = None;
    // Poses given in the camera frame are drawn as they are: say which frames will not show
    // every marker whole (the tracker will miss them there).
    for f in 0..task.n_frames() {
        if let Some(why) = leaves_image(
            &task.poses,
            &task.branches,
            f,
            &DualQuat::identity(),
            &camera,
            a.marker_size,
            0.0,
        ) {
            eprintln!("warning: frame {f}: {why}");
        }
    }
    let digits = task.n_frames().to_string().len().max(4);
    let mut names = Vec::new();
    for f in 0..task.n_frames() {
        let specs: Vec<MarkerSpec> = task
            .poses
            .iter()
            .filter_map(|b| b[f].map(|p| MarkerSpec::plain(p, a.marker_size)))
            .collect();
        let o = RenderOptions {
            supersample: a.supersample,
            blur_sigma_px: a.blur,
            noise_sigma: a.noise,
            clutter: a.clutter,
            seed: a.seed.wrapping_add(f as u64),
            ..RenderOptions::default()
        };
        let img = render(&camera, &specs, &o);
        let name = format!("frame_{f:0digits$}.png");
        let path = a.output.join(&name);
        img.to_luma8()
            .save(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        names.push(name);
    }
    task.frame_names = names;
    write_task_json(&a.output.join("truth.json"), &task)?;
    super::write_output(Some(&a.output.join("camera.yml")), &camera.to_opencv_yaml())?;
    eprintln!("{} frames -> {}", task.n_frames(), a.output.display());
    Ok(())
}

/// Where the markers of `frame` leave the image seen through `camera_from_task`: the first
/// such branch and why, or `None` when all of them are inside with `margin` px to spare.
fn leaves_image(
    poses: &[Vec<Option<DualQuat>>],
    branches: &[String],
    frame: usize,
    camera_from_task: &DualQuat,
    camera: &handsynth_vision::Camera,
    side_mm: f64,
    margin: f64,
) -> Option<String> {
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    for (b, name) in poses.iter().zip(branches) {
        let Some(p) = b.get(frame).copied().flatten() else {
            continue;
        };
        let spec = MarkerSpec::plain(*camera_from_task * p, side_mm);
        let Some(c) = spec.corners_px(camera) else {
            return Some(format!("the `{name}` marker is behind the camera"));
        };
        if let Some(q) = c.iter().find(|q| {
            !(q.x >= margin && q.y >= margin && q.x <= w - 1.0 - margin && q.y <= h - 1.0 - margin)
        }) {
            return Some(format!(
                "the `{name}` marker leaves the {}x{} image (a corner at ({:.0}, {:.0}) px)",
                camera.width, camera.height, q.x, q.y
            ));
        }
    }
    None
}

/// `camera_from_model` that sees every frame's markers: looking along the mean nail normal
/// of all frames at the centre of the nails' bounding box (across the view), from the
/// nearest distance (in 5 % steps) at which every marker of every frame lies inside the
/// image with a 5 % margin. Refused, naming the frame, when no distance up to 50x that
/// achieves it.
fn place_in_view(
    poses: &[Vec<Option<DualQuat>>],
    branches: &[String],
    camera: &handsynth_vision::Camera,
    side_mm: f64,
) -> anyhow::Result<DualQuat> {
    let all: Vec<DualQuat> = poses.iter().flatten().filter_map(|p| *p).collect();
    if all.is_empty() {
        bail!("no nail is observed in any frame");
    }
    let normal = all
        .iter()
        .map(|p| p.transform_vector(&Vector3::z()))
        .sum::<Vector3<f64>>();
    let normal = normal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    // Camera z looks along −normal.
    let z_cam = -normal;
    let rot = UnitQuaternion::rotation_between(&z_cam, &Vector3::z()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    // The nails' bounding box in the camera's axes: centred across the view, its nearest
    // face (towards the camera) at the depth the distance is measured from.
    let local: Vec<Vector3<f64>> = all.iter().map(|p| rot * p.translation()).collect();
    let (lo, hi) = local.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let mid = rot.inverse() * Vector3::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y), lo.z);
    let extent = 0.5 * (hi.x - lo.x).max(hi.y - lo.y) + side_mm;
    let margin = 0.05 * f64::from(camera.width.min(camera.height));
    let n_frames = poses.iter().map(Vec::len).max().unwrap_or(0);
    let placement = |dist: f64| {
        // camera_from_model: x ↦ rot (x − eye).
        let eye = mid + normal * dist;
        DualQuat::from_rotation_translation(&rot, &(-(rot * eye)))
    };
    // Start where the box would span the whole image, then back off.
    let d0 = camera.fx.min(camera.fy) * extent / (0.5 * f64::from(camera.width.min(camera.height)));
    let mut worst = None;
    for k in 0..=80 {
        let dist = d0.max(side_mm) * 1.05f64.powi(k);
        let cam = placement(dist);
        worst = (0..n_frames).find_map(|f| {
            leaves_image(poses, branches, f, &cam, camera, side_mm, margin).map(|why| (f, why))
        });
        if worst.is_none() {
            return Ok(cam);
        }
    }
    let (f, why) = worst.unwrap_or_default();
    bail!(
        "frame {f}: {why} from every camera distance tried (up to {:.0} mm along the mean nail \
         normal); the nails turn too far from one common view",
        d0.max(side_mm) * 1.05f64.powi(80)
    )
}
