//! `handsynth render`: synthetic marker images of a task's nail poses.

use std::path::PathBuf;

use anyhow::{bail, Context};
use handsynth_dualquat::DualQuat;
use handsynth_kinematics::io::{read_task, write_task_json};
use handsynth_kinematics::PoseFrame;
use handsynth_vision::render::{render, MarkerSpec, RenderOptions};
use nalgebra::{UnitQuaternion, Vector3};

use super::vision_common::{check_marker_size, load_camera};

/// Render the nail markers of a task as a camera would see them.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Renders one image per frame of a task: a marker (white square with a black \
square inside, thesis §3.3) on every observed nail, seen by the calibrated camera with its lens \
distortion, anti-aliased, with optional blur, pixel noise and background clutter. The marker \
frame is the nail frame (z out of the nail).\n\n\
Tasks in the camera frame (from `handsynth track`) are drawn as they are. Tasks in the model \
frame (from `handsynth gen-data`) are first placed in front of the camera: looking along the \
mean nail normal of the first frame, at the distance where the hand spans about 60 % of the \
image; that placement is written with the images. The output folder gets frame_NNNN.png, \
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
    /// Side of the markers' black square, mm.
    #[arg(long, value_name = "MM", default_value_t = 9.0)]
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
    check_marker_size(a.marker_size)?;
    if !(a.blur >= 0.0 && a.noise >= 0.0) || a.supersample == 0 {
        bail!("--blur and --noise must be >= 0 and --supersample >= 1");
    }
    let camera = load_camera(&a.camera)?;
    let mut task =
        read_task(&a.task).with_context(|| format!("cannot read task {}", a.task.display()))?;
    if task.n_frames() == 0 {
        bail!("{}: the task has no frames", a.task.display());
    }
    let camera_from_frame = match task.pose_frame {
        PoseFrame::Camera => DualQuat::identity(),
        PoseFrame::Model => place_in_view(&task.poses, &camera, a.marker_size)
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

/// `camera_from_model` looking along the mean nail normal of the first frame at the hand's
/// centre, from the distance where the nails span ~60 % of the image.
fn place_in_view(
    poses: &[Vec<Option<DualQuat>>],
    camera: &handsynth_vision::Camera,
    side_mm: f64,
) -> anyhow::Result<DualQuat> {
    let first: Vec<DualQuat> = poses
        .iter()
        .filter_map(|b| b.first().copied().flatten())
        .collect();
    if first.is_empty() {
        bail!("no nail is observed in the first frame");
    }
    let centre = first.iter().map(|p| p.translation()).sum::<Vector3<f64>>() / first.len() as f64;
    let normal = first
        .iter()
        .map(|p| p.transform_vector(&Vector3::z()))
        .sum::<Vector3<f64>>();
    let normal = normal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    let extent = first
        .iter()
        .map(|p| (p.translation() - centre).norm())
        .fold(side_mm, f64::max);
    let span_px = 0.3 * f64::from(camera.width.min(camera.height));
    let dist = camera.fx.min(camera.fy) * (extent + side_mm) / span_px;
    // Camera z looks along −normal; the camera sits at centre + dist · normal.
    let z_cam = -normal;
    let rot = UnitQuaternion::rotation_between(&z_cam, &Vector3::z()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    // camera_from_model: x ↦ rot (x − eye).
    let eye = centre + normal * dist;
    Ok(DualQuat::from_rotation_translation(&rot, &(-(rot * eye))))
}
