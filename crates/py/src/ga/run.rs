//! The starting point of :func:`solve_ga` and the call of the library's hybrid GA
//! (`handsynth_synth::ga::solve_hybrid`, the set-up `handsynth solve -S ga` uses too).

use std::sync::atomic::AtomicBool;

use handsynth_kinematics::{nominal_hand, Task};
use handsynth_synth::ga::{
    solve_hybrid, GaState, GaTermination, GenerationStats, HybridInit, HybridOptions,
    HybridOutcome, HybridSolution, OnGeneration,
};
use pyo3::prelude::*;

use super::results::Decoded;
use crate::error::{Error, Result};
use crate::kin::PyTreeModel;

pub(super) fn init_from(init: &Bound<'_, PyAny>) -> Result<HybridInit> {
    if let Ok(m) = init.cast::<PyTreeModel>() {
        return Ok(HybridInit::Model(m.get().0.clone()));
    }
    match init.extract::<String>().ok().as_deref() {
        Some("random") => Ok(HybridInit::Random),
        Some("nominal") => Ok(HybridInit::Model(nominal_hand())),
        _ => Err(Error::value(format!(
            "init: expected \"random\", \"nominal\" or a TreeModel, got {}",
            init.repr()
                .map_or_else(|_| "?".to_string(), |r| r.to_string())
        ))),
    }
}

/// What the worker hands back.
pub(super) struct RunOut {
    pub(super) best: Decoded,
    pub(super) termination: GaTermination,
    pub(super) state: GaState,
    pub(super) solutions: Vec<(Decoded, u64, u64)>,
}

/// A decoded individual as the results hold it.
fn decoded(s: HybridSolution) -> Decoded {
    Decoded {
        model: s.model,
        state: s.state,
        angles: s.angles,
        error: s.error,
        fitness: s.fitness,
    }
}

/// Runs the hybrid GA (on the calling thread, inside a pool of `opts.threads`); an LM seed
/// that fails ends the run with its error. Keeps the `opts.solutions` best distinct
/// solutions.
pub(super) fn run_ga(
    task: &Task,
    init: &HybridInit,
    opts: &HybridOptions,
    stop: &AtomicBool,
    observer: impl FnMut(&GenerationStats) -> bool + Send,
) -> Result<RunOut> {
    let out = solve_hybrid(task, init, opts, stop, &mut OnGeneration(observer))?;
    Ok(run_out(out, opts.solutions))
}

/// What the results hold of an outcome: the best and the `solutions` best distinct
/// solutions, decoded.
pub(super) fn run_out(out: HybridOutcome, solutions: usize) -> RunOut {
    let solutions = out
        .solutions
        .into_iter()
        .take(solutions)
        .map(|a| (decoded(a.solution), a.found_at, a.hits))
        .collect();
    RunOut {
        best: decoded(out.best),
        termination: out.termination,
        state: out.state,
        solutions,
    }
}
