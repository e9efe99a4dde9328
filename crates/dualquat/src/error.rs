//! Errors of this crate.

/// What a conversion into a unit dual quaternion refused.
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
}
