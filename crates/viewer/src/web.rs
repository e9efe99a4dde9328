//! The browser entry point: a `WebHandle` that `web/index.html` creates and starts on its
//! canvas, following eframe's documented web pattern.
//!
//! Readiness protocol (the browser test waits on it): once the first frame has been drawn
//! the page title becomes `handsynth ready: <backend>` (e.g. `wgpu Gl / ANGLE (…)` or
//! `wgpu BrowserWebGpu / …`); when starting fails the page sets `handsynth error`.

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::prelude::*;

use crate::app::{Inbox, Incoming};
use crate::ViewerApp;

#[derive(Default)]
struct Shared {
    ctx: Option<egui::Context>,
    projection_json: String,
    backend: String,
}

/// The viewer in a canvas, driven from JavaScript.
#[wasm_bindgen]
pub struct WebHandle {
    runner: eframe::WebRunner,
    inbox: Inbox,
    shared: Rc<RefCell<Shared>>,
}

#[wasm_bindgen]
impl WebHandle {
    /// Installs the panic handler and the console logger.
    #[wasm_bindgen(constructor)]
    #[expect(clippy::new_without_default)]
    pub fn new() -> Self {
        // A second init (two handles on one page) only fails to replace the logger.
        let _ = eframe::WebLogger::init(log::LevelFilter::Info);
        Self {
            runner: eframe::WebRunner::new(),
            inbox: Inbox::default(),
            shared: Rc::default(),
        }
    }

    /// Starts the viewer on `canvas`. `backend`: `"gl"` forces WebGL2, anything else lets
    /// wgpu try WebGPU first and fall back to WebGL2. `empty`: start without the nominal hand.
    pub async fn start(
        &self,
        canvas: web_sys::HtmlCanvasElement,
        backend: String,
        empty: bool,
    ) -> Result<(), JsValue> {
        let mut options = eframe::WebOptions::default();
        if backend == "gl" {
            if let eframe::egui_wgpu::WgpuSetup::CreateNew(c) = &mut options.wgpu_options.wgpu_setup
            {
                c.instance_descriptor.backends = eframe::wgpu::Backends::GL;
            }
        }
        let mut app = if empty {
            ViewerApp::empty("")
        } else {
            ViewerApp::new("")
        };
        app.use_inbox(Inbox::clone(&self.inbox));
        let shared = Rc::clone(&self.shared);
        self.runner
            .start(
                canvas,
                options,
                Box::new(move |cc| {
                    let name = crate::backend_name(cc);
                    log::info!("renderer: {name}");
                    app.set_backend(name.clone());
                    {
                        let mut s = shared.borrow_mut();
                        s.ctx = Some(cc.egui_ctx.clone());
                        s.backend = name;
                    }
                    let on_frame_shared = Rc::clone(&shared);
                    app.set_on_frame(move |app| {
                        let mut s = on_frame_shared.borrow_mut();
                        s.projection_json = projection_json(app);
                        if app.frames_drawn() == 2 {
                            set_title(&format!("handsynth ready: {}", s.backend));
                        }
                        if app.frames_drawn() <= 2 {
                            if let Some(ctx) = &s.ctx {
                                ctx.request_repaint();
                            }
                        }
                    });
                    Ok(Box::new(app))
                }),
            )
            .await
    }

    /// Loads a model or task from JSON text (`name` labels it in the legend and in errors).
    pub fn load_json(&self, name: String, text: String) {
        if let Ok(mut v) = self.inbox.lock() {
            v.push(Incoming {
                name,
                text: Ok(text),
            });
        }
        if let Some(ctx) = &self.shared.borrow().ctx {
            ctx.request_repaint();
        }
    }

    /// Where the last frame drew each visible layer's joints and nails, as JSON:
    /// `{"view": [x, y, w, h], "layers": [{"name", "colour": [r, g, b], "points": [[x, y], …]}]}`
    /// in CSS pixels relative to the canvas.
    pub fn projection_json(&self) -> String {
        self.shared.borrow().projection_json.clone()
    }

    /// The nominal hand as model JSON (for pages and tests that derive other models from it).
    pub fn nominal_model_json(&self) -> String {
        crate::load::model_to_json(&handsynth_kinematics::nominal_hand())
    }

    /// Whether the app has panicked.
    pub fn has_panicked(&self) -> bool {
        self.runner.has_panicked()
    }

    /// The panic message, if any.
    pub fn panic_message(&self) -> Option<String> {
        self.runner.panic_summary().map(|s| s.message())
    }
}

fn projection_json(app: &ViewerApp) -> String {
    let p = app.projection();
    let view = p
        .view
        .map(|r| vec![r.min.x, r.min.y, r.width(), r.height()])
        .unwrap_or_default();
    let layers: Vec<serde_json::Value> = p
        .layers
        .iter()
        .map(|(name, c, pts)| {
            serde_json::json!({
                "name": name,
                "colour": [c.r(), c.g(), c.b()],
                "points": pts.iter().map(|(_, q)| [q.x, q.y]).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::json!({"view": view, "layers": layers}).to_string()
}

fn set_title(title: &str) {
    if let Some(doc) = web_sys::window().and_then(|w| w.document()) {
        doc.set_title(title);
    }
}
