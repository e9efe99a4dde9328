//! Model and task files, and synthetic data generation, of `handsynth-kinematics`
//! (`io`, `gen`).

use std::path::PathBuf;

use handsynth_kinematics::{self as hk, io as hio, GenOptions, SubjectOptions};
use numpy::PyArrayDyn;
use pyo3::prelude::*;

use crate::arrays;
use crate::error::Result;
use crate::kin::PyTreeModel;
use crate::task::PyTask;

/// The random stream of generated joint angles and tasks (see `rng_for`).
const STREAM_ANGLES: u64 = 0;
/// The random stream of generated subjects.
const STREAM_SUBJECT: u64 = 1;

fn write_file(path: PathBuf, text: String) -> Result<()> {
    std::fs::write(&path, text).map_err(|source| hk::Error::Io { path, source })?;
    Ok(())
}

/// Reads a model file: URDF when the name ends in ``.urdf``, otherwise ``handsynth.model/1``
/// JSON (or the truth model of a ``handsynth.task/1`` file). Errors name the file and line.
#[pyfunction]
pub fn load_model(py: Python<'_>, path: PathBuf) -> Result<PyTreeModel> {
    Ok(PyTreeModel(py.detach(|| hio::read_model(&path))?))
}

/// Writes a model: URDF when the name ends in ``.urdf``, MJCF (MuJoCo) when it ends in
/// ``.xml`` (e.g. ``model.mjcf.xml``), otherwise ``handsynth.model/1`` JSON (exact round trip
/// of every number). URDF and MJCF carry the model's geometry (capsules, palm box, nail
/// markers) and inertias at 1100 kg/m³, with ROS-safe names (``index_MCP_FE``); the MJCF has a
/// site per nail (``index_nail``) whose frame is the nail frame.
#[pyfunction]
pub fn save_model(py: Python<'_>, model: &PyTreeModel, path: PathBuf) -> Result<()> {
    let m = &model.0;
    py.detach(|| {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("urdf") => write_file(path, hio::urdf::model_to_urdf(m)?),
            Some("xml") => write_file(path, hio::mjcf::model_to_mjcf(m)?),
            _ => Ok(hio::write_model_json(&path, m)?),
        }
    })
}

/// Reads a task: a ``handsynth.task/1`` JSON file, or a folder in the thesis's text format
/// (``<finger>FK.txt`` files, App. D.2). Errors name the file, line and frame.
#[pyfunction]
pub fn load_task(py: Python<'_>, path: PathBuf) -> Result<PyTask> {
    Ok(PyTask(py.detach(|| hio::read_task(&path))?))
}

/// Writes a task as ``handsynth.task/1`` JSON.
#[pyfunction]
pub fn save_task(py: Python<'_>, task: &PyTask, path: PathBuf) -> Result<()> {
    let t = &task.0;
    py.detach(|| Ok(hio::write_task_json(&path, t)?))
}

/// Writes a task as a folder in the thesis's text format (App. D.2): ``<finger>FK.txt`` per
/// branch and, with a truth, ``anglesTest.txt`` and ``axes.txt``. Returns the files written.
/// Refused for branch names that are not fingers and for unobserved poses.
#[pyfunction]
pub fn save_task_thesis(py: Python<'_>, task: &PyTask, folder: PathBuf) -> Result<Vec<PathBuf>> {
    let t = &task.0;
    py.detach(|| Ok(hio::thesis::write_thesis_dir(&folder, t)?))
}

fn gen_options(poses: usize, zero: bool, nolimits: bool, smooth: bool) -> Result<GenOptions> {
    if poses == 0 {
        return Err(crate::error::Error::value("poses: must be at least 1"));
    }
    Ok(GenOptions {
        poses,
        zero,
        nolimits,
        smooth,
    })
}

/// Joint angles as the thesis's ``gen_data`` draws them (App. D.3): uniform within each
/// joint's limits (or ``[-π, π]`` with ``nolimits``), or a linear sweep from the lower to the
/// upper limit with ``smooth``; the first pose all zero with ``zero``. Deterministic for a
/// ``seed``.
///
/// Returns
/// -------
/// ndarray, shape (poses, r).
#[pyfunction]
#[pyo3(signature = (model, *, poses = hk::gen::DEFAULT_POSES, zero = false, nolimits = false, smooth = false, seed = 1))]
pub fn generate_angles<'py>(
    py: Python<'py>,
    model: &PyTreeModel,
    poses: usize,
    zero: bool,
    nolimits: bool,
    smooth: bool,
    seed: u64,
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let o = gen_options(poses, zero, nolimits, smooth)?;
    let m = &model.0;
    let a = py.detach(|| hk::generate_angles(m, &o, &mut hk::rng_for(seed, STREAM_ANGLES)));
    let data: Vec<f64> = a.iter().flatten().copied().collect();
    arrays::to_py(py, data, &[a.len(), m.dof()])
}

/// A synthetic task: the angles of :func:`generate_angles` (same options and seed give the
/// same angles) and the nail poses ``model`` reaches with them, in the model frame, with
/// ``model`` and the angles stored as the truth.
#[pyfunction]
#[pyo3(signature = (model, *, poses = hk::gen::DEFAULT_POSES, zero = false, nolimits = false, smooth = false, seed = 1))]
pub fn generate_task(
    py: Python<'_>,
    model: &PyTreeModel,
    poses: usize,
    zero: bool,
    nolimits: bool,
    smooth: bool,
    seed: u64,
) -> Result<PyTask> {
    let o = gen_options(poses, zero, nolimits, smooth)?;
    let m = &model.0;
    m.validate()?;
    Ok(PyTask(py.detach(|| {
        hk::generate_task(m, &o, &mut hk::rng_for(seed, STREAM_ANGLES))
    })))
}

/// A personalised subject drawn around ``nominal``: segment lengths scaled by factors in
/// ``[scale_min, scale_max]``, each axis tilted by up to ``tilt_deg`` degrees about its joint
/// point and moved by up to ``offset_mm`` mm perpendicular to itself. Deterministic for a
/// ``seed``.
#[pyfunction]
#[pyo3(signature = (nominal, *, scale_min = 0.85, scale_max = 1.15, tilt_deg = 5.0, offset_mm = 2.0, seed = 1))]
pub fn random_subject(
    py: Python<'_>,
    nominal: &PyTreeModel,
    scale_min: f64,
    scale_max: f64,
    tilt_deg: f64,
    offset_mm: f64,
    seed: u64,
) -> Result<PyTreeModel> {
    let o = SubjectOptions {
        scale_min,
        scale_max,
        tilt_deg,
        offset_mm,
    };
    let m = &nominal.0;
    Ok(PyTreeModel(py.detach(|| {
        hk::random_subject(m, &o, &mut hk::rng_for(seed, STREAM_SUBJECT))
    })?))
}

/// The library's default subject options (the keyword arguments of :func:`random_subject`).
#[pyfunction]
pub fn subject_defaults() -> (f64, f64, f64, f64) {
    let o = SubjectOptions::default();
    (o.scale_min, o.scale_max, o.tilt_deg, o.offset_mm)
}
