//! `handsynth solve`: dimensional synthesis of the hand from a task (thesis ch. 5, App. D.1).
//!
//! [`args`]: the command line; [`options`]: the flags given, set by the library on its
//! default options; [`progress`]: what the solve shows and records while it runs;
//! [`outputs`]: the files of OUT and the report on stdout; [`plot`]: convergence.png;
//! [`noise`]: the App. A noise experiment.

use anyhow::{bail, Context};
use handsynth_kinematics::{io, nominal_hand};
use handsynth_synth::noise::NoiseOptions;
use handsynth_synth::solve;

mod args;
mod noise;
mod options;
mod outputs;
mod plot;
mod progress;

pub use args::Args;
pub(crate) use outputs::wrote_line;
pub(crate) use progress::PlainProgress;

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    if a.solver != "lm" {
        bail!(
            "-S {}: this command runs `lm`; the genetic algorithm has its own options",
            a.solver
        );
    }
    // A missing or unreadable DATA is named as such, not as bad data.
    if let Err(e) = std::fs::symlink_metadata(&a.data) {
        bail!("cannot read {}: {e}", a.data.display());
    }
    let mut task = io::read_task(&a.data)
        .with_context(|| format!("invalid task data in {}", a.data.display()))?;
    let data_truth = task.truth.clone();
    task = crate::cmd::select_fingers(task, &a.finger)?;
    // Truth for errors (the task's own before any -f selection), read before the solve so
    // that a bad --truth file fails at once.
    let truth_axes =
        crate::cmd::truth_axes(a.truth.as_deref(), &task.branches, data_truth.as_ref())?;
    let init = match &a.init {
        Some(p) => io::read_model(p).with_context(|| format!("invalid model {}", p.display()))?,
        None => nominal_hand(),
    };
    if let Some(c) = a.common {
        if c != init.common.len() {
            bail!(
                "-c {c}: the initial model has {} common joints",
                init.common.len()
            );
        }
    }
    // Every option given, set on the library's defaults and checked, before any work.
    let opts = options::solve_options(&a)?;
    let stop = crate::cmd::stop_flag();
    let noise = NoiseOptions {
        rot: a.noise_rot,
        trans: a.noise_trans,
        angle: a.noise_angle,
        repetitions: a.repetitions,
        levels: a.noise_levels,
        seed: a.seed,
    };
    // A negative or NaN sigma is an error, not "no noise".
    noise.validate()?;
    // OUT is checked (and a staging folder beside it made) before the work starts; every
    // file is written into the staging folder, which replaces OUT as a whole at the end.
    let out_dir = crate::cmd::OutDir::prepare(&a.out)?;
    let a = Args {
        out: out_dir.path().to_path_buf(),
        ..a
    };
    if noise.any() {
        return noise::run_noise(&a, &task, &opts, &noise, &stop, out_dir);
    }
    let mut rec = progress::Recorder::new(&stop);
    let sol = solve(&task, &init, &opts, &mut |p| rec.observe(p))
        .with_context(|| format!("cannot solve {}", a.data.display()))?;
    rec.finish();
    let mut report = outputs::write_outputs(&a, &task, &sol, &opts, truth_axes.as_deref(), &rec)?;
    let out = out_dir.target().to_path_buf();
    let replaced = out_dir.commit()?;
    report.push_str(&wrote_line(&out, replaced));
    report.push('\n');
    crate::cmd::write_output(None, &report)?;
    if sol.stopped {
        // Stopped either by Ctrl-C/SIGTERM (the process's stop flag) or by the solve's own
        // time limit; only the first is an interruption.
        if stop.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(crate::cmd::Interrupted { out }.into());
        }
        eprintln!(
            "note: the solve stopped at its time limit (--max-seconds); the best result so far \
             was written to {}",
            out.display()
        );
    }
    Ok(())
}
