//! `DualQuat`, `Line`, `ScrewMotion` and the screw functions of `handsynth-dualquat`.

use handsynth_dualquat::{self as hdq, DualQuat, Line, ScrewMotion};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::{PyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arrays::{self, ArrayIn};
use crate::error::{Error, Result};

fn q_arr(q: &Quaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Applies `f` to one `(3,)` point or to each row of `(N, 3)`, keeping the input's shape.
fn map_points<'py>(
    py: Python<'py>,
    what: &str,
    p: &ArrayIn<'py>,
    f: impl Fn(&Vector3<f64>) -> Vector3<f64> + Send + Sync,
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let r = arrays::rows(what, p, 3)?;
    let out: Vec<f64> = py.detach(|| {
        r.data
            .chunks_exact(3)
            .flat_map(|c| {
                let v = f(&Vector3::new(c[0], c[1], c[2]));
                [v.x, v.y, v.z]
            })
            .collect()
    });
    let shape: Vec<usize> = if r.batched { vec![r.n, 3] } else { vec![3] };
    arrays::to_py(py, out, &shape)
}

/// A dual quaternion ``Q = q + ε q⁰`` (thesis §4.8.1).
///
/// A *unit* dual quaternion is a rigid displacement "rotate by ``r``, then translate by
/// ``t``": ``Q = r + ε ½ t r``. ``Q`` and ``-Q`` are the same displacement. Products compose
/// right to left: in ``a * b``, ``b`` acts first. Lengths are millimetres, angles radians.
///
/// Parameters
/// ----------
/// components : array_like, shape (8,), optional
///     ``[w, x, y, z, εw, εx, εy, εz]``: the real part's scalar and vector, then the dual
///     part's (the order of :meth:`to_array`). Omitted: the identity. Any eight finite
///     numbers are accepted (general dual quaternions); use :meth:`normalized` or
///     :meth:`is_unit` for displacements.
#[pyclass(name = "DualQuat", module = "handsynth", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyDualQuat(pub DualQuat);

#[pymethods]
impl PyDualQuat {
    #[new]
    #[pyo3(signature = (components = None))]
    fn new(components: Option<ArrayIn<'_>>) -> Result<Self> {
        match components {
            None => Ok(Self(DualQuat::identity())),
            Some(c) => Ok(Self(DualQuat::from_array(arrays::fixed::<8>(
                "components",
                &c,
            )?))),
        }
    }

    /// The identity displacement.
    #[staticmethod]
    fn identity() -> Self {
        Self(DualQuat::identity())
    }

    /// The displacement "rotate by ``rotation``, then translate by ``translation``".
    ///
    /// Parameters
    /// ----------
    /// rotation : array_like, shape (4,) or (3, 3)
    ///     A quaternion ``[w, x, y, z]`` (normalised here; must be non-zero) or a rotation
    ///     matrix (must be orthonormal with determinant +1 to 1e-6).
    /// translation : array_like, shape (3,), optional
    ///     mm; default zero.
    #[staticmethod]
    #[pyo3(signature = (rotation, translation = None))]
    fn from_rotation_translation(
        rotation: ArrayIn<'_>,
        translation: Option<ArrayIn<'_>>,
    ) -> Result<Self> {
        let t = match translation {
            Some(t) => arrays::vec3("translation", &t)?,
            None => Vector3::zeros(),
        };
        if rotation.ndim() == 2 {
            let r = arrays::mat3("rotation", &rotation)?;
            return Ok(Self(DualQuat::try_from_rotation_matrix(&r, &t)?));
        }
        let [w, x, y, z] = arrays::fixed::<4>("rotation", &rotation)?;
        let q = Quaternion::new(w, x, y, z);
        if q.norm() == 0.0 {
            return Err(Error::value("rotation: the quaternion is zero"));
        }
        Ok(Self(DualQuat::from_rotation_translation(
            &UnitQuaternion::new_normalize(q),
            &t,
        )))
    }

    /// A pure translation ``1 + ε ½ t`` (``t`` in mm, shape (3,)).
    #[staticmethod]
    fn from_translation(translation: ArrayIn<'_>) -> Result<Self> {
        Ok(Self(DualQuat::from_translation(&arrays::vec3(
            "translation",
            &translation,
        )?)))
    }

    /// From a 4×4 homogeneous matrix ``[[R, t], [0, 1]]``.
    ///
    /// Raises HandsynthError when an entry is not finite, the last row is not
    /// ``[0, 0, 0, 1]``, or ``R`` is not a rotation (orthonormal, det +1, to 1e-6).
    #[staticmethod]
    fn from_matrix(matrix: ArrayIn<'_>) -> Result<Self> {
        let m = arrays::mat4("matrix", &matrix)?;
        Ok(Self(DualQuat::try_from_matrix4(&m)?))
    }

    /// From the thesis's component order ``[q1, q2, q3, q0, q4, q5, q6, q7]`` (eq. 4.11).
    #[staticmethod]
    fn from_thesis(components: ArrayIn<'_>) -> Result<Self> {
        Ok(Self(DualQuat::from_thesis(arrays::fixed::<8>(
            "components",
            &components,
        )?)))
    }

    /// The D-H link transform ``Rot_z(θ) Trans_z(d) Trans_x(a) Rot_x(α)`` (thesis §2.3).
    #[staticmethod]
    fn dh(theta: f64, d: f64, alpha: f64, a: f64) -> Self {
        Self(DualQuat::dh(theta, d, alpha, a))
    }

    /// The pure dual quaternion ``s + ε s⁰`` of a line (thesis §4.8.1).
    #[staticmethod]
    fn from_line(line: &PyLine) -> Self {
        Self(DualQuat::from_line(&line.0))
    }

    /// The real part ``[w, x, y, z]``, shape (4,).
    #[getter]
    fn real<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, q_arr(&self.0.real).to_vec(), &[4])
    }

    /// The dual part ``[w, x, y, z]``, shape (4,).
    #[getter]
    fn dual<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, q_arr(&self.0.dual).to_vec(), &[4])
    }

    /// The eight components ``[w, x, y, z, εw, εx, εy, εz]``, shape (8,).
    fn to_array<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, self.0.to_array().to_vec(), &[8])
    }

    /// The thesis's component order ``[q1, q2, q3, q0, q4, q5, q6, q7]`` (eq. 4.11), shape (8,).
    fn to_thesis<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, self.0.to_thesis().to_vec(), &[8])
    }

    /// The rotation as a unit quaternion ``[w, x, y, z]``, shape (4,).
    fn rotation<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, q_arr(self.0.rotation().quaternion()).to_vec(), &[4])
    }

    /// The rotation as a 3×3 matrix.
    fn rotation_matrix<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let m = self.0.rotation().to_rotation_matrix().into_inner();
        let data: Vec<f64> = (0..3)
            .flat_map(|r| (0..3).map(move |c| m[(r, c)]))
            .collect();
        arrays::to_py(py, data, &[3, 3])
    }

    /// The translation ``t = 2 q⁰ q*`` (mm), shape (3,).
    fn translation<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let t = self.0.translation();
        arrays::to_py(py, vec![t.x, t.y, t.z], &[3])
    }

    /// The 4×4 homogeneous matrix ``[[R, t], [0, 1]]``.
    fn to_matrix<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, arrays::matrix_rows(&self.0).to_vec(), &[4, 4])
    }

    /// Conjugate ``Q* = q* + ε q⁰*`` (eq. 4.14); the inverse of a unit dual quaternion.
    fn conjugate(&self) -> Self {
        Self(self.0.conjugate())
    }

    /// Conjugate ``Q† = q* − ε q⁰*`` (eq. 4.15), used by the point action.
    fn conjugate_dagger(&self) -> Self {
        Self(self.0.conjugate_dagger())
    }

    /// The general inverse ``Q* / (Q Q*)``; raises HandsynthError when the real part is zero.
    fn inverse(&self) -> Result<Self> {
        self.0
            .try_inverse()
            .map(Self)
            .ok_or_else(|| Error::value("a dual quaternion with a zero real part has no inverse"))
    }

    /// The nearest unit dual quaternion (real part scaled to 1, dual part made orthogonal to
    /// it); raises HandsynthError when the real part is zero.
    fn normalized(&self) -> Result<Self> {
        self.0
            .try_normalize()
            .map(Self)
            .ok_or_else(|| Error::value("cannot normalise a dual quaternion with a zero real part"))
    }

    /// True when ``Q Q* = 1`` to ``tol`` (eqs. 4.12, 4.13).
    #[pyo3(signature = (tol = hdq::UNIT_TOLERANCE))]
    fn is_unit(&self, tol: f64) -> bool {
        self.0.is_unit(tol)
    }

    /// ``Q Q*`` as the dual number ``(a, b)`` = ``(|q|², 2 q·q⁰)``.
    fn norm_squared(&self) -> (f64, f64) {
        self.0.norm_squared()
    }

    /// ``self`` or ``-self``, whichever is nearer ``reference`` component-wise (double cover).
    fn aligned_to(&self, reference: &PyDualQuat) -> Self {
        Self(self.0.aligned_to(&reference.0))
    }

    /// Moves points: ``r p r* + t`` (eq. 4.17).
    ///
    /// Parameters
    /// ----------
    /// points : array_like, shape (3,) or (N, 3)
    ///
    /// Returns
    /// -------
    /// ndarray of the input's shape.
    fn transform_points<'py>(
        &self,
        py: Python<'py>,
        points: ArrayIn<'py>,
    ) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let q = self.0;
        map_points(py, "points", &points, move |p| q.transform_point(p))
    }

    /// Rotates directions (no translation); shape (3,) or (N, 3), same shape out.
    fn transform_vectors<'py>(
        &self,
        py: Python<'py>,
        vectors: ArrayIn<'py>,
    ) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let q = self.0;
        map_points(py, "vectors", &vectors, move |p| q.transform_vector(p))
    }

    /// Moves a line: ``Q L Q*`` (eq. 4.16).
    fn transform_line(&self, line: &PyLine) -> PyLine {
        PyLine(self.0.transform_line(&line.0))
    }

    /// The screw of a unit dual quaternion: axis, angle in [0, π] and translation, such that
    /// ``log().exp()`` is this displacement up to sign.
    fn log(&self) -> PyScrewMotion {
        PyScrewMotion(self.0.log())
    }

    /// ``Q^t = exp(t log Q)`` of a unit dual quaternion.
    fn powf(&self, t: f64) -> Self {
        Self(self.0.powf(t))
    }

    /// The dual quaternion product; ``(a * b)`` applies ``b`` first. A float scales every
    /// component.
    fn __mul__(&self, other: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let py = other.py();
        if let Ok(o) = other.cast::<PyDualQuat>() {
            return Ok(Py::new(py, Self(self.0 * o.get().0))?.into_any());
        }
        if let Ok(s) = other.extract::<f64>() {
            return Ok(Py::new(py, Self(self.0.scale(s)))?.into_any());
        }
        Ok(py.NotImplemented())
    }

    fn __rmul__(&self, other: f64) -> Self {
        Self(self.0.scale(other))
    }

    fn __add__(&self, other: &PyDualQuat) -> Self {
        Self(self.0 + other.0)
    }

    fn __sub__(&self, other: &PyDualQuat) -> Self {
        Self(self.0 - other.0)
    }

    fn __neg__(&self) -> Self {
        Self(-self.0)
    }

    /// Exact equality of the eight components (``Q`` and ``-Q`` differ here; compare poses
    /// with :func:`pose_distance`).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyDualQuat>()
            .map(|o| o.get().0 == self.0)
            .unwrap_or(false)
    }

    fn __getnewargs__(&self) -> (Vec<f64>,) {
        (self.0.to_array().to_vec(),)
    }

    fn __repr__(&self) -> String {
        let c = self.0.to_array();
        format!(
            "DualQuat([{}, {}, {}, {}, {}, {}, {}, {}])",
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
        )
    }
}

/// A directed line in Plücker coordinates ``S = s + ε s⁰``: unit direction ``s`` and moment
/// ``s⁰ = c × s`` for any point ``c`` on it (thesis §4.7, eq. 4.6). ``L`` and ``-L`` are the
/// same set of points. Lengths in mm.
///
/// Parameters
/// ----------
/// point : array_like, shape (3,)
///     Any point on the line.
/// direction : array_like, shape (3,)
///     Non-zero; normalised here.
#[pyclass(name = "Line", module = "handsynth", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyLine(pub Line);

#[pymethods]
impl PyLine {
    #[new]
    fn new(point: ArrayIn<'_>, direction: ArrayIn<'_>) -> Result<Self> {
        let p = arrays::vec3("point", &point)?;
        let d = arrays::vec3("direction", &direction)?;
        Line::try_from_point_dir(&p, &d)
            .map(Self)
            .ok_or_else(|| Error::value("direction: must be non-zero"))
    }

    /// The line from ``a`` through ``b`` (the points must differ).
    #[staticmethod]
    fn from_points(a: ArrayIn<'_>, b: ArrayIn<'_>) -> Result<Self> {
        let a = arrays::vec3("a", &a)?;
        let b = arrays::vec3("b", &b)?;
        Line::try_from_points(&a, &b)
            .map(Self)
            .ok_or_else(|| Error::value("the two points coincide"))
    }

    /// From any direction and moment: the direction is normalised and the moment scaled with
    /// it and stripped of its component along it, so that ``|s| = 1`` and ``s·s⁰ = 0``.
    #[staticmethod]
    fn from_plucker(direction: ArrayIn<'_>, moment: ArrayIn<'_>) -> Result<Self> {
        let d = arrays::vec3("direction", &direction)?;
        let m = arrays::vec3("moment", &moment)?;
        Line::try_from_plucker(&d, &m)
            .map(Self)
            .ok_or_else(|| Error::value("direction: must be non-zero"))
    }

    /// The unit direction ``s``, shape (3,).
    #[getter]
    fn direction<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let d = self.0.direction();
        arrays::to_py(py, vec![d.x, d.y, d.z], &[3])
    }

    /// The moment ``s⁰``, shape (3,).
    #[getter]
    fn moment<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let m = self.0.moment();
        arrays::to_py(py, vec![m.x, m.y, m.z], &[3])
    }

    /// The point of the line nearest the origin, ``s × s⁰``, shape (3,).
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let p = self.0.point();
        arrays::to_py(py, vec![p.x, p.y, p.z], &[3])
    }

    /// The six Plücker coordinates ``[s, s⁰]``, shape (6,).
    fn to_array<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        arrays::to_py(py, self.0.to_array().to_vec(), &[6])
    }

    /// The same line with the opposite direction.
    fn flipped(&self) -> Self {
        Self(self.0.flipped())
    }

    /// ``self`` or its flip, whichever points the same way as ``reference``.
    fn aligned_to(&self, reference: &PyLine) -> Self {
        Self(self.0.aligned_to(&reference.0))
    }

    /// The points of the line nearest ``points``; shape (3,) or (N, 3), same shape out.
    fn closest_point<'py>(
        &self,
        py: Python<'py>,
        points: ArrayIn<'py>,
    ) -> Result<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.0;
        map_points(py, "points", &points, move |p| l.closest_point(p))
    }

    /// Distances (mm) from points to the line: a float for shape (3,), an (N,) array for (N, 3).
    fn distance_to_point<'py>(&self, py: Python<'py>, points: ArrayIn<'py>) -> Result<Py<PyAny>> {
        let r = arrays::rows("points", &points, 3)?;
        let d: Vec<f64> = r
            .data
            .chunks_exact(3)
            .map(|c| self.0.distance_to_point(&Vector3::new(c[0], c[1], c[2])))
            .collect();
        if r.batched {
            Ok(arrays::to_py(py, d, &[r.n])?.into_any().unbind())
        } else {
            Ok(pyo3::types::PyFloat::new(py, d[0]).into_any().unbind())
        }
    }

    /// Shortest distance (mm) between the two lines (length of their common normal).
    fn distance_to(&self, other: &PyLine) -> f64 {
        self.0.distance_to(&other.0)
    }

    /// Angle (rad, in [0, π/2]) between the directions, ignoring their sense.
    fn angle_to(&self, other: &PyLine) -> f64 {
        self.0.angle_to(&other.0)
    }

    /// The feet of the common normal ``(on self, on other)``, two (3,) arrays.
    #[allow(clippy::type_complexity)]
    fn common_normal<'py>(
        &self,
        py: Python<'py>,
        other: &PyLine,
    ) -> Result<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
        let (a, b) = self.0.common_normal(&other.0);
        Ok((
            arrays::to_py(py, vec![a.x, a.y, a.z], &[3])?,
            arrays::to_py(py, vec![b.x, b.y, b.z], &[3])?,
        ))
    }

    /// True when both are the same set of points: angle ≤ ``ang_tol`` (rad) and distance
    /// ≤ ``dist_tol`` (mm).
    #[pyo3(signature = (other, ang_tol = 1e-9, dist_tol = 1e-9))]
    fn same_line(&self, other: &PyLine, ang_tol: f64, dist_tol: f64) -> bool {
        self.0.same_line(&other.0, ang_tol, dist_tol)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyLine>()
            .map(|o| o.get().0 == self.0)
            .unwrap_or(false)
    }

    fn __repr__(&self) -> String {
        let a = self.0.to_array();
        format!(
            "Line(direction=[{}, {}, {}], moment=[{}, {}, {}])",
            a[0], a[1], a[2], a[3], a[4], a[5]
        )
    }
}

/// A finite screw motion: rotation ``angle`` (rad) about ``axis`` and translation
/// ``translation`` (mm) along it (Chasles, thesis §4.4); dual angle ``angle + ε translation``.
///
/// Parameters
/// ----------
/// axis : Line
/// angle : float
///     rad.
/// translation : float, optional
///     mm along the axis; default 0 (a revolute motion).
#[pyclass(name = "ScrewMotion", module = "handsynth", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyScrewMotion(pub ScrewMotion);

#[pymethods]
impl PyScrewMotion {
    #[new]
    #[pyo3(signature = (axis, angle, translation = 0.0))]
    fn new(axis: &PyLine, angle: f64, translation: f64) -> Result<Self> {
        arrays::finite("angle, translation", &[angle, translation])?;
        Ok(Self(ScrewMotion {
            axis: axis.0,
            angle,
            translation,
        }))
    }

    /// The screw axis.
    #[getter]
    fn axis(&self) -> PyLine {
        PyLine(self.0.axis)
    }

    /// Rotation about the axis, rad.
    #[getter]
    fn angle(&self) -> f64 {
        self.0.angle
    }

    /// Translation along the axis, mm.
    #[getter]
    fn translation(&self) -> f64 {
        self.0.translation
    }

    /// ``translation / angle`` (mm/rad); infinite for a pure translation.
    #[getter]
    fn pitch(&self) -> f64 {
        self.0.pitch()
    }

    /// The exponential map ``e^{θ̂/2 S}`` (eq. 4.25): the unit dual quaternion of this motion.
    fn exp(&self) -> PyDualQuat {
        PyDualQuat(self.0.exp())
    }

    /// This motion with angle and translation multiplied by ``t``.
    fn scaled(&self, t: f64) -> Self {
        Self(self.0.scaled(t))
    }

    fn __repr__(&self) -> String {
        format!(
            "ScrewMotion(axis={}, angle={}, translation={})",
            PyLine(self.0.axis).__repr__(),
            self.0.angle,
            self.0.translation
        )
    }
}

/// The revolute joint displacement ``e^{θ/2 S} = cos(θ/2) + sin(θ/2) S`` (thesis eq. 4.26).
///
/// Parameters
/// ----------
/// axis : Line
///     The joint axis.
/// angle : float
///     rad.
#[pyfunction]
pub fn exp_revolute(axis: &PyLine, angle: f64) -> PyDualQuat {
    PyDualQuat(hdq::exp_revolute(&axis.0, angle))
}

/// Screw linear interpolation ``a (a⁻¹ b)^t`` along the short path: ``t = 0`` gives ``a``,
/// ``t = 1`` gives ``b`` (up to sign).
#[pyfunction]
pub fn sclerp(a: &PyDualQuat, b: &PyDualQuat, t: f64) -> PyDualQuat {
    PyDualQuat(hdq::sclerp(&a.0, &b.0, t))
}

/// Rotation angle (rad, in [0, π]) and translation distance (mm) between two displacements,
/// independent of the sign of either (the double cover). Returns ``(angle, distance)``.
#[pyfunction]
pub fn pose_distance(a: &PyDualQuat, b: &PyDualQuat) -> (f64, f64) {
    hdq::pose_distance(&a.0, &b.0)
}

/// Product of revolute exponentials ``e^{θ₁/2 S₁} ⋯ e^{θₙ/2 Sₙ}`` (thesis eq. 4.28).
///
/// Parameters
/// ----------
/// axes : array_like, shape (n, 6)
///     Plücker rows ``[direction, moment]`` in the reference configuration.
/// angles : array_like, shape (n,)
///     rad, relative to the reference configuration.
#[pyfunction]
pub fn product_of_exponentials(axes: ArrayIn<'_>, angles: ArrayIn<'_>) -> Result<PyDualQuat> {
    let ls = arrays::lines("axes", &axes)?;
    let a = arrays::rows("angles", &angles, ls.len())?;
    if a.batched {
        return Err(Error::value(format!(
            "angles: expected shape ({},), one angle per axis",
            ls.len()
        )));
    }
    Ok(PyDualQuat(hdq::product_of_exponentials(&ls, &a.data)))
}
