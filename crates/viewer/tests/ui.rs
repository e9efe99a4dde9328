//! UI logic of the viewer, driven through egui_kittest (AccessKit queries, simulated pointer),
//! and an offscreen render of real frames through wgpu (lavapipe/llvmpipe on this machine)
//! whose pixels are checked.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use egui::{Color32, Pos2, Vec2};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use handsynth_kinematics::{fk_all, nominal_hand, Task, Truth};
use handsynth_viewer::app::PALETTE;
use handsynth_viewer::ViewerApp;

const SIZE: Vec2 = Vec2::new(1100.0, 750.0);

fn harness(app: ViewerApp) -> Harness<'static, ViewerApp> {
    let mut h = Harness::builder()
        .with_size(SIZE)
        .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    h.run_steps(3);
    h
}

fn anchor(app: &ViewerApp, layer: usize, label: &str) -> Pos2 {
    let (_, _, pts) = &app.projection().layers[layer];
    pts.iter()
        .find(|(l, _)| l == label)
        .map(|(_, p)| *p)
        .unwrap_or_else(|| panic!("no anchor {label}"))
}

/// 40 frames from the lower to the upper joint limits, with the ground truth attached.
fn sweep_task() -> Task {
    let hand = nominal_hand();
    let qs: Vec<Vec<f64>> = (0..40)
        .map(|f| {
            hand.joints()
                .map(|j| j.lower + (j.upper - j.lower) * f64::from(f) / 39.0)
                .collect()
        })
        .collect();
    let poses: Vec<Vec<_>> = qs.iter().map(|q| fk_all(&hand, q)).collect();
    let mut task = Task::from_poses(
        hand.branches.iter().map(|b| b.name.clone()).collect(),
        (0..5)
            .map(|k| poses.iter().map(|p| p[k]).collect())
            .collect(),
    );
    task.truth = Some(Truth {
        model: hand,
        angles: qs,
    });
    task
}

#[test]
fn starts_with_the_nominal_hand_in_the_legend_and_projected_in_the_view() {
    let h = harness(ViewerApp::new("test"));
    h.get_by_label("nominal hand");
    let app = h.state();
    assert_eq!(app.layers().len(), 1);
    let view = app.projection().view.expect("view drawn");
    let (_, _, pts) = &app.projection().layers[0];
    assert_eq!(pts.len(), 26 + 5);
    // Fitted: every joint and nail lands inside the view.
    assert!(
        pts.iter().all(|(_, p)| view.contains(*p)),
        "{pts:?} {view:?}"
    );
}

#[test]
fn reset_view_button_restores_the_camera_after_dragging() {
    let mut h = harness(ViewerApp::new("test"));
    let home = *h.state().camera();
    let view = h.state().projection().view.unwrap();
    // Orbit by dragging in the view.
    h.drag_at(view.center());
    h.run_steps(1);
    for k in 1..=4 {
        h.hover_at(view.center() + Vec2::new(20.0, 8.0) * k as f32);
        h.run_steps(1);
    }
    h.drop_at(view.center() + Vec2::new(80.0, 32.0));
    h.run_steps(2);
    assert_ne!(*h.state().camera(), home, "dragging orbits the camera");
    h.get_by_label("Reset view").click();
    h.run_steps(2);
    assert_eq!(*h.state().camera(), home);
}

#[test]
fn hovering_a_nail_shows_its_label() {
    let mut h = harness(ViewerApp::new("test"));
    let p = anchor(h.state(), 0, "thumb nail");
    h.hover_at(p + Vec2::new(2.0, 1.0));
    h.run_steps(2);
    let hovered = h.state().hovered().expect("a label under the pointer");
    assert!(hovered.contains("thumb nail"), "{hovered}");
    // Far from everything: no label.
    let view = h.state().projection().view.unwrap();
    h.hover_at(view.right_bottom() - Vec2::new(5.0, 5.0));
    h.run_steps(2);
    assert_eq!(h.state().hovered(), None);
}

#[test]
fn second_model_gets_its_own_colour_and_legend_entry_and_can_be_hidden() {
    let mut h = harness(ViewerApp::new("test"));
    let mut m = nominal_hand();
    m.name = "fitted".into();
    let text = serde_json::to_string(&m).unwrap();
    h.state_mut().load_text("fitted.json", &text).unwrap();
    h.run_steps(2);
    h.get_by_label("fitted (fitted.json)");
    let layers = h.state().layers();
    assert_eq!(layers.len(), 2);
    assert_eq!(layers[0].colour, PALETTE[0]);
    assert_eq!(layers[1].colour, PALETTE[1]);
    assert_eq!(h.state().projection().layers.len(), 2);
    // Hiding it through its legend checkbox removes it from the view.
    h.get_by_label("fitted (fitted.json)").click();
    h.run_steps(2);
    assert!(!h.state().layers()[1].visible);
    assert_eq!(h.state().projection().layers.len(), 1);
}

#[test]
fn bad_file_is_reported_in_the_ui() {
    let mut h = harness(ViewerApp::new("test"));
    let e = h
        .state_mut()
        .load_text("broken.json", "{\"name\": 3}")
        .unwrap_err();
    assert!(e.to_string().starts_with("broken.json: "));
    h.state()
        .inbox()
        .lock()
        .unwrap()
        .push(handsynth_viewer::app::Incoming {
            name: "broken.json".into(),
            text: Ok("{".into()),
        });
    h.run_steps(2);
    assert_eq!(h.state().messages().len(), 1);
    let msg = h.state().messages()[0].clone();
    h.get_by_label(&msg);
}

#[test]
fn play_pause_and_truth_layer_follow_the_task() {
    let mut h = Harness::builder()
        .with_size(SIZE)
        .with_step_dt(0.1)
        .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), ViewerApp::new("test"));
    let text = serde_json::to_string(&sweep_task()).unwrap();
    h.state_mut().load_text("task.json", &text).unwrap();
    h.run_steps(2);
    assert_eq!(h.state().layers().len(), 2, "truth layer added");
    assert_eq!(h.state().player().frame, 0);
    let nail0 = anchor(h.state(), 1, "index nail");
    h.get_by_label("Play").click();
    h.run_steps(3);
    assert!(h.state().player().playing);
    let f = h.state().player().frame;
    assert!(f >= 1, "frames advance while playing (frame {f})");
    h.get_by_label("Pause").click();
    h.run_steps(1);
    let stopped = h.state().player().frame;
    h.run_steps(5);
    assert_eq!(h.state().player().frame, stopped, "paused");
    assert!(!h.state().player().playing);
    // The truth layer moved with the frames; the nominal layer did not.
    let nail1 = anchor(h.state(), 1, "index nail");
    assert!(
        (nail1 - nail0).length() > 5.0,
        "frame {stopped}: index nail {nail0:?} -> {nail1:?}"
    );
    let task = h.state().task().unwrap().1.clone();
    let truth = task.truth.as_ref().unwrap();
    assert_eq!(h.state().layers()[1].q, truth.angles[stopped]);
    assert!(h.state().layers()[0].q.iter().all(|&a| a == 0.0));
}

fn count_near(img: &image::RgbaImage, c: Color32, tol: i32) -> usize {
    img.pixels()
        .filter(|p| {
            (i32::from(p[0]) - i32::from(c.r())).abs() <= tol
                && (i32::from(p[1]) - i32::from(c.g())).abs() <= tol
                && (i32::from(p[2]) - i32::from(c.b())).abs() <= tol
        })
        .count()
}

/// The native smoke test: real frames rendered offscreen by egui's wgpu renderer (the same
/// renderer the window uses), pixels checked where the model projects.
#[test]
fn offscreen_render_draws_the_hand_where_it_projects() {
    let mut h = harness(ViewerApp::new("test"));
    let img = h
        .render()
        .expect("wgpu offscreen render (needs a Vulkan/GL adapter, e.g. lavapipe)");
    let ppp = img.width() as f32 / SIZE.x;
    let orange = PALETTE[0];
    let n = count_near(&img, orange, 40);
    assert!(n > 500, "only {n} orange pixels");
    // Joint anchors lie on their axis segments: orange pixels within 3 px of most of them.
    let (_, _, pts) = h.state().projection().layers[0].clone();
    let hit = pts
        .iter()
        .filter(|(l, _)| !l.ends_with("nail"))
        .filter(|(_, p)| {
            let (cx, cy) = ((p.x * ppp) as i64, (p.y * ppp) as i64);
            (-3..=3).any(|dy| {
                (-3..=3).any(|dx| {
                    let (x, y) = (cx + dx, cy + dy);
                    x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() && {
                        let q = img.get_pixel(x as u32, y as u32);
                        (i32::from(q[0]) - 255).abs() <= 40
                            && (i32::from(q[1]) - 140).abs() <= 40
                            && i32::from(q[2]) <= 40
                    }
                })
            })
        })
        .count();
    assert!(hit >= 20, "only {hit} of 26 joints have orange nearby");

    // Hide the model: no orange left in the view (negative control of the check above).
    h.get_by_label("nominal hand").click();
    h.run_steps(2);
    let img = h.render().unwrap();
    let view = h.state().projection().view.unwrap();
    let inside = img
        .enumerate_pixels()
        .filter(|(x, y, _)| view.contains(Pos2::new(*x as f32 / ppp, *y as f32 / ppp)))
        .filter(|(_, _, p)| {
            (i32::from(p[0]) - 255).abs() <= 40
                && (i32::from(p[1]) - 140).abs() <= 40
                && i32::from(p[2]) <= 40
        })
        .count();
    assert_eq!(inside, 0);
}
