//! Errors of this crate.

/// What a conversion into a unit dual quaternion, or a rigid fit ([`crate::fit`]), refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A component is NaN or infinite.
    #[error("a component is not finite (NaN or infinite)")]
    NotFinite,
    /// The 3×3 rotation block is not orthonormal.
    #[error("rotation is not orthonormal: max |RᵀR − I| = {deviation:.3e}")]
    NotOrthonormal {
        /// Largest entry of `|RᵀR − I|`.
        deviation: f64,
    },
    /// The rotation block is a reflection.
    #[error("rotation has determinant {determinant:.6} (a reflection, not a rotation)")]
    ImproperRotation {
        /// The determinant found.
        determinant: f64,
    },
    /// The last row of a homogeneous matrix is not `[0 0 0 1]`.
    #[error("last row of the homogeneous matrix is {row:?}, expected [0, 0, 0, 1]")]
    BadLastRow {
        /// The row found.
        row: [f64; 4],
    },
    /// A rigid fit was given fewer than three point pairs.
    #[error("a rigid fit needs at least 3 point pairs, got {found}")]
    TooFewPoints {
        /// Pairs given.
        found: usize,
    },
    /// A rigid fit was given two point lists of different lengths.
    #[error("a rigid fit was given {found} measured points for {expected} model points")]
    PointCount {
        /// Measured points.
        found: usize,
        /// Model points.
        expected: usize,
    },
    /// The points of a rigid fit are collinear: the rotation about their line is undetermined.
    #[error("the points are collinear: the rotation about their line is undetermined")]
    Collinear,
}
