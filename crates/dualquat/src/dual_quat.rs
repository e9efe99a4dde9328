//! Dual quaternions `Q = q + ε q⁰` (thesis §4.8.1).

use core::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::Line;

/// Tolerance under which a dual quaternion counts as unit (eqs. 4.12, 4.13).
pub const UNIT_TOLERANCE: f64 = 1e-9;

/// A dual quaternion `Q = q + ε q⁰` with real part `q` and dual part `q⁰`.
///
/// Both parts are nalgebra [`Quaternion`]s, whose storage order is `(i, j, k, w)`.
/// The thesis (eq. 4.11) writes the same eight numbers as
/// `{q1, q2, q3, q0} + ε {q4, q5, q6, q7}`, that is `real = q0 + q1 i + q2 j + q3 k` and
/// `dual = q7 + q4 i + q5 j + q6 k`; [`DualQuat::to_thesis`] and [`DualQuat::from_thesis`]
/// convert. The McCarthy basis `{1, e23, e31, e12, e41, e42, e43, e1234}` of eq. (4.10) is
/// `{1, i, j, k, εi, εj, εk, ε}`, so the product below reproduces Table 4.1.
///
/// A *unit* dual quaternion represents the rigid displacement "rotate by `r`, then translate
/// by `t`" as `Q = r + ε ½ t r` (`t` a pure quaternion). This is the same convention as
/// nalgebra's `UnitDualQuaternion`, so [`DualQuat::to_nalgebra`] is a plain copy.
/// `Q` and `-Q` are the same displacement (the double cover); every comparison in this crate
/// (`pose_distance`, [`DualQuat::aligned_to`]) takes care of that.
///
/// Lengths are millimetres throughout the project, angles radians.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DualQuat {
    /// Real part `q` (the rotation, for a unit dual quaternion).
    pub real: Quaternion<f64>,
    /// Dual part `q⁰` (`½ t q` for a unit dual quaternion).
    pub dual: Quaternion<f64>,
}

impl Default for DualQuat {
    fn default() -> Self {
        Self::identity()
    }
}

impl DualQuat {
    /// Builds a dual quaternion from its two parts.
    pub const fn new(real: Quaternion<f64>, dual: Quaternion<f64>) -> Self {
        Self { real, dual }
    }

    /// The identity displacement `1`.
    pub fn identity() -> Self {
        Self::new(Quaternion::identity(), Quaternion::new(0.0, 0.0, 0.0, 0.0))
    }

    /// All eight components zero.
    pub fn zero() -> Self {
        let z = Quaternion::new(0.0, 0.0, 0.0, 0.0);
        Self::new(z, z)
    }

    /// From the thesis's component order `[q1, q2, q3, q0, q4, q5, q6, q7]` (eq. 4.11).
    pub fn from_thesis(c: [f64; 8]) -> Self {
        Self::new(
            Quaternion::new(c[3], c[0], c[1], c[2]),
            Quaternion::new(c[7], c[4], c[5], c[6]),
        )
    }

    /// To the thesis's component order `[q1, q2, q3, q0, q4, q5, q6, q7]` (eq. 4.11).
    pub fn to_thesis(&self) -> [f64; 8] {
        let (r, d) = (&self.real, &self.dual);
        [r.i, r.j, r.k, r.w, d.i, d.j, d.k, d.w]
    }

    /// The eight components as `[real.w, real.i, real.j, real.k, dual.w, dual.i, dual.j, dual.k]`.
    pub fn to_array(&self) -> [f64; 8] {
        let (r, d) = (&self.real, &self.dual);
        [r.w, r.i, r.j, r.k, d.w, d.i, d.j, d.k]
    }

    /// Inverse of [`DualQuat::to_array`].
    pub fn from_array(c: [f64; 8]) -> Self {
        Self::new(
            Quaternion::new(c[0], c[1], c[2], c[3]),
            Quaternion::new(c[4], c[5], c[6], c[7]),
        )
    }

    /// A pure rotation.
    pub fn from_rotation(r: &UnitQuaternion<f64>) -> Self {
        Self::new(*r.quaternion(), Quaternion::new(0.0, 0.0, 0.0, 0.0))
    }

    /// A pure translation `1 + ε ½ t`.
    pub fn from_translation(t: &Vector3<f64>) -> Self {
        Self::new(
            Quaternion::identity(),
            Quaternion::new(0.0, 0.5 * t.x, 0.5 * t.y, 0.5 * t.z),
        )
    }

    /// The displacement "rotate by `r`, then translate by `t`": `Q = r + ε ½ t r`.
    pub fn from_rotation_translation(r: &UnitQuaternion<f64>, t: &Vector3<f64>) -> Self {
        let q = *r.quaternion();
        let tq = Quaternion::new(0.0, t.x, t.y, t.z);
        Self::new(q, tq * q * 0.5)
    }

    /// The rotation of a unit dual quaternion (its real part, renormalised).
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::new_normalize(self.real)
    }

    /// The translation `t = 2 q⁰ q*` of a unit dual quaternion.
    pub fn translation(&self) -> Vector3<f64> {
        let t = self.dual * self.real.conjugate() * 2.0;
        Vector3::new(t.i, t.j, t.k)
    }

    /// Conjugation `Q* = q* + ε q⁰*` (eq. 4.14).
    pub fn conjugate(&self) -> Self {
        Self::new(self.real.conjugate(), self.dual.conjugate())
    }

    /// Conjugation `Q† = q* − ε q⁰*` (eq. 4.15), used by the point action.
    pub fn conjugate_dagger(&self) -> Self {
        Self::new(self.real.conjugate(), -self.dual.conjugate())
    }

    /// `Q Q*` as a dual number `(a, b)`, `a + ε b`: `a = |q|²`, `b = 2 q·q⁰`.
    /// A unit dual quaternion has `(1, 0)` (eqs. 4.12, 4.13).
    pub fn norm_squared(&self) -> (f64, f64) {
        (self.real.norm_squared(), 2.0 * self.real.dot(&self.dual))
    }

    /// True when eqs. (4.12) and (4.13) hold to `tol`.
    pub fn is_unit(&self, tol: f64) -> bool {
        let (a, b) = self.norm_squared();
        (a - 1.0).abs() <= tol && b.abs() <= tol
    }

    /// The nearest unit dual quaternion: scales the real part to unit length and removes from
    /// the dual part its component along the real part, so that `q·q⁰ = 0`.
    ///
    /// Returns `None` when the real part is zero (no rotation can be recovered).
    pub fn try_normalize(&self) -> Option<Self> {
        let n = self.real.norm();
        if n <= 0.0 || !n.is_finite() {
            return None;
        }
        let real = self.real / n;
        let dual = self.dual / n;
        let dual = dual - real * real.dot(&dual);
        Some(Self::new(real, dual))
    }

    /// [`DualQuat::try_normalize`], panicking on a zero real part.
    #[track_caller]
    pub fn normalize(&self) -> Self {
        self.try_normalize()
            .expect("cannot normalise a dual quaternion with a zero real part")
    }

    /// The general inverse `Q⁻¹ = Q* / (Q Q*)` (dual-number division); `None` when the real part
    /// is zero (such elements have no inverse, thesis §4.8.1).
    pub fn try_inverse(&self) -> Option<Self> {
        let (a, b) = self.norm_squared();
        if a <= 0.0 || !a.is_finite() {
            return None;
        }
        // 1 / (a + ε b) = 1/a − ε b/a².
        let (ia, ib) = (1.0 / a, -b / (a * a));
        let c = self.conjugate();
        Some(Self::new(c.real * ia, c.dual * ia + c.real * ib))
    }

    /// Inverse of a unit dual quaternion: its conjugate `Q*`. For a non-unit element use
    /// [`DualQuat::try_inverse`].
    pub fn inverse_unit(&self) -> Self {
        self.conjugate()
    }

    /// The Euclidean dot product of the eight components.
    pub fn dot(&self, other: &Self) -> f64 {
        self.real.dot(&other.real) + self.dual.dot(&other.dual)
    }

    /// The sum of squares of the eight components.
    pub fn coeff_norm_squared(&self) -> f64 {
        self.dot(self)
    }

    /// `self` or `-self`, whichever is nearer to `reference` in the eight components: the
    /// representative of the double cover to compare with `reference`.
    pub fn aligned_to(&self, reference: &Self) -> Self {
        if self.dot(reference) < 0.0 {
            -*self
        } else {
            *self
        }
    }

    /// Multiplies each component by `s`.
    pub fn scale(&self, s: f64) -> Self {
        Self::new(self.real * s, self.dual * s)
    }

    /// The point action f4G (eq. 4.17): `Q (1 + ε p) Q†`, i.e. `r p r* + t`.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation_part_apply(p) + self.translation()
    }

    /// Rotates a direction by the real part (no translation).
    pub fn transform_vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation_part_apply(v)
    }

    fn rotation_part_apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let q = self.real;
        let u = Vector3::new(q.i, q.j, q.k);
        let w = q.w;
        // r v r* for a unit r, without building quaternions.
        let t = u.cross(v) * 2.0;
        v + t * w + u.cross(&t)
    }

    /// The line action f2G (eq. 4.16): `Q L Q*`. The direction is rotated; the moment becomes
    /// `r s⁰ r* + t × (r s r*)`.
    pub fn transform_line(&self, l: &Line) -> Line {
        let d = self.rotation_part_apply(l.direction());
        let m = self.rotation_part_apply(l.moment()) + self.translation().cross(&d);
        Line::from_plucker_unchecked(d, m)
    }

    /// The pure dual quaternion `s + ε s⁰` of a line (thesis §4.8.1).
    pub fn from_line(l: &Line) -> Self {
        let (d, m) = (l.direction(), l.moment());
        Self::new(
            Quaternion::new(0.0, d.x, d.y, d.z),
            Quaternion::new(0.0, m.x, m.y, m.z),
        )
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|c| c.is_finite())
    }
}

impl Mul for DualQuat {
    type Output = DualQuat;
    /// The dual quaternion product `(a + ε a⁰)(b + ε b⁰) = ab + ε (a b⁰ + a⁰ b)` (Table 4.1).
    fn mul(self, rhs: DualQuat) -> DualQuat {
        DualQuat::new(
            self.real * rhs.real,
            self.real * rhs.dual + self.dual * rhs.real,
        )
    }
}

impl Mul<&DualQuat> for &DualQuat {
    type Output = DualQuat;
    fn mul(self, rhs: &DualQuat) -> DualQuat {
        *self * *rhs
    }
}

impl Add for DualQuat {
    type Output = DualQuat;
    fn add(self, rhs: DualQuat) -> DualQuat {
        DualQuat::new(self.real + rhs.real, self.dual + rhs.dual)
    }
}

impl Sub for DualQuat {
    type Output = DualQuat;
    fn sub(self, rhs: DualQuat) -> DualQuat {
        DualQuat::new(self.real - rhs.real, self.dual - rhs.dual)
    }
}

impl Neg for DualQuat {
    type Output = DualQuat;
    fn neg(self) -> DualQuat {
        DualQuat::new(-self.real, -self.dual)
    }
}

/// Rotation angle (rad, in `[0, π]`) and translation distance between two displacements,
/// independent of the sign of either (the double cover).
pub fn pose_distance(a: &DualQuat, b: &DualQuat) -> (f64, f64) {
    let rel = a.inverse_unit() * *b;
    let w = rel.real.w.abs() / rel.real.norm().max(f64::MIN_POSITIVE);
    let angle = 2.0 * w.min(1.0).acos();
    let dt = (a.translation() - b.translation()).norm();
    (angle, dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn table_4_1_products() {
        // Basis elements in the thesis order {1, i, j, k, εi, εj, εk, ε}.
        let basis = |n: usize| {
            let mut c = [0.0; 8];
            // to_array order: [w, i, j, k, εw, εi, εj, εk]
            let idx = [0, 1, 2, 3, 5, 6, 7, 4][n];
            c[idx] = 1.0;
            DualQuat::from_array(c)
        };
        let (one, i, j, k, ei, ej, ek, e) = (
            basis(0),
            basis(1),
            basis(2),
            basis(3),
            basis(4),
            basis(5),
            basis(6),
            basis(7),
        );
        assert_eq!(i * i, -one);
        assert_eq!(i * j, k);
        assert_eq!(j * i, -k);
        assert_eq!(i * ei, -e);
        assert_eq!(i * ej, ek);
        assert_eq!(ei * ej, DualQuat::zero());
        assert_eq!(e * i, ei);
        assert_eq!(ek * k, -e);
    }

    #[test]
    fn thesis_order_round_trip() {
        let c = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
        let q = DualQuat::from_thesis(c);
        assert_eq!(q.real.w, 4.0);
        assert_eq!(q.dual.w, 8.0);
        assert_eq!(q.to_thesis(), c);
    }

    #[test]
    fn translation_of_point_eq_4_18() {
        let t = Vector3::new(1.0, -2.0, 3.0);
        let p = Vector3::new(0.5, 0.25, -1.0);
        let q = DualQuat::from_translation(&t);
        // Algebraic action Q P Q†.
        let pp = DualQuat::new(Quaternion::identity(), Quaternion::new(0.0, p.x, p.y, p.z));
        let r = q * pp * q.conjugate_dagger();
        assert_relative_eq!(r.dual.i, p.x + t.x, epsilon = 1e-15);
        assert_relative_eq!(q.transform_point(&p), p + t, epsilon = 1e-15);
    }

    #[test]
    fn inverse_of_non_unit() {
        let q = DualQuat::from_array([1.0, 0.2, -0.3, 0.5, 0.1, 0.7, -0.2, 0.4]);
        let inv = q.try_inverse().expect("invertible");
        let id = q * inv;
        for (a, b) in id.to_array().iter().zip(DualQuat::identity().to_array()) {
            assert_relative_eq!(*a, b, epsilon = 1e-14);
        }
        assert!(DualQuat::zero().try_inverse().is_none());
    }

    #[test]
    fn normalize_projects_onto_unit() {
        let q = DualQuat::from_array([1.0, 0.2, -0.3, 0.5, 0.1, 0.7, -0.2, 0.4]).normalize();
        assert!(q.is_unit(1e-14));
    }

    #[test]
    fn pose_distance_ignores_sign() {
        let r = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let q = DualQuat::from_rotation_translation(&r, &Vector3::new(1.0, 2.0, 3.0));
        let (a, d) = pose_distance(&q, &-q);
        assert!(a < 1e-7 && d < 1e-12);
    }
}
