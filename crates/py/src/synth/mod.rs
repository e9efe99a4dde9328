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

/// What each keyword option of :func:`solve` is: a dict from its name to one line, in the
/// order of the signature (the library's option table, which also gives the defaults of
/// :func:`solve_defaults`).
#[pyfunction]
pub fn solve_option_docs(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for k in hsy::OPTION_KEYS {
        d.set_item(k.name, k.doc)?;
    }
    Ok(d)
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
/// nail poses of ``task`` (frame 1, index 0, is the reference and must observe every
/// branch) by Levenberg-Marquardt (thesis chapters 4-5), with basin hopping and restarts
/// while the fit is not exact; returns a :class:`Solution`.
///
/// The options are keywords, one per library option: :func:`solve_option_docs` says what
/// each one is, :func:`solve_defaults` gives its default. ``progress`` is called after
/// every LM iteration with a dict (``attempt``, ``run``, ``iteration``, ``cost``,
/// ``lambda``, ``step_norm``, ``accepted``, ``seconds``); returning ``True`` stops the
/// solve, an exception it raises stops it and is re-raised. Ctrl-C stops it too and returns
/// the best result so far (``stopped`` and ``interrupted`` set); the GIL is released.
// The options arrive as one dict and go to the library as they are
// (`SolveOptions::from_keys`: unknown names and wrong types are errors naming them). The
// typed wrapper in __init__.py declares one keyword per `OPTION_KEYS` entry and passes them
// all on (test_stubs.py and test_solve.py keep its keywords equal to `OPTION_KEYS`).
#[pyfunction]
#[pyo3(
    signature = (task, model, *, progress = None, **options),
    text_signature = "(task, model, *, progress=None, **options)"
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
