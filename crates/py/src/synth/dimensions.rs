//! System dimensions (`dims`, `tree_dims` and their `Dims` class).

use handsynth_synth::dims as hdims;
use pyo3::prelude::*;

use crate::kin::PyTreeModel;

/// System dimensions of the design equations (thesis §5.2, eqs. 5.1-5.5, Table 5.2).
#[pyclass(name = "Dims", module = "handsynth", frozen, get_all)]
pub struct PyDims {
    /// Branches ``b``.
    branches: usize,
    /// Unknown axes ``r``.
    dof: usize,
    /// Frames ``m`` these numbers are for.
    frames: usize,
    /// Independent unknowns ``n_x⁰ = r (4 + m − 1)``.
    nx0: usize,
    /// Independent equations ``n_f⁰ = 6 b (m − 1)``.
    nf0: usize,
    /// All unknowns ``n_x = r (6 + m − 1)`` (eq. 5.1).
    nx: usize,
    /// All equations ``n_f = 8 b (m − 1) + 2 r``.
    nf: usize,
    /// The fewest frames that determine the system (eq. 5.3); None when ``6 b <= r``.
    min_frames: Option<usize>,
    /// ``log10`` of the Bézout bound ``D`` (eq. 5.5).
    log10_bezout: f64,
}

impl From<hdims::Dims> for PyDims {
    fn from(d: hdims::Dims) -> Self {
        Self {
            branches: d.branches,
            dof: d.dof,
            frames: d.frames,
            nx0: d.nx0,
            nf0: d.nf0,
            nx: d.nx,
            nf: d.nf,
            min_frames: d.min_frames,
            log10_bezout: d.log10_bezout,
        }
    }
}

#[pymethods]
impl PyDims {
    fn __repr__(&self) -> String {
        let min = self
            .min_frames
            .map_or_else(|| "None".to_string(), |m| m.to_string());
        format!(
            "Dims(branches={}, dof={}, frames={}, nx0={}, nf0={}, nx={}, nf={}, min_frames={min}, log10_bezout={:.1})",
            self.branches, self.dof, self.frames, self.nx0, self.nf0, self.nx, self.nf,
            self.log10_bezout
        )
    }
}

/// System dimensions of fitting ``model`` (thesis §5.2, Table 5.2).
///
/// Parameters
/// ----------
/// model : TreeModel
///     Its common chain and branches give ``b``, ``r`` and the chain lengths.
/// frames : int, optional
///     ``m``; default the minimal number of frames (eq. 5.3), or 1 when none exists.
/// common_solved : bool
///     The common chain's axes are already known (not unknowns).
#[pyfunction]
#[pyo3(signature = (model, *, frames = None, common_solved = false))]
pub fn dims(model: &PyTreeModel, frames: Option<usize>, common_solved: bool) -> PyDims {
    let m = &model.0;
    hdims::tree_dims(
        m.common.len(),
        common_solved,
        &m.joints_per_branch(),
        frames,
    )
    .into()
}

/// System dimensions for a tree of ``common`` shared joints and branches of
/// ``branch_joints[k]`` own joints (thesis Table 5.2 rows); see :func:`dims`.
#[pyfunction]
#[pyo3(signature = (common, branch_joints, *, frames = None, common_solved = false))]
pub fn tree_dims(
    common: usize,
    branch_joints: Vec<usize>,
    frames: Option<usize>,
    common_solved: bool,
) -> PyDims {
    hdims::tree_dims(common, common_solved, &branch_joints, frames).into()
}
