//! One module per subcommand: each has an `Args` (clap derive) and a `run(Args)`.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

pub mod demo;
pub mod detect;
pub mod dims;
pub mod gen_data;
pub mod inspect;
pub mod markers;
pub mod mocap;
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
        covariances: if task.covariances.is_empty() {
            Vec::new()
        } else {
            idx.iter().map(|&k| task.covariances[k].clone()).collect()
        },
        truth: None,
        ..task
    })
}

/// The truth's axes at frame 1's configuration for the fingers `branches`, to report errors
/// against: from `--truth FILE` when given (a model JSON or URDF in the data's frame whose
/// reference configuration is frame 1's, or a task JSON whose truth is taken at that task's
/// first frame, i.e. the same data's), else from `data_truth` (DATA's embedded truth, before
/// any `-f` selection) at its first frame; `None` when there is none.
pub fn truth_axes(
    truth: Option<&Path>,
    branches: &[String],
    data_truth: Option<&handsynth_kinematics::Truth>,
) -> anyhow::Result<Option<Vec<handsynth_dualquat::Line>>> {
    use handsynth_kinematics::io;
    let names: Vec<&str> = branches.iter().map(String::as_str).collect();
    let at_frame1 = |t: &handsynth_kinematics::Truth| -> anyhow::Result<Vec<_>> {
        let m = t.model.select_branches(&names)?;
        let all = t.model.qualified_joint_names();
        let q: Vec<f64> = m
            .qualified_joint_names()
            .iter()
            .map(|n| {
                all.iter()
                    .position(|x| x == n)
                    .map_or(0.0, |i| t.angles[0][i])
            })
            .collect();
        Ok(handsynth_kinematics::axes_at(&m, &q))
    };
    match truth {
        Some(p) if let Some(text) = task_text(p) => {
            let t = io::task_from_json(&text, p)
                .with_context(|| format!("invalid truth {}", p.display()))?;
            let tr = t
                .truth
                .as_ref()
                .with_context(|| format!("truth {}: this task has no truth model", p.display()))?;
            Ok(Some(at_frame1(tr).with_context(|| {
                format!("truth {} lacks fingers of DATA", p.display())
            })?))
        }
        Some(p) => {
            let m = io::read_model(p).with_context(|| format!("invalid truth {}", p.display()))?;
            let m = m
                .select_branches(&names)
                .with_context(|| format!("truth {} lacks fingers of DATA", p.display()))?;
            Ok(Some(m.axes()))
        }
        None => Ok(data_truth.and_then(|t| at_frame1(t).ok())),
    }
}

/// The text of `path` when it is a `handsynth.task/1` JSON document (read once, parsed by
/// the caller); `None` for a URDF, a model JSON or an unreadable file (`io::read_model` then
/// says what is wrong).
fn task_text(path: &Path) -> Option<String> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
    {
        return None;
    }
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    (v.get("schema").and_then(|x| x.as_str()) == Some(handsynth_kinematics::TASK_SCHEMA))
        .then_some(text)
}
