//! The generation loop: breeding, parallel evaluation, migration, archive, checkpoints.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::operators::{breed_differential, breed_genetic, Child};
use super::resume::resume_state;
use super::{
    Archive, GaOptions, GaProblem, GaState, GenerationStats, Individual, Variant, CHECKPOINT_SCHEMA,
};
use crate::Error;

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GaTermination {
    /// The best fitness reached the target.
    TargetReached,
    /// The generation limit.
    GenerationLimit,
    /// The time limit.
    TimeLimit,
    /// The stop flag was raised (Ctrl-C) or the observer asked to stop.
    Interrupted,
}

/// The result of [`run`]: the final state (also what the last checkpoint holds) and why it
/// stopped.
#[derive(Clone, Debug)]
pub struct GaOutcome {
    /// The final state.
    pub state: GaState,
    /// Why the run stopped.
    pub termination: GaTermination,
}

/// Called after every generation with its statistics; returning `false` stops the run.
pub type GaObserver<'a> = &'a mut dyn FnMut(&GenerationStats) -> bool;

pub(super) const PURPOSE_INIT: u64 = 1;
pub(super) const PURPOSE_BREED: u64 = 2;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream for `(seed, generation, island, purpose, index)`.
pub(super) fn stream(
    seed: u64,
    generation: u64,
    island: u64,
    purpose: u64,
    index: u64,
) -> ChaCha8Rng {
    let mut h = splitmix(seed);
    for v in [generation, island, purpose, index] {
        h = splitmix(h ^ v);
    }
    ChaCha8Rng::seed_from_u64(h)
}

pub(super) fn sort_population(pop: &mut [Individual]) {
    pop.sort_by(|a, b| a.error.total_cmp(&b.error));
}

pub(super) fn sanitize(e: f64) -> f64 {
    // Non-finite errors become f64::MAX so that checkpoints (JSON) stay representable.
    if e.is_finite() {
        e.max(0.0)
    } else {
        f64::MAX
    }
}

/// Repairs, optionally polishes, and scores `x`. The error stored is always `p.error` of
/// the final genes (not the local search's own figure), so that a resumed run can recompute
/// every stored error from the genes and get the same numbers bit for bit.
pub(super) fn evaluate<P: GaProblem + ?Sized>(p: &P, o: &GaOptions, mut x: Vec<f64>) -> Individual {
    p.repair(&mut x);
    if o.local_search {
        p.local_search(&mut x, o.local_iterations);
    }
    Individual {
        error: sanitize(p.error(&x)),
        x,
    }
}

fn stats(state: &GaState) -> GenerationStats {
    let all: Vec<&Individual> = state.islands.iter().flatten().collect();
    let n = all.len().max(1) as f64;
    // Each term capped at 1e300 so the mean stays finite (and JSON-representable).
    let mean = all
        .iter()
        .map(|i| i.inverse_fitness().min(1e300) / n)
        .sum::<f64>();
    GenerationStats {
        generation: state.generation,
        best_fitness: state.best.inverse_fitness(),
        mean_fitness: mean,
        best_error: state.best.error,
        archived: state.archive.len(),
        elapsed_secs: state.elapsed_secs,
    }
}

fn update_best_and_archive<P: GaProblem + ?Sized>(p: &P, state: &mut GaState) {
    let o = &state.options;
    let threshold = 1.0 / o.target_fitness;
    for isl in &state.islands {
        if let Some(b) = isl.first() {
            if b.error < state.best.error {
                state.best = b.clone();
            }
        }
        for ind in isl {
            if ind.error <= threshold {
                state
                    .archive
                    .insert(p, ind, state.generation, o.archive_tolerance);
            }
        }
    }
}

fn migrate(state: &mut GaState) {
    let k = state.options.n_migrants();
    let n = state.islands.len();
    if k == 0 || n < 2 {
        return;
    }
    let migrants: Vec<Vec<Individual>> = state
        .islands
        .iter()
        .map(|isl| isl[..k.min(isl.len())].to_vec())
        .collect();
    for (i, m) in migrants.into_iter().enumerate() {
        let dst = &mut state.islands[(i + 1) % n];
        let len = dst.len();
        for (j, ind) in m.into_iter().enumerate() {
            dst[len - 1 - j] = ind;
        }
        sort_population(dst);
    }
}

/// The initial population of island `island` (generation 0), scored and sorted by error.
///
/// One of the per-island steps that [`run`] is made of (with [`breed_island`],
/// [`start_state`] and [`end_generation`]): a front-end that keeps each island elsewhere (a
/// process, a machine) and calls them in the same order gets the same run bit for bit. An
/// island depends only on `(problem, options, island)`; the individuals are scored in
/// parallel on the current rayon pool.
pub fn init_island<P: GaProblem + ?Sized>(p: &P, o: &GaOptions, island: usize) -> Vec<Individual> {
    let mut isl: Vec<Individual> = (0..o.population)
        .into_par_iter()
        .map(|k| {
            let mut rng = stream(o.seed, 0, island as u64, PURPOSE_INIT, k as u64);
            let x = p
                .initial_individual(island, k)
                .unwrap_or_else(|| p.random_individual(&mut rng));
            evaluate(p, o, x)
        })
        .collect();
    sort_population(&mut isl);
    isl
}

/// Breeds island `island` into its population of generation `generation` (the state's
/// generation + 1): selection, crossover and mutation (or differential evolution) from the
/// island's own random stream, the children scored in parallel on the current rayon pool,
/// sorted by error. Depends only on `(problem, options, generation, island, isl)`; the
/// migration between islands is [`end_generation`]'s.
pub fn breed_island<P: GaProblem + ?Sized>(
    p: &P,
    o: &GaOptions,
    generation: u64,
    island: usize,
    isl: &mut Vec<Individual>,
) {
    let chromosomes = p.chromosomes();
    let mut rng = stream(o.seed, generation, island as u64, PURPOSE_BREED, 0);
    match o.variant {
        Variant::Genetic => {
            let children = breed_genetic(p, o, isl, &chromosomes, &mut rng);
            let mut next: Vec<Individual> = children
                .into_par_iter()
                .map(|c| match c {
                    Child::Keep(ind) => ind,
                    Child::Eval(x) => evaluate(p, o, x),
                })
                .collect();
            sort_population(&mut next);
            *isl = next;
        }
        Variant::Differential => {
            let trials = breed_differential(o, isl, &chromosomes, &mut rng);
            let evaluated: Vec<Individual> =
                trials.into_par_iter().map(|x| evaluate(p, o, x)).collect();
            for (cur, t) in isl.iter_mut().zip(evaluated) {
                if t.error <= cur.error {
                    *cur = t;
                }
            }
            sort_population(isl);
        }
    }
}

/// The state of a fresh run from its initial islands (island `i` from [`init_island`] with
/// `i`): the best, the archive and the first history entry (generation 0), `elapsed_secs`
/// seconds into the run.
pub fn start_state<P: GaProblem + ?Sized>(
    p: &P,
    o: &GaOptions,
    islands: Vec<Vec<Individual>>,
    elapsed_secs: f64,
) -> GaState {
    let best = islands
        .iter()
        .filter_map(|i| i.first())
        .min_by(|a, b| a.error.total_cmp(&b.error))
        .cloned()
        .unwrap_or(Individual {
            x: vec![0.0; p.dim()],
            error: f64::MAX,
        });
    let mut s = GaState {
        schema: CHECKPOINT_SCHEMA.to_string(),
        options: o.clone(),
        dim: p.dim(),
        generation: 0,
        islands,
        best,
        history: Vec::new(),
        archive: Archive::default(),
        elapsed_secs: 0.0,
    };
    update_best_and_archive(p, &mut s);
    s.elapsed_secs = elapsed_secs;
    let st = stats(&s);
    s.history.push(st);
    s
}

/// Ends a generation whose islands were each bred by [`breed_island`] (in `state.islands`):
/// counts it, migrates (a ring: each island's best `n_migrants` replace the worst of the
/// next island), updates the best and the archive (islands in order), and records and
/// returns its statistics, `elapsed_secs` seconds into the run.
pub fn end_generation<P: GaProblem + ?Sized>(
    p: &P,
    state: &mut GaState,
    elapsed_secs: f64,
) -> GenerationStats {
    state.generation += 1;
    migrate(state);
    update_best_and_archive(p, state);
    state.elapsed_secs = elapsed_secs;
    let st = stats(state);
    state.history.push(st.clone());
    st
}

/// Why a run in `state` stops before its next generation, if it does: the target reached
/// (with `stop_at_target`), the generation limit, the time limit, or `stop` (checked in
/// that order).
pub fn termination(state: &GaState, stop: bool) -> Option<GaTermination> {
    let o = &state.options;
    if state.best.inverse_fitness() >= o.target_fitness && o.stop_at_target {
        return Some(GaTermination::TargetReached);
    }
    if state.generation >= o.generations {
        return Some(GaTermination::GenerationLimit);
    }
    if let Some(t) = o.time_limit {
        if state.elapsed_secs >= t.as_secs_f64() {
            return Some(GaTermination::TimeLimit);
        }
    }
    stop.then_some(GaTermination::Interrupted)
}

/// Whether the checkpoint cadence asks for a checkpoint after the generation just ended:
/// every `checkpoint_every_generations` generations, or when `checkpoint_every` has passed
/// `since_last` the last one.
pub fn checkpoint_due(state: &GaState, since_last: Duration) -> bool {
    let o = &state.options;
    let by_count = o.checkpoint_every_generations > 0
        && state
            .generation
            .is_multiple_of(o.checkpoint_every_generations);
    let by_time = o.checkpoint_every.is_some_and(|d| since_last >= d);
    by_count || by_time
}

/// A state read from a checkpoint, made safe to continue with `options`' limits and
/// checkpoint cadence (as [`run`] does on resume): checked in full, every stored error
/// recomputed from the genes. `checkpoint` names the file in errors.
pub fn resume<P: GaProblem + ?Sized>(
    problem: &P,
    options: &GaOptions,
    state: GaState,
    checkpoint: Option<&Path>,
) -> Result<GaState, Error> {
    options.validate()?;
    resume_state(problem, options, state, checkpoint)
}

/// Runs (or, with `resume`, continues) a GA search.
///
/// The evaluation runs on the current rayon pool (install a pool to choose the thread
/// count). With `checkpoint`, the whole state is written atomically every
/// `checkpoint_every_generations` generations, whenever `checkpoint_every` has passed, and
/// when the run ends for any reason; a resumed run takes its options from the checkpoint
/// except the limits (`generations`, `time_limit`, `stop_at_target`) and the checkpoint
/// cadence, which come from `options`. A resumed state is checked in full first and its
/// stored errors are recomputed from the genes (a checkpoint is never trusted: an edited one
/// is refused with the place of the fault, never run or panicked on). `stop` is polled
/// between generations (Ctrl-C keeps the best so far).
pub fn run<P: GaProblem + ?Sized>(
    problem: &P,
    options: &GaOptions,
    resume: Option<GaState>,
    checkpoint: Option<&Path>,
    stop: &AtomicBool,
    observer: GaObserver<'_>,
) -> Result<GaOutcome, Error> {
    options.validate()?;
    let started = Instant::now();
    let mut state = match resume {
        Some(s) => resume_state(problem, options, s, checkpoint)?,
        None => {
            let islands = (0..options.islands)
                .into_par_iter()
                .map(|i| init_island(problem, options, i))
                .collect();
            start_state(problem, options, islands, started.elapsed().as_secs_f64())
        }
    };
    let base_elapsed = state.elapsed_secs - started.elapsed().as_secs_f64();
    let mut last_checkpoint = Instant::now();
    let save = |s: &GaState| -> Result<(), Error> {
        match checkpoint {
            Some(path) => s.save(path),
            None => Ok(()),
        }
    };
    let termination = loop {
        if let Some(t) = termination(&state, stop.load(Ordering::SeqCst)) {
            break t;
        }
        let o = state.options.clone();
        let g = state.generation + 1;
        for (i, isl) in state.islands.iter_mut().enumerate() {
            breed_island(problem, &o, g, i, isl);
        }
        let st = end_generation(
            problem,
            &mut state,
            base_elapsed + started.elapsed().as_secs_f64(),
        );
        if checkpoint_due(&state, last_checkpoint.elapsed()) {
            save(&state)?;
            last_checkpoint = Instant::now();
        }
        if !observer(&st) {
            break GaTermination::Interrupted;
        }
    };
    save(&state)?;
    Ok(GaOutcome { state, termination })
}

#[cfg(test)]
mod tests;
