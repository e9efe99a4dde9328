//! One module per subcommand: each has an `Args` (clap derive) and a `run(Args)`.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

pub mod demo;
pub mod detect;
pub mod dims;
pub mod gen_data;
pub mod inspect;
pub mod model;
pub mod render;
pub mod simulate_pose;
pub mod solve;
pub mod solve_ga;
pub mod track;
pub mod view;
pub mod vision_common;

/// Writes `text` to `path`, or to standard output when `path` is `None`. A closed pipe on
/// standard output (`handsynth model | head`) is not an error.
pub fn write_output(path: Option<&Path>, text: &str) -> anyhow::Result<()> {
    match path {
        Some(p) => {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create folder {}", dir.display()))?;
            }
            std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display()))
        }
        None => match std::io::stdout().lock().write_all(text.as_bytes()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
            r => r.context("cannot write to standard output"),
        },
    }
}

/// Writes `bytes` to `path` atomically: to a temporary file beside it, then renamed over it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp~");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// The task restricted to `fingers` (in that order; all of them when empty). The truth is
/// dropped, as its model would no longer match; an unknown finger names the ones DATA has.
pub fn select_fingers(
    task: handsynth_kinematics::Task,
    fingers: &[String],
) -> anyhow::Result<handsynth_kinematics::Task> {
    if fingers.is_empty() {
        return Ok(task);
    }
    let mut idx = Vec::new();
    for f in fingers {
        let k = task.branches.iter().position(|b| b == f).with_context(|| {
            format!("-f {f}: DATA has the fingers {}", task.branches.join(", "))
        })?;
        idx.push(k);
    }
    Ok(handsynth_kinematics::Task {
        branches: idx.iter().map(|&k| task.branches[k].clone()).collect(),
        poses: idx.iter().map(|&k| task.poses[k].clone()).collect(),
        truth: None,
        ..task
    })
}
