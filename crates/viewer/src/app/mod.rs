//! The viewer application: layers of models, one task, the player, the 3D view and the
//! panels. The same code runs natively (eframe + winit) and in the browser (eframe's web
//! runner); only loading files differs (see [`ViewerApp::open_dialog`]).

mod input;
mod panels;
mod view;

use std::sync::{Arc, Mutex};

use egui::{Color32, Pos2, Rect};
use handsynth_kinematics::{nominal_hand, Task, TreeModel};

use crate::camera::OrbitCamera;
use crate::load::{parse_document, Document};
use crate::scene::{bounds, Scene, SceneStyle};
use crate::Error;

pub use view::paint_scene;

/// Layer colours, in the order layers are added: distinct hues, none close to the nail-frame
/// axis colours ([`AXIS_COLOURS`]) or to the measured-pose colour.
pub const PALETTE: [Color32; 6] = [
    Color32::from_rgb(255, 140, 0),   // orange
    Color32::from_rgb(0, 200, 220),   // cyan
    Color32::from_rgb(230, 60, 200),  // magenta
    Color32::from_rgb(170, 230, 30),  // lime
    Color32::from_rgb(150, 110, 255), // violet
    Color32::from_rgb(255, 215, 90),  // sand
];

/// Colours of a nail frame's `x`, `y`, `z` axes.
pub const AXIS_COLOURS: [Color32; 3] = [
    Color32::from_rgb(225, 45, 45),
    Color32::from_rgb(40, 190, 60),
    Color32::from_rgb(60, 90, 255),
];

/// Colour of measured nail markers (from a task).
pub const MEASURED_COLOUR: Color32 = Color32::from_rgb(235, 235, 235);

/// Background of the 3D view.
pub const BACKGROUND: Color32 = Color32::from_rgb(24, 26, 32);

/// A model shown in the view.
#[derive(Clone, Debug)]
pub struct Layer {
    /// Legend name.
    pub name: String,
    /// The model.
    pub model: TreeModel,
    /// Its joint angles (global order).
    pub q: Vec<f64>,
    /// Its colour.
    pub colour: Color32,
    /// Drawn or not.
    pub visible: bool,
    /// Take the angles from the task's ground truth while playing (when the joint counts
    /// match).
    pub follow_task: bool,
}

/// Frame playback of a task.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Player {
    /// Current frame.
    pub frame: usize,
    /// Playing or paused.
    pub playing: bool,
    /// Frames per second.
    pub fps: f32,
    /// Loop at the end (otherwise stop on the last frame).
    pub looping: bool,
    accumulated: f32,
}

impl Default for Player {
    fn default() -> Self {
        Self {
            frame: 0,
            playing: false,
            fps: 10.0,
            looping: true,
            accumulated: 0.0,
        }
    }
}

impl Player {
    /// Advances by `dt` seconds through `n_frames` frames; returns whether the frame changed.
    pub fn advance(&mut self, dt: f32, n_frames: usize) -> bool {
        if n_frames == 0 {
            self.frame = 0;
            self.playing = false;
            return false;
        }
        self.frame = self.frame.min(n_frames - 1);
        if !self.playing || dt.is_nan() || dt <= 0.0 || self.fps.is_nan() || self.fps <= 0.0 {
            return false;
        }
        self.accumulated += dt * self.fps;
        let steps = self.accumulated.floor();
        if steps < 1.0 {
            return false;
        }
        self.accumulated -= steps;
        let before = self.frame;
        let target = self.frame + steps as usize;
        if target < n_frames {
            self.frame = target;
        } else if self.looping {
            self.frame = target % n_frames;
        } else {
            self.frame = n_frames - 1;
            self.playing = false;
        }
        self.frame != before
    }
}

/// A document handed to the app from outside the UI thread's control flow: a file read by a
/// dialog or a drop, or a JSON string from the web page's hook.
#[derive(Clone, Debug)]
pub struct Incoming {
    /// File name or label.
    pub name: String,
    /// The text, or why it could not be read.
    pub text: Result<String, String>,
}

/// Where asynchronous loads deliver their documents; drained every frame.
pub type Inbox = Arc<Mutex<Vec<Incoming>>>;

/// One visible layer as projected: name, colour, and the projected anchors (label, position).
pub type ProjectedLayer = (String, Color32, Vec<(String, Pos2)>);

/// A callback run after every frame drawn (tests use it to read the app's state).
type FrameHook = Box<dyn FnMut(&ViewerApp)>;

/// Where each layer's anchors landed on screen in the last frame drawn.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Projection {
    /// The 3D view's rectangle (egui points).
    pub view: Option<Rect>,
    /// Per visible layer: name, colour, and the projected anchors (label, position).
    pub layers: Vec<ProjectedLayer>,
}

/// The viewer.
pub struct ViewerApp {
    layers: Vec<Layer>,
    task: Option<(String, Task)>,
    player: Player,
    camera: OrbitCamera,
    style: SceneStyle,
    selected: usize,
    messages: Vec<String>,
    inbox: Inbox,
    backend: String,
    frames_drawn: u64,
    projection: Projection,
    hovered: Option<String>,
    show_measured: bool,
    fit_pending: bool,
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))] // the path field is native only
    path_field: String,
    on_frame: Option<FrameHook>,
}

impl ViewerApp {
    /// The app with the nominal hand loaded. `backend` is shown in the status bar.
    pub fn new(backend: impl Into<String>) -> Self {
        let mut app = Self::empty(backend);
        app.add_model("nominal hand", nominal_hand());
        app
    }

    /// The app with nothing loaded.
    pub fn empty(backend: impl Into<String>) -> Self {
        Self {
            layers: Vec::new(),
            task: None,
            player: Player::default(),
            camera: OrbitCamera::default(),
            style: SceneStyle::default(),
            selected: 0,
            messages: Vec::new(),
            inbox: Inbox::default(),
            backend: backend.into(),
            frames_drawn: 0,
            projection: Projection::default(),
            hovered: None,
            show_measured: true,
            fit_pending: true,
            path_field: String::new(),
            on_frame: None,
        }
    }

    /// A handle for delivering documents from other code (dialogs, drops, the web hook).
    pub fn inbox(&self) -> Inbox {
        Arc::clone(&self.inbox)
    }

    /// Makes the app drain `inbox` instead of its own (for handles created before the app).
    pub fn use_inbox(&mut self, inbox: Inbox) {
        self.inbox = inbox;
    }

    /// Called after every frame is laid out (the web entry uses it to report readiness).
    pub fn set_on_frame(&mut self, f: impl FnMut(&ViewerApp) + 'static) {
        self.on_frame = Some(Box::new(f));
    }

    /// Adds a model as a new layer at its reference configuration, coloured by its position.
    pub fn add_model(&mut self, name: impl Into<String>, model: TreeModel) {
        let colour = PALETTE[self.layers.len() % PALETTE.len()];
        let q = vec![0.0; model.dof()];
        self.layers.push(Layer {
            name: name.into(),
            model,
            q,
            colour,
            visible: true,
            follow_task: false,
        });
        self.fit_pending = true;
    }

    /// Sets the task; its ground truth model, if any, becomes a layer that follows it.
    pub fn set_task(&mut self, name: impl Into<String>, task: Task) {
        let name = name.into();
        if let Some(truth) = &task.truth {
            self.add_model(format!("truth ({name})"), truth.model.clone());
            if let Some(l) = self.layers.last_mut() {
                l.follow_task = true;
            }
        }
        self.player = Player::default();
        self.task = Some((name, task));
        self.fit_pending = true;
        self.apply_task_angles();
    }

    /// Parses and adds a document (model or task). `name` labels it in the legend and in
    /// errors.
    pub fn load_text(&mut self, name: &str, text: &str) -> Result<(), Error> {
        match parse_document(name, text)? {
            Document::Model(m) => {
                let label = if m.name.is_empty() {
                    name.to_string()
                } else {
                    format!("{} ({name})", m.name)
                };
                self.add_model(label, m);
            }
            Document::Task(t) => self.set_task(name, t),
        }
        Ok(())
    }

    /// Reads and adds a file (native only).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn load_path(&mut self, path: &std::path::Path) -> Result<(), Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        self.load_text(&path.display().to_string(), &text)
    }

    /// The layers.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Mutable access to the layers (angles, visibility).
    pub fn layers_mut(&mut self) -> &mut [Layer] {
        &mut self.layers
    }

    /// The loaded task, with its name.
    pub fn task(&self) -> Option<(&str, &Task)> {
        self.task.as_ref().map(|(n, t)| (n.as_str(), t))
    }

    /// The player.
    pub fn player(&self) -> &Player {
        &self.player
    }

    /// The camera.
    pub fn camera(&self) -> &OrbitCamera {
        &self.camera
    }

    /// Mutable camera.
    pub fn camera_mut(&mut self) -> &mut OrbitCamera {
        &mut self.camera
    }

    /// Messages shown in the status area (load errors and notes), oldest first.
    pub fn messages(&self) -> &[String] {
        &self.messages
    }

    /// The label under the pointer in the last frame, if any.
    pub fn hovered(&self) -> Option<&str> {
        self.hovered.as_deref()
    }

    /// Where things were drawn in the last frame.
    pub fn projection(&self) -> &Projection {
        &self.projection
    }

    /// Sets the rendering backend's description (known once the window exists).
    pub fn set_backend(&mut self, backend: impl Into<String>) {
        self.backend = backend.into();
    }

    /// The rendering backend's description.
    pub fn backend(&self) -> &str {
        &self.backend
    }

    /// Frames laid out so far.
    pub fn frames_drawn(&self) -> u64 {
        self.frames_drawn
    }

    fn note(&mut self, msg: String) {
        log::warn!("{msg}");
        self.messages.push(msg);
        let n = self.messages.len();
        if n > 8 {
            self.messages.drain(..n - 8);
        }
    }

    fn drain_inbox(&mut self) {
        let incoming: Vec<Incoming> = match self.inbox.lock() {
            Ok(mut v) => std::mem::take(&mut *v),
            Err(poisoned) => std::mem::take(&mut *poisoned.into_inner()),
        };
        for doc in incoming {
            match doc.text {
                Ok(text) => {
                    if let Err(e) = self.load_text(&doc.name, &text) {
                        self.note(e.to_string());
                    }
                }
                Err(e) => self.note(format!("{}: {e}", doc.name)),
            }
        }
    }

    fn apply_task_angles(&mut self) {
        let Some((_, task)) = &self.task else { return };
        let Some(truth) = &task.truth else { return };
        let Some(angles) = truth.angles.get(self.player.frame) else {
            return;
        };
        for l in self.layers.iter_mut().filter(|l| l.follow_task) {
            if l.q.len() == angles.len() {
                l.q.clone_from(angles);
            }
        }
    }

    /// The scenes of the visible layers (index, scene) and of the measured poses.
    fn scenes(&self) -> (Vec<(usize, Scene)>, Option<Scene>, Vec<String>) {
        let mut out = Vec::new();
        for (i, l) in self.layers.iter().enumerate().filter(|(_, l)| l.visible) {
            // Angles always have the model's length (set by add_model, sliders, the task).
            if let Ok(s) = Scene::from_model(&l.model, &l.q, &self.style) {
                out.push((i, s));
            }
        }
        let (measured, missing) = match (&self.task, self.show_measured) {
            (Some((_, task)), true) => {
                let model = self.layers.first().map(|l| &l.model);
                let (s, missing) = Scene::measured(
                    task,
                    self.player.frame,
                    |n| model.and_then(|m| m.branch_index(n)),
                    &self.style,
                );
                (Some(s), missing)
            }
            _ => (None, Vec::new()),
        };
        (out, measured, missing)
    }

    /// Frames the camera on everything visible.
    pub fn fit_view(&mut self) {
        let (scenes, measured, _) = self.scenes();
        let pts = scenes
            .iter()
            .flat_map(|(_, s)| s.points().collect::<Vec<_>>())
            .chain(measured.iter().flat_map(|s| s.points().collect::<Vec<_>>()));
        if let Some((c, r)) = bounds(pts) {
            self.camera = OrbitCamera::framing(c, r);
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        ViewerApp::ui(self, ui);
    }
}

#[cfg(test)]
mod tests;
