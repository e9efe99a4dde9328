//! `handsynth view MODEL [TASK...]`: the 3D viewer in a native window (the solver manual's
//! `-V, --visualize`, thesis App. D.1).
//!
//! The viewer (egui/eframe + wgpu) is a heavy build, so by default the CLI does not link it:
//! it runs the viewer's own binary, `handsynth-viewer-native`, found through the
//! `HANDSYNTH_VIEWER` environment variable, next to the `handsynth` executable, or on `PATH`,
//! and passes the files on. That binary validates every file before opening the window and
//! exits with an error naming the file otherwise; its exit status becomes ours.
//! Built with `--features viewer`, the CLI links the viewer and opens the window itself.

use std::path::PathBuf;

#[cfg(not(feature = "viewer"))]
use anyhow::Context;

/// Show models and tasks in 3D.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Opens the 3D viewer: each joint axis as a segment, the common normals between \
consecutive axes, links, and the nail frames with their marker squares. MODEL and each TASK \
are JSON files (a model: handsynth.model/1 or a plain tree model; a task: handsynth.task/1); \
several models are overlaid in distinct colours; a task's measured nail poses are drawn \
beside the model's, and its frames can be played. More files can be opened or dropped onto \
the window.\n\n\
The viewer is the separate binary handsynth-viewer-native (cargo build --release -p \
handsynth-viewer), looked up in $HANDSYNTH_VIEWER, next to this executable, then on PATH; a \
CLI built with --features viewer opens it in-process.",
    after_help = "EXAMPLES:\n    \
handsynth model -o hand.json && handsynth view hand.json\n    \
handsynth view hand.json fitted.json out/task.json"
)]
pub struct Args {
    /// Model and task JSON files (the first is normally the model).
    #[arg(value_name = "MODEL [TASK...]", required = true, num_args = 1..)]
    pub files: Vec<PathBuf>,
    /// Also show the built-in nominal hand.
    #[arg(long)]
    pub nominal: bool,
}

/// Runs the command.
#[cfg(not(feature = "viewer"))]
pub fn run(args: Args) -> anyhow::Result<()> {
    let exe = viewer_binary()?;
    let mut cmd = std::process::Command::new(&exe);
    if args.nominal {
        cmd.arg("--nominal");
    }
    cmd.args(&args.files);
    let status = cmd
        .status()
        .with_context(|| format!("cannot start the viewer {}", exe.display()))?;
    if !status.success() {
        anyhow::bail!("the viewer ({}) exited with {status}", exe.display());
    }
    Ok(())
}

/// Runs the command.
#[cfg(feature = "viewer")]
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut app = if args.nominal {
        handsynth_viewer::ViewerApp::new("")
    } else {
        handsynth_viewer::ViewerApp::empty("")
    };
    for f in &args.files {
        app.load_path(f)?;
    }
    handsynth_viewer::run_native(app, "handsynth viewer")
        .map_err(|e| anyhow::anyhow!("could not open the viewer window: {e}"))
}

#[cfg(not(feature = "viewer"))]
fn viewer_binary() -> anyhow::Result<PathBuf> {
    const NAME: &str = "handsynth-viewer-native";
    if let Some(p) = std::env::var_os("HANDSYNTH_VIEWER") {
        return Ok(PathBuf::from(p));
    }
    let sibling = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join(NAME)))
        .filter(|p| p.is_file());
    if let Some(p) = sibling {
        return Ok(p);
    }
    let on_path = std::env::var_os("PATH").and_then(|path| {
        std::env::split_paths(&path)
            .map(|d| d.join(NAME))
            .find(|p| p.is_file())
    });
    on_path.ok_or_else(|| {
        anyhow::anyhow!(
            "the viewer binary `{NAME}` was not found (not in $HANDSYNTH_VIEWER, not next to \
             this executable, not on PATH); build it with `cargo build --release -p \
             handsynth-viewer`, or build the CLI with `--features viewer`"
        )
    })
}
