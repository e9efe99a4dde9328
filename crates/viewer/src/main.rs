//! `handsynth-viewer-native [--empty | --nominal] [FILE...]`: the viewer in a native window. Each FILE is
//! a model or task JSON document, checked before the window opens (a bad one is an error
//! naming it, exit status 1). Without FILEs the nominal hand is shown; `--empty` starts with
//! nothing. `handsynth view` runs this binary.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    use std::process::ExitCode;
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        println!(
            "usage: handsynth-viewer-native [--empty | --nominal] [FILE...]\n\n\
             Shows handsynth models and tasks (JSON, URDF) in 3D. Without FILEs the nominal hand \
             is shown, with FILEs only they are (--nominal adds it); --empty starts with nothing."
        );
        return ExitCode::SUCCESS;
    }
    // The nominal hand shows when nothing else is given.
    let files: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let nominal = args.iter().any(|a| a == "--nominal");
    let empty = args.iter().any(|a| a == "--empty") || (!files.is_empty() && !nominal);
    let mut app = if empty {
        handsynth_viewer::ViewerApp::empty("")
    } else {
        handsynth_viewer::ViewerApp::new("")
    };
    for a in files {
        if let Err(e) = app.load_path(std::path::Path::new(a)) {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    }
    // Tells scripts (scripts/test-native-viewer.sh) that a frame was drawn, and with what.
    app.set_on_frame(|app| {
        if app.frames_drawn() == 2 {
            eprintln!("handsynth-viewer: ready, renderer: {}", app.backend());
        }
    });
    match handsynth_viewer::run_native(app, "handsynth viewer") {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: could not open the viewer window: {e}");
            ExitCode::FAILURE
        }
    }
}

/// On wasm32 the viewer is the library's `WebHandle`; this binary does nothing there.
#[cfg(target_arch = "wasm32")]
fn main() {}
