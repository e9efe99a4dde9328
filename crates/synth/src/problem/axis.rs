//! A joint axis as a point on the manifold of lines: unit direction and anchor point, its
//! tangent basis, retraction, and tangent coordinates relative to another axis.

use handsynth_dualquat::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use handsynth_dualquat::{DualQuat, Line};

/// A joint axis on its manifold: unit direction and an anchor point on the line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    /// Unit direction `s`.
    pub dir: Vector3<f64>,
    /// A point on the line (kept near the joint; moves only normal to `s`).
    pub point: Vector3<f64>,
}

impl Axis {
    /// From a line, anchored at its point nearest `near`.
    pub fn from_line(l: &Line, near: &Vector3<f64>) -> Self {
        Self {
            dir: *l.direction(),
            point: l.closest_point(near),
        }
    }

    /// The Plücker line `(s, p × s)`.
    pub fn line(&self) -> Line {
        Line::from_plucker_unchecked(self.dir, self.point.cross(&self.dir))
    }

    /// An orthonormal basis `(u, v)` of the plane normal to `s`, with `(u, v, s)`
    /// right-handed; a fixed function of `s`.
    pub fn tangent(&self) -> (Vector3<f64>, Vector3<f64>) {
        let s = self.dir;
        let a = s.iamin();
        let mut e = Vector3::zeros();
        e[a] = 1.0;
        let u = (e - s * s[a]).normalize();
        let v = s.cross(&u);
        (u, v)
    }

    /// The axis moved by the tangent step `d = [δ₀, δ₁, δ₂, δ₃]` (rad, rad, mm, mm).
    pub fn retract(&self, d: &[f64]) -> Axis {
        let (u, v) = self.tangent();
        let w = u * d[0] + v * d[1];
        let dir = (UnitQuaternion::from_scaled_axis(w) * self.dir).normalize();
        Axis {
            dir,
            point: self.point + u * d[2] + v * d[3],
        }
    }

    /// `∂(s, s⁰)/∂δ_a` at `δ = 0`, as pure dual quaternions.
    pub fn tangent_lines(&self) -> [DualQuat; 4] {
        let (u, v) = self.tangent();
        let s = self.dir;
        let p = self.point;
        let pure = |a: Vector3<f64>, b: Vector3<f64>| {
            DualQuat::new(
                Quaternion::new(0.0, a.x, a.y, a.z),
                Quaternion::new(0.0, b.x, b.y, b.z),
            )
        };
        let ds0 = u.cross(&s);
        let ds1 = v.cross(&s);
        [
            pure(ds0, p.cross(&ds0)),
            pure(ds1, p.cross(&ds1)),
            pure(Vector3::zeros(), u.cross(&s)),
            pure(Vector3::zeros(), v.cross(&s)),
        ]
    }

    /// Tangent coordinates of the line through `point` along `dir` relative to this axis:
    /// the sense-aligned direction change and the anchor's displacement, on this axis's
    /// basis ([`Axis::tangent`]).
    pub(crate) fn tangent_delta(&self, dir: &Vector3<f64>, point: &Vector3<f64>) -> [f64; 4] {
        let (u, v) = self.tangent();
        let sgn = if dir.dot(&self.dir) < 0.0 { -1.0 } else { 1.0 };
        let ds = dir * sgn - self.dir;
        let dp = point - self.point;
        [ds.dot(&u), ds.dot(&v), dp.dot(&u), dp.dot(&v)]
    }
}
