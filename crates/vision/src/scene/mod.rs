//! Realistic synthetic hand sequences for testing the tracker: a kinematic hand whose
//! fingers move independently through their joint ranges, the thumb sweeping across the
//! other fingers at times, the wrist turning fast and swinging the hand partly out of the
//! view, drawn with its flesh as occluders (capsules, lit), the nail markers on the
//! fingertips, motion blur, changing light, pixel noise and background clutter. Every frame
//! comes with its truth: each nail's `camera_from_nail`, the marker corners in pixels, the
//! fraction of each marker visible, and the joint angles. Deterministic for a seed.
//!
//! The forearm stays fixed in front of the camera (as in a recording with the forearm on a
//! rest): all motion is the tree's own, so the nail poses in the camera frame are exactly
//! those of the model seen from one constant `camera_from_base`, and a solver can be run on
//! the true poses.
//!
//! [`Scene::new`] plans a sequence; [`Scene::renderer`] draws its frames one at a time
//! (each independent of the others, so frames can be drawn in any order).

mod body;
mod motion;
mod raster;

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{fk_all, rng_for, TreeModel};
use nalgebra::{Point2, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

pub use body::{Capsule, FleshRadii, HandBody};
pub use motion::{Motion, MotionOptions};

use crate::render::MarkerSpec;
use crate::track::{Finger, FingerLabels};
use crate::{Camera, Error, GrayImage, Result};
use motion::Drive;
use raster::{Light, RayGrid, Samples, OWNER_MARKER0};

/// The schema tag of a scene's truth file.
pub const SCENE_TRUTH_SCHEMA: &str = "handsynth.scene-truth/1";

/// What a scene shows and how it is drawn. `Default` is the realistic case: 300 frames, 8 mm
/// markers, every effect on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneOptions {
    /// Number of frames.
    pub frames: usize,
    /// Side of the markers' black square, mm.
    pub marker_side_mm: f64,
    /// Seed of everything random (motion, light, clutter, noise).
    pub seed: u64,
    /// Speed factor of all motion (1: wrist turns up to about 8°/frame).
    pub speed: f64,
    /// Thumb opposition episodes.
    pub opposition: bool,
    /// Wrist excursions that swing part of the hand out of the view.
    pub excursions: bool,
    /// Draw the flesh (fingers, palm, forearm) as occluders; off: the markers float alone.
    pub occlusion: bool,
    /// Motion blur: each frame the mean of sub-frames spread over the exposure.
    pub motion_blur: bool,
    /// Exposure time as a fraction of the frame interval (motion blur's length).
    pub shutter: f64,
    /// Samples per pixel along each axis.
    pub supersample: usize,
    /// Defocus: Gaussian blur sigma, px, after drawing.
    pub defocus_px: f64,
    /// Standard deviation of additive Gaussian pixel noise (intensity 0..1).
    pub noise_sigma: f64,
    /// Random shapes in the (static) background.
    pub clutter: usize,
    /// Light that changes between frames: overall gain drifting and stepping (lights
    /// switched, exposure changing) and a moving light direction.
    pub lighting_changes: bool,
    /// Fraction of the shorter image side the nails span at rest (sets the distance).
    pub framing: f64,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            frames: 300,
            marker_side_mm: 8.0,
            seed: 1,
            speed: 1.0,
            opposition: true,
            excursions: true,
            occlusion: true,
            motion_blur: true,
            shutter: 0.4,
            supersample: 2,
            defocus_px: 0.6,
            noise_sigma: 0.01,
            clutter: 20,
            lighting_changes: true,
            framing: 0.55,
        }
    }
}

impl SceneOptions {
    /// Refuses values outside their useful ranges (naming the option).
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, value: f64, reason: &'static str| {
            Err(Error::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if self.frames == 0 || self.frames > 100_000 {
            return bad("frames", self.frames as f64, "must be 1 to 100000");
        }
        if !(self.marker_side_mm.is_finite() && (1.0..=30.0).contains(&self.marker_side_mm)) {
            return bad("marker_side_mm", self.marker_side_mm, "must be 1 to 30 mm");
        }
        if !(self.speed.is_finite() && (0.01..=10.0).contains(&self.speed)) {
            return bad("speed", self.speed, "must be 0.01 to 10");
        }
        if !(self.shutter.is_finite() && (0.0..=1.0).contains(&self.shutter)) {
            return bad("shutter", self.shutter, "must be 0 to 1 frame interval");
        }
        if !(1..=8).contains(&self.supersample) {
            return bad("supersample", self.supersample as f64, "must be 1 to 8");
        }
        if !(self.defocus_px.is_finite() && (0.0..=20.0).contains(&self.defocus_px)) {
            return bad("defocus_px", self.defocus_px, "must be 0 to 20 px");
        }
        if !(self.noise_sigma.is_finite() && (0.0..=1.0).contains(&self.noise_sigma)) {
            return bad("noise_sigma", self.noise_sigma, "must be 0 to 1");
        }
        if self.clutter > 10_000 {
            return bad("clutter", self.clutter as f64, "must be at most 10000");
        }
        if !(self.framing.is_finite() && (0.05..=2.0).contains(&self.framing)) {
            return bad("framing", self.framing, "must be 0.05 to 2");
        }
        Ok(())
    }
}

/// One nail in one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NailTruth {
    /// The finger (branch name).
    pub finger: String,
    /// The nail's (and marker's) pose in the camera, mm.
    pub camera_from_nail: DualQuat,
    /// Its translation, mm (the marker's centre), for readers without dual quaternions.
    pub position_mm: [f64; 3],
    /// The black square's corners in pixels (distortion applied, the order of
    /// [`crate::pnp::square_corners`]); `None` when a corner is behind the camera.
    pub corners_px: Option<[[f64; 2]; 4]>,
    /// Fraction of the printed marker (square and border) visible in the image, 0..1: after
    /// occlusion by the hand and by the image border, 0 when it faces away from the camera.
    pub visibility: f64,
    /// Whether the marker's face is turned towards the camera.
    pub facing: bool,
}

impl NailTruth {
    /// Its finger; `None` for a branch name that is not one of the five.
    pub fn finger(&self) -> Option<Finger> {
        Finger::ALL.into_iter().find(|f| f.name() == self.finger)
    }

    /// The centre of the black square's corners, px (`None` as for `corners_px`).
    pub fn centre_px(&self) -> Option<Point2<f64>> {
        let c = self.corners_px?;
        Some(Point2::new(
            c.iter().map(|p| p[0]).sum::<f64>() / 4.0,
            c.iter().map(|p| p[1]).sum::<f64>() / 4.0,
        ))
    }
}

impl FrameTruth {
    /// This frame's markers labelled by their true fingers, as a user's labelling file
    /// labels them (`handsynth track --labels`): each nail's square centre; with
    /// `shown_only`, only the nails whose marker shows at all (visibility above 0).
    pub fn finger_labels(&self, shown_only: bool) -> FingerLabels {
        let mut l = FingerLabels::default();
        for n in &self.nails {
            if shown_only && n.visibility <= 0.0 {
                continue;
            }
            if let (Some(f), Some(p)) = (n.finger(), n.centre_px()) {
                l.set(f, [p.x, p.y]);
            }
        }
        l
    }
}

/// The truth of one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Frame index, from 0.
    pub frame: usize,
    /// The image's file name, when written.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub image: String,
    /// Joint angles (the model's global joint order), rad.
    pub angles: Vec<f64>,
    /// One entry per finger, in the model's branch order.
    pub nails: Vec<NailTruth>,
    /// How far into a thumb opposition episode this frame is (0 outside, 1 at its height).
    pub opposition: f64,
    /// Sub-frames averaged for motion blur.
    pub subframes: usize,
    /// The light's overall gain.
    pub gain: f64,
}

/// The truth of a whole sequence (schema [`SCENE_TRUTH_SCHEMA`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneTruth {
    /// Always [`SCENE_TRUTH_SCHEMA`].
    pub schema: String,
    /// The options the sequence was made with.
    pub options: SceneOptions,
    /// The camera.
    pub camera: Camera,
    /// Width of the markers' white border, mm.
    pub marker_border_mm: f64,
    /// The model's base (the forearm) in the camera, constant over the sequence.
    pub camera_from_base: DualQuat,
    /// Branch names, in the order of every frame's `nails`.
    pub fingers: Vec<String>,
    /// Per frame.
    pub frames: Vec<FrameTruth>,
}

/// A planned sequence ([`Scene::new`]).
#[derive(Clone, Debug)]
pub struct Scene {
    model: TreeModel,
    camera: Camera,
    opts: SceneOptions,
    camera_from_base: DualQuat,
    motion: Motion,
    body: HandBody,
    light_gain: Drive,
    light_steps: Vec<(f64, f64)>,
    light_dir: (Drive, Drive),
}

impl Scene {
    /// Plans the sequence of `model` (a hand in the nominal hand's base frame) in front of
    /// `camera`: the camera looks at the rest pose from the back of the hand, turned towards
    /// the thumb, from the distance at which the nails span `opts.framing` of the shorter
    /// image side.
    pub fn new(model: &TreeModel, camera: &Camera, opts: &SceneOptions) -> Result<Self> {
        opts.validate()?;
        let mopts = MotionOptions {
            frames: opts.frames,
            speed: opts.speed,
            opposition: opts.opposition,
            excursions: opts.excursions,
        };
        // The rest pose does not depend on the random plan: place the camera from it, then
        // find the opposition pose in that view.
        let rest = Motion::new(model, &mopts, None, &mut rng_for(opts.seed, 0));
        let body = HandBody::new(model, &FleshRadii::default());
        let camera_from_base = choose_view(model, &body, rest.rest(), camera, opts);
        let opp = opposition_pose(model, rest.rest(), camera, &camera_from_base, opts.seed);
        let motion = Motion::new(model, &mopts, opp, &mut rng_for(opts.seed, 0));
        let mut lr = rng_for(opts.seed, 2);
        let light_gain = Drive::random(&mut lr, 60.0, 240.0);
        let mut light_steps = Vec::new();
        let mut t = lr.random_range(20.0..80.0);
        while t < opts.frames as f64 {
            light_steps.push((t, lr.random_range(0.7..1.3)));
            t += lr.random_range(40.0..150.0);
        }
        let light_dir = (
            Drive::random(&mut lr, 80.0, 300.0),
            Drive::random(&mut lr, 80.0, 300.0),
        );
        Ok(Self {
            model: model.clone(),
            camera: *camera,
            opts: opts.clone(),
            camera_from_base,
            motion,
            body,
            light_gain,
            light_steps,
            light_dir,
        })
    }

    /// The options.
    pub fn options(&self) -> &SceneOptions {
        &self.opts
    }

    /// The model's base in the camera.
    pub fn camera_from_base(&self) -> DualQuat {
        self.camera_from_base
    }

    /// The planned motion.
    pub fn motion(&self) -> &Motion {
        &self.motion
    }

    /// The joint angles of frame `frame`.
    pub fn angles(&self, frame: usize) -> Vec<f64> {
        self.motion.angles_at(frame as f64)
    }

    /// Every nail's `camera_from_nail` at time `t` (frames), in branch order.
    pub fn nails_at(&self, t: f64) -> Vec<DualQuat> {
        fk_all(&self.model, &self.motion.angles_at(t))
            .into_iter()
            .map(|p| self.camera_from_base * p)
            .collect()
    }

    /// The markers at time `t`.
    fn markers_at(&self, t: f64) -> Vec<MarkerSpec> {
        self.nails_at(t)
            .into_iter()
            .map(|p| MarkerSpec::plain(p, self.opts.marker_side_mm))
            .collect()
    }

    /// The light's gain at time `t`: a slow drift of ±12 % and steps (a light switched)
    /// eased over two frames.
    fn gain_at(&self, t: f64) -> f64 {
        if !self.opts.lighting_changes {
            return 1.0;
        }
        let step = self.light_steps.iter().fold(1.0, |g, &(s, f)| {
            g * (1.0 + (f - 1.0) * motion::smoothstep((t - s) / 2.0))
        });
        (1.0 + 0.12 * self.light_gain.at(t)) * step.clamp(0.6, 1.6)
    }

    fn light_at(&self, t: f64) -> Light {
        let (a, b) = if self.opts.lighting_changes {
            (self.light_dir.0.at(t), self.light_dir.1.at(t))
        } else {
            (0.0, 0.0)
        };
        Light {
            towards: Vector3::new(0.2 + 0.5 * a, -0.4 + 0.4 * b, -1.0).normalize(),
            ambient: 0.5,
            diffuse: 0.55,
        }
    }

    /// The truth of the whole sequence with the per-frame records `frames`.
    pub fn truth(&self, frames: Vec<FrameTruth>) -> SceneTruth {
        SceneTruth {
            schema: SCENE_TRUTH_SCHEMA.to_string(),
            options: self.opts.clone(),
            camera: self.camera,
            marker_border_mm: 0.25 * self.opts.marker_side_mm,
            camera_from_base: self.camera_from_base,
            fingers: self.model.branches.iter().map(|b| b.name.clone()).collect(),
            frames,
        }
    }

    /// A renderer of this scene's frames (holds the buffers, about 10 bytes per sample,
    /// and the background).
    pub fn renderer(&self) -> Renderer<'_> {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        Renderer {
            scene: self,
            grid: RayGrid::new(&self.camera),
            samples: Samples::new(w, h, self.opts.supersample),
            background: background(w, h, self.opts.clutter, self.opts.seed),
        }
    }
}

/// Draws a [`Scene`]'s frames.
pub struct Renderer<'a> {
    scene: &'a Scene,
    grid: RayGrid,
    samples: Samples,
    background: GrayImage,
}

/// Largest number of sub-frames of one frame's motion blur, and the nail motion (px) one
/// sub-frame step stands for.
const MAX_SUBFRAMES: usize = 7;
const SUBFRAME_STEP_PX: f64 = 4.0;
/// Grey levels: skin, the markers' white and black (as [`crate::render::RenderOptions`]).
const SKIN: f64 = 0.6;
const WHITE: f32 = 0.92;
const BLACK: f32 = 0.06;

impl Renderer<'_> {
    /// Draws frame `frame` and returns the image with its truth.
    pub fn render(&mut self, frame: usize) -> (GrayImage, FrameTruth) {
        let s = self.scene;
        let cam = &s.camera;
        let t = frame as f64;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let n_sub = if s.opts.motion_blur && s.opts.shutter > 0.0 {
            self.subframes(t)
        } else {
            1
        };
        let gain = s.gain_at(t);
        let mut acc = vec![0.0f32; w * h];
        let mut visibility = vec![0.0; s.model.n_branches()];
        for k in 0..n_sub {
            let dt = if n_sub > 1 {
                s.opts.shutter * (k as f64 / (n_sub - 1) as f64 - 0.5)
            } else {
                0.0
            };
            let ts = t + dt;
            let q = s.motion.angles_at(ts);
            let light = s.light_at(ts);
            let specs = draw(
                &mut self.samples,
                &self.grid,
                cam,
                s,
                &q,
                &s.camera_from_base,
                &light,
            );
            if k == n_sub / 2 {
                visibility = marker_visibility(&self.samples, cam, &specs);
            }
            self.samples
                .resolve_into(&self.background, gain as f32, 1.0 / n_sub as f32, &mut acc);
        }
        let mut img = GrayImage::from_vec(w, h, acc).expect("buffer of the image's size");
        if s.opts.defocus_px > 0.0 {
            img = img.gaussian_blur(s.opts.defocus_px);
        }
        if s.opts.noise_sigma > 0.0 {
            if let Ok(nd) = Normal::new(0.0f32, s.opts.noise_sigma as f32) {
                let mut rng = rng_for(s.opts.seed ^ (frame as u64).wrapping_mul(0x9E37_79B9), 4);
                for v in img.data_mut() {
                    *v += nd.sample(&mut rng);
                }
            }
        }
        for v in img.data_mut() {
            *v = (v.clamp(0.0, 1.0) * 255.0).round() / 255.0;
        }
        let q = s.angles(frame);
        let nails = s
            .nails_at(t)
            .into_iter()
            .zip(&s.model.branches)
            .zip(visibility)
            .map(|((p, b), vis)| {
                let spec = MarkerSpec::plain(p, s.opts.marker_side_mm);
                let facing = p.transform_vector(&Vector3::z()).dot(&p.translation()) < 0.0;
                let tr = p.translation();
                NailTruth {
                    finger: b.name.clone(),
                    camera_from_nail: p,
                    position_mm: [tr.x, tr.y, tr.z],
                    corners_px: spec.corners_px(cam).map(|c| c.map(|p| [p.x, p.y])),
                    visibility: if facing { vis } else { 0.0 },
                    facing,
                }
            })
            .collect();
        let truth = FrameTruth {
            frame,
            image: String::new(),
            angles: q,
            nails,
            opposition: s.motion.opposition_weight(t),
            subframes: n_sub,
            gain,
        };
        (img, truth)
    }

    /// Sub-frames for frame time `t`: enough that no marker corner moves more than
    /// [`SUBFRAME_STEP_PX`] between two of them over the exposure (odd, so the middle one is
    /// the frame's own instant), at most [`MAX_SUBFRAMES`].
    fn subframes(&self, t: f64) -> usize {
        let s = self.scene;
        let half = 0.5 * s.opts.shutter;
        let corners = |ts: f64| -> Vec<Point2<f64>> {
            s.markers_at(ts)
                .iter()
                .filter_map(|m| m.corners_px(&s.camera))
                .flatten()
                .collect()
        };
        let (a, b) = (corners(t - half), corners(t + half));
        let moved = if a.len() == b.len() {
            a.iter()
                .zip(&b)
                .map(|(p, q)| (p - q).norm())
                .fold(0.0, f64::max)
        } else {
            f64::INFINITY
        };
        let steps = (moved / SUBFRAME_STEP_PX).ceil().min(MAX_SUBFRAMES as f64) as usize;
        (1 + 2 * steps.div_ceil(2)).min(MAX_SUBFRAMES)
    }
}

/// Draws the hand at `q` (its flesh when the scene has occlusion, then the markers) into
/// emptied `samples` and returns the markers.
fn draw(
    samples: &mut Samples,
    grid: &RayGrid,
    cam: &Camera,
    s: &Scene,
    q: &[f64],
    camera_from_base: &DualQuat,
    light: &Light,
) -> Vec<MarkerSpec> {
    draw_parts(
        samples,
        grid,
        cam,
        &s.model,
        &s.body,
        &s.opts,
        q,
        camera_from_base,
        light,
    )
}

#[allow(clippy::too_many_arguments)]
fn draw_parts(
    samples: &mut Samples,
    grid: &RayGrid,
    cam: &Camera,
    model: &TreeModel,
    body: &HandBody,
    opts: &SceneOptions,
    q: &[f64],
    camera_from_base: &DualQuat,
    light: &Light,
) -> Vec<MarkerSpec> {
    samples.clear();
    if opts.occlusion {
        for c in body.posed(model, q, camera_from_base) {
            samples.capsule(grid, cam, &c, SKIN, light);
        }
    }
    let marker_light = Light {
        ambient: 0.75,
        diffuse: 0.3,
        ..*light
    };
    let specs: Vec<MarkerSpec> = fk_all(model, q)
        .into_iter()
        .map(|p| MarkerSpec::plain(*camera_from_base * p, opts.marker_side_mm))
        .collect();
    for (m, spec) in specs.iter().enumerate() {
        let owner = OWNER_MARKER0 + m as u8;
        samples.marker(grid, cam, spec, owner, (WHITE, BLACK), &marker_light);
    }
    specs
}

/// The fraction of each marker's printed area (projected outline) that `samples` show.
fn marker_visibility(samples: &Samples, cam: &Camera, specs: &[MarkerSpec]) -> Vec<f64> {
    let ss2 = (samples.supersample() * samples.supersample()) as f64;
    specs
        .iter()
        .enumerate()
        .map(|(m, spec)| {
            let full = crate::render::outline_px(
                cam,
                &spec.camera_from_marker,
                spec.side_mm * 0.5 + spec.border_mm,
            )
            .map_or(0.0, |o| raster::polygon_area(&o));
            let seen = samples.count(OWNER_MARKER0 + m as u8) as f64 / ss2;
            if full > 0.0 {
                (seen / full).min(1.0)
            } else {
                0.0
            }
        })
        .collect()
}

/// The view of the rest pose `q` in which the worst-seen marker is seen best (its visible
/// fraction times the cosine of its tilt from the view; then the mean): directions up to 75° from the mean dorsal nail normal, tried on a quarter-size
/// copy of the camera (the fractions seen do not depend on the scale).
fn choose_view(
    model: &TreeModel,
    body: &HandBody,
    q: &[f64],
    camera: &Camera,
    opts: &SceneOptions,
) -> DualQuat {
    let poses = fk_all(model, q);
    let dorsal = poses
        .iter()
        .enumerate()
        .filter(|(k, _)| Some(*k) != model.branch_index("thumb"))
        .map(|(_, p)| p.transform_vector(&Vector3::z()))
        .sum::<Vector3<f64>>()
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::z);
    let small = Camera {
        fx: camera.fx / 4.0,
        fy: camera.fy / 4.0,
        cx: (camera.cx + 0.5) / 4.0 - 0.5,
        cy: (camera.cy + 0.5) / 4.0 - 0.5,
        width: (camera.width / 4).max(8),
        height: (camera.height / 4).max(8),
        distortion: camera.distortion,
    };
    let grid = RayGrid::new(&small);
    let mut samples = Samples::new(small.width as usize, small.height as usize, 2);
    let light = Light {
        towards: -Vector3::z(),
        ambient: 0.5,
        diffuse: 0.5,
    };
    // Two axes across the dorsal normal.
    let a = dorsal
        .cross(&Vector3::y())
        .try_normalize(1e-9)
        .unwrap_or_else(|| dorsal.cross(&Vector3::x()).normalize());
    let b = dorsal.cross(&a);
    let mut best: Option<((f64, f64), DualQuat)> = None;
    for tilt_step in 0..=5 {
        let tilt = (15.0 * tilt_step as f64).to_radians();
        let n_az = if tilt_step == 0 { 1 } else { 12 };
        for az_step in 0..n_az {
            let az = std::f64::consts::TAU * az_step as f64 / n_az as f64;
            let dir = dorsal * tilt.cos() + (a * az.cos() + b * az.sin()) * tilt.sin();
            let view = placement(model, q, &small, opts.framing, &dir);
            let specs = draw_parts(
                &mut samples,
                &grid,
                &small,
                model,
                body,
                opts,
                q,
                &view,
                &light,
            );
            // What is seen of each marker, foreshortening included.
            let vis: Vec<f64> = marker_visibility(&samples, &small, &specs)
                .iter()
                .zip(&specs)
                .map(|(v, m)| {
                    let p = &m.camera_from_marker;
                    let cos = -p
                        .transform_vector(&Vector3::z())
                        .dot(&p.translation().normalize());
                    v * cos.max(0.0)
                })
                .collect();
            let worst = vis.iter().copied().fold(1.0, f64::min);
            let mean = vis.iter().sum::<f64>() / vis.len().max(1) as f64;
            // Worst first, in steps of 5 %, then the mean.
            let score = ((worst * 20.0).floor(), mean);
            if best.as_ref().is_none_or(|(s, _)| score > *s) {
                best = Some((score, placement(model, q, camera, opts.framing, &dir)));
            }
        }
    }
    best.map_or_else(
        || placement(model, q, camera, opts.framing, &dorsal),
        |b| b.1,
    )
}

/// `camera_from_base` looking at the rest pose `q` along `-normal` (the camera on the
/// `normal` side of the nails' centre), the hand's long axis along the image's longer side
/// with the fingers to the right, from the distance at which the nails span `framing` of
/// the shorter image side.
fn placement(
    model: &TreeModel,
    q: &[f64],
    camera: &Camera,
    framing: f64,
    normal: &Vector3<f64>,
) -> DualQuat {
    let poses = fk_all(model, q);
    let centre =
        poses.iter().map(|p| p.translation()).sum::<Vector3<f64>>() / poses.len().max(1) as f64;
    let normal = normal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    let extent = poses
        .iter()
        .map(|p| (p.translation() - centre).norm())
        .fold(10.0, f64::max);
    let span_px = 0.5 * framing * f64::from(camera.width.min(camera.height));
    let dist = camera.fx.min(camera.fy) * (extent + 15.0) / span_px;
    let rot = UnitQuaternion::rotation_between(&(-normal), &Vector3::z()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    // Wrist flexion then swings the fingers across the shorter side.
    let y_img = rot * Vector3::y();
    let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -y_img.y.atan2(y_img.x));
    let rot = roll * rot;
    let eye = centre + normal * dist;
    DualQuat::from_rotation_translation(&rot, &(-(rot * eye)))
}

/// The thumb's angles (branch order) that bring its nail nearest, in the image, to the
/// point between the index and middle nails, from the rest pose `q` (600 random thumb
/// configurations inside its limits); `None` without a thumb.
fn opposition_pose(
    model: &TreeModel,
    q: &[f64],
    camera: &Camera,
    camera_from_base: &DualQuat,
    seed: u64,
) -> Option<Vec<f64>> {
    let k = model.branch_index("thumb")?;
    let off = model.branch_offset(k);
    let n = model.branches[k].joints.len();
    let px = |q: &[f64], b: usize| {
        camera.project(&(*camera_from_base * fk_all(model, q)[b]).translation())
    };
    let target = match (model.branch_index("index"), model.branch_index("middle")) {
        (Some(i), Some(m)) => {
            let (a, b) = (px(q, i)?, px(q, m)?);
            Point2::from((a.coords + b.coords) * 0.5)
        }
        _ => return None,
    };
    let (lo, hi) = model.limits();
    let mut rng = rng_for(seed, 3);
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut trial = q.to_vec();
    for _ in 0..600 {
        for i in off..off + n {
            trial[i] = if hi[i] > lo[i] {
                rng.random_range(lo[i]..=hi[i])
            } else {
                lo[i]
            };
        }
        if let Some(p) = px(&trial, k) {
            let d = (p - target).norm();
            if best.as_ref().is_none_or(|b| d < b.0) {
                best = Some((d, trial[off..off + n].to_vec()));
            }
        }
    }
    best.map(|b| b.1)
}

/// A static background: a smooth illumination gradient plus `clutter` random rectangles,
/// discs and bars, some dark (shapes without a white border, which the detector must
/// reject).
fn background(w: usize, h: usize, clutter: usize, seed: u64) -> GrayImage {
    crate::render::cluttered_background(w, h, 0.45, clutter, &mut rng_for(seed, 5))
}
