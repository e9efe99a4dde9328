//! The result class of `solve` (`Solution`) and the axis errors it shares with the GA's results.

use handsynth_synth as hsy;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use super::TERMINATION;
use crate::arrays::{self, ArrayIn};
use crate::dq::PyDualQuat;
use crate::error::{Error, Result};
use crate::kin::PyTreeModel;

/// A report as Python objects by its JSON form (dicts, lists, numbers); `None` as None.
fn as_python<'py, T: serde::Serialize>(
    py: Python<'py>,
    v: Option<&T>,
) -> PyResult<Bound<'py, PyAny>> {
    let v = v
        .map_or(Ok(serde_json::Value::Null), serde_json::to_value)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    super::from_json(py, &v)
}

/// The identifiability report as a dict (see :attr:`Solution.identifiability`).
fn identifiability_dict<'py>(
    py: Python<'py>,
    id: &hsy::quality::Identifiability,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("parameters", id.parameters)?;
    d.set_item("rank", id.rank)?;
    d.set_item("condition", id.condition)?;
    d.set_item("min_relative_eigenvalue", id.min_relative_eigenvalue)?;
    d.set_item("residual_variance", id.residual_variance)?;
    let und: Vec<(String, &str, f64)> = id
        .undetermined
        .iter()
        .map(|u| {
            let kind = match u.kind {
                hsy::quality::ParamKind::Direction => "direction",
                hsy::quality::ParamKind::Position => "position",
            };
            (u.joint.clone(), kind, u.null_share)
        })
        .collect();
    d.set_item("undetermined", und)?;
    let std: Vec<(String, Option<f64>, Option<f64>)> = id
        .std_devs
        .iter()
        .map(|s| (s.joint.clone(), s.direction, s.position))
        .collect();
    d.set_item("std_devs", std)?;
    Ok(d)
}

/// The result of :func:`solve`: the fitted model, the angles of every frame, and how they were
/// found.
#[pyclass(name = "Solution", module = "handsynth", frozen)]
pub struct PySolution {
    pub(super) sol: hsy::Solution,
    pub(super) interrupted: bool,
}

#[pymethods]
impl PySolution {
    /// The fitted model in the data's frame; its reference configuration is frame 1 (angles
    /// zero), its tools the marker poses of frame 1.
    #[getter]
    fn model(&self) -> PyTreeModel {
        PyTreeModel(self.sol.model.clone())
    }

    /// Joint angles (rad) of every frame relative to frame 1, shape (m, r); row 0 is zeros.
    #[getter]
    fn angles<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let r = self.sol.model.dof();
        let data: Vec<f64> = self.sol.angles.iter().flatten().copied().collect();
        arrays::to_py(py, data, &[self.sol.angles.len(), r])
    }

    /// Final cost ``½ Σ r²`` without the prior.
    #[getter]
    fn cost(&self) -> f64 {
        self.sol.cost
    }

    /// RMS nail position error (mm) over all observed poses.
    #[getter]
    fn rms_position(&self) -> f64 {
        self.sol.rms.0
    }

    /// RMS nail rotation error (rad) over all observed poses.
    #[getter]
    fn rms_rotation(&self) -> f64 {
        self.sol.rms.1
    }

    /// RMS nail position error (mm) of the initialisation (nominal axes, IK angles).
    #[getter]
    fn initial_rms_position(&self) -> f64 {
        self.sol.initial.rms_position
    }

    /// The estimated base transform ``data_from_model`` of the initialisation.
    #[getter]
    fn initial_base(&self) -> PyDualQuat {
        PyDualQuat(self.sol.initial.base)
    }

    /// Wall time, s.
    #[getter]
    fn seconds(&self) -> f64 {
        self.sol.seconds
    }

    /// Attempts made (1 + the restarts and scaled attempts used).
    #[getter]
    fn attempts(&self) -> usize {
        self.sol.attempts
    }

    /// Distinct exact fits found among the attempts (more than one: the data admit several
    /// hands; the one nearest the initial model is returned).
    #[getter]
    fn exact_fits(&self) -> usize {
        self.sol.exact_fits
    }

    /// The other distinct exact fits (square data: the minimal number of frames), as fitted
    /// models in the same frame and configuration as :attr:`model`, in the order the
    /// attempts found them; empty when there is one exact fit or none. The CLI writes them as
    /// ``alternative_K.json``.
    #[getter]
    fn alternatives(&self) -> Vec<PyTreeModel> {
        self.sol
            .alternatives
            .iter()
            .map(|alt| PyTreeModel(hsy::fitted_model(&self.sol.problem, alt, &self.sol.initial)))
            .collect()
    }

    /// True when the solve was stopped early (by the progress callback or by
    /// KeyboardInterrupt); the result is the best found so far.
    #[getter]
    fn stopped(&self) -> bool {
        self.sol.stopped
    }

    /// The poses judged outliers and left out of the fit (``robust_loss``): dicts with
    /// ``branch``, ``frame_index`` (0-based), ``statistic`` (standardised residual),
    /// ``dof``, ``threshold``, ``position_error_mm`` and ``rotation_error_rad``; empty
    /// with ``robust_loss="none"`` (the default).
    #[getter]
    fn outliers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.sol.robust {
            Some(r) => as_python(py, Some(&r.outliers)),
            None => super::from_json(py, &serde_json::Value::Array(Vec::new())),
        }
    }

    /// The robust estimation's report (a dict: ``options``, ``outliers``, ``tested``,
    /// ``noise_mm``, ``from_covariances``, ``chi_square``, ``rounds``, ``skipped``; with
    /// ``robust_loss="none"`` no pose is tested and ``skipped`` says so).
    #[getter]
    fn robust<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        as_python(py, self.sol.robust.as_ref())
    }

    /// The held-out validation over frames (``holdout_folds``; a dict: ``folds``,
    /// ``frames``, ``scores``, a list of dicts with ``fit`` (``"least squares"``,
    /// ``"maximum a posteriori"``, ``"initial model"``), ``rms_position_mm``,
    /// ``rms_rotation_rad`` and ``score_mm``, then ``best`` and ``seconds``); None when off
    /// or when a fold's training frames are too few to determine the axes.
    #[getter]
    fn holdout<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        as_python(py, self.sol.holdout.as_ref())
    }

    /// True when KeyboardInterrupt (Ctrl-C) stopped the solve.
    #[getter]
    fn interrupted(&self) -> bool {
        self.interrupted
    }

    /// Every LM run of the attempt kept, in order: dicts with ``iterations``,
    /// ``initial_cost``, ``final_cost``, ``termination`` (``"small_cost"``,
    /// ``"small_reduction"``, ``"small_step"``, ``"max_iterations"``, ``"stalled"``,
    /// ``"stopped"``), ``converged``, ``seconds`` and ``costs`` (cost after each iteration,
    /// an (iterations,) array).
    #[getter]
    fn runs<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for r in &self.sol.runs {
            let d = PyDict::new(py);
            d.set_item("iterations", r.iterations)?;
            d.set_item("initial_cost", r.initial_cost)?;
            d.set_item("final_cost", r.final_cost)?;
            d.set_item("termination", TERMINATION.name(r.termination))?;
            d.set_item("converged", r.termination.converged())?;
            d.set_item("seconds", r.seconds)?;
            let costs: Vec<f64> = r.history.iter().map(|i| i.cost).collect();
            let n = costs.len();
            d.set_item("costs", arrays::to_py(py, costs, &[n])?)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The identifiability report: a dict with ``parameters`` (4 per free axis), ``rank``,
    /// ``condition``, ``min_relative_eigenvalue``, ``residual_variance``, ``undetermined``
    /// (list of ``(joint, "direction" | "position", null_share)``) and ``std_devs`` (list of
    /// ``(joint, direction_rad or None, position_mm or None)``).
    #[getter]
    fn identifiability<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        identifiability_dict(py, &self.sol.identifiability)
    }

    /// With ``posterior=True``: always a dict, with the same keys whether or not the maximum
    /// a posteriori fit under the variability prior was made: ``fitted`` (bool), ``reason``
    /// (None when fitted, else a str saying why not: exact data, no noise estimate at the
    /// minimal number of frames), ``model``, ``angles`` (m, r), ``cost`` and
    /// ``rms_position`` (without the prior), ``pose_noise`` (mm), ``noise_given``,
    /// ``from_initial`` (the run that gave it started from the initial model rather than the
    /// least-squares fit) and ``identifiability`` (its ``std_devs`` are posterior standard
    /// deviations), these None when not fitted. None without ``posterior=True``.
    #[getter]
    fn posterior<'py>(&self, py: Python<'py>) -> Result<Option<Bound<'py, PyAny>>> {
        let Some(p) = &self.sol.posterior else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        let p = match p {
            Ok(p) => p,
            Err(why) => {
                d.set_item("fitted", false)?;
                d.set_item("reason", PyString::new(py, why))?;
                for k in [
                    "model",
                    "angles",
                    "cost",
                    "rms_position",
                    "pose_noise",
                    "noise_given",
                    "from_initial",
                    "identifiability",
                ] {
                    d.set_item(k, py.None())?;
                }
                return Ok(Some(d.into_any()));
            }
        };
        d.set_item("fitted", true)?;
        d.set_item("reason", py.None())?;
        d.set_item("model", PyTreeModel(p.model.clone()))?;
        let r = p.model.dof();
        let data: Vec<f64> = p.angles.iter().flatten().copied().collect();
        d.set_item("angles", arrays::to_py(py, data, &[p.angles.len(), r])?)?;
        d.set_item("cost", p.cost)?;
        d.set_item("rms_position", p.rms.0)?;
        d.set_item("pose_noise", p.pose_noise)?;
        d.set_item("noise_given", p.noise_given)?;
        d.set_item("from_initial", p.from_initial)?;
        d.set_item(
            "identifiability",
            identifiability_dict(py, &p.identifiability)?,
        )?;
        Ok(Some(d.into_any()))
    }

    /// Errors of every fitted axis against true axes in the same frame and configuration
    /// (frame 1, e.g. ``axes_at(truth_model, truth_angles[0])`` for a synthetic task in the
    /// model frame), measured at the fitted anchor points near each joint.
    ///
    /// Parameters
    /// ----------
    /// truth_axes : array_like, shape (r, 6)
    ///     Plücker rows ``[direction, moment]``.
    ///
    /// Returns
    /// -------
    /// (names, direction_errors, position_errors): joint names, angles (rad, modulo the
    /// line's sense) and distances (mm) as (r,) arrays. Axis parameters listed as
    /// undetermined in :attr:`identifiability` are the solver's gauge choice, not a
    /// measurement, and can differ from the truth by any amount.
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
        axis_errors_of(py, &self.sol.model, &self.sol.state, &truth_axes)
    }

    fn __repr__(&self) -> String {
        format!(
            "Solution(dof={}, frames={}, rms_position={:.3e} mm, rms_rotation={:.3e} rad, attempts={}, stopped={}, seconds={:.2})",
            self.sol.model.dof(),
            self.sol.angles.len(),
            self.sol.rms.0,
            self.sol.rms.1,
            self.sol.attempts,
            self.sol.stopped,
            self.sol.seconds
        )
    }
}

/// The axis errors of a fitted `model` with unknowns `state` (its anchor points near each
/// joint) against `truth_axes`: the body of ``Solution.axis_errors`` and of the GA results'.
#[allow(clippy::type_complexity)]
pub fn axis_errors_of<'py>(
    py: Python<'py>,
    model: &handsynth_kinematics::TreeModel,
    state: &hsy::State,
    truth_axes: &ArrayIn<'py>,
) -> Result<(
    Vec<String>,
    Bound<'py, PyArrayDyn<f64>>,
    Bound<'py, PyArrayDyn<f64>>,
)> {
    let truth = arrays::lines("truth_axes", truth_axes)?;
    let fitted = state.lines();
    if truth.len() != fitted.len() {
        return Err(Error::value(format!(
            "truth_axes: {} rows for a solution of {} joints",
            truth.len(),
            fitted.len()
        )));
    }
    let names = model.qualified_joint_names();
    let near: Vec<_> = state.axes.iter().map(|a| a.point).collect();
    let errs = hsy::quality::axis_errors(&names, &fitted, &near, &truth);
    let n = errs.len();
    let dir: Vec<f64> = errs.iter().map(|e| e.direction).collect();
    let pos: Vec<f64> = errs.iter().map(|e| e.position).collect();
    Ok((
        errs.into_iter().map(|e| e.joint).collect(),
        arrays::to_py(py, dir, &[n])?,
        arrays::to_py(py, pos, &[n])?,
    ))
}
