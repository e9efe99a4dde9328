//! The result classes of :func:`solve_ga` (`GaResult`, `GaSolution`) and the decoded
//! individuals they hold.

use handsynth_kinematics::TreeModel;
use handsynth_synth::ga::{GaOptions, GaTermination, GenerationStats};
use handsynth_synth::State;
use numpy::{IntoPyArray, PyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{engine_options, TERMINATION};
use crate::arrays::{self, ArrayIn};
use crate::error::Result;
use crate::kin::PyTreeModel;
use crate::synth::axis_errors_of;

/// A model and the angles it moves through; the result of decoding one individual.
pub(super) struct Decoded {
    pub(super) model: TreeModel,
    /// The unknowns (axes with their anchor points), for the axis errors.
    pub(super) state: State,
    /// Per frame (frame 1 included, zeros), relative to frame 1.
    pub(super) angles: Vec<Vec<f64>>,
    pub(super) error: f64,
    pub(super) fitness: f64,
}

fn angles_to_py<'py>(py: Python<'py>, a: &[Vec<f64>]) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let r = a.first().map_or(0, Vec::len);
    arrays::to_py(py, a.iter().flatten().copied().collect(), &[a.len(), r])
}

/// One distinct exact solution found by :func:`solve_ga`.
#[pyclass(name = "GaSolution", module = "handsynth", frozen)]
pub struct PyGaSolution {
    pub(super) d: Decoded,
    pub(super) found_at: u64,
    pub(super) hits: u64,
}

#[pymethods]
impl PyGaSolution {
    /// The mechanism, in the data's frame, reference configuration frame 1 (as
    /// :attr:`Solution.model`).
    #[getter]
    fn model(&self) -> PyTreeModel {
        PyTreeModel(self.d.model.clone())
    }

    /// Joint angles (rad) of every frame relative to frame 1, shape (m, r); row 0 is zeros.
    #[getter]
    fn angles<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        angles_to_py(py, &self.d.angles)
    }

    /// Summed squared error of the design equations (thesis eq. 5.7).
    #[getter]
    fn error(&self) -> f64 {
        self.d.error
    }

    /// Inverse fitness ``1 / error`` (thesis eq. 5.9).
    #[getter]
    fn fitness(&self) -> f64 {
        self.d.fitness
    }

    /// Generation at which it was first found.
    #[getter]
    fn found_at(&self) -> u64 {
        self.found_at
    }

    /// How many individuals landed on it.
    #[getter]
    fn hits(&self) -> u64 {
        self.hits
    }

    /// Errors of every axis against true axes in the same frame and configuration (frame 1);
    /// see :meth:`Solution.axis_errors`.
    #[allow(clippy::type_complexity)]
    fn axis_errors<'py>(
        &self,
        py: Python<'py>,
        truth_axes: ArrayIn<'py>,
    ) -> Result<(
        Vec<String>,
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArrayDyn<f64>>,
    )> {
        axis_errors_of(py, &self.d.model, &self.d.state, &truth_axes)
    }

    fn __repr__(&self) -> String {
        format!(
            "GaSolution(error={:.3e}, found_at={}, hits={})",
            self.d.error, self.found_at, self.hits
        )
    }
}

/// The result of :func:`solve_ga`: the best mechanism found, the distinct exact solutions and
/// the fitness history.
#[pyclass(name = "GaResult", module = "handsynth", frozen)]
pub struct PyGaResult {
    pub(super) best: Decoded,
    pub(super) termination: GaTermination,
    pub(super) interrupted: bool,
    pub(super) generations: u64,
    pub(super) seconds: f64,
    pub(super) distinct: usize,
    pub(super) solutions: Vec<Py<PyGaSolution>>,
    pub(super) history: Vec<GenerationStats>,
    pub(super) options: GaOptions,
}

#[pymethods]
impl PyGaResult {
    /// The best mechanism found (exact or not), in the data's frame, reference configuration
    /// frame 1.
    #[getter]
    fn model(&self) -> PyTreeModel {
        PyTreeModel(self.best.model.clone())
    }

    /// Joint angles (rad) of the best individual, every frame relative to frame 1, shape
    /// (m, r); row 0 is zeros.
    #[getter]
    fn angles<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        angles_to_py(py, &self.best.angles)
    }

    /// Summed squared error of the best individual (thesis eq. 5.7).
    #[getter]
    fn error(&self) -> f64 {
        self.best.error
    }

    /// Inverse fitness of the best individual, ``1 / error`` (thesis eq. 5.9); at or above
    /// ``target_fitness`` it is an exact solution.
    #[getter]
    fn fitness(&self) -> f64 {
        self.best.fitness
    }

    /// True when the best fitness reached ``target_fitness``.
    #[getter]
    fn solved(&self) -> bool {
        self.best.fitness >= self.options.target_fitness
    }

    /// Why the run stopped: ``"target_reached"``, ``"generation_limit"``, ``"time_limit"`` or
    /// ``"interrupted"`` (the callback or Ctrl-C).
    #[getter]
    fn termination(&self) -> &'static str {
        TERMINATION.name(self.termination)
    }

    /// True when KeyboardInterrupt (Ctrl-C or raised by the callback) stopped the run; the
    /// result is the best found so far.
    #[getter]
    fn interrupted(&self) -> bool {
        self.interrupted
    }

    /// The last completed generation (0: the initial population).
    #[getter]
    fn generations(&self) -> u64 {
        self.generations
    }

    /// Seconds of work, summed over resumptions.
    #[getter]
    fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Number of distinct exact solutions archived (``solutions`` holds the best of them).
    #[getter]
    fn distinct_solutions(&self) -> usize {
        self.distinct
    }

    /// The best ``solutions`` (the keyword argument) distinct exact solutions, best first.
    #[getter]
    fn solutions(&self, py: Python<'_>) -> Vec<Py<PyGaSolution>> {
        self.solutions.iter().map(|s| s.clone_ref(py)).collect()
    }

    /// Per generation (from 0, the initial population): a dict of 1-D arrays
    /// ``generation``, ``best_fitness``, ``mean_fitness``, ``best_error``, ``archived``
    /// (distinct solutions so far) and ``seconds`` (since the run began), thesis Fig. 5.1.
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let h = &self.history;
        let n = h.len();
        let col = |f: &dyn Fn(&GenerationStats) -> f64| {
            arrays::to_py(py, h.iter().map(f).collect(), &[n])
        };
        let d = PyDict::new(py);
        d.set_item(
            "generation",
            h.iter()
                .map(|s| s.generation)
                .collect::<Vec<u64>>()
                .into_pyarray(py),
        )?;
        d.set_item("best_fitness", col(&|s| s.best_fitness)?)?;
        d.set_item("mean_fitness", col(&|s| s.mean_fitness)?)?;
        d.set_item("best_error", col(&|s| s.best_error)?)?;
        d.set_item(
            "archived",
            h.iter()
                .map(|s| s.archived as u64)
                .collect::<Vec<u64>>()
                .into_pyarray(py),
        )?;
        d.set_item("seconds", col(&|s| s.elapsed_secs)?)?;
        Ok(d)
    }

    /// The engine options the run used (a resumed run's come from its checkpoint, except the
    /// limits and the checkpoint cadence), as a dict with the keyword arguments' names.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        engine_options(py, &self.options)
    }

    /// Errors of every axis of the best mechanism against true axes in the same frame and configuration (frame 1);
    /// see :meth:`Solution.axis_errors`.
    #[allow(clippy::type_complexity)]
    fn axis_errors<'py>(
        &self,
        py: Python<'py>,
        truth_axes: ArrayIn<'py>,
    ) -> Result<(
        Vec<String>,
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArrayDyn<f64>>,
    )> {
        axis_errors_of(py, &self.best.model, &self.best.state, &truth_axes)
    }

    fn __repr__(&self) -> String {
        format!(
            "GaResult(dof={}, frames={}, fitness={:.3e}, termination={}, generations={}, distinct_solutions={}, seconds={:.2})",
            self.best.model.dof(),
            self.best.angles.len(),
            self.best.fitness,
            TERMINATION.name(self.termination),
            self.generations,
            self.distinct,
            self.seconds
        )
    }
}
