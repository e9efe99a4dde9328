//! The handsynth viewer: tree models of revolute joints and their tasks in 3D, natively and
//! in the browser, from one code base (egui/eframe 0.37 with the wgpu 30 renderer).
//!
//! * [`scene`]: what is drawn, as plain 3D geometry built by a pure function from a model
//!   at a configuration (thesis Fig. 2.3: axes as segments, common normals between
//!   consecutive axes, links, nail frames with marker squares).
//! * [`camera`]: the orbit camera and its pinhole projection (hand-written, unit-tested).
//! * [`load`]: recognising model and task JSON documents.
//! * [`app`]: the egui application (layers with a legend, joint sliders, task playback,
//!   hover labels, file dialog and drag-and-drop).
//! * `web` (wasm32 only): the `WebHandle` the page's JavaScript drives.
//! * [`run_native`] (not on wasm32): opens the native window.
//!
//! # Conventions
//! Units mm and rad, joint order common then each branch proximal→distal (as everywhere in
//! handsynth). Drawing uses egui's 2D painter over a hand-written projection; there is no
//! depth buffer, so pieces are painted in a fixed order (markers, links, normals, axes,
//! nail frames) rather than by depth — adequate for line drawings of a few hundred segments.
//!
//! # Colours
//! Layers take [`app::PALETTE`] colours in load order (first orange, then cyan, magenta, …);
//! nail frame axes are red/green/blue (`x`/`y`/`z`); measured nail poses are light grey
//! with dashed axes. The browser test looks for these colours.

#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod app;
pub mod camera;
mod error;
pub mod load;
pub mod scene;
#[cfg(target_arch = "wasm32")]
mod web;

pub use app::ViewerApp;
pub use camera::OrbitCamera;
pub use error::Error;
pub use scene::{Scene, SceneStyle};

/// A one-line description of the renderer eframe picked, e.g.
/// `wgpu Vulkan / llvmpipe (LLVM 15.0.6, 256 bits)`.
pub fn backend_name(cc: &eframe::CreationContext<'_>) -> String {
    match &cc.wgpu_render_state {
        Some(rs) => {
            let info = rs.adapter.get_info();
            format!("wgpu {:?} / {}", info.backend, info.name)
        }
        None => "no wgpu render state".to_string(),
    }
}

/// Opens the native window showing `app` (which may already hold models and a task) and
/// returns when it is closed.
#[cfg(not(target_arch = "wasm32"))]
pub fn run_native(mut app: ViewerApp, title: &str) -> Result<(), eframe::Error> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title(title)
            .with_drag_and_drop(true),
        ..Default::default()
    };
    eframe::run_native(
        title,
        options,
        Box::new(move |cc| {
            app.set_backend(backend_name(cc));
            log::info!("renderer: {}", app.backend());
            Ok(Box::new(app))
        }),
    )
}
