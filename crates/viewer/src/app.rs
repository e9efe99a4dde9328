//! The viewer application: layers of models, one task, the player, the 3D view and the
//! panels. The same code runs natively (eframe + winit) and in the browser (eframe's web
//! runner); only loading files differs (see [`ViewerApp::open_dialog`]).

use std::sync::{Arc, Mutex};

use egui::{Color32, Pos2, Rect, Sense, Shape, Stroke, Vec2};
use handsynth_kinematics::{nominal_hand, Task, TreeModel};
use nalgebra::Vector3;

use crate::camera::OrbitCamera;
use crate::load::{parse_document, Document};
use crate::scene::{bounds, Chain, Scene, SceneStyle, SegmentKind};
use crate::Error;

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

    /// Opens the platform's file dialog; the chosen files arrive through the inbox.
    pub fn open_dialog(&mut self) {
        #[cfg(not(target_arch = "wasm32"))]
        {
            let files = rfd::FileDialog::new()
                .add_filter("handsynth model or task (JSON)", &["json"])
                .pick_files();
            for path in files.unwrap_or_default() {
                let text = std::fs::read_to_string(&path).map_err(|e| e.to_string());
                self.push_incoming(path.display().to_string(), text);
            }
        }
        #[cfg(target_arch = "wasm32")]
        {
            let inbox = self.inbox();
            wasm_bindgen_futures::spawn_local(async move {
                let files = rfd::AsyncFileDialog::new()
                    .add_filter("handsynth model or task (JSON)", &["json"])
                    .pick_files()
                    .await;
                for f in files.unwrap_or_default() {
                    let bytes = f.read().await;
                    let text = String::from_utf8(bytes).map_err(|e| e.to_string());
                    if let Ok(mut v) = inbox.lock() {
                        v.push(Incoming {
                            name: f.file_name(),
                            text,
                        });
                    }
                }
            });
        }
    }

    #[cfg_attr(target_arch = "wasm32", allow(dead_code))] // wasm loads asynchronously
    fn push_incoming(&self, name: String, text: Result<String, String>) {
        if let Ok(mut v) = self.inbox.lock() {
            v.push(Incoming { name, text });
        }
    }

    fn take_dropped_files(&mut self, ctx: &egui::Context) {
        let dropped: Vec<egui::DroppedFileHandle> = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            let name = f.path().display().to_string();
            #[cfg(not(target_arch = "wasm32"))]
            {
                let text = f
                    .bytes()
                    .and_then(|b| String::from_utf8(b).map_err(|e| e.to_string()));
                self.push_incoming(name, text);
            }
            #[cfg(target_arch = "wasm32")]
            {
                let inbox = self.inbox();
                let ctx = ctx.clone();
                wasm_bindgen_futures::spawn_local(async move {
                    let text = f
                        .bytes_async()
                        .await
                        .and_then(|b| String::from_utf8(b).map_err(|e| e.to_string()));
                    if let Ok(mut v) = inbox.lock() {
                        v.push(Incoming { name, text });
                    }
                    ctx.request_repaint();
                });
            }
        }
    }

    /// Lays out one frame of the whole UI into `ui`.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.take_dropped_files(&ctx);
        self.drain_inbox();

        let n_frames = self.task.as_ref().map_or(0, |(_, t)| t.n_frames());
        let dt = ctx.input(|i| i.stable_dt).min(0.25);
        if self.player.advance(dt, n_frames) {
            self.apply_task_angles();
        }
        // Playing needs frames; so do the first few (fit, readiness reports).
        if self.player.playing || self.frames_drawn < 3 {
            ctx.request_repaint();
        }

        egui::Panel::top("menu").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        egui::Panel::left("layers")
            .resizable(true)
            .default_size(270.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE.fill(BACKGROUND))
            .show(ui, |ui| self.view(ui));

        self.frames_drawn += 1;
        if let Some(mut f) = self.on_frame.take() {
            f(self);
            self.on_frame = Some(f);
        }
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("handsynth viewer");
            if ui.button("Open…").clicked() {
                self.open_dialog();
            }
            #[cfg(not(target_arch = "wasm32"))]
            {
                let r = ui.add(
                    egui::TextEdit::singleline(&mut self.path_field)
                        .hint_text("path to a model or task JSON")
                        .desired_width(240.0),
                );
                let enter = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if (ui.button("Load path").clicked() || enter) && !self.path_field.is_empty() {
                    let p = std::path::PathBuf::from(self.path_field.trim());
                    if let Err(e) = self.load_path(&p) {
                        self.note(e.to_string());
                    }
                }
            }
            if ui.button("Add nominal hand").clicked() {
                self.add_model("nominal hand", nominal_hand());
            }
            if ui.button("Reset view").clicked() {
                self.camera.reset();
            }
            if ui.button("Fit").clicked() {
                self.fit_view();
            }
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.label(format!("renderer: {}", self.backend));
            ui.separator();
            ui.label("drag: orbit · right/middle drag or shift: pan · scroll: zoom · double-click: reset");
            if let Some(h) = &self.hovered {
                ui.separator();
                ui.label(format!("under pointer: {h}"));
            }
        });
        for m in &self.messages {
            ui.colored_label(Color32::from_rgb(255, 120, 120), m);
        }
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Models");
        let mut remove = None;
        for (i, l) in self.layers.iter_mut().enumerate() {
            ui.horizontal(|ui| {
                let (r, p) = ui.allocate_painter(Vec2::splat(14.0), Sense::hover());
                p.rect_filled(r.rect, 2.0, l.colour);
                ui.checkbox(&mut l.visible, l.name.as_str());
                if ui.small_button("remove").clicked() {
                    remove = Some(i);
                }
            });
        }
        if let Some(i) = remove {
            self.layers.remove(i);
        }
        if self.layers.is_empty() {
            ui.label("No model loaded: use Open…, drop a JSON file here, or add the nominal hand.");
        }
        self.selected = self.selected.min(self.layers.len().saturating_sub(1));

        ui.separator();
        self.task_panel(ui);

        ui.separator();
        ui.heading("Joints");
        if self.layers.is_empty() {
            return;
        }
        let names: Vec<String> = self.layers.iter().map(|l| l.name.clone()).collect();
        egui::ComboBox::from_label("model")
            .selected_text(names[self.selected].clone())
            .show_ui(ui, |ui| {
                for (i, n) in names.iter().enumerate() {
                    ui.selectable_value(&mut self.selected, i, n);
                }
            });
        let layer = &mut self.layers[self.selected];
        ui.horizontal(|ui| {
            if ui.button("Zero").clicked() {
                layer.q.iter_mut().for_each(|a| *a = 0.0);
            }
            if ui.button("Mid-range").clicked() {
                for (a, j) in layer.q.iter_mut().zip(layer.model.joints()) {
                    *a = j.mid_range();
                }
            }
            ui.checkbox(&mut layer.follow_task, "follow task");
        });
        let model = &layer.model;
        let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
        if !model.common.is_empty() {
            groups.push(("common".into(), (0..model.common.len()).collect()));
        }
        for (k, b) in model.branches.iter().enumerate() {
            let off = model.branch_offset(k);
            groups.push((b.name.clone(), (off..off + b.joints.len()).collect()));
        }
        let joints: Vec<_> = model.joints().cloned().collect();
        for (g, idx) in groups {
            egui::CollapsingHeader::new(g.as_str())
                .id_salt(("joints", self.selected, &g))
                .show(ui, |ui| {
                    for i in idx {
                        let j = &joints[i];
                        let (lo, hi) = if j.lower < j.upper {
                            (j.lower, j.upper)
                        } else {
                            (j.lower - 1e-3, j.upper + 1e-3)
                        };
                        ui.add(
                            egui::Slider::new(&mut layer.q[i], lo..=hi)
                                .text(j.name.as_str())
                                .custom_formatter(|v, _| format!("{:.1}°", v.to_degrees())),
                        );
                    }
                });
        }
    }

    fn task_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Task");
        let Some((name, task)) = &self.task else {
            ui.label("No task loaded.");
            return;
        };
        let n = task.n_frames();
        ui.label(format!(
            "{name}: {} branches, {n} frames, poses in the {} frame",
            task.branches.len(),
            match task.pose_frame {
                handsynth_kinematics::PoseFrame::Model => "model",
                handsynth_kinematics::PoseFrame::Camera => "camera",
            }
        ));
        if task.pose_frame == handsynth_kinematics::PoseFrame::Camera {
            ui.label("Camera-frame poses are drawn as they are, not registered to the model.");
        }
        if let Some(f) = task.frame_names.get(self.player.frame) {
            ui.label(format!("frame: {f}"));
        }
        ui.horizontal(|ui| {
            let label = if self.player.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                self.player.playing = !self.player.playing;
            }
            ui.checkbox(&mut self.player.looping, "loop");
            ui.checkbox(&mut self.show_measured, "measured poses");
        });
        ui.add(
            egui::Slider::new(&mut self.player.fps, 0.5..=60.0)
                .text("frames/s")
                .logarithmic(true),
        );
        let mut f = self.player.frame;
        if n > 0
            && ui
                .add(egui::Slider::new(&mut f, 0..=n - 1).text("frame"))
                .changed()
        {
            self.player.frame = f;
            self.apply_task_angles();
        }
    }

    fn view(&mut self, ui: &mut egui::Ui) {
        let (response, painter) = ui.allocate_painter(ui.available_size(), Sense::click_and_drag());
        let rect = response.rect;
        if self.fit_pending {
            self.fit_pending = false;
            self.fit_view();
        }
        // Camera interaction.
        let shift = ui.input(|i| i.modifiers.shift);
        if response.dragged_by(egui::PointerButton::Primary) && !shift {
            self.camera.orbit(response.drag_delta());
        } else if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || (response.dragged_by(egui::PointerButton::Primary) && shift)
        {
            self.camera.pan(response.drag_delta(), rect.height());
        }
        if response.hovered() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            if scroll != 0.0 {
                self.camera.zoom(f64::from((-scroll * 0.002).exp()));
            }
            if zoom != 1.0 && zoom > 0.0 {
                self.camera.zoom(1.0 / f64::from(zoom));
            }
        }
        if response.double_clicked() {
            self.camera.reset();
        }

        let (scenes, measured, missing) = self.scenes();
        let mut projection = Projection {
            view: Some(rect),
            layers: Vec::new(),
        };
        for (i, scene) in &scenes {
            let layer = &self.layers[*i];
            paint_scene(&painter, rect, &self.camera, scene, layer.colour);
            let anchors = scene
                .anchors
                .iter()
                .filter_map(|a| {
                    self.camera
                        .project(&a.pos, rect)
                        .map(|(p, _)| (a.label.clone(), p))
                })
                .collect();
            projection
                .layers
                .push((layer.name.clone(), layer.colour, anchors));
        }
        if let Some(m) = &measured {
            paint_scene(&painter, rect, &self.camera, m, MEASURED_COLOUR);
        }
        self.paint_legend(&painter, rect, &missing);

        // Hover labels: the anchors within 10 points of the pointer.
        self.hovered = None;
        if let Some(ptr) = response.hover_pos() {
            let mut near: Vec<(f32, String)> = Vec::new();
            let all = scenes
                .iter()
                .map(|(i, s)| (self.layers[*i].name.as_str(), s))
                .chain(measured.iter().map(|s| ("task", s)));
            for (layer, s) in all {
                for a in &s.anchors {
                    if let Some((p, _)) = self.camera.project(&a.pos, rect) {
                        let d = p.distance(ptr);
                        if d < 10.0 {
                            near.push((d, format!("{} — {layer}", a.label)));
                        }
                    }
                }
            }
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            if !near.is_empty() {
                let text: Vec<&str> = near.iter().take(4).map(|(_, s)| s.as_str()).collect();
                let text = text.join("\n");
                let galley = painter.layout_no_wrap(
                    text.clone(),
                    egui::FontId::proportional(14.0),
                    Color32::WHITE,
                );
                let pos = ptr + Vec2::new(14.0, -galley.size().y - 6.0);
                painter.rect_filled(
                    Rect::from_min_size(pos, galley.size()).expand(4.0),
                    3.0,
                    Color32::from_black_alpha(200),
                );
                painter.galley(pos, galley, Color32::WHITE);
                self.hovered = Some(text);
            }
        }
        self.projection = projection;
    }

    fn paint_legend(&self, painter: &egui::Painter, rect: Rect, missing: &[String]) {
        let mut y = rect.top() + 10.0;
        let font = egui::FontId::proportional(13.0);
        let widest = self
            .layers
            .iter()
            .filter(|l| l.visible)
            .map(|l| {
                painter
                    .layout_no_wrap(l.name.clone(), font.clone(), Color32::WHITE)
                    .size()
                    .x
            })
            .fold(200.0_f32, f32::max);
        let x = (rect.right() - widest - 40.0).max(rect.left() + 10.0);
        for l in self.layers.iter().filter(|l| l.visible) {
            painter.rect_filled(
                Rect::from_min_size(Pos2::new(x, y + 2.0), Vec2::new(18.0, 10.0)),
                2.0,
                l.colour,
            );
            painter.text(
                Pos2::new(x + 24.0, y),
                egui::Align2::LEFT_TOP,
                &l.name,
                font.clone(),
                Color32::from_gray(220),
            );
            y += 18.0;
        }
        if let Some((name, task)) = &self.task {
            painter.rect_stroke(
                Rect::from_min_size(Pos2::new(x, y + 2.0), Vec2::new(18.0, 10.0)),
                2.0,
                Stroke::new(1.5, MEASURED_COLOUR),
                egui::StrokeKind::Inside,
            );
            let mut text = format!(
                "measured: {name}, frame {}/{}",
                self.player.frame + 1,
                task.n_frames()
            );
            if !missing.is_empty() {
                text.push_str(&format!(" (not observed: {})", missing.join(", ")));
            }
            painter.text(
                Pos2::new(x + 24.0, y),
                egui::Align2::LEFT_TOP,
                text,
                font,
                Color32::from_gray(220),
            );
        }
    }
}

/// Paints one scene with the layer colour: links as wide translucent bands, axes solid,
/// common normals dashed, nail frames in the axis colours, markers as translucent squares.
pub fn paint_scene(
    painter: &egui::Painter,
    rect: Rect,
    camera: &OrbitCamera,
    scene: &Scene,
    colour: Color32,
) {
    let proj = |p: &Vector3<f64>| camera.project(p, rect).map(|(q, _)| q);
    for m in &scene.markers {
        let pts: Option<Vec<Pos2>> = m.corners.iter().map(proj).collect();
        if let Some(pts) = pts {
            let c = if m.measured { MEASURED_COLOUR } else { colour };
            // A square seen edge-on projects to a sliver; egui's anti-aliased fill of a
            // degenerate polygon throws long spikes, so draw only its edges then.
            let n = pts.len();
            let area2: f32 = (0..n)
                .map(|i| pts[i].x * pts[(i + 1) % n].y - pts[(i + 1) % n].x * pts[i].y)
                .sum();
            // (Separate segments: a joined path that doubles back has miter spikes too.)
            if area2.abs() < 4.0 {
                for i in 0..n {
                    painter.line_segment([pts[i], pts[(i + 1) % n]], Stroke::new(1.0, c));
                }
            } else {
                painter.add(Shape::convex_polygon(
                    pts,
                    c.gamma_multiply(0.35),
                    Stroke::new(1.0, c),
                ));
            }
        }
    }
    let mut order: Vec<_> = scene.segments.iter().collect();
    // Links first (underneath), then normals, axes, frames.
    order.sort_by_key(|s| match s.kind {
        SegmentKind::Link => 0,
        SegmentKind::CommonNormal => 1,
        SegmentKind::Axis => 2,
        SegmentKind::NailAxis(_) | SegmentKind::MeasuredAxis(_) => 3,
    });
    for s in order {
        let (Some(a), Some(b)) = (proj(&s.a), proj(&s.b)) else {
            continue;
        };
        if (a - b).length() < 0.01 {
            continue;
        }
        let wrist = s.chain == Chain::Common;
        match s.kind {
            SegmentKind::Link => {
                painter.line_segment([a, b], Stroke::new(6.0, colour.gamma_multiply(0.45)));
            }
            SegmentKind::CommonNormal => {
                painter.extend(Shape::dashed_line(
                    &[a, b],
                    Stroke::new(1.5, colour),
                    5.0,
                    3.0,
                ));
            }
            SegmentKind::Axis => {
                painter.line_segment([a, b], Stroke::new(if wrist { 3.0 } else { 2.5 }, colour));
            }
            SegmentKind::NailAxis(c) => {
                painter.line_segment([a, b], Stroke::new(2.0, AXIS_COLOURS[usize::from(c % 3)]));
            }
            SegmentKind::MeasuredAxis(c) => {
                painter.extend(Shape::dashed_line(
                    &[a, b],
                    Stroke::new(2.0, AXIS_COLOURS[usize::from(c % 3)]),
                    3.0,
                    2.0,
                ));
            }
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        ViewerApp::ui(self, ui);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn player_advances_loops_and_stops() {
        let mut p = Player {
            playing: true,
            fps: 10.0,
            ..Player::default()
        };
        assert!(!p.advance(0.05, 5));
        assert!(p.advance(0.05, 5));
        assert_eq!(p.frame, 1);
        assert!(p.advance(0.35, 5));
        assert_eq!(p.frame, 4);
        assert!(p.advance(0.1, 5));
        assert_eq!(p.frame, 0, "loops");
        p.looping = false;
        p.frame = 3;
        p.advance(1.0, 5);
        assert_eq!(p.frame, 4);
        assert!(!p.playing, "stops at the end");
        p.playing = true;
        assert!(!p.advance(0.1, 0));
        assert_eq!(p.frame, 0);
        let mut paused = Player::default();
        assert!(!paused.advance(10.0, 5));
        assert_eq!(paused.frame, 0);
    }

    #[test]
    fn load_errors_become_messages_not_panics() {
        let mut app = ViewerApp::new("test");
        let inbox = app.inbox();
        inbox.lock().unwrap().push(Incoming {
            name: "broken.json".into(),
            text: Ok("{".into()),
        });
        inbox.lock().unwrap().push(Incoming {
            name: "gone.json".into(),
            text: Err("no such file".into()),
        });
        app.drain_inbox();
        assert_eq!(app.layers().len(), 1);
        assert_eq!(app.messages().len(), 2);
        assert!(app.messages()[0].starts_with("broken.json: "));
        assert!(app.messages()[1].contains("gone.json: no such file"));
    }

    #[test]
    fn layers_get_distinct_colours_and_task_truth_follows() {
        let mut app = ViewerApp::new("test");
        let hand = nominal_hand();
        app.add_model("second", hand.clone());
        assert_ne!(app.layers()[0].colour, app.layers()[1].colour);
        let q1: Vec<f64> = hand.joints().map(|j| j.mid_range()).collect();
        let q0 = vec![0.0; hand.dof()];
        let poses = |q: &[f64]| handsynth_kinematics::fk_all(&hand, q);
        let (p0, p1) = (poses(&q0), poses(&q1));
        let mut task = Task::from_poses(
            hand.branches.iter().map(|b| b.name.clone()).collect(),
            (0..5).map(|k| vec![p0[k], p1[k]]).collect(),
        );
        task.truth = Some(handsynth_kinematics::Truth {
            model: hand.clone(),
            angles: vec![q0.clone(), q1.clone()],
        });
        app.set_task("t.json", task);
        assert_eq!(app.layers().len(), 3);
        assert!(app.layers()[2].follow_task);
        assert_eq!(app.layers()[2].q, q0);
        app.player.frame = 1;
        app.apply_task_angles();
        assert_eq!(app.layers()[2].q, q1);
        assert_eq!(app.layers()[0].q, q0, "other layers keep their angles");
    }
}
