//! proptest strategies for the types of this crate, shared with the crates above.

use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

use crate::{DualQuat, Line, ScrewMotion};

/// A vector with components in `[-r, r]`.
pub fn vector3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// A unit direction (rejecting near-zero draws).
pub fn direction() -> impl Strategy<Value = Vector3<f64>> {
    vector3(1.0)
        .prop_filter("non-zero", |v| v.norm() > 1e-3)
        .prop_map(|v| v.normalize())
}

/// A rotation, uniform enough for tests.
pub fn rotation() -> impl Strategy<Value = UnitQuaternion<f64>> {
    (direction(), -core::f64::consts::PI..core::f64::consts::PI)
        .prop_map(|(d, a)| UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(d), a))
}

/// A unit dual quaternion with translation components in `[-r, r]` mm.
pub fn unit_dual_quat(r: f64) -> impl Strategy<Value = DualQuat> {
    (rotation(), vector3(r)).prop_map(|(q, t)| DualQuat::from_rotation_translation(&q, &t))
}

/// A line passing within `r` of the origin.
pub fn line(r: f64) -> impl Strategy<Value = Line> {
    (vector3(r), direction()).prop_map(|(p, d)| Line::from_point_dir(&p, &d))
}

/// A screw motion with angle in `(-π, π)` and translation in `[-r, r]`.
pub fn screw_motion(r: f64) -> impl Strategy<Value = ScrewMotion> {
    (line(r), -3.1..3.1f64, -r..r).prop_map(|(axis, angle, translation)| ScrewMotion {
        axis,
        angle,
        translation,
    })
}
