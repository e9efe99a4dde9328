//! Getting documents in: the platform's file dialog and files dropped on the window, both
//! delivered through the inbox.

use super::{Incoming, ViewerApp};

impl ViewerApp {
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

    pub(super) fn take_dropped_files(&mut self, ctx: &egui::Context) {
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
}
