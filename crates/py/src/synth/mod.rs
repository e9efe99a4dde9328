//! Synthesis (`solve`) and system dimensions (`dims`) of `handsynth-synth`.

mod dimensions;
mod solution;

use handsynth_synth::{self as hsy, JacobianMode, LinearSolver, SolveOptions, Termination};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::choice::Choices;
use crate::error::{Error, Result};
use crate::kin::PyTreeModel;
use crate::task::PyTask;
use crate::watch::Watch;

pub use dimensions::{dims, tree_dims, PyDims};
pub use solution::{axis_errors_of, PySolution};

/// ``jacobian=``.
const JACOBIAN: Choices<JacobianMode> = Choices {
    arg: "jacobian",
    table: &[
        ("analytic", JacobianMode::Analytic),
        ("fd", JacobianMode::FiniteDifference),
    ],
};

/// ``linear=``.
const LINEAR: Choices<LinearSolver> = Choices {
    arg: "linear",
    table: &[
        ("schur", LinearSolver::Schur),
        ("schur-qr", LinearSolver::SchurQr),
        ("dense", LinearSolver::Dense),
    ],
};

/// The ``termination`` of a run (output only).
pub const TERMINATION: Choices<Termination> = Choices {
    arg: "termination",
    table: &[
        ("small_cost", Termination::SmallCost),
        ("small_reduction", Termination::SmallReduction),
        ("small_step", Termination::SmallStep),
        ("max_iterations", Termination::MaxIterations),
        ("stalled", Termination::Stalled),
        ("stopped", Termination::Stopped),
    ],
};

/// The library's default solve options as a dict (the keyword arguments of :func:`solve`).
#[pyfunction]
pub fn solve_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let o = SolveOptions::default();
    let d = PyDict::new(py);
    d.set_item("tolerance", o.lm.tolerance)?;
    d.set_item("max_iterations", o.lm.max_iterations)?;
    d.set_item("jacobian", JACOBIAN.name(o.lm.jacobian))?;
    d.set_item("linear", LINEAR.name(o.lm.linear))?;
    d.set_item("initial_lambda", o.lm.initial_lambda)?;
    d.set_item("lambda_decrease", o.lm.lambda_decrease)?;
    d.set_item("cost_floor", o.lm.cost_floor)?;
    d.set_item("inner_iterations", o.lm.inner_iterations)?;
    d.set_item("rot_scale", o.rot_scale)?;
    d.set_item("prior_schedule", o.prior_schedule.clone())?;
    d.set_item(
        "stages",
        o.stages
            .iter()
            .map(|s| s.branches.clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("restarts", o.restarts)?;
    d.set_item("restart_scales", o.restart_scales.clone())?;
    d.set_item("restart_sigma", o.restart_sigma)?;
    d.set_item("accept_rms", o.accept_rms)?;
    d.set_item("seed", o.seed)?;
    d.set_item("rank_tolerance", o.rank_tolerance)?;
    d.set_item("range_weight", o.range_weight)?;
    d.set_item("range_slack", o.range_slack)?;
    d.set_item("angle_starts", o.angle_starts)?;
    d.set_item("axis_hops", o.axis_hops)?;
    d.set_item("hop_sizes", o.hop_sizes.clone())?;
    d.set_item("plateau_window", o.lm.plateau_window)?;
    d.set_item("plateau_reduction", o.lm.plateau_reduction)?;
    d.set_item("prior_plateau_window", o.prior_plateau_window)?;
    d.set_item("prior_plateau_reduction", o.prior_plateau_reduction)?;
    d.set_item("per_branch_starts", o.per_branch_starts)?;
    d.set_item("nearest_exact", o.nearest_exact)?;
    d.set_item("square_plain_pull", o.square_plain_pull)?;
    d.set_item("plain_prior", o.prior_shape.is_none())?;
    d.set_item("prior_sigma", o.prior_sigma)?;
    d.set_item("posterior", o.posterior.is_some())?;
    // None: the default variability (see solve's docs).
    d.set_item("variability", None::<Vec<f64>>)?;
    d.set_item("pose_noise", o.pose_noise)?;
    Ok(d)
}

/// The dict passed to the progress callback.
fn progress_dict<'py>(
    py: Python<'py>,
    attempt: usize,
    run: usize,
    it: &hsy::Iteration,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("attempt", attempt)?;
    d.set_item("run", run)?;
    d.set_item("iteration", it.iteration)?;
    d.set_item("cost", it.cost)?;
    d.set_item("lambda", it.lambda)?;
    d.set_item("step_norm", it.step_norm)?;
    d.set_item("accepted", it.accepted)?;
    d.set_item("seconds", it.seconds)?;
    Ok(d)
}

/// Fits the joint axes of ``model`` (its topology; its axes as the starting point) to the
/// nail poses of ``task`` by Levenberg-Marquardt (thesis chapters 4-5): initialisation by
/// inverse kinematics, a prior toward the initial axes relaxed step by step, then basin
/// hopping (every frame's angles re-solved from random starts, then random perturbations of
/// the axes) while the fit is not exact, and optional restarts from perturbed angles.
///
/// Parameters
/// ----------
/// task : Task
///     The measured poses; frame 1 (index 0) is the reference and must observe every branch.
/// model : TreeModel
///     The initial model (e.g. :func:`nominal_hand`); only the task's branches are used.
/// tolerance : float
///     Stop a run when the relative cost reduction or step is below this, in (0, 1).
/// max_iterations : int
///     Iteration limit of each LM run.
/// jacobian : {"analytic", "fd"}
///     Exact derivatives or forward differences (MINPACK ``lmdif``).
/// linear : {"schur", "dense"}
///     Eliminate the per-frame angles (Schur complement) or solve the whole system.
/// initial_lambda : float
///     Initial LM damping, relative to the diagonal.
/// lambda_decrease : float
///     Smallest factor by which an accepted step lowers the damping (Nielsen's rule
///     ``λ ← λ · max(lambda_decrease, 1 − (2ρ − 1)³)``), in (0, 1); default 1/3. Measured
///     (BENCHMARKS.md): 0.1 with ``prior_schedule=[1, 0.01, 1e-4, 0]`` is faster at 50
///     frames (total time 1.55x lower over 20 subjects, all recovered) but recovers fewer
///     subjects near the minimal number of frames.
/// cost_floor : float
///     Stop when the cost ``½ Σ r²`` falls below this.
/// inner_iterations : int
///     After every LM step, re-optimise each frame's angles with the axes held, by up to
///     this many damped Gauss-Newton iterations per frame (a nonlinear variable projection,
///     as Ceres's inner iterations); 0: off.
/// rot_scale : float
///     ``ℓ``, mm per rad, weighing rotation against position errors.
/// prior_schedule : sequence of float
///     Prior weights toward the initial axes, one LM run each (the last should be 0).
/// stages : sequence of sequence of str, optional
///     Branch groups solved one after another before the joint solve (thesis §5.2.1).
/// restarts : int
///     Extra attempts from perturbed angles when the RMS error exceeds ``accept_rms``.
/// restart_scales : sequence of float
///     When no attempt fits exactly (RMS above ``accept_rms``): the whole strategy again
///     from the initial model scaled about its base origin by each factor in turn; the
///     lowest cost wins. Empty: none.
/// restart_sigma : float
///     Standard deviation (rad) of the restart perturbation.
/// accept_rms : float
///     RMS nail position error (mm) under which no restart is made.
/// seed : int
///     Seed of the restart perturbations.
/// rank_tolerance : float
///     Relative eigenvalue under which an axis parameter counts as undetermined.
/// range_weight : float
///     Weight (mm² per rad²) of the joint-range penalty on the absolute angles (the
///     frame-1 angles are unknowns): among the exact solutions it picks those that move
///     within the initial model's joint ranges; 0: off. Finite and non-negative.
/// range_slack : float
///     Slack (rad) added on both sides of every joint range before the penalty applies.
///     Finite and non-negative.
/// angle_starts : int
///     Basin hopping over the angles when the final fit is not exact: random starting
///     points per frame (uniform in the joint ranges) for re-solving every frame's angles
///     with the axes held, then another run; 0: off.
/// axis_hops : int
///     Basin hopping over the axes: random perturbations of every axis tried after the
///     angle hops, each kept when it lowers the cost; 0: off.
/// hop_sizes : sequence of float
///     Sizes of the axis perturbations, used in turn, as multiples of 20 rad per mm of the
///     current RMS nail error (clamped to [1e-4, 0.05] rad; positions: 30 mm per rad).
/// plateau_window : int
///     Plateau stop: a run ends when its cost fell by less than ``plateau_reduction``
///     (relative) over its last ``plateau_window`` iterations (runs that finish a
///     near-exact fit never use it); 0: off.
/// plateau_reduction : float
///     See ``plateau_window``; in [0, 1).
/// prior_plateau_window : int
///     The same for the runs with the prior on (they only steer toward the anatomical
///     basin); 0: off.
/// prior_plateau_reduction : float
///     See ``prior_plateau_window``; in [0, 1).
/// per_branch_starts : bool
///     Angle re-solves start each branch's own joints from every random point with the
///     shared (wrist) joints held and keep each branch's best start, then polish the whole
///     frame; False: every joint of a frame from the same random point.
/// nearest_exact : bool
///     At the minimal number of frames (square design equations), run every attempt even
///     after an exact fit and return the exact fit nearest the initial model
///     (``Solution.exact_fits`` counts the distinct ones); False: the first exact fit.
/// square_plain_pull : bool
///     There (and with the shaped pull, the default), run every attempt a second time with
///     the plain pull and choose among all their exact fits (each pull finds subjects the
///     other misses; about twice the time). Default True.
/// plain_prior : bool
///     The prior runs pull every axis toward its initial line alike, instead of by the
///     Gaussian prior of ``variability`` (how a subject's hand differs from ``model``); at
///     the minimal number of frames the exact fit nearest in plain axis distance is then
///     returned. Default False.
/// prior_sigma : float
///     The pose noise (mm) the variability prior stands for at weight 1 of
///     ``prior_schedule`` (at weight w: prior_sigma·√w); unused with ``plain_prior``.
///     Default 1.
/// posterior : bool
///     After the fit, also the maximum a posteriori fit under a Gaussian prior of how hands
///     vary around ``model`` (:attr:`Solution.posterior`): for noisy data, where the data
///     alone leave the weakest axes far outside the linear regime.
/// variability : sequence of float
///     How hands vary around ``model``: the shape of the prior runs' pull and the prior of
///     ``posterior=True``, as standard deviations: relative link length, axis tilt (rad per
///     component), axis offset (mm per component), optionally followed by the frame-1
///     joint angles (rad), base rotation (rad) and base translation (mm) that the
///     initialisation estimates. Default: the generic subjects (lengths ±15 %, tilts up to
///     5°, offsets up to 2 mm: 0.0866, 0.0356, 0.816) and 0.2, 0.1, 10.
/// pose_noise : float
///     Pose noise of the data, mm per translation component (rotation: this / rot_scale),
///     for the predicted standard deviations and the posterior; default: estimated from the
///     residual (impossible at the minimal number of frames).
/// progress : callable, optional
///     Called after every LM iteration with a dict (``attempt``, ``run``, ``iteration``,
///     ``cost``, ``lambda``, ``step_norm``, ``accepted``, ``seconds``); returning ``True``
///     stops the solve. An exception it raises stops the solve and is re-raised.
///
/// Returns
/// -------
/// Solution
///     KeyboardInterrupt (Ctrl-C) during the solve stops it and returns the best result so
///     far, with ``stopped`` and ``interrupted`` set. The GIL is released while solving.
#[pyfunction]
#[pyo3(signature = (
    task, model, *, tolerance = None, max_iterations = None, jacobian = None, linear = None,
    initial_lambda = None, lambda_decrease = None, cost_floor = None, inner_iterations = None,
    rot_scale = None,
    prior_schedule = None, stages = None, restarts = None, restart_scales = None,
    restart_sigma = None,
    accept_rms = None, seed = None, rank_tolerance = None, range_weight = None,
    range_slack = None, angle_starts = None, axis_hops = None, hop_sizes = None,
    plateau_window = None, plateau_reduction = None, prior_plateau_window = None,
    prior_plateau_reduction = None, per_branch_starts = None, nearest_exact = None,
    square_plain_pull = None, plain_prior = None, prior_sigma = None, posterior = None, variability = None,
    pose_noise = None, progress = None
))]
#[allow(clippy::too_many_arguments)]
pub fn solve(
    py: Python<'_>,
    task: &PyTask,
    model: &PyTreeModel,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
    jacobian: Option<&str>,
    linear: Option<&str>,
    initial_lambda: Option<f64>,
    lambda_decrease: Option<f64>,
    cost_floor: Option<f64>,
    inner_iterations: Option<usize>,
    rot_scale: Option<f64>,
    prior_schedule: Option<Vec<f64>>,
    stages: Option<Vec<Vec<String>>>,
    restarts: Option<usize>,
    restart_scales: Option<Vec<f64>>,
    restart_sigma: Option<f64>,
    accept_rms: Option<f64>,
    seed: Option<u64>,
    rank_tolerance: Option<f64>,
    range_weight: Option<f64>,
    range_slack: Option<f64>,
    angle_starts: Option<usize>,
    axis_hops: Option<usize>,
    hop_sizes: Option<Vec<f64>>,
    plateau_window: Option<usize>,
    plateau_reduction: Option<f64>,
    prior_plateau_window: Option<usize>,
    prior_plateau_reduction: Option<f64>,
    per_branch_starts: Option<bool>,
    nearest_exact: Option<bool>,
    square_plain_pull: Option<bool>,
    plain_prior: Option<bool>,
    prior_sigma: Option<f64>,
    posterior: Option<bool>,
    variability: Option<Vec<f64>>,
    pose_noise: Option<f64>,
    progress: Option<Py<PyAny>>,
) -> Result<PySolution> {
    let mut o = SolveOptions::default();
    if let Some(v) = tolerance {
        o.lm.tolerance = v;
    }
    if let Some(v) = max_iterations {
        o.lm.max_iterations = v;
    }
    if let Some(v) = jacobian {
        o.lm.jacobian = JACOBIAN.parse(v)?;
    }
    if let Some(v) = linear {
        o.lm.linear = LINEAR.parse(v)?;
    }
    if let Some(v) = initial_lambda {
        o.lm.initial_lambda = v;
    }
    if let Some(v) = lambda_decrease {
        o.lm.lambda_decrease = v;
    }
    if let Some(v) = cost_floor {
        o.lm.cost_floor = v;
    }
    if let Some(v) = inner_iterations {
        o.lm.inner_iterations = v;
    }
    if let Some(v) = rot_scale {
        o.rot_scale = v;
    }
    if let Some(v) = prior_schedule {
        o.prior_schedule = v;
    }
    if let Some(v) = stages {
        o.stages = v
            .into_iter()
            .map(|branches| hsy::Stage { branches })
            .collect();
    }
    if let Some(v) = restarts {
        o.restarts = v;
    }
    if let Some(v) = restart_scales {
        o.restart_scales = v;
    }
    if let Some(v) = restart_sigma {
        o.restart_sigma = v;
    }
    if let Some(v) = accept_rms {
        o.accept_rms = v;
    }
    if let Some(v) = seed {
        o.seed = v;
    }
    if let Some(v) = rank_tolerance {
        o.rank_tolerance = v;
    }
    if let Some(v) = range_weight {
        o.range_weight = v;
    }
    if let Some(v) = range_slack {
        o.range_slack = v;
    }
    if let Some(v) = angle_starts {
        o.angle_starts = v;
    }
    if let Some(v) = axis_hops {
        o.axis_hops = v;
    }
    if let Some(v) = hop_sizes {
        o.hop_sizes = v;
    }
    if let Some(v) = plateau_window {
        o.lm.plateau_window = v;
    }
    if let Some(v) = plateau_reduction {
        o.lm.plateau_reduction = v;
    }
    if let Some(v) = prior_plateau_window {
        o.prior_plateau_window = v;
    }
    if let Some(v) = prior_plateau_reduction {
        o.prior_plateau_reduction = v;
    }
    if let Some(v) = per_branch_starts {
        o.per_branch_starts = v;
    }
    if let Some(v) = nearest_exact {
        o.nearest_exact = v;
    }
    if let Some(v) = square_plain_pull {
        o.square_plain_pull = v;
    }
    if let Some(v) = pose_noise {
        o.pose_noise = Some(v);
    }
    let plain = plain_prior.unwrap_or(false);
    let posterior = posterior.unwrap_or(false);
    if plain && variability.is_some() && !posterior {
        return Err(Error::Value(
            "variability shapes the prior runs (off with plain_prior=True) and posterior=True's prior: pass posterior=True too, or leave out plain_prior".into(),
        ));
    }
    let var = match variability {
        None => hsy::prior::Variability::default(),
        Some(v) => hsy::prior::Variability::from_values(&v)?,
    };
    o.prior_shape = (!plain).then_some(var);
    if let Some(v) = prior_sigma {
        o.prior_sigma = v;
    }
    if posterior {
        o.posterior = Some(var);
    }
    o.validate()?;
    let task = &task.0;
    let init = &model.0;
    let mut w = Watch::default();
    let result = py.detach(|| {
        // (the progress type is not exported by handsynth-synth; its fields are used directly)
        hsy::solve(task, init, &o, &mut |p| {
            Python::attach(|py| {
                w.poll(py, progress.as_ref(), |py| {
                    progress_dict(py, p.attempt, p.run, p.iteration)
                })
            })
        })
    });
    if let Some(e) = w.raised {
        return Err(Error::Python(e));
    }
    Ok(PySolution {
        sol: result?,
        interrupted: w.interrupted,
    })
}
