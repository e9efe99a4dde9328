//! Setting up and running one GA from a task and a starting point: the topology, design
//! equations, reference model, prior and seeded individuals of `handsynth solve -S ga`.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use handsynth_kinematics::{nominal_hand, Task, TreeModel};
use handsynth_synth::ga::{
    self, GaOptions, GaState, GaTermination, GenerationStats, MechanismGa, RandomBox,
};
use handsynth_synth::{check_frames, fitted_model, initialise, LmOptions, Prior, Problem, State};
use pyo3::prelude::*;

use super::results::Decoded;
use crate::error::{Error, Result};
use crate::kin::PyTreeModel;

/// Where the search starts.
pub(super) enum Init {
    /// No anatomical knowledge: every individual drawn in a box around the data.
    Random,
    /// Part of the population seeded from this model, the local search pulled toward it.
    Model(TreeModel),
}

pub(super) fn init_from(init: &Bound<'_, PyAny>) -> Result<Init> {
    if let Ok(m) = init.cast::<PyTreeModel>() {
        return Ok(Init::Model(m.get().0.clone()));
    }
    match init.extract::<String>().ok().as_deref() {
        Some("random") => Ok(Init::Random),
        Some("nominal") => Ok(Init::Model(nominal_hand())),
        _ => Err(Error::value(format!(
            "init: expected \"random\", \"nominal\" or a TreeModel, got {}",
            init.repr()
                .map_or_else(|_| "?".to_string(), |r| r.to_string())
        ))),
    }
}

/// Everything a run needs besides the engine options, owned so that it can move to the
/// worker thread.
pub(super) struct Setup {
    pub(super) init: Init,
    pub(super) prior: f64,
    pub(super) seed_fraction: f64,
    pub(super) seed_sigma: f64,
    pub(super) rot_scale: f64,
    pub(super) solutions: usize,
    pub(super) threads: usize,
    pub(super) checkpoint: Option<PathBuf>,
    pub(super) resume: bool,
    pub(super) lm_seed: bool,
}

/// What the worker hands back.
pub(super) struct RunOut {
    pub(super) best: Decoded,
    pub(super) termination: GaTermination,
    pub(super) state: GaState,
    pub(super) solutions: Vec<(Decoded, u64, u64)>,
}

/// The model and angles of an individual.
fn decode(
    ga: &MechanismGa<'_>,
    problem: &Problem,
    reference: &handsynth_synth::Initial,
    ind: &ga::Individual,
) -> Decoded {
    let st: State = ga.decode(&ind.x);
    let model = fitted_model(problem, &st, reference);
    let mut angles = vec![vec![0.0; problem.n_joints()]];
    angles.extend(st.angles.iter().cloned());
    Decoded {
        model,
        state: st,
        angles,
        error: ind.error,
        fitness: ind.inverse_fitness(),
    }
}

/// Sets up and runs the GA (on the calling thread, inside a pool of `s.threads`).
pub(super) fn run_ga(
    task: &Task,
    s: &Setup,
    opts: &GaOptions,
    stop: &AtomicBool,
    mut observer: impl FnMut(&GenerationStats) -> bool + Send,
) -> Result<RunOut> {
    let anatomical = match &s.init {
        Init::Random => None,
        Init::Model(m) => Some(m),
    };
    let names: Vec<&str> = task.branches.iter().map(String::as_str).collect();
    let full = anatomical.cloned().unwrap_or_else(nominal_hand);
    let topology = full.select_branches(&names)?;
    let problem = Problem::new(&topology, task, s.rot_scale)?;
    check_frames(&problem)?;
    // The starting model moved onto the data: the reference of the fitted models, the seeds
    // and the prior.
    let reference = initialise(anatomical.unwrap_or(&topology), task, s.rot_scale)?;
    let prior = (anatomical.is_some() && s.prior > 0.0)
        .then(|| Prior::new(reference.state.axes.clone(), s.prior));
    let mut mech = MechanismGa::new(
        &problem,
        prior.as_ref(),
        LmOptions::default(),
        RandomBox::around(&problem),
    );
    if let Some(init) = anatomical {
        let exact = if s.lm_seed && !s.resume {
            vec![ga::lm_seed(task, init, opts.seed, stop)?.state]
        } else {
            Vec::new()
        };
        mech = mech
            .with_seeds(vec![reference.state.clone()], s.seed_fraction, s.seed_sigma)
            .with_exact_seeds(exact)
            .with_prior_schedule(vec![s.prior, s.prior * 1e-2, 0.0]);
    }
    let resume = match (&s.checkpoint, s.resume) {
        (Some(p), true) => Some(GaState::load(p)?),
        _ => None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(s.threads)
        .build()
        .map_err(|e| Error::value(format!("threads: cannot start the thread pool: {e}")))?;
    let outcome = pool.install(|| {
        ga::run(
            &mech,
            opts,
            resume,
            s.checkpoint.as_deref(),
            stop,
            &mut observer,
        )
    })?;
    let st = outcome.state;
    let best = decode(&mech, &problem, &reference, &st.best);
    let mut sols: Vec<_> = st.archive.solutions.iter().collect();
    sols.sort_by(|a, b| a.individual.error.total_cmp(&b.individual.error));
    let solutions = sols
        .into_iter()
        .take(s.solutions)
        .map(|a| {
            (
                decode(&mech, &problem, &reference, &a.individual),
                a.found_at,
                a.hits,
            )
        })
        .collect();
    Ok(RunOut {
        best,
        termination: outcome.termination,
        state: st,
        solutions,
    })
}
