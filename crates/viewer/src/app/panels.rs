//! The panels around the 3D view: the top bar, the status bar, the layer list and the task
//! player.

use egui::{Color32, Sense, Vec2};
use handsynth_kinematics::nominal_hand;

use super::{ViewerApp, BACKGROUND};

impl ViewerApp {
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
}
