//! numpy <-> nalgebra conversions with shape checks that name the argument at fault.
//!
//! Inputs are taken as `PyArrayLike…<f64, AllowTypeChange>`, so lists, tuples and integer
//! arrays are accepted and converted by numpy; outputs are fresh C-contiguous `float64`
//! arrays. Inputs are copied into owned Rust values before any GIL release, so that no
//! Python thread can change them while Rust reads them.

use handsynth_dualquat::{DualQuat, Line};
use nalgebra::{Matrix3, Matrix4, Vector3};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::{Error, Result};

/// An array-like input of any shape, converted to `float64` by numpy when needed.
pub type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// A new `float64` array of `shape` holding `data` in C order.
pub fn to_py<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    shape: &[usize],
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| Error::value(format!("internal shape error: {e}")))?;
    Ok(a.into_pyarray(py))
}

/// The array's shape and its elements in C order (copied).
pub fn read(a: &ArrayIn<'_>) -> (Vec<usize>, Vec<f64>) {
    let v = a.as_array();
    (a.shape().to_vec(), v.iter().copied().collect())
}

pub fn shape_str(s: &[usize]) -> String {
    let parts: Vec<String> = s.iter().map(|d| d.to_string()).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// Refuses NaN and infinities, naming the argument and the flat index.
pub fn finite(what: &str, data: &[f64]) -> Result<()> {
    match data.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::value(format!(
            "{what}: element {i} is {} (must be finite)",
            data[i]
        ))),
    }
}

/// A fixed-length vector, e.g. a point `(3,)` or quaternion `(4,)`.
pub fn fixed<const N: usize>(what: &str, a: &ArrayIn<'_>) -> Result<[f64; N]> {
    let (shape, data) = read(a);
    if shape != [N] {
        return Err(Error::value(format!(
            "{what}: expected shape ({N},), got {}",
            shape_str(&shape)
        )));
    }
    finite(what, &data)?;
    let mut out = [0.0; N];
    out.copy_from_slice(&data);
    Ok(out)
}

/// A 3-vector.
pub fn vec3(what: &str, a: &ArrayIn<'_>) -> Result<Vector3<f64>> {
    let [x, y, z] = fixed::<3>(what, a)?;
    Ok(Vector3::new(x, y, z))
}

/// A `(3, 3)` matrix.
pub fn mat3(what: &str, a: &ArrayIn<'_>) -> Result<Matrix3<f64>> {
    let (shape, data) = read(a);
    if shape != [3, 3] {
        return Err(Error::value(format!(
            "{what}: expected shape (3, 3), got {}",
            shape_str(&shape)
        )));
    }
    Ok(Matrix3::from_row_slice(&data))
}

/// A `(4, 4)` matrix (non-finite entries are left to `DualQuat::try_from_matrix4` to refuse).
pub fn mat4(what: &str, a: &ArrayIn<'_>) -> Result<Matrix4<f64>> {
    let (shape, data) = read(a);
    if shape != [4, 4] {
        return Err(Error::value(format!(
            "{what}: expected shape (4, 4), got {}",
            shape_str(&shape)
        )));
    }
    Ok(Matrix4::from_row_slice(&data))
}

/// Rows of a fixed width `W`: shape `(W,)` (one row, `batched = false`) or `(N, W)`.
pub struct Rows {
    /// Elements in C order, `n * width`.
    pub data: Vec<f64>,
    /// Number of rows.
    pub n: usize,
    /// False when the input was a single `(W,)` row.
    pub batched: bool,
}

/// Reads `(W,)` or `(N, W)`, finite.
pub fn rows(what: &str, a: &ArrayIn<'_>, width: usize) -> Result<Rows> {
    let (shape, data) = read(a);
    let (n, batched) = match shape.as_slice() {
        [w] if *w == width => (1, false),
        [n, w] if *w == width => (*n, true),
        _ => {
            return Err(Error::value(format!(
                "{what}: expected shape ({width},) or (N, {width}), got {}",
                shape_str(&shape)
            )))
        }
    };
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        let at = if batched {
            format!("row {}, column {}", i / width, i % width)
        } else {
            format!("element {i}")
        };
        return Err(Error::value(format!(
            "{what}: {at} is {} (must be finite)",
            data[i]
        )));
    }
    Ok(Rows { data, n, batched })
}

/// `[dir, moment]` rows `(r, 6)` as Plücker lines, refusing rows that violate eq. (4.8)
/// (`|s| = 1`, `s·s⁰ = 0`) by more than `1e-6`.
pub fn lines(what: &str, a: &ArrayIn<'_>) -> Result<Vec<Line>> {
    let (shape, data) = read(a);
    if shape.len() != 2 || shape[1] != 6 {
        return Err(Error::value(format!(
            "{what}: expected shape (r, 6) of Plücker rows [direction, moment], got {}",
            shape_str(&shape)
        )));
    }
    finite(what, &data)?;
    data.chunks_exact(6)
        .enumerate()
        .map(|(i, c)| {
            let d = Vector3::new(c[0], c[1], c[2]);
            let m = Vector3::new(c[3], c[4], c[5]);
            let (n, o) = ((d.norm() - 1.0).abs(), d.dot(&m).abs());
            if n > 1e-6 || o > 1e-6 * m.norm().max(1.0) {
                return Err(Error::value(format!(
                    "{what}: row {i} is not a Plücker line (|s| - 1 = {n:.2e}, s·s0 = {o:.2e}); \
                     use Line.from_plucker to project arbitrary rows"
                )));
            }
            Line::try_from_plucker(&d, &m)
                .ok_or_else(|| Error::value(format!("{what}: row {i} has a zero direction")))
        })
        .collect()
}

/// Lines as an `(r, 6)` array of `[direction, moment]` rows.
pub fn lines_to_py<'py>(py: Python<'py>, ls: &[Line]) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let data: Vec<f64> = ls.iter().flat_map(|l| l.to_array()).collect();
    to_py(py, data, &[ls.len(), 6])
}

/// Row-major elements of a pose's 4×4 matrix.
pub fn matrix_rows(q: &DualQuat) -> [f64; 16] {
    let m = q.to_matrix4();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[4 * r + c] = m[(r, c)];
        }
    }
    out
}

/// Poses as `(..., 4, 4)` homogeneous matrices; `lead` is the shape before the two 4s.
pub fn poses_to_py<'py>(
    py: Python<'py>,
    poses: &[DualQuat],
    lead: &[usize],
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let data: Vec<f64> = poses.iter().flat_map(matrix_rows).collect();
    let mut shape = lead.to_vec();
    shape.extend([4, 4]);
    to_py(py, data, &shape)
}
