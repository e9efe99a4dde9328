//! The hybrid genetic algorithm (`handsynth_synth::ga`) as :func:`solve_ga`.
//!
//! The set-up of a GA run from a task and a starting point (topology, design equations,
//! reference model, prior, seeded individuals) and its defaults are the library's
//! (`handsynth_synth::ga::solve_hybrid`, `HybridOptions::default()`), shared with
//! `handsynth solve -S ga`.
//!
//! # Threads, the GIL and Ctrl-C
//! The run happens on a worker thread inside its own rayon pool (`threads`), with the GIL
//! released. The worker attaches once per generation to call the progress callback. The
//! calling thread waits for the worker and attaches every [`SIGNAL_POLL`] to run
//! `Python::check_signals`: Python runs signal handlers only on the main thread, and the
//! engine's stop flag is polled between generations, so Ctrl-C ends the run at the end of the
//! current generation with the best found so far (`interrupted = True`).

mod islands;
mod results;
mod run;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use handsynth_synth::ga::{
    FitnessMode, GaOptions, GaTermination, GenerationStats, HybridInit, HybridOptions, Variant,
};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::choice::Choices;
use crate::error::{Error, Result};
use crate::task::PyTask;

pub use islands::{PyGaIsland, PyGaIslands};
pub use results::{PyGaResult, PyGaSolution};
use run::{init_from, run_ga, RunOut};

/// How often the waiting thread checks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// ``fitness=``.
const FITNESS: Choices<FitnessMode> = Choices {
    arg: "fitness",
    table: &[
        ("inverse", FitnessMode::Inverse),
        ("linear", FitnessMode::Linear),
    ],
};

/// ``variant=``.
const VARIANT: Choices<Variant> = Choices {
    arg: "variant",
    table: &[("ga", Variant::Genetic), ("de", Variant::Differential)],
};

/// The ``termination`` of a run (output only).
const TERMINATION: Choices<GaTermination> = Choices {
    arg: "termination",
    table: &[
        ("target_reached", GaTermination::TargetReached),
        ("generation_limit", GaTermination::GenerationLimit),
        ("time_limit", GaTermination::TimeLimit),
        ("interrupted", GaTermination::Interrupted),
    ],
};

/// The default of ``checkpoint_seconds`` (that of `HybridOptions::default()`), s.
fn default_checkpoint_seconds() -> Option<f64> {
    HybridOptions::default()
        .ga
        .checkpoint_every
        .map(|t| t.as_secs_f64())
}

/// The engine options as the keyword arguments of :func:`solve_ga` name them.
fn engine_options<'py>(py: Python<'py>, o: &GaOptions) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("population", o.population)?;
    d.set_item("generations", o.generations)?;
    d.set_item("time_limit", o.time_limit.map(|t| t.as_secs_f64()))?;
    d.set_item("seed", o.seed)?;
    d.set_item("islands", o.islands)?;
    d.set_item("migration_rate", o.migration_rate)?;
    d.set_item("variant", VARIANT.name(o.variant))?;
    d.set_item("crossover_rate", o.crossover_rate)?;
    d.set_item("mutation_rate", o.mutation_rate)?;
    d.set_item("mutation_sigma", o.mutation_sigma)?;
    d.set_item("elite_fraction", o.elite_fraction)?;
    d.set_item("fitness", FITNESS.name(o.fitness))?;
    d.set_item("target_fitness", o.target_fitness)?;
    d.set_item("stop_at_target", o.stop_at_target)?;
    d.set_item("local_search", o.local_search)?;
    d.set_item("local_iterations", o.local_iterations)?;
    d.set_item("distinct_tolerance", o.archive_tolerance)?;
    d.set_item("checkpoint_every", o.checkpoint_every_generations)?;
    d.set_item(
        "checkpoint_seconds",
        o.checkpoint_every.map(|t| t.as_secs_f64()),
    )?;
    Ok(d)
}

/// The defaults of :func:`solve_ga`'s keyword arguments as a dict.
#[pyfunction]
pub fn solve_ga_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let h = HybridOptions::default();
    let d = engine_options(py, &h.ga)?;
    d.set_item("init", "random")?;
    d.set_item("threads", None::<usize>)?;
    d.set_item("prior", h.prior)?;
    d.set_item("seed_fraction", h.seed_fraction)?;
    d.set_item("seed_sigma", h.seed_sigma)?;
    d.set_item("rot_scale", h.rot_scale)?;
    d.set_item("checkpoint", h.checkpoint)?;
    d.set_item("resume", h.resume)?;
    d.set_item("overwrite", false)?;
    d.set_item("lm_seed", h.lm_seed)?;
    d.set_item("solutions", h.solutions)?;
    d.set_item("cluster", None::<bool>)?;
    Ok(d)
}

/// The dict passed to the progress callback.
fn progress_dict<'py>(py: Python<'py>, s: &GenerationStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("generation", s.generation)?;
    d.set_item("best_fitness", s.best_fitness)?;
    d.set_item("mean_fitness", s.mean_fitness)?;
    d.set_item("best_error", s.best_error)?;
    d.set_item("archived", s.archived)?;
    d.set_item("seconds", s.elapsed_secs)?;
    Ok(d)
}

/// A non-negative, finite number of seconds as a duration.
fn seconds(what: &str, s: Option<f64>) -> Result<Option<Duration>> {
    match s {
        None => Ok(None),
        Some(v) if v.is_finite() && v >= 0.0 => Ok(Some(Duration::from_secs_f64(v))),
        Some(v) => Err(Error::value(format!(
            "{what}: expected a non-negative number of seconds, got {v}"
        ))),
    }
}

/// The options of :func:`solve_ga` as its keywords name them (None: the library default),
/// also read from a dict holding every one of these keys (the island classes of a
/// distributed run, :mod:`handsynth.distributed`).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct GaArgs {
    population: Option<usize>,
    generations: Option<u64>,
    time_limit: Option<f64>,
    seed: Option<u64>,
    threads: Option<usize>,
    islands: Option<usize>,
    migration_rate: Option<f64>,
    variant: Option<String>,
    crossover_rate: Option<f64>,
    mutation_rate: Option<f64>,
    mutation_sigma: Option<f64>,
    elite_fraction: Option<f64>,
    fitness: Option<String>,
    target_fitness: Option<f64>,
    stop_at_target: Option<bool>,
    local_search: Option<bool>,
    local_iterations: Option<usize>,
    prior: Option<f64>,
    seed_fraction: Option<f64>,
    seed_sigma: Option<f64>,
    rot_scale: Option<f64>,
    distinct_tolerance: Option<f64>,
    checkpoint: Option<PathBuf>,
    checkpoint_every: Option<u64>,
    checkpoint_seconds: Option<f64>,
    resume: bool,
    overwrite: bool,
    solutions: Option<usize>,
    lm_seed: bool,
}

impl GaArgs {
    /// The library's options, checked.
    fn options(&self) -> Result<HybridOptions> {
        let h = HybridOptions::default();
        let d = &h.ga;
        let opts = HybridOptions {
            ga: GaOptions {
                population: self.population.unwrap_or(d.population),
                generations: self.generations.unwrap_or(d.generations),
                elite_fraction: self.elite_fraction.unwrap_or(d.elite_fraction),
                crossover_rate: self.crossover_rate.unwrap_or(d.crossover_rate),
                mutation_rate: self.mutation_rate.unwrap_or(d.mutation_rate),
                mutation_sigma: self.mutation_sigma.unwrap_or(d.mutation_sigma),
                fitness: self
                    .fitness
                    .as_deref()
                    .map_or(Ok(d.fitness), |s| FITNESS.parse(s))?,
                target_fitness: self.target_fitness.unwrap_or(d.target_fitness),
                stop_at_target: self.stop_at_target.unwrap_or(d.stop_at_target),
                local_search: self.local_search.unwrap_or(d.local_search),
                local_iterations: self.local_iterations.unwrap_or(d.local_iterations),
                variant: self
                    .variant
                    .as_deref()
                    .map_or(Ok(d.variant), |s| VARIANT.parse(s))?,
                islands: self.islands.unwrap_or(d.islands),
                migration_rate: self.migration_rate.unwrap_or(d.migration_rate),
                time_limit: seconds("time_limit", self.time_limit)?,
                seed: self.seed.unwrap_or(d.seed),
                checkpoint_every_generations: self
                    .checkpoint_every
                    .unwrap_or(d.checkpoint_every_generations),
                checkpoint_every: seconds("checkpoint_seconds", self.checkpoint_seconds)?,
                archive_tolerance: self.distinct_tolerance.unwrap_or(d.archive_tolerance),
            },
            prior: self.prior.unwrap_or(h.prior),
            seed_fraction: self.seed_fraction.unwrap_or(h.seed_fraction),
            seed_sigma: self.seed_sigma.unwrap_or(h.seed_sigma),
            rot_scale: self.rot_scale.unwrap_or(h.rot_scale),
            solutions: self.solutions.unwrap_or(h.solutions),
            lm_seed: self.lm_seed,
            checkpoint: self.checkpoint.clone(),
            resume: self.resume,
            threads: self.threads.unwrap_or(h.threads),
        };
        if opts.resume && opts.checkpoint.is_none() {
            // Named as the keyword (HybridOptions::validate refuses it too).
            return Err(Error::value(
                "resume: needs checkpoint= (the file to resume from)",
            ));
        }
        opts.validate()?;
        Ok(opts)
    }

    /// Refuses to replace an existing checkpoint unless resuming or told to overwrite.
    fn check_checkpoint(&self, opts: &HybridOptions) -> Result<()> {
        if let Some(ck) = opts.checkpoint.as_deref() {
            if !opts.resume && !self.overwrite && std::fs::symlink_metadata(ck).is_ok() {
                return Err(Error::value(format!(
                    "checkpoint: {} already exists; resume=True continues that run, \
                     overwrite=True starts a new one and replaces it",
                    ck.display()
                )));
            }
        }
        Ok(())
    }
}

/// Searches for exact solutions of the design equations (thesis eq. 4.29) with the hybrid
/// genetic algorithm of thesis §5.3.2-5.3.3 and App. B: each individual is every joint axis
/// (a direction and a point) and every joint's angles across frames 2..m, bred by
/// fitness-proportional selection, gene-swap crossover, mutation and elitism (or
/// differential evolution), on one or more islands, and moved to its local minimum by
/// Levenberg-Marquardt before it is ranked. The result is the same for a given ``seed``
/// whatever the number of threads.
///
/// Parameters
/// ----------
/// task : Task
///     The measured poses; frame 1 (index 0) is the reference and must observe every branch.
///     Its branches are the ones solved: for a sub-problem, e.g.
///     ``Task(["index", "middle"], task.poses[:, :2])``.
/// init : {"random", "nominal"} or TreeModel
///     ``"random"``: no anatomical knowledge, individuals drawn in a box around the data (the
///     exact solutions found need not look like a hand, thesis Fig. 5.2). ``"nominal"`` or a
///     model: a ``seed_fraction`` of the first population starts from that model moved onto
///     the data, and the local search is pulled toward it by ``prior``.
/// population : int
///     Individuals per island (thesis ``-p``).
/// generations : int
///     Generation limit (``-g``).
/// time_limit : float, optional
///     Wall-clock limit, s (``-T``); None: none.
/// seed : int
///     Seed of every random stream.
/// threads : int, optional
///     Threads evaluating individuals; None: all cores. Does not change the result.
/// islands : int
///     Number of islands (``-A``).
/// migration_rate : float
///     Fraction of an island's best sent to the next island each generation (``-M``).
/// variant : {"ga", "de"}
///     Genetic breeding, or differential evolution (``-E``).
/// crossover_rate : float
///     Probability that a selected pair is crossed over (``-C``); with ``"de"`` the
///     per-chromosome crossover probability CR.
/// mutation_rate : float
///     Probability that a child is mutated (``-m``); with ``"de"`` the differential weight F.
/// mutation_sigma : float
///     Standard deviation of a mutation (times the chromosome's scale).
/// elite_fraction : float
///     Fraction of each island copied unchanged into the next generation.
/// fitness : {"inverse", "linear"}
///     ``1 / error`` (thesis eq. 5.9, ``-i``) or ``worst error − error`` in the generation.
/// target_fitness : float
///     Fitness of an exact solution (``-F``, thesis §5.4: 1e12).
/// stop_at_target : bool
///     Stop at the first exact solution; False: run on to a limit, collecting distinct ones.
/// local_search : bool
///     Hybrid (``-N``): LM moves each individual to its local minimum before ranking.
/// local_iterations : int
///     LM iterations per individual and generation.
/// prior : float
///     Weight of the pull toward the ``init`` model in the local search (relaxed to zero
///     within each polish); 0 disables it. Ignored with ``init="random"``.
/// seed_fraction : float
///     Fraction of the first population started from the ``init`` model.
/// seed_sigma : float
///     Perturbation of the seeded individuals: rad for directions and angles, ×10 mm for
///     points.
/// rot_scale : float
///     ``ℓ``, mm per rad, weighing rotation against position errors.
/// distinct_tolerance : float
///     Two exact solutions whose axes differ by less than this (mm, directions weighed by
///     ``rot_scale``) are one solution.
/// checkpoint : path, optional
///     File the whole state is written to atomically (every ``checkpoint_every``
///     generations, every ``checkpoint_seconds``, and at the end, Ctrl-C included).
/// checkpoint_every : int
///     Generations between checkpoints (0: not by count).
/// checkpoint_seconds : float, optional
///     Seconds between checkpoints; None: not by time.
/// resume : bool
///     Continue the run saved in ``checkpoint`` exactly as if it had not stopped (its options
///     are kept, except the limits and the checkpoint cadence, which come from this call).
/// overwrite : bool
///     Let a fresh run replace an existing ``checkpoint`` file; without it (and without
///     ``resume``) an existing file is an error, so a finished run is never lost by accident.
/// solutions : int
///     How many of the best distinct exact solutions to return as models.
/// lm_seed : bool
///     With an anatomical ``init``, first run :func:`solve`'s whole default strategy from it
///     (with this ``seed``) and put its fit unperturbed into the initial population.
/// cluster : str or True, optional
///     Run each island in a Ray actor (``handsynth.distributed``, needs Ray: ``pip install
///     "handsynth[ray]"``): a Ray address (``"auto"``, ``"HOST:PORT"``, ``"ray://..."``), or
///     ``True`` / ``"local"`` for a local Ray started for the run (an existing ``ray.init``
///     connection is used as it is). The driver (this process) keeps the state, migrates,
///     archives and writes the checkpoints; with the same seed and island count the result
///     is the one-machine run's bit for bit. None (the default): all islands here.
/// progress : callable, optional
///     Called after every generation with a dict (``generation``, ``best_fitness``,
///     ``mean_fitness``, ``best_error``, ``archived``, ``seconds``); returning ``True``
///     stops the run. KeyboardInterrupt raised in it stops the run like Ctrl-C; any other
///     exception stops it and is re-raised.
///
/// Returns
/// -------
/// GaResult
///     KeyboardInterrupt (Ctrl-C) stops the run at the end of the current generation and
///     returns the best so far, with ``interrupted`` set. The GIL is released while the GA
///     runs.
#[pyfunction]
#[pyo3(signature = (
    task, *, init = None, population = None, generations = None, time_limit = None,
    seed = None, threads = None, islands = None, migration_rate = None, variant = None,
    crossover_rate = None, mutation_rate = None, mutation_sigma = None, elite_fraction = None,
    fitness = None, target_fitness = None, stop_at_target = None, local_search = None,
    local_iterations = None, prior = None, seed_fraction = None, seed_sigma = None,
    rot_scale = None, distinct_tolerance = None, checkpoint = None, checkpoint_every = None,
    checkpoint_seconds = default_checkpoint_seconds(), resume = false, overwrite = false,
    solutions = None, lm_seed = true, cluster = None, progress = None
))]
#[allow(clippy::too_many_arguments)]
pub fn solve_ga(
    py: Python<'_>,
    task: &PyTask,
    init: Option<&Bound<'_, PyAny>>,
    population: Option<usize>,
    generations: Option<u64>,
    time_limit: Option<f64>,
    seed: Option<u64>,
    threads: Option<usize>,
    islands: Option<usize>,
    migration_rate: Option<f64>,
    variant: Option<&str>,
    crossover_rate: Option<f64>,
    mutation_rate: Option<f64>,
    mutation_sigma: Option<f64>,
    elite_fraction: Option<f64>,
    fitness: Option<&str>,
    target_fitness: Option<f64>,
    stop_at_target: Option<bool>,
    local_search: Option<bool>,
    local_iterations: Option<usize>,
    prior: Option<f64>,
    seed_fraction: Option<f64>,
    seed_sigma: Option<f64>,
    rot_scale: Option<f64>,
    distinct_tolerance: Option<f64>,
    checkpoint: Option<PathBuf>,
    checkpoint_every: Option<u64>,
    checkpoint_seconds: Option<f64>,
    resume: bool,
    overwrite: bool,
    solutions: Option<usize>,
    lm_seed: bool,
    cluster: Option<&Bound<'_, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> Result<PyGaResult> {
    if let Some(c) = cluster {
        if !c.is_none() && c.is_truthy()? {
            return Err(Error::value(
                "cluster: the islands on a Ray cluster are run by handsynth.solve_ga (the Python \
                 package's handsynth.distributed), not by handsynth._native.solve_ga",
            ));
        }
    }
    let args = GaArgs {
        population,
        generations,
        time_limit,
        seed,
        threads,
        islands,
        migration_rate,
        variant: variant.map(str::to_string),
        crossover_rate,
        mutation_rate,
        mutation_sigma,
        elite_fraction,
        fitness: fitness.map(str::to_string),
        target_fitness,
        stop_at_target,
        local_search,
        local_iterations,
        prior,
        seed_fraction,
        seed_sigma,
        rot_scale,
        distinct_tolerance,
        checkpoint,
        checkpoint_every,
        checkpoint_seconds,
        resume,
        overwrite,
        solutions,
        lm_seed,
    };
    let opts = args.options()?;
    let init = match init {
        None => HybridInit::Random,
        Some(i) => init_from(i)?,
    };
    args.check_checkpoint(&opts)?;

    let task = &task.0;
    let stop = AtomicBool::new(false);
    let mut raised: Option<PyErr> = None;
    let mut interrupted = false;
    let result = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                // Runs on the worker: attaches once per generation for the callback.
                let mut err: Option<PyErr> = None;
                let observer = |s: &GenerationStats| -> bool {
                    if stop.load(Ordering::SeqCst) {
                        return false;
                    }
                    let Some(cb) = &progress else {
                        return true;
                    };
                    Python::attach(|py| {
                        match progress_dict(py, s)
                            .and_then(|d| cb.call1(py, (d,)))
                            .and_then(|r| r.is_truthy(py))
                        {
                            Ok(stop_now) => !stop_now,
                            Err(e) => {
                                err = Some(e);
                                false
                            }
                        }
                    })
                };
                let out = run_ga(task, &init, &opts, &stop, observer);
                (out, err)
            });
            // Runs on the calling (main) thread: Ctrl-C is only seen here.
            while !worker.is_finished() {
                std::thread::sleep(SIGNAL_POLL);
                let sig = Python::attach(|py| py.check_signals());
                if let Err(e) = sig {
                    stop.store(true, Ordering::SeqCst);
                    Python::attach(|py| {
                        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                            interrupted = true;
                        } else {
                            raised = Some(e);
                        }
                    });
                }
            }
            worker.join()
        })
    });
    let (out, cb_err) = match result {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    if let Some(e) = cb_err {
        if Python::attach(|py| e.is_instance_of::<PyKeyboardInterrupt>(py)) {
            interrupted = true;
        } else if raised.is_none() {
            raised = Some(e);
        }
    }
    if let Some(e) = raised {
        return Err(Error::Python(e));
    }
    ga_result(py, out?, interrupted)
}

/// The result object of a run.
fn ga_result(py: Python<'_>, out: RunOut, interrupted: bool) -> Result<PyGaResult> {
    let solutions = out
        .solutions
        .into_iter()
        .map(|(d, found_at, hits)| Py::new(py, PyGaSolution { d, found_at, hits }))
        .collect::<PyResult<Vec<_>>>()?;
    let st = out.state;
    Ok(PyGaResult {
        best: out.best,
        termination: out.termination,
        interrupted,
        generations: st.generation,
        seconds: st.elapsed_secs,
        distinct: st.archive.len(),
        solutions,
        history: st.history,
        options: st.options,
    })
}
