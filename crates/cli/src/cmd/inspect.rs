//! `handsynth inspect`: validate a task and describe it.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context};
use handsynth_kinematics::{io, nominal_hand, Task, TreeModel};

/// Validate a task (JSON or thesis folder) and print what it holds.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Reads DATA, a task: a `handsynth.task/1` JSON file or a folder in the thesis's \
text format (anglesTest.txt, axes.txt, <finger>FK.txt; App. D.2). Validates it: every number \
finite, every rotation orthonormal, every pose a rigid transform, counts consistent between \
files (joints, frames, fingers), known and unique finger names, at least one frame and one \
finger, and the limits of docs/LIMITS.md (file sizes, nesting depth, translations within 10 m, \
joint limits and angles within 4π). An expected file that is a folder, a FIFO or a dangling \
link is an error naming it. Then prints the number of frames, the \
fingers (branches) present with their observed poses, the joints per finger, the topology \
(the common chain and the branches) and whether a ground truth is included.\n\n\
On bad data it prints a message naming the file, the line (or frame) and what was expected, and \
exits with status 1.",
    after_help = "EXAMPLES:\n    \
handsynth inspect out/task.json\n    \
handsynth inspect out/thesis40\n\n\
EXIT STATUS:\n    \
0 valid data, 1 invalid or unreadable data, 2 bad command line."
)]
pub struct Args {
    /// A task JSON file or a thesis-format folder.
    #[arg(value_name = "DATA")]
    pub data: PathBuf,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let p = &args.data;
    let bad = || format!("invalid task data in {}", p.display());
    // Metadata only: a dangling link, a FIFO or a device is named, never opened.
    let is_dir = match std::fs::metadata(p) {
        Ok(m) => m.is_dir(),
        Err(_) if std::fs::symlink_metadata(p).is_err() => {
            bail!("{}: no such file or folder", p.display())
        }
        Err(_) => false,
    };
    let task = if is_dir {
        io::read_task(p).with_context(bad)?
    } else {
        let text = io::read_task_text(p).with_context(bad)?;
        if let Ok(v) = serde_json::from_str::<SchemaTag>(&text) {
            if v.schema.as_deref() == Some(io::MODEL_SCHEMA) {
                bail!(
                    "{} is a model file, not a task; use `handsynth model {}`",
                    p.display(),
                    p.display()
                );
            }
        }
        io::task_from_json(&text, p).with_context(bad)?
    };
    let kind = if is_dir { "thesis folder" } else { "task JSON" };
    super::write_output(None, &describe(&task, &format!("{} ({kind})", p.display())))
}

/// Only the schema tag of a JSON document (everything else ignored).
#[derive(serde::Deserialize)]
struct SchemaTag {
    schema: Option<String>,
}

/// A human-readable description of a valid task.
pub fn describe(task: &Task, source: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{source}: valid");
    let _ = writeln!(s, "frames: {}", task.n_frames());
    let _ = writeln!(s, "pose frame: {:?}", task.pose_frame);
    let (model, whose): (TreeModel, &str) = match &task.truth {
        Some(t) => (t.model.clone(), "ground truth"),
        None => (nominal_hand(), "nominal hand (the task has no model)"),
    };
    let _ = writeln!(s, "fingers: {}", task.branches.len());
    for (b, poses) in task.branches.iter().zip(&task.poses) {
        let seen = poses.iter().filter(|p| p.is_some()).count();
        let joints = model
            .branch_index(b)
            .map(|k| model.branches[k].joints.len().to_string())
            .unwrap_or_else(|| "?".into());
        let _ = writeln!(
            s,
            "  {b:<8} joints: {joints:<2} poses observed: {seen}/{}",
            poses.len()
        );
    }
    let _ = writeln!(s, "topology ({whose}): {} joints", model.dof());
    let names = |js: &[handsynth_kinematics::Joint]| {
        js.iter()
            .map(|j| j.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        s,
        "  common chain: {} joints ({})",
        model.common.len(),
        names(&model.common)
    );
    for b in &model.branches {
        let _ = writeln!(
            s,
            "  {:<8} {} joints ({})",
            b.name,
            b.joints.len(),
            names(&b.joints)
        );
    }
    match &task.truth {
        Some(t) => {
            let _ = writeln!(
                s,
                "ground truth: yes ({}; angles for {} frames)",
                t.model.name,
                t.angles.len()
            );
        }
        None => {
            let _ = writeln!(s, "ground truth: no");
        }
    }
    s
}
