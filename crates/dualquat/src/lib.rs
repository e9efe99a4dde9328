//! Unit dual quaternions, Plücker lines and screws for rigid-body kinematics.
//!
//! This crate is the mathematical floor of handsynth (thesis chapter 4). It owns every piece
//! of pose and line math the other crates use: the dual quaternion product, both
//! conjugations, the actions on points and lines, the exponential map of a screw and its
//! logarithm, ScLERP, line–line distances and angles, pose comparison modulo the double cover,
//! and conversions to 4×4 matrices, nalgebra types and D-H link transforms.
//! It is *not* a general linear algebra library (that is nalgebra) and knows nothing of
//! joints, chains or hands (that is `handsynth-kinematics`).
//!
//! # Conventions
//! * **Basis**: McCarthy's `{1, i, j, k, εi, εj, εk, ε}` (thesis eq. 4.10, Table 4.1). A
//!   [`DualQuat`] stores `real` and `dual` as nalgebra quaternions (storage order `i, j, k, w`);
//!   [`DualQuat::to_thesis`] gives the thesis's order `{q1, q2, q3, q0} + ε{q4, q5, q6, q7}`.
//! * **Displacements**: `Q = r + ε ½ t r` means "rotate by `r`, then translate by `t`", the
//!   same as nalgebra's `UnitDualQuaternion`. Products compose right to left: in `A * B`, `B`
//!   acts first. Name poses by their frames, read right to left: `world_from_nail`.
//! * **Actions**: points by f4G, `Q P Q†` (eq. 4.17); lines by f2G, `Q L Q*` (eq. 4.16).
//! * **Double cover**: `Q` and `−Q` are one displacement. [`pose_distance`] and
//!   [`DualQuat::aligned_to`] choose the sign; [`DualQuat::log`] returns angles in `[0, π]`.
//! * **Units**: millimetres and radians everywhere.
//! * **Math notation** in the docs is plain Unicode.

#![deny(missing_docs)]

mod convert;
mod dual_quat;
mod error;
pub mod fit;
mod line;
mod screw;

#[cfg(test)]
mod property_tests;
#[cfg(any(test, feature = "proptest"))]
pub mod proptest;

pub use convert::{dh_matrix, ORTHONORMAL_TOLERANCE};
pub use dual_quat::{pose_distance, DualQuat, UNIT_TOLERANCE};
pub use error::Error;
pub use line::{Line, PARALLEL_TOLERANCE};
pub use screw::{exp_revolute, sclerp, ScrewMotion, LOG_SMALL_ANGLE};

pub use nalgebra;

/// Product of revolute exponentials `e^{θ₁/2 S₁} ⋯ e^{θₙ/2 Sₙ}` (thesis eq. 4.28) for axes in a
/// reference configuration and angles relative to it.
///
/// # Panics
/// When `axes` and `angles` differ in length.
#[track_caller]
pub fn product_of_exponentials(axes: &[Line], angles: &[f64]) -> DualQuat {
    assert_eq!(axes.len(), angles.len(), "one angle per axis");
    axes.iter()
        .zip(angles)
        .fold(DualQuat::identity(), |acc, (l, &t)| {
            acc * exp_revolute(l, t)
        })
}
