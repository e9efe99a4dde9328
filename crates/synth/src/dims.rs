//! System dimensions of the design equations (thesis §5.2, eqs. 5.1-5.5, Table 5.2).
//!
//! For `b` branches with `r` unknown joint axes in total (the common chain counted once, and
//! not at all when it is already solved) and `m` frames:
//!
//! * independent unknowns `n_x⁰ = r (4 + (m − 1))` (4 per Plücker line, one angle per joint
//!   and relative frame), all unknowns `n_x = r (6 + (m − 1))` (eq. 5.1);
//! * independent equations `n_f⁰ = 6 b (m − 1)` (6 per unit dual quaternion), all equations
//!   `n_f = 8 b (m − 1) + 2 r` (the 8 dual-quaternion components plus the two Plücker
//!   constraints (4.8) per line: the reading that reproduces every `n_f` of Table 5.2,
//!   which eq. 5.2 prints without the `2 r`);
//! * the fewest frames that determine the system, `m = ⌈4 r / (6 b − r)⌉ + 1`, which exists
//!   only when `6 b > r` (eqs. 5.3, 5.4);
//! * the Bézout bound `D = ∏_k (3 n_k)^{6 (m − 1)}` with `n_k` the joints of branch `k`'s
//!   whole chain (eq. 5.5, the `(3r)⁶` total-degree estimate per pose equation).

use serde::{Deserialize, Serialize};

/// Dimensions of one synthesis problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dims {
    /// Branches `b`.
    pub branches: usize,
    /// Unknown axes `r`.
    pub dof: usize,
    /// Frames `m` these numbers are for.
    pub frames: usize,
    /// `n_x⁰`.
    pub nx0: usize,
    /// `n_f⁰`.
    pub nf0: usize,
    /// `n_x`.
    pub nx: usize,
    /// `n_f`.
    pub nf: usize,
    /// The minimal `m` (eq. 5.3), `None` when `6 b <= r`.
    pub min_frames: Option<usize>,
    /// `log10 D` (eq. 5.5).
    pub log10_bezout: f64,
}

/// The minimal number of frames for `b` branches and `r` unknown axes (eq. 5.3):
/// `⌈4 r / (6 b − r)⌉ + 1`, `None` when `6 b <= r` (eq. 5.4).
pub fn min_frames(branches: usize, dof: usize) -> Option<usize> {
    let denom = (6 * branches).checked_sub(dof).filter(|&d| d > 0)?;
    Some((4 * dof).div_ceil(denom) + 1)
}

/// The dimensions for `chain_joints[k]` = the number of joints in branch `k`'s whole chain
/// (common joints included, for the Bézout bound), `dof` unknown axes and `frames` frames.
/// With `frames = None` the minimal number of frames is used (or 1 when there is none).
pub fn dims(chain_joints: &[usize], dof: usize, frames: Option<usize>) -> Dims {
    let b = chain_joints.len();
    let min = min_frames(b, dof);
    let m = frames.or(min).unwrap_or(1).max(1);
    let f = m - 1;
    let log10_bezout = chain_joints
        .iter()
        .map(|&n| 6.0 * f as f64 * (3.0 * n as f64).max(1.0).log10())
        .sum();
    Dims {
        branches: b,
        dof,
        frames: m,
        nx0: dof * (4 + f),
        nf0: 6 * b * f,
        nx: dof * (6 + f),
        nf: 8 * b * f + 2 * dof,
        min_frames: min,
        log10_bezout,
    }
}

/// The dimensions of a tree with `common` common joints (`common_solved`: already known,
/// so not unknown) and branches of `branch_joints[k]` own joints.
pub fn tree_dims(
    common: usize,
    common_solved: bool,
    branch_joints: &[usize],
    frames: Option<usize>,
) -> Dims {
    let own: usize = branch_joints.iter().sum();
    let dof = own + if common_solved { 0 } else { common };
    let chains: Vec<usize> = branch_joints.iter().map(|n| n + common).collect();
    dims(&chains, dof, frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    type Row = (
        &'static [usize],
        bool,
        usize,
        usize,
        usize,
        usize,
        usize,
        Option<f64>,
    );

    /// Table 5.2, rows `(b, r, n_x⁰ = n_f⁰, n_x, n_f, m, log10 D)` and how each was built.
    #[test]
    fn reproduces_table_5_2() {
        let rows: [Row; 8] = [
            (
                &[4, 4, 5, 5, 5],
                false,
                26,
                780,
                832,
                1092,
                27,
                Some(1058.0),
            ),
            (&[5, 5, 5, 4], false, 22, 1056, 1100, 1452, 45, Some(1442.0)),
            (&[5, 5, 4, 4], false, 21, 672, 714, 938, 29, Some(908.0)),
            (&[5, 5, 4], false, 17, 1224, 1258, 1666, 69, Some(1666.0)),
            (&[5, 4, 4], false, 16, 576, 608, 800, 33, Some(773.0)),
            (&[4, 4], false, 11, 528, 550, 726, 45, Some(698.0)),
            // The two "common solved" rows print D = 10^325 and 10^119, which eq. (5.5)
            // does not give for any reading we found (docs/THESIS-MAP.md); the other columns
            // match.
            (&[5], true, 5, 120, 130, 170, 21, None),
            (&[4], true, 4, 48, 56, 72, 9, None),
        ];
        for (v, solved, r, n0, nx, nf, m, d) in rows {
            let t = tree_dims(3, solved, v, None);
            assert_eq!(t.dof, r, "{v:?}");
            assert_eq!(t.branches, v.len());
            assert_eq!(t.min_frames, Some(m), "{v:?}");
            assert_eq!(t.frames, m);
            assert_eq!(t.nx0, n0, "{v:?}");
            assert_eq!(t.nf0, n0, "{v:?}");
            assert_eq!(t.nx, nx, "{v:?}");
            assert_eq!(t.nf, nf, "{v:?}");
            if let Some(d) = d {
                assert!(
                    (t.log10_bezout - d).abs() < 1.0,
                    "{v:?}: {}",
                    t.log10_bezout
                );
            }
        }
    }

    #[test]
    fn never_determined_without_enough_branches() {
        // One 7R chain: 6 * 1 - 7 < 0.
        assert_eq!(min_frames(1, 7), None);
        assert_eq!(min_frames(1, 6), None);
        assert_eq!(min_frames(1, 5), Some(21));
    }
}
