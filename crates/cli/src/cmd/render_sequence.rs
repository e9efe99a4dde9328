//! `handsynth render-sequence`: a realistic hand sequence (the scene renderer of
//! `handsynth_vision::scene`) with its truth, for testing `handsynth track`.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use anyhow::{bail, Context};
use handsynth_kinematics::io::{read_model, write_task_json};
use handsynth_kinematics::{nominal_hand, PoseFrame, Task, TASK_SCHEMA};
use handsynth_vision::scene::{FrameTruth, Renderer, Scene, SceneOptions};
use handsynth_vision::{Camera, Error as VisionError};
use rayon::prelude::*;

use super::vision_common::load_camera;

/// Render a realistic moving hand with nail markers, and its truth.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Renders a realistic synthetic sequence for testing `handsynth track`: a \
kinematic hand (the nominal hand, or --model) whose fingers move independently through their \
joint ranges, the thumb sweeping across the other fingers at times (--no-opposition: never), \
the wrist turning fast and swinging the hand partly out of the view (--no-excursions: never), \
drawn with its flesh hiding markers (--no-occlusion: the markers float alone), a marker on \
every nail, motion blur (--no-blur: none; the lens defocus stays), changing light \
(--no-lighting-changes: constant), pixel noise (--noise) and background clutter (--clutter). \
The forearm stays fixed in front of the camera, so the nail poses in the camera frame are \
exactly the model's seen from one constant placement. Deterministic for a --seed.\n\n\
The output folder gets frame_NNNN.png (8-bit grey), truth.json (handsynth.scene-truth/1: the \
options, camera and placement, and per frame the joint angles, every nail's pose in the \
camera, its marker corners in pixels and the fraction of the marker visible), task.json (the \
true nail poses as a handsynth.task/1 task in the camera frame, frames named after the \
images: compare `handsynth track` output with it, or run `handsynth solve` on it) and \
camera.yml (the calibration, as `handsynth render` writes it).\n\n\
Frames are drawn in parallel. The folder is written as a whole: everything goes into a \
staging folder beside it that replaces OUT (all of its content) at the end, so OUT is never \
half written. Ctrl-C or SIGTERM stops after the frames being drawn and writes the first \
frames so far as a complete, shorter sequence (exit status 130); truth.json's options then \
still give the planned number of frames.",
    after_help = "EXAMPLES:\n    \
handsynth render-sequence -o seq\n    \
handsynth render-sequence -o seq --frames 100 --seed 7 --camera calib.yml --marker-size 9\n    \
handsynth render-sequence -o easy --no-occlusion --no-blur --no-lighting-changes --clutter 0\n    \
handsynth track seq --camera seq/camera.yml --marker-size 8 -o tracked.json\n    \
handsynth solve seq/task.json -o fit"
)]
pub struct Args {
    /// Output folder (replaced as a whole).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Number of frames (1 to 100000).
    #[arg(long, value_name = "N", default_value_t = SceneOptions::default().frames)]
    pub frames: usize,
    /// Seed of everything random (motion, light, clutter, noise).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Calibration file (OpenCV YAML/XML or JSON); default a 1288x964 Flea2-like camera.
    #[arg(long, value_name = "CALIB")]
    pub camera: Option<PathBuf>,
    /// The hand (handsynth.model/1 JSON or URDF, in the nominal hand's base frame); default
    /// the nominal hand.
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Side of the markers' black square, mm (1 to 30).
    #[arg(long, value_name = "MM", default_value_t = SceneOptions::default().marker_side_mm,
          allow_negative_numbers = true)]
    pub marker_size: f64,
    /// Speed factor of all motion (0.01 to 10; 1: the wrist turns up to about 8°/frame).
    #[arg(long, value_name = "F", default_value_t = SceneOptions::default().speed,
          allow_negative_numbers = true)]
    pub speed: f64,
    /// Draw no flesh: the markers float alone, never hidden by the hand.
    #[arg(long)]
    pub no_occlusion: bool,
    /// No motion blur (the lens defocus stays).
    #[arg(long)]
    pub no_blur: bool,
    /// No thumb opposition episodes.
    #[arg(long)]
    pub no_opposition: bool,
    /// No wrist excursions swinging part of the hand out of the view.
    #[arg(long)]
    pub no_excursions: bool,
    /// Constant light.
    #[arg(long)]
    pub no_lighting_changes: bool,
    /// Pixel noise standard deviation (intensity 0..1).
    #[arg(long, value_name = "SIGMA", default_value_t = SceneOptions::default().noise_sigma,
          allow_negative_numbers = true)]
    pub noise: f64,
    /// Random shapes in the background (0 to 10000).
    #[arg(long, value_name = "N", default_value_t = SceneOptions::default().clutter)]
    pub clutter: usize,
    /// Samples per pixel along each axis (1 to 8).
    #[arg(long, value_name = "N", default_value_t = SceneOptions::default().supersample)]
    pub supersample: usize,
}

/// Memory the renderers together may hold, bytes (fewer frames are drawn at once beyond it).
const RENDER_MEMORY_BUDGET: u64 = 2 << 30;
/// Memory one renderer may hold, bytes (refused beyond it).
const RENDERER_MEMORY_LIMIT: u64 = 8 << 30;

impl Args {
    /// The scene options the command line asks for.
    fn scene_options(&self) -> SceneOptions {
        SceneOptions {
            frames: self.frames,
            marker_side_mm: self.marker_size,
            seed: self.seed,
            speed: self.speed,
            opposition: !self.no_opposition,
            excursions: !self.no_excursions,
            occlusion: !self.no_occlusion,
            motion_blur: !self.no_blur,
            noise_sigma: self.noise,
            clutter: self.clutter,
            supersample: self.supersample,
            lighting_changes: !self.no_lighting_changes,
            ..SceneOptions::default()
        }
    }
}

/// The command-line option of a [`SceneOptions`] field, when it has one.
fn option_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "frames" => "--frames",
        "marker_side_mm" => "--marker-size",
        "speed" => "--speed",
        "noise_sigma" => "--noise",
        "clutter" => "--clutter",
        "supersample" => "--supersample",
        _ => return None,
    })
}

/// The scene options' check, its error naming the command-line option.
fn validate(opts: &SceneOptions) -> anyhow::Result<()> {
    match opts.validate() {
        Ok(()) => Ok(()),
        Err(VisionError::InvalidParameter {
            name,
            value,
            reason,
        }) if option_of(name).is_some() => {
            bail!("{} {value}: {reason}", option_of(name).unwrap_or(name))
        }
        Err(e) => Err(e.into()),
    }
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    let opts = a.scene_options();
    validate(&opts)?;
    let camera = match &a.camera {
        Some(p) => load_camera(p)?,
        None => handsynth_vision::testing::flea2_camera(),
    };
    let model = match &a.model {
        Some(p) => read_model(p).with_context(|| format!("cannot read model {}", p.display()))?,
        None => nominal_hand(),
    };
    if model.n_branches() == 0 {
        bail!(
            "{}: the model has no finger to put a marker on",
            a.model.as_deref().unwrap_or(Path::new("model")).display()
        );
    }
    let parallel = renderers_at_once(&camera, opts.supersample, opts.frames)?;
    let stop = super::stop_flag();
    // OUT is checked (and a staging folder beside it made) before the work starts.
    let out_dir = super::OutDir::prepare(&a.output)?;
    let dir = out_dir.path().to_path_buf();
    let scene = Scene::new(&model, &camera, &opts).context("cannot plan the sequence")?;

    let digits = opts.frames.to_string().len().max(4);
    let name_of = |f: usize| format!("frame_{f:0digits$}.png");
    let mut progress = super::solve::PlainProgress::for_stderr();
    let bar = if progress.plain() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(opts.frames as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} frame {pos}/{len} [{elapsed_precise}, {eta} left] {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    // One renderer per frame drawn at once; frames are drawn in batches of that many, in
    // order, so that a stop between batches leaves the first frames complete.
    let mut renderers: Vec<Renderer<'_>> = (0..parallel).map(|_| scene.renderer()).collect();
    let mut truths: Vec<FrameTruth> = Vec::with_capacity(opts.frames);
    let mut start = 0;
    while start < opts.frames && !stop.load(Ordering::SeqCst) {
        let end = (start + parallel).min(opts.frames);
        let batch: Vec<anyhow::Result<FrameTruth>> = renderers
            .par_iter_mut()
            .zip(start..end)
            .map(|(r, f)| {
                let (img, mut truth) = r.render(f);
                let name = name_of(f);
                let path = dir.join(&name);
                img.to_luma8()
                    .save(&path)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                truth.image = name;
                Ok(truth)
            })
            .collect();
        for t in batch {
            truths.push(t?);
        }
        start = end;
        bar.set_position(start as u64);
        progress.tick(|| format!("render-sequence: frame {start}/{}", opts.frames));
    }
    bar.finish_and_clear();
    drop(renderers);
    let out = out_dir.target().to_path_buf();
    if truths.is_empty() {
        // Stopped before the first frame: the staging folder goes, OUT stays as it was.
        drop(out_dir);
        return Err(
            anyhow::Error::new(super::Interrupted { out: out.clone() }).context(format!(
                "interrupted (Ctrl-C or SIGTERM) before the first frame: {} left as it was",
                out.display()
            )),
        );
    }
    let n = truths.len();
    super::write_output(Some(&dir.join("camera.yml")), &camera.to_opencv_yaml())?;
    let task = true_task(&scene, &truths);
    let task_path = dir.join("task.json");
    write_task_json(&task_path, &task)
        .with_context(|| format!("cannot write {}", task_path.display()))?;
    let truth = scene.truth(truths);
    let text = serde_json::to_string_pretty(&truth).context("cannot serialise the truth")? + "\n";
    super::write_atomic(&dir.join("truth.json"), text.as_bytes())?;
    let replaced = out_dir.commit()?;
    eprintln!(
        "{n} frames -> {}{}",
        out.display(),
        if replaced { " (replaced)" } else { "" }
    );
    if stop.load(Ordering::SeqCst) && n < opts.frames {
        return Err(super::Interrupted { out }.into());
    }
    Ok(())
}

/// The true nail poses of `frames` as a task in the camera frame, its frames named after
/// their images.
fn true_task(scene: &Scene, frames: &[FrameTruth]) -> Task {
    let fingers = scene.truth(Vec::new()).fingers;
    let poses = (0..fingers.len())
        .map(|b| {
            frames
                .iter()
                .map(|f| f.nails.get(b).map(|n| n.camera_from_nail))
                .collect()
        })
        .collect();
    Task {
        schema: TASK_SCHEMA.to_string(),
        branches: fingers,
        pose_frame: PoseFrame::Camera,
        frame_names: frames.iter().map(|f| f.image.clone()).collect(),
        poses,
        covariances: Vec::new(),
        truth: None,
    }
}

/// How many renderers to run at once for `camera` at `supersample`: one per thread, at most
/// one per frame, as many as [`RENDER_MEMORY_BUDGET`] holds (at least one); refused when one
/// alone would hold more than [`RENDERER_MEMORY_LIMIT`].
fn renderers_at_once(camera: &Camera, supersample: usize, frames: usize) -> anyhow::Result<usize> {
    let pixels = u64::from(camera.width) * u64::from(camera.height);
    let ss = supersample as u64;
    // About 10 bytes per sample, plus the background, the accumulator and the image.
    let bytes = pixels * ss * ss * 10 + pixels * 16;
    if bytes > RENDERER_MEMORY_LIMIT {
        bail!(
            "--supersample {supersample}: drawing a {}x{} frame would take about {:.1} GiB; \
             use a smaller --supersample",
            camera.width,
            camera.height,
            bytes as f64 / f64::from(1u32 << 30)
        );
    }
    let by_memory = (RENDER_MEMORY_BUDGET / bytes.max(1)).max(1) as usize;
    Ok(rayon::current_num_threads()
        .min(by_memory)
        .min(frames)
        .max(1))
}
