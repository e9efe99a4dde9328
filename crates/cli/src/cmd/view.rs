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
The viewer is the separate binary handsynth-viewer-native, looked up in $HANDSYNTH_VIEWER, \
next to this executable, then on PATH. Install it next to an installed handsynth with `cargo \
install --locked --path crates/viewer` (from a clone of the repository), or build it with \
`cargo build --release -p handsynth-viewer`; a CLI built with --features viewer opens it \
in-process.\n\n\
It needs a display ($DISPLAY or $WAYLAND_DISPLAY). Without one (a server, ssh, CI) run it \
under a virtual X display, `xvfb-run -a handsynth view FILE` (Debian package xvfb), or use \
the web viewer: `scripts/build-web.sh out/web && python3 -m http.server -d out/web`, open \
http://localhost:8000 and drop the files on the page.",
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

/// What to do without a display, for the error when neither `DISPLAY` nor `WAYLAND_DISPLAY`
/// is set (Linux and the BSDs; macOS and Windows always have one). `get` reads a variable.
fn no_display_hint(get: impl Fn(&str) -> Option<std::ffi::OsString>) -> Option<String> {
    if cfg!(any(target_os = "macos", target_os = "windows")) {
        return None;
    }
    let set = |k: &str| get(k).is_some_and(|v| !v.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") {
        return None;
    }
    Some(
        "no display: neither $DISPLAY nor $WAYLAND_DISPLAY is set, so the viewer window cannot \
         open. Run it under a virtual X display: `xvfb-run -a handsynth view FILE...` (Debian: \
         `apt-get install xvfb`, or `scripts/setup.sh`), or use the web viewer: \
         `scripts/build-web.sh out/web && python3 -m http.server -d out/web`, then open \
         http://localhost:8000 and drop the files on the page"
            .to_string(),
    )
}

fn check_display() -> anyhow::Result<()> {
    match no_display_hint(|k| std::env::var_os(k)) {
        Some(h) => anyhow::bail!(h),
        None => Ok(()),
    }
}

/// Runs the command.
#[cfg(not(feature = "viewer"))]
pub fn run(args: Args) -> anyhow::Result<()> {
    let exe = viewer_binary()?;
    check_display()?;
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
    check_display()?;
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
    find_viewer(
        std::env::var_os("HANDSYNTH_VIEWER"),
        std::env::current_exe().ok(),
        std::env::var_os("PATH"),
    )
}

/// The viewer binary: `$HANDSYNTH_VIEWER` (a path, which must exist, or a bare name looked up
/// on PATH when it is run), else next to `exe` (where
/// `cargo install` puts both), else on `path`; the error says how to install it.
#[cfg(not(feature = "viewer"))]
fn find_viewer(
    env: Option<std::ffi::OsString>,
    exe: Option<PathBuf>,
    path: Option<std::ffi::OsString>,
) -> anyhow::Result<PathBuf> {
    const NAME: &str = "handsynth-viewer-native";
    if let Some(p) = env.filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if p.components().count() > 1 && !p.is_file() {
            anyhow::bail!(
                "not found: {} ($HANDSYNTH_VIEWER names the viewer binary `{NAME}`)",
                p.display()
            );
        }
        return Ok(p);
    }
    let sibling = exe
        .and_then(|e| e.parent().map(|d| d.join(NAME)))
        .filter(|p| p.is_file());
    if let Some(p) = sibling {
        return Ok(p);
    }
    let on_path = path.and_then(|path| {
        std::env::split_paths(&path)
            .map(|d| d.join(NAME))
            .find(|p| p.is_file())
    });
    on_path.ok_or_else(|| {
        anyhow::anyhow!(
            "the viewer binary `{NAME}` was not found (not in $HANDSYNTH_VIEWER, not next to \
             this executable, not on PATH). Install it next to handsynth with `cargo install \
             --locked --path crates/viewer` (in a clone of the repository), or build it with \
             `cargo build --release -p handsynth-viewer` and set HANDSYNTH_VIEWER to \
             target/release/{NAME}; or install the CLI with the viewer linked in: `cargo \
             install --locked --path crates/cli --features viewer`"
        )
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::ffi::OsString;

    #[test]
    fn without_a_display_the_error_says_how() {
        let none = |_: &str| None::<OsString>;
        let h = no_display_hint(none);
        if cfg!(any(target_os = "macos", target_os = "windows")) {
            assert!(h.is_none());
            return;
        }
        let h = h.expect("no DISPLAY, no WAYLAND_DISPLAY: a hint");
        assert!(h.contains("xvfb-run -a handsynth view"), "{h}");
        assert!(h.contains("scripts/build-web.sh"), "{h}");
        let empty = |_: &str| Some(OsString::new());
        assert!(
            no_display_hint(empty).is_some(),
            "empty variables are unset"
        );
        let x = |k: &str| (k == "DISPLAY").then(|| OsString::from(":99"));
        assert!(no_display_hint(x).is_none());
        let w = |k: &str| (k == "WAYLAND_DISPLAY").then(|| OsString::from("wayland-0"));
        assert!(no_display_hint(w).is_none());
    }

    #[cfg(not(feature = "viewer"))]
    #[test]
    fn a_missing_viewer_says_how_to_install_it() {
        let dir = tempfile::tempdir().unwrap();
        let exe = dir.path().join("handsynth");
        let e = find_viewer(None, Some(exe.clone()), Some(OsString::from(dir.path())))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cargo install --locked --path crates/viewer"),
            "{e}"
        );
        assert!(e.contains("--features viewer"), "{e}");
        // A HANDSYNTH_VIEWER that names nothing is reported, not run.
        let bad = dir.path().join("nope");
        let e = find_viewer(Some(bad.clone().into()), None, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("not found: {}", bad.display())), "{e}");
        // `cargo install` puts both binaries in one folder: found next to the executable.
        let viewer = dir.path().join("handsynth-viewer-native");
        std::fs::write(&viewer, b"").unwrap();
        assert_eq!(find_viewer(None, Some(exe), None).unwrap(), viewer);
        let other = tempfile::tempdir().unwrap();
        assert_eq!(
            find_viewer(
                None,
                Some(other.path().join("handsynth")),
                Some(dir.path().into())
            )
            .unwrap(),
            viewer
        );
    }
}
