//! The hybrid GA of `handsynth solve -S ga` and Python's `solve_ga` as one function: the
//! topology and design equations of a task, the frame check, the starting model moved onto
//! the data (the reference of the fitted models, the seeds and the prior), Synthesis I's LM
//! fit as an exact seed, and the prior relaxed to zero within each polish.
//!
//! [`solve_hybrid`] does it all in one call. Front-ends that check their output place between
//! the set-up and the search (the command line's OUT and checkpoint) use its two halves,
//! [`HybridProblem::new`] and [`HybridProblem::run`].

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use handsynth_kinematics::{nominal_hand, Task, TreeModel};

use super::{lm_seed, run, GaOptions, GaState, GaTermination, GenerationStats, Individual};
use super::{MechanismGa, RandomBox};
use crate::{
    check_frames, fitted_model, initialise, Error, Initial, LmOptions, Prior, Problem, Solution,
    State,
};

/// Where the search starts.
#[derive(Debug, Clone)]
pub enum HybridInit {
    /// No anatomical knowledge: every individual drawn in a box around the data (the exact
    /// solutions found need not look like a hand, thesis Fig. 5.2).
    Random,
    /// Part of the population seeded from this model moved onto the data, the local search
    /// pulled toward it by the prior.
    Model(TreeModel),
}

impl HybridInit {
    /// The anatomical starting model, if any.
    pub fn model(&self) -> Option<&TreeModel> {
        match self {
            Self::Random => None,
            Self::Model(m) => Some(m),
        }
    }
}

/// Everything a hybrid run needs besides the task and the start. The defaults are those of
/// `handsynth solve -S ga` and Python's `solve_ga`: a small hybrid population (20 per
/// island, 60 LM iterations per individual), a checkpoint every 5 generations and every
/// minute, the rest as [`GaOptions::default`].
#[derive(Debug, Clone)]
pub struct HybridOptions {
    /// The engine's options.
    pub ga: GaOptions,
    /// Weight of the pull toward the starting model in the local search (relaxed to zero
    /// within each polish: `prior`, `prior / 100`, 0); 0 disables it. Unused with
    /// [`HybridInit::Random`].
    pub prior: f64,
    /// Fraction of the first population started from the starting model.
    pub seed_fraction: f64,
    /// Perturbation of the seeded individuals: rad for directions and angles, ×10 mm for
    /// points.
    pub seed_sigma: f64,
    /// `ℓ`, mm per rad, weighing rotation against position errors.
    pub rot_scale: f64,
    /// How many of the best distinct exact solutions the front-ends write or return as
    /// models ([`HybridOutcome::solutions`] holds them all).
    pub solutions: usize,
    /// With an anatomical start, first run Synthesis I's whole default strategy from it
    /// (with the GA's seed) and put its fit unperturbed into the initial population.
    pub lm_seed: bool,
    /// File the whole state is written to atomically.
    pub checkpoint: Option<PathBuf>,
    /// Continue the run saved in `checkpoint`.
    pub resume: bool,
    /// Threads evaluating individuals; 0: all cores. The result does not depend on it.
    pub threads: usize,
}

impl Default for HybridOptions {
    fn default() -> Self {
        Self {
            ga: GaOptions {
                population: 20,
                local_search: true,
                local_iterations: 60,
                checkpoint_every_generations: 5,
                checkpoint_every: Some(Duration::from_secs(60)),
                ..GaOptions::default()
            },
            prior: 1.0,
            seed_fraction: 0.5,
            seed_sigma: 0.02,
            rot_scale: 50.0,
            solutions: 5,
            lm_seed: true,
            checkpoint: None,
            resume: false,
            threads: 0,
        }
    }
}

impl HybridOptions {
    /// Refuses options that cannot run: the engine's ([`GaOptions::validate`]) and the
    /// set-up's. NaN fails every range check.
    pub fn validate(&self) -> Result<(), Error> {
        self.ga.validate()?;
        let bad = |what: String| Err(Error::InvalidOptions(what));
        for (v, what) in [(self.prior, "prior"), (self.seed_sigma, "seed_sigma")] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!(
                    "{what}: expected a finite non-negative number, got {v}"
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.seed_fraction) {
            return bad(format!(
                "seed_fraction: expected a number in [0, 1], got {}",
                self.seed_fraction
            ));
        }
        if !(self.rot_scale.is_finite() && self.rot_scale > 0.0) {
            return bad(format!(
                "rot_scale: expected a positive number of mm per rad, got {}",
                self.rot_scale
            ));
        }
        if self.resume && self.checkpoint.is_none() {
            return bad("resume: needs a checkpoint (the file to resume from)".into());
        }
        Ok(())
    }
}

/// The step of [`HybridProblem::new`] that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetupStage {
    /// The model lacks a branch of the task.
    Topology,
    /// The design equations could not be set up (the task does not fit the model).
    Equations,
    /// Too few frames for the design equations.
    Frames,
    /// The starting model could not be placed on the data.
    Reference,
}

/// A failed set-up: which step, and why.
#[derive(Debug, thiserror::Error)]
#[error("{source}")]
pub struct SetupError {
    /// The step that failed.
    pub stage: SetupStage,
    /// Why.
    pub source: Error,
}

impl From<SetupError> for Error {
    fn from(e: SetupError) -> Self {
        e.source
    }
}

/// Hears what a hybrid run does: the LM seed's start and end, and every generation.
pub trait HybridObserver {
    /// The LM seed starts.
    fn lm_seed_started(&mut self) {}
    /// The LM seed was fitted.
    fn lm_seed_done(&mut self, fit: &Solution) {
        let _ = fit;
    }
    /// The LM seed failed: `true` goes on without it, `false` (the default) ends the run
    /// with the error.
    fn lm_seed_failed(&mut self, error: &Error) -> bool {
        let _ = error;
        false
    }
    /// After every generation; `false` stops the run.
    fn generation(&mut self, stats: &GenerationStats) -> bool;
}

/// A [`HybridObserver`] that only hears the generations (an LM seed failure ends the run).
pub struct OnGeneration<F>(pub F);

impl<F: FnMut(&GenerationStats) -> bool> HybridObserver for OnGeneration<F> {
    fn generation(&mut self, stats: &GenerationStats) -> bool {
        (self.0)(stats)
    }
}

/// An individual decoded: the model and the angles it moves through.
#[derive(Debug, Clone)]
pub struct HybridSolution {
    /// The mechanism in the data's frame at frame 1's configuration.
    pub model: TreeModel,
    /// The unknowns (axes with their anchor points), for axis errors.
    pub state: State,
    /// Joint angles of every frame relative to frame 1 (row 0 zeros).
    pub angles: Vec<Vec<f64>>,
    /// Design-equation error.
    pub error: f64,
    /// Inverse fitness.
    pub fitness: f64,
}

/// A distinct exact solution of the archive.
#[derive(Debug, Clone)]
pub struct ArchivedHybridSolution {
    /// The solution.
    pub solution: HybridSolution,
    /// Generation it was first found at.
    pub found_at: u64,
    /// How often it was found again.
    pub hits: u64,
}

/// What a hybrid run gives back.
#[derive(Debug, Clone)]
pub struct HybridOutcome {
    /// The best individual.
    pub best: HybridSolution,
    /// Every distinct exact solution of the archive, lowest error first.
    pub solutions: Vec<ArchivedHybridSolution>,
    /// Why it stopped.
    pub termination: GaTermination,
    /// The final state (history, options, archive).
    pub state: GaState,
}

/// A task set up for the hybrid GA: its design equations, the starting model moved onto the
/// data and the prior toward it.
pub struct HybridProblem<'t> {
    task: Cow<'t, Task>,
    anatomical: Option<TreeModel>,
    problem: Problem,
    reference: Initial,
    prior: Option<Prior>,
}

impl<'t> HybridProblem<'t> {
    /// Sets up the design equations of `task`'s branches on the starting model's topology
    /// (the nominal hand's with [`HybridInit::Random`]), checks that there are enough
    /// frames, and moves the starting model onto the data.
    pub fn new(
        task: &'t Task,
        init: &HybridInit,
        opts: &HybridOptions,
    ) -> Result<Self, SetupError> {
        Self::set_up(Cow::Borrowed(task), init, opts)
    }

    /// As [`HybridProblem::new`], owning the task (for a front-end that keeps the set-up
    /// problem between calls, e.g. one island of a distributed run).
    pub fn owned(
        task: Task,
        init: &HybridInit,
        opts: &HybridOptions,
    ) -> Result<HybridProblem<'static>, SetupError> {
        HybridProblem::set_up(Cow::Owned(task), init, opts)
    }

    fn set_up(
        task: Cow<'t, Task>,
        init: &HybridInit,
        opts: &HybridOptions,
    ) -> Result<Self, SetupError> {
        let at = |stage: SetupStage| move |source: Error| SetupError { stage, source };
        let anatomical = init.model().cloned();
        let names: Vec<&str> = task.branches.iter().map(String::as_str).collect();
        let topology = anatomical
            .clone()
            .unwrap_or_else(nominal_hand)
            .select_branches(&names)
            .map_err(|e| at(SetupStage::Topology)(e.into()))?;
        let problem =
            Problem::new(&topology, &task, opts.rot_scale).map_err(at(SetupStage::Equations))?;
        check_frames(&problem).map_err(at(SetupStage::Frames))?;
        let reference = initialise(
            anatomical.as_ref().unwrap_or(&topology),
            &task,
            opts.rot_scale,
        )
        .map_err(at(SetupStage::Reference))?;
        let prior = (anatomical.is_some() && opts.prior > 0.0)
            .then(|| Prior::new(reference.state.axes.clone(), opts.prior));
        Ok(Self {
            task,
            anatomical,
            problem,
            reference,
            prior,
        })
    }

    /// The design equations.
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The starting model moved onto the data (the nominal hand's with a random start).
    pub fn reference(&self) -> &Initial {
        &self.reference
    }

    /// Runs the search: the LM seed (with an anatomical start and `opts.lm_seed`, not on
    /// resume), then the GA from `resume` or a fresh population, inside a pool of
    /// `opts.threads`. `stop` ends it at the end of the current generation.
    pub fn run(
        &self,
        opts: &HybridOptions,
        resume: Option<GaState>,
        stop: &AtomicBool,
        observer: &mut (dyn HybridObserver + Send),
    ) -> Result<HybridOutcome, Error> {
        let exact = match resume {
            None => self.exact_seeds(opts, stop, observer)?,
            Some(_) => Vec::new(),
        };
        let mech = self.mechanism(opts, exact);
        let outcome = thread_pool(opts.threads)?.install(|| {
            run(
                &mech,
                &opts.ga,
                resume,
                opts.checkpoint.as_deref(),
                stop,
                &mut |s| observer.generation(s),
            )
        })?;
        Ok(self.outcome(&mech, outcome.state, outcome.termination))
    }

    /// The exact seeds of the initial population: with an anatomical start and
    /// `opts.lm_seed`, Synthesis I's fit from it (with the GA's seed; [`lm_seed`]), else
    /// none. A failed fit ends the run with its error unless the observer says to go on.
    pub fn exact_seeds(
        &self,
        opts: &HybridOptions,
        stop: &AtomicBool,
        observer: &mut dyn HybridObserver,
    ) -> Result<Vec<State>, Error> {
        let mut exact = Vec::new();
        if let (Some(init), true) = (self.anatomical.as_ref(), opts.lm_seed) {
            observer.lm_seed_started();
            match lm_seed(&self.task, init, opts.ga.seed, stop) {
                Ok(sol) => {
                    observer.lm_seed_done(&sol);
                    exact.push(sol.state);
                }
                Err(e) => {
                    if !observer.lm_seed_failed(&e) {
                        return Err(e);
                    }
                }
            }
        }
        Ok(exact)
    }

    /// The GA problem of a run: the design equations, the prior, the random box, and with an
    /// anatomical start its seeds (`exact` from [`HybridProblem::exact_seeds`]; they only
    /// enter island 0's initial population, so the other islands and the driver of a
    /// distributed run may pass none) and the relaxed prior.
    pub fn mechanism(&self, opts: &HybridOptions, exact: Vec<State>) -> MechanismGa<'_> {
        let mut mech = MechanismGa::new(
            &self.problem,
            self.prior.as_ref(),
            LmOptions::default(),
            RandomBox::around(&self.problem),
        );
        if self.anatomical.is_some() {
            mech = mech
                .with_seeds(
                    vec![self.reference.state.clone()],
                    opts.seed_fraction,
                    opts.seed_sigma,
                )
                .with_exact_seeds(exact)
                .with_prior_schedule(vec![opts.prior, opts.prior * 1e-2, 0.0]);
        }
        mech
    }

    /// The outcome of a run that ended in `state` for `termination`: the best and every
    /// archived solution decoded, lowest error first.
    pub fn outcome(
        &self,
        mech: &MechanismGa<'_>,
        state: GaState,
        termination: GaTermination,
    ) -> HybridOutcome {
        let best = self.decode(mech, &state.best);
        let mut sols: Vec<_> = state.archive.solutions.iter().collect();
        sols.sort_by(|a, b| a.individual.error.total_cmp(&b.individual.error));
        let solutions = sols
            .into_iter()
            .map(|a| ArchivedHybridSolution {
                solution: self.decode(mech, &a.individual),
                found_at: a.found_at,
                hits: a.hits,
            })
            .collect();
        HybridOutcome {
            best,
            solutions,
            termination,
            state,
        }
    }

    /// The model and angles of an individual.
    fn decode(&self, mech: &MechanismGa<'_>, ind: &Individual) -> HybridSolution {
        let state = mech.decode(&ind.x);
        let model = fitted_model(&self.problem, &state, &self.reference);
        let mut angles = vec![vec![0.0; self.problem.n_joints()]];
        angles.extend(state.angles.iter().cloned());
        HybridSolution {
            model,
            state,
            angles,
            error: ind.error,
            fitness: ind.inverse_fitness(),
        }
    }
}

/// A rayon pool of `threads` threads (0: all cores), the one [`HybridProblem::run`] evaluates
/// in.
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::InvalidOptions(format!("threads: cannot start the thread pool: {e}")))
}

/// Sets up and runs the hybrid GA on `task` from `init` ([`HybridProblem::new`], then
/// [`HybridProblem::run`], resuming from `opts.checkpoint` when `opts.resume`). The options
/// are checked first ([`HybridOptions::validate`]).
pub fn solve_hybrid(
    task: &Task,
    init: &HybridInit,
    opts: &HybridOptions,
    stop: &AtomicBool,
    observer: &mut (dyn HybridObserver + Send),
) -> Result<HybridOutcome, Error> {
    opts.validate()?;
    let hp = HybridProblem::new(task, init, opts)?;
    let resume = match (&opts.checkpoint, opts.resume) {
        (Some(p), true) => Some(GaState::load(p)?),
        _ => None,
    };
    hp.run(opts, resume, stop, observer)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ga::tests_support::rng;
    use crate::ga::{breed_island, end_generation, init_island, start_state, termination};
    use crate::test_support::random_task;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert!(HybridOptions::default().validate().is_ok());
        let bad = |o: HybridOptions, what: &str| {
            let e = o.validate().expect_err(what).to_string();
            assert!(e.contains(what), "{e}");
        };
        let d = HybridOptions::default;
        bad(HybridOptions { prior: -1.0, ..d() }, "prior");
        bad(
            HybridOptions {
                seed_sigma: f64::NAN,
                ..d()
            },
            "seed_sigma",
        );
        bad(
            HybridOptions {
                seed_fraction: 1.5,
                ..d()
            },
            "seed_fraction",
        );
        bad(
            HybridOptions {
                rot_scale: 0.0,
                ..d()
            },
            "rot_scale",
        );
        bad(
            HybridOptions {
                resume: true,
                ..d()
            },
            "resume",
        );
        let mut o = d();
        o.ga.population = 0;
        assert!(o.validate().is_err());
    }

    #[test]
    fn too_few_frames_is_named_as_such() {
        let hand = nominal_hand();
        let (_, task) = random_task(&hand, 2, &mut rng(1));
        let e = HybridProblem::new(&task, &HybridInit::Random, &HybridOptions::default())
            .err()
            .map(|e| e.stage);
        assert_eq!(e, Some(SetupStage::Frames));
    }

    #[test]
    fn a_run_does_not_depend_on_the_threads() {
        let hand = nominal_hand()
            .select_branches(&["index", "middle"])
            .expect("index, middle");
        let (_, task) = random_task(&hand, 46, &mut rng(2));
        let run = |threads| {
            let mut opts = HybridOptions {
                threads,
                ..HybridOptions::default()
            };
            opts.ga.population = 6;
            opts.ga.generations = 2;
            opts.ga.checkpoint_every = None;
            let stop = AtomicBool::new(false);
            let mut seen = 0;
            let out = solve_hybrid(
                &task,
                &HybridInit::Random,
                &opts,
                &stop,
                &mut OnGeneration(|_: &GenerationStats| {
                    seen += 1;
                    true
                }),
            )
            .expect("runs");
            (out, seen)
        };
        let ((a, na), (b, nb)) = (run(1), run(2));
        assert_eq!(na, nb);
        assert_eq!(a.best.error.to_bits(), b.best.error.to_bits());
        assert_eq!(a.best.angles.len(), task.n_frames());
        assert_eq!(a.solutions.len(), b.solutions.len());
    }

    /// A distributed front-end's path: each island's problem set up apart (only island 0
    /// with the exact seeds), the islands initialised and bred by the per-island steps, the
    /// generation ended by a driver's problem without seeds: the one-machine run bit for bit.
    #[test]
    fn islands_set_up_apart_reproduce_the_run() {
        let hand = nominal_hand()
            .select_branches(&["index", "middle"])
            .expect("index, middle");
        let (_, task) = random_task(&hand, 46, &mut rng(3));
        let mut opts = HybridOptions {
            threads: 1,
            lm_seed: false,
            ..HybridOptions::default()
        };
        opts.ga.population = 5;
        opts.ga.generations = 3;
        opts.ga.islands = 3;
        opts.ga.migration_rate = 0.2;
        opts.ga.stop_at_target = false;
        opts.ga.checkpoint_every = None;
        let init = HybridInit::Model(nominal_hand());
        let stop = AtomicBool::new(false);
        let hp = HybridProblem::owned(task.clone(), &init, &opts).expect("set up");
        // An exact seed as the LM seed would give one (its fit is too slow for a unit test):
        // the reference, which only island 0's initial population holds.
        let exact = vec![hp.reference().state.clone()];
        let whole = thread_pool(1)
            .expect("pool")
            .install(|| {
                run(
                    &hp.mechanism(&opts, exact.clone()),
                    &opts.ga,
                    None,
                    None,
                    &stop,
                    &mut |_| true,
                )
            })
            .expect("runs")
            .state;
        let o = &opts.ga;
        let islands: Vec<_> = (0..o.islands)
            .map(|i| {
                let worker = HybridProblem::new(&task, &init, &opts).expect("set up");
                let seeds = if i == 0 { exact.clone() } else { Vec::new() };
                let mech = worker.mechanism(&opts, seeds);
                init_island(&mech, o, i)
            })
            .collect();
        let unseeded = init_island(&hp.mechanism(&opts, Vec::new()), o, 0);
        assert_ne!(islands[0], unseeded, "the exact seed enters island 0");
        let driver = hp.mechanism(&opts, Vec::new());
        let mut s = start_state(&driver, o, islands, 0.0);
        while termination(&s, false).is_none() {
            let g = s.generation + 1;
            for i in 0..o.islands {
                let worker = HybridProblem::new(&task, &init, &opts).expect("set up");
                let mech = worker.mechanism(&opts, Vec::new());
                breed_island(&mech, o, g, i, &mut s.islands[i]);
            }
            end_generation(&driver, &mut s, 0.0);
        }
        assert_eq!(s.islands, whole.islands);
        assert_eq!(s.best.error.to_bits(), whole.best.error.to_bits());
        assert_eq!(s.best, whole.best);
        assert_eq!(s.archive, whole.archive);
        assert_eq!(s.history.len(), whole.history.len());
    }
}
