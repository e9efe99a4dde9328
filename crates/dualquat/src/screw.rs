//! Screws, the exponential map and its inverse (thesis §4.4, §4.9, eqs. 4.24-4.26).

use nalgebra::Vector3;

use crate::{DualQuat, Line};

/// Below this `sin(θ/2)` a displacement's rotation is treated as zero in [`DualQuat::log`].
pub const LOG_SMALL_ANGLE: f64 = 1e-12;

/// A finite screw motion: a rotation `angle` (rad) about `axis` together with a translation
/// `translation` (mm) along it (Chasles, thesis §4.4). Its dual angle is
/// `θ̂ = angle + ε translation`.
///
/// * revolute joint: `translation = 0`;
/// * prismatic joint: `angle = 0` (only the axis's direction matters);
/// * general screw of pitch `h`: `translation = h · angle`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ScrewMotion {
    /// The screw axis.
    pub axis: Line,
    /// Rotation about the axis, rad.
    pub angle: f64,
    /// Translation along the axis, mm.
    pub translation: f64,
}

impl ScrewMotion {
    /// A rotation of `angle` about `axis`.
    pub fn revolute(axis: Line, angle: f64) -> Self {
        Self {
            axis,
            angle,
            translation: 0.0,
        }
    }

    /// A translation of `distance` along `axis`.
    pub fn prismatic(axis: Line, distance: f64) -> Self {
        Self {
            axis,
            angle: 0.0,
            translation: distance,
        }
    }

    /// A screw motion of pitch `pitch` (mm/rad): `translation = pitch · angle`.
    pub fn with_pitch(axis: Line, angle: f64, pitch: f64) -> Self {
        Self {
            axis,
            angle,
            translation: pitch * angle,
        }
    }

    /// The pitch `translation / angle`; infinite for a pure translation.
    pub fn pitch(&self) -> f64 {
        if self.angle == 0.0 {
            f64::INFINITY
        } else {
            self.translation / self.angle
        }
    }

    /// The exponential map `e^{θ̂/2 S} = cos(θ̂/2) + sin(θ̂/2) S` (eq. 4.25) with dual-number
    /// sine and cosine: `cos(θ̂/2) = cos(θ/2) − ε d/2 sin(θ/2)` and
    /// `sin(θ̂/2) = sin(θ/2) + ε d/2 cos(θ/2)`.
    pub fn exp(&self) -> DualQuat {
        let (s, c) = (0.5 * self.angle).sin_cos();
        let h = 0.5 * self.translation;
        let dir = self.axis.direction();
        let m = self.axis.moment();
        let real = nalgebra::Quaternion::new(c, s * dir.x, s * dir.y, s * dir.z);
        let dv = m * s + dir * (h * c);
        let dual = nalgebra::Quaternion::new(-h * s, dv.x, dv.y, dv.z);
        DualQuat::new(real, dual)
    }

    /// This motion scaled by `t`: angle and translation multiplied, the axis kept. For a unit
    /// `Q = exp(S)`, `exp(t S)` is `Qᵗ`.
    pub fn scaled(&self, t: f64) -> Self {
        Self {
            axis: self.axis,
            angle: self.angle * t,
            translation: self.translation * t,
        }
    }
}

/// The revolute joint displacement `e^{θ/2 S} = cos(θ/2) + sin(θ/2) S` (eq. 4.26): the hot
/// path of forward kinematics.
#[inline]
pub fn exp_revolute(axis: &Line, angle: f64) -> DualQuat {
    let (s, c) = (0.5 * angle).sin_cos();
    let d = axis.direction();
    let m = axis.moment();
    DualQuat::new(
        nalgebra::Quaternion::new(c, s * d.x, s * d.y, s * d.z),
        nalgebra::Quaternion::new(0.0, s * m.x, s * m.y, s * m.z),
    )
}

impl DualQuat {
    /// The logarithm of a unit dual quaternion: its screw axis, angle in `[0, π]` and
    /// translation, such that `log(Q).exp()` is `Q` up to sign.
    ///
    /// A pure translation gives `angle = 0` and an axis through the origin along the
    /// translation; the identity gives angle and translation zero about the z axis.
    pub fn log(&self) -> ScrewMotion {
        let q = if self.real.w < 0.0 { -*self } else { *self };
        let v = Vector3::new(q.real.i, q.real.j, q.real.k);
        let sn = v.norm();
        let cs = q.real.w;
        if sn < LOG_SMALL_ANGLE {
            let t = q.translation();
            let tn = t.norm();
            return if tn == 0.0 {
                ScrewMotion::prismatic(Line::from_point_dir(&Vector3::zeros(), &Vector3::z()), 0.0)
            } else {
                ScrewMotion::prismatic(Line::from_point_dir(&Vector3::zeros(), &t), tn)
            };
        }
        let angle = 2.0 * sn.atan2(cs);
        let s = v / sn;
        let d = -2.0 * q.dual.w / sn;
        let dv = Vector3::new(q.dual.i, q.dual.j, q.dual.k);
        let m = (dv - s * (0.5 * d * cs)) / sn;
        let axis = Line::from_plucker_unchecked(s, m - s * s.dot(&m));
        ScrewMotion {
            axis,
            angle,
            translation: d,
        }
    }

    /// `Qᵗ = exp(t log Q)` for a unit dual quaternion.
    pub fn powf(&self, t: f64) -> DualQuat {
        self.log().scaled(t).exp()
    }
}

/// Screw linear interpolation `ScLERP(a, b, t) = a (a⁻¹ b)ᵗ`, with `b`'s sign chosen nearest
/// `a` so the path is the short one. `t = 0` gives `a`, `t = 1` gives `b` (up to sign).
pub fn sclerp(a: &DualQuat, b: &DualQuat, t: f64) -> DualQuat {
    let b = b.aligned_to(a);
    let rel = a.inverse_unit() * b;
    *a * rel.powf(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose_distance;
    use approx::assert_relative_eq;
    use core::f64::consts::PI;

    fn close(a: &DualQuat, b: &DualQuat, tol: f64) {
        let b = b.aligned_to(a);
        for (x, y) in a.to_array().iter().zip(b.to_array()) {
            assert!((x - y).abs() < tol, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn revolute_matches_point_rotation() {
        // Rotation by π/2 about the z-parallel line through (1, 0, 0).
        let axis = Line::from_point_dir(&Vector3::new(1.0, 0.0, 0.0), &Vector3::z());
        let q = exp_revolute(&axis, PI / 2.0);
        let p = q.transform_point(&Vector3::new(2.0, 0.0, 0.0));
        assert_relative_eq!(p, Vector3::new(1.0, 1.0, 0.0), epsilon = 1e-14);
        close(&q, &ScrewMotion::revolute(axis, PI / 2.0).exp(), 1e-15);
    }

    #[test]
    fn prismatic_translates() {
        let axis = Line::from_point_dir(&Vector3::new(5.0, 5.0, 0.0), &Vector3::x());
        let q = ScrewMotion::prismatic(axis, 3.0).exp();
        assert_relative_eq!(
            q.translation(),
            Vector3::new(3.0, 0.0, 0.0),
            epsilon = 1e-14
        );
        let l = q.log();
        assert_relative_eq!(l.translation, 3.0, epsilon = 1e-14);
        assert_relative_eq!(l.angle, 0.0);
    }

    #[test]
    fn curated_log_exp_edge_cases() {
        let axis =
            Line::from_point_dir(&Vector3::new(1.0, -2.0, 0.5), &Vector3::new(0.3, 0.4, 0.5));
        for &angle in &[0.0, 1e-4, 1e-8, 0.5, PI - 1e-6, PI] {
            for &tr in &[0.0, 1e-3, 2.0, -7.0] {
                let q = ScrewMotion {
                    axis,
                    angle,
                    translation: tr,
                }
                .exp();
                let back = q.log().exp();
                let (a, d) = pose_distance(&q, &back);
                assert!(a < 1e-9 && d < 1e-9, "angle {angle} tr {tr}: {a} {d}");
            }
        }
        close(
            &DualQuat::identity().log().exp(),
            &DualQuat::identity(),
            1e-15,
        );
    }

    #[test]
    fn sclerp_endpoints_and_midpoint() {
        let axis = Line::from_point_dir(&Vector3::new(0.0, 1.0, 0.0), &Vector3::z());
        let a = DualQuat::identity();
        let b = ScrewMotion {
            axis,
            angle: 1.0,
            translation: 2.0,
        }
        .exp();
        close(&sclerp(&a, &b, 0.0), &a, 1e-14);
        close(&sclerp(&a, &b, 1.0), &b, 1e-14);
        let mid = ScrewMotion {
            axis,
            angle: 0.5,
            translation: 1.0,
        }
        .exp();
        close(&sclerp(&a, &b, 0.5), &mid, 1e-14);
        // The other sign of b gives the same path.
        close(&sclerp(&a, &-b, 0.5), &mid, 1e-14);
    }
}
