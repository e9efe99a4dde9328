//! The noise experiments of thesis App. A (`noise_experiment`, `handsynth_synth::noise`):
//! plain Levenberg-Marquardt started from the task's truth perturbed by Gaussian noise.

use handsynth_synth::noise::{self as hn, NoiseOptions, NoiseRun};
use handsynth_synth::{LmOptions, SolveOptions};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::error::{Error, Result};
use crate::synth::TERMINATION;
use crate::task::PyTask;
use crate::watch::Watch;

/// The library's defaults of :func:`noise_experiment` as a dict (its keyword arguments).
#[pyfunction]
pub fn noise_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let n = NoiseOptions::default();
    let lm = LmOptions::default();
    let d = PyDict::new(py);
    d.set_item("rot", n.rot)?;
    d.set_item("trans", n.trans)?;
    d.set_item("angle", n.angle)?;
    d.set_item("repetitions", n.repetitions)?;
    d.set_item("levels", n.levels)?;
    d.set_item("seed", n.seed)?;
    d.set_item("rot_scale", SolveOptions::default().rot_scale)?;
    d.set_item("tolerance", lm.tolerance)?;
    d.set_item("max_iterations", lm.max_iterations)?;
    d.set_item("inner_iterations", lm.inner_iterations)?;
    Ok(d)
}

/// The dict passed to the progress callback after each run.
fn run_dict<'py>(
    py: Python<'py>,
    done: usize,
    total: usize,
    r: &NoiseRun,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("done", done)?;
    d.set_item("total", total)?;
    d.set_item("level", r.level)?;
    d.set_item("repetition", r.repetition)?;
    d.set_item("final_cost", r.final_cost)?;
    d.set_item("max_error_direction", r.max_error.0)?;
    d.set_item("max_error_position", r.max_error.1)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("termination", TERMINATION.name(r.termination))?;
    d.set_item("seconds", r.seconds)?;
    Ok(d)
}

/// The runs as a dict of (runs,) arrays.
fn runs_dict<'py>(
    py: Python<'py>,
    runs: &[NoiseRun],
    stopped: bool,
    interrupted: bool,
) -> Result<Bound<'py, PyDict>> {
    let n = runs.len();
    let col = |f: &dyn Fn(&NoiseRun) -> f64| arrays::to_py(py, runs.iter().map(f).collect(), &[n]);
    let int = |f: &dyn Fn(&NoiseRun) -> usize| {
        runs.iter()
            .map(|r| f(r) as i64)
            .collect::<Vec<i64>>()
            .into_pyarray(py)
    };
    let d = PyDict::new(py);
    let set = |k: &str, v: Bound<'py, PyAny>| d.set_item(k, v).map_err(Error::Python);
    set("level", int(&|r| r.level).into_any())?;
    set("repetition", int(&|r| r.repetition).into_any())?;
    set("sigma_rot", col(&|r| r.sigmas.0)?.into_any())?;
    set("sigma_trans", col(&|r| r.sigmas.1)?.into_any())?;
    set("sigma_angle", col(&|r| r.sigmas.2)?.into_any())?;
    set("initial_cost", col(&|r| r.initial_cost)?.into_any())?;
    set("final_cost", col(&|r| r.final_cost)?.into_any())?;
    set(
        "initial_error_direction",
        col(&|r| r.initial_error.0)?.into_any(),
    )?;
    set(
        "initial_error_position",
        col(&|r| r.initial_error.1)?.into_any(),
    )?;
    set("max_error_direction", col(&|r| r.max_error.0)?.into_any())?;
    set("max_error_position", col(&|r| r.max_error.1)?.into_any())?;
    set("mean_error_direction", col(&|r| r.mean_error.0)?.into_any())?;
    set("mean_error_position", col(&|r| r.mean_error.1)?.into_any())?;
    set("iterations", int(&|r| r.iterations).into_any())?;
    let term: Vec<&str> = runs
        .iter()
        .map(|r| TERMINATION.name(r.termination))
        .collect();
    d.set_item("termination", term).map_err(Error::Python)?;
    set(
        "converged",
        runs.iter()
            .map(|r| r.termination.converged())
            .collect::<Vec<bool>>()
            .into_pyarray(py)
            .into_any(),
    )?;
    set("seconds", col(&|r| r.seconds)?.into_any())?;
    d.set_item("stopped", stopped).map_err(Error::Python)?;
    d.set_item("interrupted", interrupted)
        .map_err(Error::Python)?;
    Ok(d)
}

/// The noise experiments of thesis App. A: plain Levenberg-Marquardt (no prior, no joint-range
/// penalty: the local solver alone) started from the task's true solution perturbed by
/// Gaussian noise, and how far from the truth it ends.
///
/// Every axis moves on its manifold by a tangent step whose two rotation components are
/// ``N(0, σ_rot)`` and whose two translation components are ``N(0, σ_trans)``; every relative
/// joint angle gets ``N(0, σ_angle)``. ``levels`` noise levels scale the sigmas by
/// ``l / levels`` (``l = 1..levels``), ``repetitions`` runs each.
///
/// Parameters
/// ----------
/// task : Task
///     Must carry its truth (e.g. from :func:`generate_task`), model in the data's frame.
/// rot : float
///     ``σ_rot`` of the axis directions at the last level, rad.
/// trans : float
///     ``σ_trans`` of the axis positions at the last level, mm.
/// angle : float
///     ``σ_angle`` of the joint angles at the last level, rad.
/// repetitions : int
///     Runs per level (at least 1).
/// levels : int
///     Noise levels (at least 1).
/// seed : int
///     Seed of the perturbations (each run's stream depends on it, the level and the
///     repetition).
/// rot_scale : float
///     ``ℓ``, mm per rad, weighing rotation against position errors.
/// tolerance : float
///     Stop a run when the relative cost reduction or step is below this, in (0, 1).
/// max_iterations : int
///     Iteration limit of each run.
/// inner_iterations : int
///     Per-frame angle re-optimisation after every step (see :func:`solve`); 0: off, as in
///     the thesis.
/// progress : callable, optional
///     Called after every run with a dict (``done``, ``total``, ``level``, ``repetition``,
///     ``final_cost``, ``max_error_direction``, ``max_error_position``, ``iterations``,
///     ``termination``, ``seconds``); returning ``True`` stops the experiment. An exception
///     it raises stops it and is re-raised.
///
/// Returns
/// -------
/// dict
///     One (runs,) array per quantity, one entry per run done, level-major: ``level``
///     (1-based), ``repetition`` (0-based), ``sigma_rot``, ``sigma_trans``, ``sigma_angle``
///     (this level's), ``initial_cost``, ``final_cost`` (``½ Σ r²``),
///     ``initial_error_direction``, ``initial_error_position`` (largest axis error at the
///     start, rad and mm), ``max_error_direction``, ``max_error_position``,
///     ``mean_error_direction``, ``mean_error_position`` (at the end), ``iterations``,
///     ``termination`` (a list of str, as in :attr:`Solution.runs`), ``converged`` (bool)
///     and ``seconds``; plus ``stopped`` and ``interrupted`` (bool). KeyboardInterrupt
///     (Ctrl-C) stops the experiment at the end of the current run and returns the runs done,
///     with ``stopped`` and ``interrupted`` set. The GIL is released while running.
#[pyfunction]
#[pyo3(signature = (
    task, *, rot = None, trans = None, angle = None, repetitions = None, levels = None,
    seed = None, rot_scale = None, tolerance = None, max_iterations = None,
    inner_iterations = None, progress = None
))]
#[allow(clippy::too_many_arguments)]
pub fn noise_experiment<'py>(
    py: Python<'py>,
    task: &PyTask,
    rot: Option<f64>,
    trans: Option<f64>,
    angle: Option<f64>,
    repetitions: Option<usize>,
    levels: Option<usize>,
    seed: Option<u64>,
    rot_scale: Option<f64>,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
    inner_iterations: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> Result<Bound<'py, PyDict>> {
    let d = NoiseOptions::default();
    let o = NoiseOptions {
        rot: rot.unwrap_or(d.rot),
        trans: trans.unwrap_or(d.trans),
        angle: angle.unwrap_or(d.angle),
        repetitions: repetitions.unwrap_or(d.repetitions),
        levels: levels.unwrap_or(d.levels),
        seed: seed.unwrap_or(d.seed),
    };
    let mut lm = LmOptions::default();
    if let Some(v) = tolerance {
        lm.tolerance = v;
    }
    if let Some(v) = max_iterations {
        lm.max_iterations = v;
    }
    if let Some(v) = inner_iterations {
        lm.inner_iterations = v;
    }
    let rot_scale = rot_scale.unwrap_or(SolveOptions::default().rot_scale);
    if !(rot_scale > 0.0 && rot_scale.is_finite()) {
        // the problem would divide by it; the message of SolveOptions::validate
        return Err(Error::value(format!(
            "rotation scale must be positive, got {rot_scale}"
        )));
    }

    let task = &task.0;
    let mut w = Watch::default();
    let runs = py.detach(|| {
        hn::noise_experiment(task, &lm, rot_scale, &o, &mut |done, total, run| {
            Python::attach(|py| w.poll(py, progress.as_ref(), |py| run_dict(py, done, total, run)))
        })
    });
    if let Some(e) = w.raised {
        return Err(Error::Python(e));
    }
    runs_dict(py, &runs?, w.stopped, w.interrupted)
}
