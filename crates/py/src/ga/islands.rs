//! The hybrid GA with its islands kept apart: `GaIsland` (one island's problem, in a worker
//! process, e.g. a Ray actor of `handsynth.distributed`) and `GaIslands` (the driver: the
//! whole state, migration, archive, checkpoints, the result).
//!
//! Both are set up from the same task, start and options as :func:`solve_ga`
//! (`handsynth_synth::ga::HybridProblem`), and call the engine's own per-island steps
//! (`init_island`, `breed_island`, `start_state`, `end_generation`) in the order its
//! one-machine loop does, so a run driven through them is that run bit for bit. A
//! population crosses between them as a list of ``(genes, error)`` pairs of Python floats
//! (f64, exact).

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use handsynth_synth::ga::{
    breed_island, checkpoint_due, end_generation, init_island, resume, start_state, termination,
    thread_pool, GaProblem, GaState, GaTermination, GenerationStats, HybridInit, HybridOptions,
    HybridProblem, Individual, OnGeneration,
};
use handsynth_synth::State;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::run::{init_from, run_out};
use super::{ga_result, progress_dict, GaArgs, PyGaResult, TERMINATION};
use crate::error::{Error, Result};
use crate::task::PyTask;

/// A population as it crosses processes: ``(genes, error)`` per individual, sorted by error.
type Population = Vec<(Vec<f64>, f64)>;

fn to_py(isl: &[Individual]) -> Population {
    isl.iter().map(|i| (i.x.clone(), i.error)).collect()
}

/// A population from outside, checked against the problem (`population` individuals of
/// `dim` finite genes, non-negative errors) and sorted by error (a no-op for one this
/// module handed out).
fn from_py(what: &str, pop: Population, population: usize, dim: usize) -> Result<Vec<Individual>> {
    if pop.len() != population {
        return Err(Error::value(format!(
            "{what}: {} individual(s), the run's population is {population}",
            pop.len()
        )));
    }
    let mut out = Vec::with_capacity(pop.len());
    for (k, (x, error)) in pop.into_iter().enumerate() {
        if x.len() != dim {
            return Err(Error::value(format!(
                "{what}, individual {k}: {} gene(s), the problem has {dim}",
                x.len()
            )));
        }
        if x.iter().any(|v| !v.is_finite()) || error.is_nan() || error < 0.0 {
            return Err(Error::value(format!(
                "{what}, individual {k}: genes must be finite and the error non-negative"
            )));
        }
        out.push(Individual { x, error });
    }
    out.sort_by(|a, b| a.error.total_cmp(&b.error));
    Ok(out)
}

fn set_up(
    task: &PyTask,
    init: Option<&Bound<'_, PyAny>>,
    options: &GaArgs,
) -> Result<(HybridProblem<'static>, HybridOptions)> {
    let opts = options.options()?;
    let init = match init {
        None => HybridInit::Random,
        Some(i) => init_from(i)?,
    };
    let hp =
        HybridProblem::owned(task.0.clone(), &init, &opts).map_err(handsynth_synth::Error::from)?;
    Ok((hp, opts))
}

/// One island of a hybrid GA run whose islands live apart (a Ray actor each in
/// :func:`handsynth.solve_ga` with ``cluster=``): the problem set up once from ``task``,
/// ``init`` and ``options`` (a dict of every keyword of :func:`solve_ga` but ``task``,
/// ``init`` and ``progress``), then :meth:`init` and :meth:`step`. The GIL is released while
/// it computes, on a pool of ``threads`` threads.
#[pyclass(name = "GaIsland", module = "handsynth._native")]
pub struct PyGaIsland {
    hp: HybridProblem<'static>,
    opts: HybridOptions,
    island: usize,
    pool: rayon::ThreadPool,
}

#[pymethods]
impl PyGaIsland {
    #[new]
    #[pyo3(signature = (task, init, options, island))]
    fn new(
        task: &PyTask,
        init: Option<&Bound<'_, PyAny>>,
        options: GaArgs,
        island: usize,
    ) -> Result<Self> {
        let (hp, opts) = set_up(task, init, &options)?;
        if island >= opts.ga.islands {
            return Err(Error::value(format!(
                "island: {island} is not below the run's {} island(s)",
                opts.ga.islands
            )));
        }
        let pool = thread_pool(opts.threads)?;
        Ok(Self {
            hp,
            opts,
            island,
            pool,
        })
    }

    /// The island's initial population (generation 0), as ``[(genes, error), ...]``
    /// sorted by error. Island 0 first runs the LM seed when the run has one (an anatomical
    /// ``init`` and ``lm_seed``); its failure is raised.
    fn init(&self, py: Python<'_>) -> Result<Population> {
        let (hp, opts, island, pool) = (&self.hp, &self.opts, self.island, &self.pool);
        py.detach(|| -> Result<Population> {
            let exact: Vec<State> = if island == 0 {
                let stop = AtomicBool::new(false);
                hp.exact_seeds(opts, &stop, &mut OnGeneration(|_: &GenerationStats| true))?
            } else {
                Vec::new()
            };
            let mech = hp.mechanism(opts, exact);
            Ok(to_py(
                &pool.install(|| init_island(&mech, &opts.ga, island)),
            ))
        })
    }

    /// The island's population of ``generation`` bred from ``population`` (its population
    /// after the previous generation's migration), sorted by error.
    fn step(&self, py: Python<'_>, generation: u64, population: Population) -> Result<Population> {
        let (hp, opts, island, pool) = (&self.hp, &self.opts, self.island, &self.pool);
        let mech = hp.mechanism(opts, Vec::new());
        let mut isl = from_py("population", population, opts.ga.population, mech.dim())?;
        py.detach(|| {
            pool.install(|| breed_island(&mech, &opts.ga, generation, island, &mut isl));
        });
        Ok(to_py(&isl))
    }
}

/// The driver of a hybrid GA run whose islands live apart (:class:`GaIsland`): the whole
/// state (what a checkpoint holds), set up from the same arguments as the islands. A fresh
/// run starts from the islands' initial populations (:meth:`start`); with ``resume`` in
/// ``options`` the checkpoint is read and checked here (its errors recomputed from the
/// genes) and the islands continue from :meth:`population`. Each generation: :meth:`stop`
/// says whether the run ends, the islands step, :meth:`end_generation` migrates, archives
/// and checkpoints on the run's cadence; :meth:`finish` writes the last checkpoint and
/// gives the :class:`GaResult` of :func:`solve_ga`.
#[pyclass(name = "GaIslands", module = "handsynth._native")]
pub struct PyGaIslands {
    hp: HybridProblem<'static>,
    opts: HybridOptions,
    state: Option<GaState>,
    started: Instant,
    /// Seconds of the run before `started` (a resumed run's).
    base: f64,
    last_checkpoint: Instant,
    finished: bool,
}

impl PyGaIslands {
    fn elapsed(&self) -> f64 {
        self.base + self.started.elapsed().as_secs_f64()
    }

    fn state(&self) -> Result<&GaState> {
        match (&self.state, self.finished) {
            (_, true) => Err(Error::value("the run has finished")),
            (None, _) => Err(Error::value("the run has not started (call start first)")),
            (Some(s), _) => Ok(s),
        }
    }

    fn save(&self, s: &GaState) -> Result<()> {
        if let Some(p) = self.opts.checkpoint.as_deref() {
            s.save(p)?;
        }
        Ok(())
    }

    fn islands_from(&self, islands: Vec<Population>, dim: usize) -> Result<Vec<Vec<Individual>>> {
        let o = &self.opts.ga;
        if islands.len() != o.islands {
            return Err(Error::value(format!(
                "islands: {} population(s), the run has {} island(s)",
                islands.len(),
                o.islands
            )));
        }
        islands
            .into_iter()
            .enumerate()
            .map(|(i, p)| from_py(&format!("island {i}"), p, o.population, dim))
            .collect()
    }
}

#[pymethods]
impl PyGaIslands {
    #[new]
    #[pyo3(signature = (task, init, options))]
    fn new(task: &PyTask, init: Option<&Bound<'_, PyAny>>, options: GaArgs) -> Result<Self> {
        let (hp, opts) = set_up(task, init, &options)?;
        options.check_checkpoint(&opts)?;
        let started = Instant::now();
        let state = match (&opts.checkpoint, opts.resume) {
            (Some(p), true) => {
                let s = GaState::load(p)?;
                let mech = hp.mechanism(&opts, Vec::new());
                Some(resume(&mech, &opts.ga, s, Some(Path::new(p)))?)
            }
            _ => None,
        };
        let base = state
            .as_ref()
            .map_or(0.0, |s| s.elapsed_secs - started.elapsed().as_secs_f64());
        Ok(Self {
            hp,
            opts,
            state,
            started,
            base,
            last_checkpoint: Instant::now(),
            finished: false,
        })
    }

    /// Number of islands.
    #[getter]
    fn islands(&self) -> usize {
        self.opts.ga.islands
    }

    /// The last completed generation; None before :meth:`start` of a fresh run.
    #[getter]
    fn generation(&self) -> Option<u64> {
        self.state.as_ref().map(|s| s.generation)
    }

    /// Starts a fresh run from the islands' initial populations (island ``i`` from
    /// ``GaIsland(..., i).init()``); returns generation 0's progress dict.
    fn start<'py>(
        &mut self,
        py: Python<'py>,
        islands: Vec<Population>,
    ) -> Result<Bound<'py, PyDict>> {
        if self.state.is_some() {
            return Err(Error::value("the run has already started (or was resumed)"));
        }
        let mech = self.hp.mechanism(&self.opts, Vec::new());
        let isl = self.islands_from(islands, mech.dim())?;
        let s = start_state(&mech, &self.opts.ga, isl, self.elapsed());
        let d = progress_dict(py, s.history.last().expect("generation 0"))?;
        self.state = Some(s);
        Ok(d)
    }

    /// Island ``island``'s population now (after the last migration), to step next.
    fn population(&self, island: usize) -> Result<Population> {
        let s = self.state()?;
        s.islands.get(island).map(|i| to_py(i)).ok_or_else(|| {
            Error::value(format!(
                "island: {island} is not below the run's {} island(s)",
                s.islands.len()
            ))
        })
    }

    /// Why the run ends before its next generation (``"target_reached"``,
    /// ``"generation_limit"``, ``"time_limit"``, or ``"interrupted"`` when ``stop``), or
    /// None: it goes on.
    #[pyo3(signature = (stop = false))]
    fn stop(&self, stop: bool) -> Result<Option<&'static str>> {
        Ok(termination(self.state()?, stop).map(|t| TERMINATION.name(t)))
    }

    /// Ends the next generation from every island's population bred by
    /// ``GaIsland.step(generation + 1, population(i))``: migration, the best and the archive,
    /// the statistics, and a checkpoint when the cadence says so. Returns the generation's
    /// progress dict.
    fn end_generation<'py>(
        &mut self,
        py: Python<'py>,
        islands: Vec<Population>,
    ) -> Result<Bound<'py, PyDict>> {
        self.state()?;
        let elapsed = self.elapsed();
        let mech = self.hp.mechanism(&self.opts, Vec::new());
        let isl = self.islands_from(islands, mech.dim())?;
        let mut s = self.state.take().expect("checked");
        s.islands = isl;
        let st = end_generation(&mech, &mut s, elapsed);
        let due = checkpoint_due(&s, self.last_checkpoint.elapsed());
        let saved = if due { self.save(&s) } else { Ok(()) };
        self.state = Some(s);
        saved?;
        if due {
            self.last_checkpoint = Instant::now();
        }
        Ok(progress_dict(py, &st)?)
    }

    /// Ends the run for ``termination`` (a value :meth:`stop` gives): writes the checkpoint
    /// and returns the :class:`GaResult` (``interrupted``: stopped by Ctrl-C).
    #[pyo3(signature = (termination, interrupted = false))]
    fn finish(
        &mut self,
        py: Python<'_>,
        termination: &str,
        interrupted: bool,
    ) -> Result<PyGaResult> {
        let t: GaTermination = TERMINATION.parse(termination)?;
        let s = self.state()?.clone();
        self.save(&s)?;
        self.finished = true;
        let mech = self.hp.mechanism(&self.opts, Vec::new());
        let out = self.hp.outcome(&mech, s, t);
        ga_result(py, run_out(out, self.opts.solutions), interrupted)
    }
}
