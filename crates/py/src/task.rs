//! `Task`: measured nail poses per frame and branch (handsynth-kinematics' `Task`).

use handsynth_dualquat::DualQuat;
use handsynth_kinematics::{PoseCovariance, PoseFrame, Task, Truth};
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;

use crate::arrays::{self, ArrayIn};
use crate::choice::Choices;
use crate::error::{Error, Result};
use crate::kin::PyTreeModel;

/// ``pose_frame=``.
const POSE_FRAME: Choices<PoseFrame> = Choices {
    arg: "pose_frame",
    table: &[("model", PoseFrame::Model), ("camera", PoseFrame::Camera)],
};

/// Covariances `(m, b, 6, 6)` (NaN matrices = none) as `covariances[branch][frame]`; empty
/// when every matrix is NaN. The values are checked by `Task::validate`.
pub fn covariances_from_array(
    what: &str,
    branches: &[String],
    m: usize,
    a: &ArrayIn<'_>,
) -> Result<Vec<Vec<Option<PoseCovariance>>>> {
    let (shape, data) = arrays::read(a);
    let b = branches.len();
    if shape != [m, b, 6, 6] {
        return Err(Error::value(format!(
            "{what}: expected shape ({m}, {b}, 6, 6) (frames, branches, matrix), got {}",
            arrays::shape_str(&shape)
        )));
    }
    let mut out = vec![Vec::with_capacity(m); b];
    for f in 0..m {
        for (k, c) in out.iter_mut().enumerate() {
            let off = (f * b + k) * 36;
            let block = &data[off..off + 36];
            if block.iter().all(|x| x.is_nan()) {
                c.push(None);
            } else {
                c.push(Some(std::array::from_fn(|i| {
                    std::array::from_fn(|j| block[6 * i + j])
                })));
            }
        }
    }
    if out.iter().flatten().all(Option::is_none) {
        out.clear();
    }
    Ok(out)
}

/// Poses `(m, b, 4, 4)` (NaN matrices = not observed) as `poses[branch][frame]`.
pub fn poses_from_array(
    what: &str,
    branches: &[String],
    a: &ArrayIn<'_>,
) -> Result<Vec<Vec<Option<DualQuat>>>> {
    let (shape, data) = arrays::read(a);
    let b = branches.len();
    if shape.len() != 4 || shape[1] != b || shape[2] != 4 || shape[3] != 4 {
        return Err(Error::value(format!(
            "{what}: expected shape (m, {b}, 4, 4) (frames, branches, matrix), got {}",
            arrays::shape_str(&shape)
        )));
    }
    let m = shape[0];
    let mut out = vec![Vec::with_capacity(m); b];
    for f in 0..m {
        for (k, name) in branches.iter().enumerate() {
            let off = (f * b + k) * 16;
            let block = &data[off..off + 16];
            if block.iter().all(|x| x.is_nan()) {
                out[k].push(None);
                continue;
            }
            let mat = nalgebra::Matrix4::from_row_slice(block);
            let q = DualQuat::try_from_matrix4(&mat)
                .map_err(|e| Error::value(format!("{what}: frame {f}, branch `{name}`: {e}")))?;
            out[k].push(Some(q));
        }
    }
    Ok(out)
}

/// A synthesis task: for each frame and branch the pose of the nail (``frame_from_nail``), or
/// nothing where it was not observed (thesis §4.11), optionally with the ground truth that
/// generated it.
///
/// Parameters
/// ----------
/// branches : sequence of str
///     Branch names, a subset of the model's, in the model's order.
/// poses : array_like, shape (m, b, 4, 4)
///     Homogeneous matrices per frame and branch (the layout :func:`fk_all` returns for a
///     batch). A matrix of NaNs marks a pose that was not observed; any other matrix must be
///     a rigid transform.
/// pose_frame : {"model", "camera"}
///     ``"model"``: poses in the model's base frame (synthetic data); ``"camera"``: in a
///     camera's frame, an unknown constant transform from the model's base (tracked data).
/// frame_names : sequence of str, optional
///     One label per frame (image names).
/// covariances : array_like, shape (m, b, 6, 6), optional
///     Each pose's error covariance: of ``d = (wx, wy, wz, vx, vy, vz)`` with
///     ``measured = true @ D``, ``D`` the rigid transform of rotation vector ``w`` (rad) and
///     translation ``v`` (mm), both in the nail's own frame; units rad², rad·mm, mm². A matrix
///     of NaNs where none is known; any other must be symmetric positive definite and belong
///     to an observed pose.
#[pyclass(name = "Task", module = "handsynth", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyTask(pub Task);

#[pymethods]
impl PyTask {
    #[new]
    #[pyo3(signature = (branches, poses, pose_frame = "model", *, frame_names = None, covariances = None))]
    fn new(
        branches: Vec<String>,
        poses: ArrayIn<'_>,
        pose_frame: &str,
        frame_names: Option<Vec<String>>,
        covariances: Option<ArrayIn<'_>>,
    ) -> Result<Self> {
        let p = poses_from_array("poses", &branches, &poses)?;
        let m = p.first().map_or(0, Vec::len);
        let c = match &covariances {
            Some(c) => covariances_from_array("covariances", &branches, m, c)?,
            None => Vec::new(),
        };
        let mut t = Task::from_poses(branches, Vec::new());
        t.poses = p;
        t.covariances = c;
        t.pose_frame = POSE_FRAME.parse(pose_frame)?;
        t.frame_names = frame_names.unwrap_or_default();
        t.validate("task")?;
        Ok(Self(t))
    }

    /// Branch names, in the order of the poses' second axis.
    #[getter]
    fn branches(&self) -> Vec<String> {
        self.0.branches.clone()
    }

    /// Number of frames ``m``.
    #[getter]
    fn n_frames(&self) -> usize {
        self.0.n_frames()
    }

    /// ``"model"`` or ``"camera"``: the frame the poses are expressed in.
    #[getter]
    fn pose_frame(&self) -> &'static str {
        POSE_FRAME.name(self.0.pose_frame)
    }

    /// Per-frame labels (empty when none were given).
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.0.frame_names.clone()
    }

    /// The poses, shape (m, b, 4, 4); NaN matrices where not observed.
    #[getter]
    fn poses<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let (m, b) = (self.0.n_frames(), self.0.branches.len());
        let mut data = Vec::with_capacity(m * b * 16);
        for f in 0..m {
            for k in 0..b {
                match self.0.poses[k][f] {
                    Some(q) => data.extend(arrays::matrix_rows(&q)),
                    None => data.extend([f64::NAN; 16]),
                }
            }
        }
        arrays::to_py(py, data, &[m, b, 4, 4])
    }

    /// Each pose's error covariance, shape (m, b, 6, 6), in the nail's own frame (order
    /// ``wx, wy, wz`` in rad, ``vx, vy, vz`` in mm; see the class docs); NaN matrices where
    /// none is known (everywhere when the task has none).
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let (m, b) = (self.0.n_frames(), self.0.branches.len());
        let mut data = Vec::with_capacity(m * b * 36);
        for f in 0..m {
            for k in 0..b {
                match self.0.covariance(k, f) {
                    Some(c) => data.extend(c.iter().flatten()),
                    None => data.extend([f64::NAN; 36]),
                }
            }
        }
        arrays::to_py(py, data, &[m, b, 6, 6])
    }

    /// Which poses were observed, a boolean array of shape (m, b).
    #[getter]
    fn observed<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<bool>>> {
        let (m, b) = (self.0.n_frames(), self.0.branches.len());
        let flags: Vec<bool> = (0..m)
            .flat_map(|f| (0..b).map(move |k| (f, k)))
            .map(|(f, k)| self.0.poses[k][f].is_some())
            .collect();
        let arr = numpy::PyArray1::from_vec(py, flags);
        Ok(arr.reshape(vec![m, b])?)
    }

    /// The model that generated the poses, when known (synthetic tasks).
    #[getter]
    fn truth_model(&self) -> Option<PyTreeModel> {
        self.0.truth.as_ref().map(|t| PyTreeModel(t.model.clone()))
    }

    /// The joint angles that generated the poses, shape (m, r), when known.
    #[getter]
    fn truth_angles<'py>(&self, py: Python<'py>) -> Result<Option<Bound<'py, PyArrayDyn<f64>>>> {
        let Some(t) = &self.0.truth else {
            return Ok(None);
        };
        let r = t.model.dof();
        let data: Vec<f64> = t.angles.iter().flatten().copied().collect();
        Ok(Some(arrays::to_py(py, data, &[t.angles.len(), r])?))
    }

    /// The same task with a ground truth attached: the generating ``model`` and its joint
    /// ``angles`` per frame, shape (m, r).
    fn with_truth(&self, model: &PyTreeModel, angles: ArrayIn<'_>) -> Result<Self> {
        let rows = arrays::rows("angles", &angles, model.0.dof())?;
        if !rows.batched {
            return Err(Error::value(format!(
                "angles: expected shape (m, {}), one row per frame",
                model.0.dof()
            )));
        }
        let dof = model.0.dof().max(1);
        let angles: Vec<Vec<f64>> = if model.0.dof() == 0 {
            vec![Vec::new(); rows.n]
        } else {
            rows.data.chunks_exact(dof).map(<[f64]>::to_vec).collect()
        };
        let mut t = self.0.clone();
        t.truth = Some(Truth {
            model: model.0.clone(),
            angles,
        });
        t.validate("task")?;
        Ok(Self(t))
    }

    /// Checks the schema, counts, pose validity and truth; raises HandsynthError.
    fn validate(&self) -> Result<()> {
        Ok(self.0.validate("task")?)
    }

    /// The task as ``handsynth.task/1`` JSON text.
    fn to_json(&self) -> String {
        handsynth_kinematics::io::task_to_json(&self.0)
    }

    /// A task from ``handsynth.task/1`` JSON text, validated.
    #[staticmethod]
    fn from_json(text: &str) -> Result<Self> {
        Ok(Self(handsynth_kinematics::io::task_from_json(
            text,
            std::path::Path::new("<string>"),
        )?))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyTask>()
            .map(|o| o.get().0 == self.0)
            .unwrap_or(false)
    }

    fn __repr__(&self) -> String {
        let seen: usize = self
            .0
            .poses
            .iter()
            .map(|b| b.iter().filter(|p| p.is_some()).count())
            .sum();
        format!(
            "Task(branches={:?}, frames={}, observed={seen}/{}, pose_frame={:?}, truth={})",
            self.0.branches,
            self.0.n_frames(),
            self.0.n_frames() * self.0.branches.len(),
            POSE_FRAME.name(self.0.pose_frame),
            self.0.truth.is_some()
        )
    }
}
