//! Conversions to and from 4×4 homogeneous matrices, nalgebra types and D-H link transforms.

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitDualQuaternion, UnitQuaternion,
    Vector3,
};

use crate::{DualQuat, Error};

/// Largest deviation of `RᵀR` from the identity accepted by [`DualQuat::try_from_matrix4`].
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

impl DualQuat {
    /// The 4×4 homogeneous matrix `[R t; 0 1]` of a unit dual quaternion.
    pub fn to_matrix4(&self) -> Matrix4<f64> {
        self.to_isometry().to_homogeneous()
    }

    /// From a 4×4 homogeneous matrix. Refused when a component is not finite, the last row is
    /// not `[0 0 0 1]`, or the rotation block is not orthonormal with determinant +1 (to
    /// [`ORTHONORMAL_TOLERANCE`]); the rotation is re-orthonormalised before conversion.
    pub fn try_from_matrix4(m: &Matrix4<f64>) -> Result<Self, Error> {
        if !m.iter().all(|c| c.is_finite()) {
            return Err(Error::NotFinite);
        }
        let last = m.fixed_view::<1, 4>(3, 0);
        if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs())
            > ORTHONORMAL_TOLERANCE
        {
            return Err(Error::BadLastRow {
                row: [last[0], last[1], last[2], last[3]],
            });
        }
        let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        Self::try_from_rotation_matrix(&r, &Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]))
    }

    /// From a rotation matrix and translation, with the checks of [`DualQuat::try_from_matrix4`].
    pub fn try_from_rotation_matrix(r: &Matrix3<f64>, t: &Vector3<f64>) -> Result<Self, Error> {
        if !r.iter().chain(t.iter()).all(|c| c.is_finite()) {
            return Err(Error::NotFinite);
        }
        let dev = (r.transpose() * r - Matrix3::identity()).abs().max();
        if dev > ORTHONORMAL_TOLERANCE {
            return Err(Error::NotOrthonormal { deviation: dev });
        }
        let det = r.determinant();
        if det < 0.0 {
            return Err(Error::ImproperRotation { determinant: det });
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(r));
        Ok(Self::from_rotation_translation(&rot, t))
    }

    /// As a nalgebra [`Isometry3`].
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.translation()), self.rotation())
    }

    /// From a nalgebra [`Isometry3`].
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Self::from_rotation_translation(&iso.rotation, &iso.translation.vector)
    }

    /// As nalgebra's [`UnitDualQuaternion`]: the same `real + ε ½ t real` convention, so a
    /// plain copy of both parts.
    pub fn to_nalgebra(&self) -> UnitDualQuaternion<f64> {
        UnitDualQuaternion::new_unchecked(nalgebra::DualQuaternion::from_real_and_dual(
            self.real, self.dual,
        ))
    }

    /// From nalgebra's [`UnitDualQuaternion`].
    pub fn from_nalgebra(q: &UnitDualQuaternion<f64>) -> Self {
        let q = q.as_ref();
        Self::new(q.real, q.dual)
    }

    /// The D-H link transform `Z(θ, d) X(α, a)` of thesis eq. (2.1): rotate `θ` about z,
    /// translate `d` along z, rotate `α` about the new x, translate `a` along it.
    pub fn dh(theta: f64, d: f64, alpha: f64, a: f64) -> Self {
        let z = Self::from_rotation_translation(
            &UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta),
            &Vector3::new(0.0, 0.0, d),
        );
        let x = Self::from_rotation_translation(
            &UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha),
            &Vector3::new(a, 0.0, 0.0),
        );
        z * x
    }
}

/// The D-H link transform `Z(θ, d) X(α, a)` (eq. 2.1) as a 4×4 matrix.
pub fn dh_matrix(theta: f64, d: f64, alpha: f64, a: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let z = Matrix4::new(
        ct, -st, 0.0, 0.0, st, ct, 0.0, 0.0, 0.0, 0.0, 1.0, d, 0.0, 0.0, 0.0, 1.0,
    );
    let x = Matrix4::new(
        1.0, 0.0, 0.0, a, 0.0, ca, -sa, 0.0, 0.0, sa, ca, 0.0, 0.0, 0.0, 0.0, 1.0,
    );
    z * x
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn dh_agrees_with_matrix() {
        let q = DualQuat::dh(0.3, 12.0, -1.1, 30.0);
        assert_relative_eq!(
            q.to_matrix4(),
            dh_matrix(0.3, 12.0, -1.1, 30.0),
            epsilon = 1e-12
        );
    }

    #[test]
    fn matrix_round_trip_and_refusals() {
        let q = DualQuat::dh(0.3, 12.0, -1.1, 30.0);
        let back = DualQuat::try_from_matrix4(&q.to_matrix4()).expect("valid");
        assert_relative_eq!(back.to_matrix4(), q.to_matrix4(), epsilon = 1e-12);
        let mut bad = q.to_matrix4();
        bad[(0, 0)] *= 2.0;
        assert!(matches!(
            DualQuat::try_from_matrix4(&bad),
            Err(Error::NotOrthonormal { .. })
        ));
        let mut mirror = Matrix4::identity();
        mirror[(2, 2)] = -1.0;
        assert!(matches!(
            DualQuat::try_from_matrix4(&mirror),
            Err(Error::ImproperRotation { .. })
        ));
        let mut nan = Matrix4::identity();
        nan[(1, 3)] = f64::NAN;
        assert!(matches!(
            DualQuat::try_from_matrix4(&nan),
            Err(Error::NotFinite)
        ));
    }

    #[test]
    fn nalgebra_round_trip() {
        let q = DualQuat::dh(0.7, -3.0, 0.4, 5.0);
        let n = q.to_nalgebra();
        let iso = n.to_isometry();
        assert_relative_eq!(iso.to_homogeneous(), q.to_matrix4(), epsilon = 1e-12);
        assert_eq!(DualQuat::from_nalgebra(&n), q);
        let back = DualQuat::from_isometry(&q.to_isometry());
        assert_relative_eq!(back.to_matrix4(), q.to_matrix4(), epsilon = 1e-12);
    }
}
