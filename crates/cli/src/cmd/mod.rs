//! One module per subcommand: each has an `Args` (clap derive) and a `run(Args)`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use anyhow::{bail, Context};

pub mod angles_out;
pub mod demo;
pub mod detect;
pub mod dims;
pub mod gen_data;
pub mod inspect;
pub mod markers;
pub mod mocap;
pub mod model;
pub mod render;
pub mod render_sequence;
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

/// Checks, before any long work, that files can be created in folder `dir` (made when
/// missing): a probe file is written and removed, so an unwritable `-o` fails at once and not
/// after the tracking or rendering it would have held.
pub fn check_output_dir(dir: &Path) -> anyhow::Result<()> {
    if std::fs::symlink_metadata(dir).is_ok_and(|m| !m.is_dir() && !m.file_type().is_symlink()) {
        bail!("output {} exists and is not a folder", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let probe = dir.join(format!(".handsynth-write-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .with_context(|| format!("cannot write in output folder {}", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Checks, before any long work, that file `path` can be written: its folder is made and
/// writable, and `path` is not a folder.
pub fn check_output_file(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!(
            "output {} is a folder, expected a file name",
            path.display()
        );
    }
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => check_output_dir(dir),
        None => check_output_dir(Path::new(".")),
    }
}

/// Writes a fit's thesis files into `dir` ([`handsynth_kinematics::io::thesis::write_thesis_fit`]):
/// `anglesTest.txt` and `axes.txt` always, the measured poses' `<finger>FK.txt` only when the
/// data has no gap, saying so on stderr when it has one.
pub fn write_fit_thesis(dir: &Path, fitted: &handsynth_kinematics::Task) -> anyhow::Result<()> {
    let fit = handsynth_kinematics::io::thesis::write_thesis_fit(dir, fitted)
        .with_context(|| format!("cannot write the thesis files in {}", dir.display()))?;
    if let Some((branch, frame)) = fit.unobserved {
        eprintln!(
            "note: no <finger>FK.txt written: the data has unobserved poses (first: {branch}, \
             frame {frame}) and the thesis format cannot mark them; anglesTest.txt and axes.txt \
             are written"
        );
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: to a temporary file beside it, then renamed over it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp~");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// Exit status of a run stopped by Ctrl-C, SIGTERM or SIGHUP after it wrote its best result
/// so far (128 + SIGINT, the shell's convention). 0 is a finished run, 1 an error, 2 a bad
/// command line.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Returned by a command that was interrupted and wrote its best result so far; `main`
/// exits with [`EXIT_INTERRUPTED`] when this is anywhere in the error's chain.
#[derive(Debug)]
pub struct Interrupted {
    /// Where the best result so far was written.
    pub out: PathBuf,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted (Ctrl-C or SIGTERM): the best result so far was written to {} (exit status {EXIT_INTERRUPTED})",
            self.out.display()
        )
    }
}

impl std::error::Error for Interrupted {}

/// The process's stop flag, raised by Ctrl-C (SIGINT), SIGTERM and SIGHUP (ctrlc's
/// `termination` feature): long commands poll it and stop with their best so far. The
/// handler is installed once per process (a second installation would fail), so every
/// command of a process (`demo` runs several) shares it. A second signal while the first is
/// being handled exits at once with [`EXIT_INTERRUPTED`].
pub fn stop_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        if let Err(e) = ctrlc::set_handler(move || {
            if f.swap(true, Ordering::SeqCst) {
                std::process::exit(i32::from(EXIT_INTERRUPTED));
            }
        }) {
            eprintln!("warning: Ctrl-C and SIGTERM will not stop the run cleanly: {e}");
        }
        flag
    })
    .clone()
}

/// An output folder written as a whole. [`OutDir::prepare`] runs before any long work, so
/// that an unusable `-o OUT` fails at once: it creates OUT's parent and a staging folder
/// beside OUT (`.NAME.partial-PID`), into which the command writes every file
/// ([`OutDir::path`]); [`OutDir::commit`] then moves it into place in one step. A run killed
/// at any moment leaves OUT either as it was or wholly replaced, never a mix; its leftover
/// staging folder is removed by the next run into the same OUT. Dropped without a commit
/// (an error), the staging folder is removed and OUT is untouched.
#[derive(Debug)]
pub struct OutDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl OutDir {
    /// Checks that `out` can be written (refusing a path that is not a folder, or whose
    /// parent cannot be created or written) and creates the staging folder beside it.
    pub fn prepare(out: &Path) -> anyhow::Result<Self> {
        let name = out
            .file_name()
            .filter(|n| !n.is_empty())
            .with_context(|| {
                format!(
                    "-o {}: name an output folder (not `.`, `..` or `/`), e.g. -o fit",
                    out.display()
                )
            })?
            .to_string_lossy()
            .into_owned();
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if let Ok(m) = std::fs::symlink_metadata(out) {
            if !m.is_dir() {
                bail!(
                    "-o {}: exists and is not a folder; name a new or existing output folder",
                    out.display()
                );
            }
        }
        std::fs::create_dir_all(&parent).with_context(|| {
            format!(
                "-o {}: cannot create the folder {} to hold it",
                out.display(),
                parent.display()
            )
        })?;
        remove_stale(&parent, &name, out);
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging)
                .with_context(|| format!("cannot remove {}", staging.display()))?;
        }
        std::fs::create_dir(&staging).with_context(|| {
            format!(
                "-o {}: cannot write in {} (checked before the work starts)",
                out.display(),
                parent.display()
            )
        })?;
        Ok(Self {
            target: out.to_path_buf(),
            staging,
            committed: false,
        })
    }

    /// The folder to write every output file into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The final output folder.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the staging folder into place as OUT and returns whether an existing OUT was
    /// replaced (its whole content: OUT is the command's). On Linux an existing OUT is
    /// exchanged with the staging folder in one step (renameat2 `RENAME_EXCHANGE`) and the
    /// old content deleted after; where that is not available the old OUT is first renamed
    /// aside (`.NAME.old-PID`, put back by the next run if the process dies in between).
    pub fn commit(mut self) -> anyhow::Result<bool> {
        self.committed = true;
        let replaced = self.target.exists();
        let what = || format!("cannot move the results into {}", self.target.display());
        if !replaced {
            std::fs::rename(&self.staging, &self.target).with_context(what)?;
            return Ok(false);
        }
        if !exchange(&self.staging, &self.target) {
            let aside = self.staging.with_file_name(
                self.staging
                    .file_name()
                    .map(|n| n.to_string_lossy().replace(".partial-", ".old-"))
                    .unwrap_or_default(),
            );
            std::fs::rename(&self.target, &aside).with_context(what)?;
            if let Err(e) = std::fs::rename(&self.staging, &self.target) {
                let _ = std::fs::rename(&aside, &self.target);
                return Err(e).with_context(what);
            }
            let _ = std::fs::remove_dir_all(&aside);
            return Ok(true);
        }
        // The staging path now holds the previous results.
        std::fs::remove_dir_all(&self.staging).with_context(|| {
            format!(
                "replaced {}, but cannot remove its previous content, now in {}",
                self.target.display(),
                self.staging.display()
            )
        })?;
        Ok(true)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Swaps two existing paths in one step; false when the system or filesystem cannot.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> bool {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).is_ok()
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> bool {
    false
}

/// Removes the staging folders a killed run into `parent/name` left (those of processes
/// that no longer run, known from /proc; where there is no /proc nothing is removed), and
/// puts back an OUT that a run died while replacing (`.NAME.old-PID` without OUT).
fn remove_stale(parent: &Path, name: &str, out: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = n.strip_prefix(&format!(".{name}.")) else {
            continue;
        };
        let (kind, pid) = match rest.split_once('-') {
            Some((k @ ("partial" | "old"), pid)) => (k, pid),
            _ => continue,
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists() {
            continue;
        }
        if kind == "old" && !out.exists() {
            if std::fs::rename(e.path(), out).is_ok() {
                eprintln!(
                    "note: put back {} from an interrupted replacement",
                    out.display()
                );
            }
            continue;
        }
        let _ = std::fs::remove_dir_all(e.path());
    }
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
    // The task reader's checks (a regular file, the size limit) come before any read, so a
    // FIFO or a huge file given as --truth is never read here.
    let text = handsynth_kinematics::io::read_task_text(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    (v.get("schema").and_then(|x| x.as_str()) == Some(handsynth_kinematics::TASK_SCHEMA))
        .then_some(text)
}
