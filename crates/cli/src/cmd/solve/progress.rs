//! Progress of a solve: the plain lines for a stderr that is not a terminal, the progress
//! bar, and the record of every iteration (convergence.csv and convergence.png).

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use handsynth_synth::{Control, Progress};

use super::plot::RunStart;

/// Progress of a long run for a stderr that is not a terminal (a pipe, a log file): a plain
/// line every few seconds instead of a progress bar, whose redraws a log cannot hold. The
/// interval is 5 s, or `HANDSYNTH_PROGRESS_SECONDS` (0: every report).
pub(crate) struct PlainProgress {
    /// `None` on a terminal (the progress bar is drawn instead).
    every: Option<f64>,
    start: Instant,
    last: f64,
}

impl PlainProgress {
    /// Plain lines when stderr is not a terminal, else none.
    pub(crate) fn for_stderr() -> Self {
        use std::io::IsTerminal as _;
        let every = (!std::io::stderr().is_terminal()).then(progress_interval);
        Self {
            every,
            start: Instant::now(),
            last: 0.0,
        }
    }

    /// True when progress goes out as plain lines (stderr is not a terminal).
    pub(crate) fn plain(&self) -> bool {
        self.every.is_some()
    }

    /// Prints `what` with the elapsed seconds when the interval has passed since the last
    /// line (`what` is only formed then).
    pub(crate) fn tick(&mut self, what: impl FnOnce() -> String) {
        let Some(every) = self.every else { return };
        let t = self.start.elapsed().as_secs_f64();
        if t - self.last >= every {
            self.last = t;
            eprintln!("{}, {t:.1} s", what());
        }
    }
}

/// `HANDSYNTH_PROGRESS_SECONDS` (a non-negative number of seconds), else 5.
fn progress_interval() -> f64 {
    match std::env::var("HANDSYNTH_PROGRESS_SECONDS") {
        Ok(v) => match v.trim().parse::<f64>() {
            Ok(x) if x >= 0.0 && x.is_finite() => x,
            _ => {
                eprintln!(
                    "warning: HANDSYNTH_PROGRESS_SECONDS={v}: expected a non-negative number of seconds; using 5"
                );
                5.0
            }
        },
        Err(_) => 5.0,
    }
}

/// What the observer of a solve keeps and shows: the iteration log, the cost curve and
/// where each run starts; the progress bar (after the first second, on a terminal) or plain
/// lines; Ctrl-C or SIGTERM (`stop`) stops the solve.
pub(super) struct Recorder<'a> {
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
    progress: PlainProgress,
    stop: &'a AtomicBool,
    /// convergence.csv.
    pub(super) log: String,
    /// Seconds and cost of every iteration.
    pub(super) curve: Vec<(f64, f64)>,
    /// Where each run starts.
    pub(super) marks: Vec<RunStart>,
}

impl<'a> Recorder<'a> {
    /// A recorder starting now.
    pub(super) fn new(stop: &'a AtomicBool) -> Self {
        Self {
            start: Instant::now(),
            bar: None,
            progress: PlainProgress::for_stderr(),
            stop,
            log: String::from("attempt,run,iteration,cost,lambda,step_norm,accepted,seconds\n"),
            curve: Vec::new(),
            marks: Vec::new(),
        }
    }

    /// Records and shows one iteration; stops when asked to.
    pub(super) fn observe(&mut self, p: &Progress) -> Control {
        let (start, marks) = (self.start, &mut self.marks);
        if marks
            .last()
            .is_none_or(|m| (m.attempt, m.run) != (p.attempt, p.run))
        {
            marks.push(RunStart {
                seconds: start.elapsed().as_secs_f64(),
                attempt: p.attempt,
                run: p.run,
            });
        }
        let it = p.iteration;
        let _ = writeln!(
            self.log,
            "{},{},{},{:e},{:e},{:e},{},{:.6}",
            p.attempt,
            p.run,
            it.iteration,
            it.cost,
            it.lambda,
            it.step_norm,
            it.accepted,
            start.elapsed().as_secs_f64()
        );
        self.curve
            .push((start.elapsed().as_secs_f64(), it.cost.max(1e-300)));
        self.progress.tick(|| {
            format!(
                "solve: attempt {} run {} iteration {} cost {:.3e}",
                p.attempt + 1,
                p.run + 1,
                it.iteration,
                it.cost
            )
        });
        if self.bar.is_none() && !self.progress.plain() && start.elapsed().as_secs_f64() > 1.0 {
            let b = indicatif::ProgressBar::new_spinner();
            b.enable_steady_tick(std::time::Duration::from_millis(200));
            self.bar = Some(b);
        }
        if let Some(b) = &self.bar {
            b.set_message(format!(
                "attempt {} run {} iteration {} cost {:.3e}",
                p.attempt, p.run, it.iteration, it.cost
            ));
        }
        if self.stop.load(Ordering::SeqCst) {
            Control::Stop
        } else {
            Control::Continue
        }
    }

    /// Clears the progress bar.
    pub(super) fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
