//! `TreeModel`, the nominal hand and forward kinematics of `handsynth-kinematics`.

use handsynth_kinematics::{self as hk, TreeModel};
use numpy::PyArrayDyn;
use pyo3::prelude::*;

use crate::arrays::{self, ArrayIn, Rows};
use crate::dq::PyDualQuat;
use crate::error::{Error, Result};

/// A tree of revolute joints: a common chain shared by every branch (the wrist), then one
/// serial chain per branch (the fingers), each ending in a tool (the nail) (thesis §4.3,
/// Fig. 4.2).
///
/// Joint order everywhere (angle vectors, axis arrays, files): the common joints, then each
/// branch's joints in branch order, each proximal to distal. Axes are Plücker lines in the
/// reference configuration (all angles zero); lengths in mm, angles in rad.
///
/// Build one with :func:`nominal_hand`, or from a model file; change axes with
/// :meth:`with_axes`.
#[pyclass(name = "TreeModel", module = "handsynth", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyTreeModel(pub TreeModel);

impl PyTreeModel {
    /// Joint configurations for this model: `(r,)` or `(N, r)`.
    fn configs(&self, what: &str, q: &ArrayIn<'_>) -> Result<Rows> {
        arrays::rows(what, q, self.0.dof())
    }

    fn branch_of(&self, branch: &Bound<'_, PyAny>) -> Result<usize> {
        if let Ok(k) = branch.extract::<usize>() {
            if k < self.0.n_branches() {
                return Ok(k);
            }
            return Err(Error::value(format!(
                "branch index {k} out of range: the model has {} branches",
                self.0.n_branches()
            )));
        }
        let name: String = branch.extract()?;
        self.0.branch_index(&name).ok_or_else(|| {
            Error::Kinematics(hk::Error::UnknownBranch {
                name,
                known: self.0.branches.iter().map(|b| b.name.clone()).collect(),
            })
        })
    }
}

#[pymethods]
impl PyTreeModel {
    /// A human-readable name.
    #[getter]
    fn name(&self) -> String {
        self.0.name.clone()
    }

    /// Branch names, in branch order.
    #[getter]
    fn branches(&self) -> Vec<String> {
        self.0.branches.iter().map(|b| b.name.clone()).collect()
    }

    /// Number of joints (degrees of freedom), ``r``.
    #[getter]
    fn dof(&self) -> usize {
        self.0.dof()
    }

    /// Number of branches, ``b``.
    #[getter]
    fn n_branches(&self) -> usize {
        self.0.n_branches()
    }

    /// Number of joints in the common chain.
    #[getter]
    fn n_common(&self) -> usize {
        self.0.common.len()
    }

    /// Joints per branch (without the common chain), the thesis's ``v``.
    #[getter]
    fn joints_per_branch(&self) -> Vec<usize> {
        self.0.joints_per_branch()
    }

    /// Joint names in the global order, qualified by chain (``common/FE``, ``index/PIP-FE``).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.0.qualified_joint_names()
    }

    /// Joint axes in the reference configuration, shape (r, 6): rows ``[direction, moment]``.
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::lines_to_py(py, &self.0.axes())
    }

    /// Lower joint limits (rad), shape (r,).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let (lo, _) = self.0.limits();
        let n = lo.len();
        arrays::to_py(py, lo, &[n])
    }

    /// Upper joint limits (rad), shape (r,).
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let (_, hi) = self.0.limits();
        let n = hi.len();
        arrays::to_py(py, hi, &[n])
    }

    /// Tool (nail) poses in the reference configuration, shape (b, 4, 4).
    #[getter]
    fn tools<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let t: Vec<_> = self.0.branches.iter().map(|b| b.tool).collect();
        arrays::poses_to_py(py, &t, &[t.len()])
    }

    /// The tool (nail) pose of one branch (index or name) in the reference configuration.
    fn tool(&self, branch: &Bound<'_, PyAny>) -> Result<PyDualQuat> {
        let k = self.branch_of(branch)?;
        Ok(PyDualQuat(self.0.branches[k].tool))
    }

    /// Global joint indices of a branch's chain (the common joints, then its own).
    fn chain_indices(&self, branch: &Bound<'_, PyAny>) -> Result<Vec<usize>> {
        let k = self.branch_of(branch)?;
        Ok(self.0.chain_indices(k))
    }

    /// Checks names, counts and numbers; raises HandsynthError naming what is wrong.
    fn validate(&self) -> Result<()> {
        Ok(self.0.validate()?)
    }

    /// The same model with every axis replaced.
    ///
    /// Parameters
    /// ----------
    /// axes : array_like, shape (r, 6)
    ///     Plücker rows ``[direction, moment]`` (unit direction, moment orthogonal to it).
    fn with_axes(&self, axes: ArrayIn<'_>) -> Result<Self> {
        let ls = arrays::lines("axes", &axes)?;
        let m = self.0.with_axes(&ls).ok_or_else(|| {
            Error::value(format!(
                "axes: {} rows for a model of {} joints",
                ls.len(),
                self.0.dof()
            ))
        })?;
        Ok(Self(m))
    }

    /// The sub-model with only the named branches (in the given order), the common chain kept.
    fn select_branches(&self, names: Vec<String>) -> Result<Self> {
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        Ok(Self(self.0.select_branches(&refs)?))
    }

    /// The same mechanism with configuration ``q`` (shape (r,)) as its reference: axes and
    /// tools moved to ``q``, limits shifted by ``-q`` (thesis §4.10).
    fn reconfigured(&self, q: ArrayIn<'_>) -> Result<Self> {
        let r = self.configs("q", &q)?;
        if r.batched {
            return Err(Error::value(format!(
                "q: expected shape ({},), one configuration",
                self.0.dof()
            )));
        }
        Ok(Self(hk::reconfigured(&self.0, &r.data)))
    }

    /// Nail poses of every branch; see :func:`fk_all`.
    fn fk_all<'py>(&self, py: Python<'py>, q: ArrayIn<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        fk_all(py, self, q)
    }

    /// Joint axes at configurations; see :func:`axes_at`.
    fn axes_at<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'py>,
    ) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        axes_at(py, self, q)
    }

    /// The model as ``handsynth.model/1`` JSON text.
    fn to_json(&self) -> String {
        handsynth_kinematics::io::model_to_json(&self.0)
    }

    /// A model from ``handsynth.model/1`` JSON text (or a task's truth model).
    #[staticmethod]
    fn from_json(text: &str) -> Result<Self> {
        Ok(Self(handsynth_kinematics::io::model_from_json(
            text,
            std::path::Path::new("<string>"),
        )?))
    }

    /// The model as URDF text (revolute joints with their limits; the nails as fixed links).
    fn to_urdf(&self) -> Result<String> {
        Ok(handsynth_kinematics::io::urdf::model_to_urdf(&self.0)?)
    }

    /// A model from URDF text (a tree of revolute joints, as :meth:`to_urdf` writes).
    #[staticmethod]
    fn from_urdf(text: &str) -> Result<Self> {
        Ok(Self(handsynth_kinematics::io::urdf::model_from_urdf(
            text,
            std::path::Path::new("<string>"),
        )?))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyTreeModel>()
            .map(|o| o.get().0 == self.0)
            .unwrap_or(false)
    }

    fn __repr__(&self) -> String {
        format!(
            "TreeModel(name={:?}, common={}, branches={:?}, dof={})",
            self.0.name,
            self.0.common.len(),
            self.0
                .branches
                .iter()
                .map(|b| format!("{}:{}", b.name, b.joints.len()))
                .collect::<Vec<_>>(),
            self.0.dof()
        )
    }
}

/// The nominal 26-DoF hand of thesis Tables 2.2-2.6: wrist FE, AA, PS, then index (4),
/// middle (4), third (5), fourth (5) and thumb (5) joints.
#[pyfunction]
pub fn nominal_hand() -> PyTreeModel {
    PyTreeModel(hk::nominal_hand())
}

/// Forward kinematics (product of exponentials, thesis eqs. 4.27, 4.28): the nail pose
/// ``base_from_nail`` of every branch.
///
/// Parameters
/// ----------
/// model : TreeModel
/// q : array_like, shape (r,) or (N, r)
///     Joint angles (rad) relative to the reference configuration, global joint order.
///
/// Returns
/// -------
/// ndarray, shape (b, 4, 4) for one configuration or (N, b, 4, 4) for a batch: homogeneous
/// matrices, in branch order. The GIL is released while computing.
#[pyfunction]
pub fn fk_all<'py>(
    py: Python<'py>,
    model: &PyTreeModel,
    q: ArrayIn<'py>,
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let r = model.configs("q", &q)?;
    let m = &model.0;
    let dof = m.dof().max(1);
    let poses: Vec<_> = py.detach(|| {
        if m.dof() == 0 {
            (0..r.n).flat_map(|_| hk::fk_all(m, &[])).collect()
        } else {
            r.data
                .chunks_exact(dof)
                .flat_map(|c| hk::fk_all(m, c))
                .collect()
        }
    });
    let b = m.n_branches();
    if r.batched {
        arrays::poses_to_py(py, &poses, &[r.n, b])
    } else {
        arrays::poses_to_py(py, &poses, &[b])
    }
}

/// The joint axes at configurations: joint ``i`` moved by the joints before it in its chain.
///
/// Parameters
/// ----------
/// model : TreeModel
/// q : array_like, shape (r,) or (N, r)
///
/// Returns
/// -------
/// ndarray, shape (r, 6) or (N, r, 6): Plücker rows ``[direction, moment]``.
#[pyfunction]
pub fn axes_at<'py>(
    py: Python<'py>,
    model: &PyTreeModel,
    q: ArrayIn<'py>,
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let r = model.configs("q", &q)?;
    let m = &model.0;
    let dof = m.dof();
    let data: Vec<f64> = py.detach(|| {
        if dof == 0 {
            Vec::new()
        } else {
            r.data
                .chunks_exact(dof)
                .flat_map(|c| hk::axes_at(m, c))
                .flat_map(|l| l.to_array())
                .collect()
        }
    });
    if r.batched {
        arrays::to_py(py, data, &[r.n, dof, 6])
    } else {
        arrays::to_py(py, data, &[dof, 6])
    }
}
