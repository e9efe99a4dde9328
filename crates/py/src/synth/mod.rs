//! Synthesis (`solve`) and system dimensions (`dims`) of `handsynth-synth`.

mod dimensions;
mod solution;

use handsynth_synth::{self as hsy, SolveOptions, Termination};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Value};

use crate::choice::Choices;
use crate::error::{Error, Result};
use crate::kin::PyTreeModel;
use crate::task::PyTask;
use crate::watch::Watch;

pub use dimensions::{dims, tree_dims, PyDims};
pub use solution::{axis_errors_of, PySolution};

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
pub fn solve_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    from_json(py, &Value::Object(SolveOptions::default_keys()))
}

/// A JSON value as a Python object (numbers as int or float, arrays as lists).
pub(crate) fn from_json<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| from_json(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, from_json(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// The keyword value `x` of option `name` as JSON (None, bool, int, float, str, lists and
/// tuples of these).
fn to_json(name: &str, x: &Bound<'_, PyAny>) -> Result<Value> {
    if x.is_none() {
        return Ok(Value::Null);
    }
    if x.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(x.extract::<bool>()?));
    }
    if x.is_instance_of::<PyInt>() {
        return Ok(match x.extract::<i64>() {
            Ok(i) => i.into(),
            Err(_) => x.extract::<u64>()?.into(),
        });
    }
    if x.is_instance_of::<PyString>() {
        return Ok(Value::String(x.extract::<String>()?));
    }
    if x.is_instance_of::<PyList>() || x.is_instance_of::<PyTuple>() {
        return x
            .try_iter()?
            .map(|e| to_json(name, &e?))
            .collect::<Result<Vec<_>>>()
            .map(Value::Array);
    }
    match x.extract::<f64>() {
        Ok(f) => Ok(hsy::finite_number(name, f)?),
        Err(_) => Err(Error::Value(format!(
            "{name}: expected a number, a string, a bool, None or a list, got {}",
            x.get_type().name()?
        ))),
    }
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
/// linear : {"schur", "schur-qr", "dense"}
///     Eliminate the per-frame angles (Schur complement, by normal equations or, with
///     "schur-qr", by orthogonal factorisations: the condition of J, not JᵀJ, for the
///     minimal number of frames) or solve the whole system ("dense"; the only one for
///     ``jacobian="fd"``).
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
/// geodesic : bool
///     Geodesic acceleration of every LM step (a second-order correction; Schur solver
///     only). Default False.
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
///     ``prior_schedule`` (at weight w: prior_sigma·√w); another value with
///     ``plain_prior`` is an error (it would have no use).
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
/// max_seconds : float, optional
///     Wall-clock limit of the whole solve, s: then it stops with the best result so far
///     (``stopped`` set), as when ``progress`` returns True. Default: none.
/// pose_frame : str
///     Whatever ``task.pose_frame`` says: ``"auto"`` (default) takes the identity base or
///     the estimated one, whichever initialisation fits better (data in a camera's or any
///     other frame get the estimate); ``"camera"`` always estimates the base transform from
///     the model's frame to the data's; ``"model"``: the poses are in the model's own frame.
/// holdout_folds : int
///     Folds of the held-out validation over frames (:attr:`Solution.holdout`): the
///     least-squares fit, the maximum a posteriori fit (``posterior=True``) and the initial
///     model each refitted without every k-th frame and scored by how well they predict
///     those frames; the answer is the better-predicting of the two fits. Default 5; 0: off.
///     Skipped when a fold's training frames are too few to determine the axes.
/// robust_loss : str
///     ``"none"`` (default): least squares, every pose kept, the residuals whitened by the
///     task's covariances where given and those checked (:attr:`Solution.robust`);
///     ``"cauchy"``, ``"huber"`` or ``"tukey"``: that loss on each pose's whitened residual,
///     then the poses failing the outlier test are left out (:attr:`Solution.outliers`). A
///     single wrong nail pose is mostly absorbed by its frame's angles, so the test finds
///     few.
/// robust_scale : float
///     The loss's scale, standard deviations of a pose residual. Default 3.
/// outlier_level : float
///     False-alarm probability of the per-pose outlier test. Default 0.001.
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
// The options arrive as one dict and go to the library as they are
// (`SolveOptions::from_keys`: unknown names and wrong types are errors naming them); the
// text signature lists them for the typed wrapper in __init__.py (test_stubs.py keeps the
// two equal, test_solve.py keeps them equal to `OPTION_KEYS`).
#[pyfunction]
#[pyo3(
    signature = (task, model, *, progress = None, **options),
    text_signature = "(task, model, *, tolerance=None, max_iterations=None, jacobian=None, linear=None, initial_lambda=None, lambda_decrease=None, cost_floor=None, inner_iterations=None, geodesic=None, rot_scale=None, prior_schedule=None, stages=None, restarts=None, restart_scales=None, restart_sigma=None, accept_rms=None, seed=None, rank_tolerance=None, range_weight=None, range_slack=None, angle_starts=None, axis_hops=None, hop_sizes=None, plateau_window=None, plateau_reduction=None, prior_plateau_window=None, prior_plateau_reduction=None, per_branch_starts=None, nearest_exact=None, square_plain_pull=None, plain_prior=None, prior_sigma=None, posterior=None, variability=None, pose_noise=None, max_seconds=None, pose_frame=None, holdout_folds=None, robust_loss=None, robust_scale=None, outlier_level=None, progress=None)"
)]
pub fn solve(
    py: Python<'_>,
    task: &PyTask,
    model: &PyTreeModel,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> Result<PySolution> {
    let mut given = Map::new();
    if let Some(d) = options {
        for (k, v) in d.iter() {
            let name: String = k.extract()?;
            let x = to_json(&name, &v)?;
            given.insert(name, x);
        }
    }
    let o = SolveOptions::from_keys(&given)?;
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
