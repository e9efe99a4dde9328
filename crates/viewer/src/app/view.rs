//! The 3D view: camera input (orbit, pan, zoom, fit), hovering, and painting the scenes and
//! the legend.

use egui::{Color32, Pos2, Rect, Sense, Shape, Stroke, Vec2};
use nalgebra::Vector3;

use super::{Projection, ViewerApp, AXIS_COLOURS, MEASURED_COLOUR};
use crate::camera::OrbitCamera;
use crate::scene::{Chain, Scene, SegmentKind};

impl ViewerApp {
    pub(super) fn view(&mut self, ui: &mut egui::Ui) {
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
