//! One frame's angles eliminated by a Cholesky factor in branch order.

use handsynth_dualquat::nalgebra::{DMatrix, DVector};

/// One frame's angles eliminated: the damped block `V + λD` in the [`Problem::elimination_order`]
/// (joints of one branch only, branch by branch, then the shared ones), and its Cholesky
/// factor `L`. For a tree whose branches share one common chain that block is an arrowhead
/// (a finger's angles couple only with their own and the common chain's), so `L` has no fill
/// outside it: `Y = L⁻¹ Wᵀ` keeps each finger axis's column to its finger's rows and the
/// shared rows, and `W V⁻¹ Wᵀ = YᵀY` is summed over those rows only.
pub(super) struct FrameElimination {
    ch: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    order: Vec<usize>,
}

impl FrameElimination {
    /// Factors `v` with `damp(i)` added to joint `i`'s diagonal; `None` when not positive
    /// definite.
    pub(super) fn new(
        v: &DMatrix<f64>,
        order: &[usize],
        damp: impl Fn(usize) -> f64,
    ) -> Option<Self> {
        let r = order.len();
        let mut vp = DMatrix::from_fn(r, r, |a, b| v[(order[a], order[b])]);
        for (a, &i) in order.iter().enumerate() {
            vp[(a, a)] += damp(i);
        }
        Some(Self {
            ch: vp.cholesky()?,
            order: order.to_vec(),
        })
    }

    /// Adds `W V⁻¹ Wᵀ` (its upper triangle, column-major `nl × nl`, into `z`) and `W V⁻¹ g`
    /// (into `zg`); the first `single` rows of the order are the joints of one branch only.
    /// The zeros are skipped, not multiplied: `Y = L⁻¹ Wᵀ` is formed by a forward
    /// substitution that starts at each column's first non-zero row and skips the rows of
    /// `L` that are zero below the diagonal (the other branches' rows, for a common chain),
    /// and `YᵀY` sums each pair of columns over the shared rows and the overlap of their
    /// single-branch rows only. The same sums as the dense `L⁻¹` and `YᵀY` without their
    /// zero terms, added in another order.
    pub(super) fn reduce_into(
        &self,
        w: &DMatrix<f64>,
        g: &DVector<f64>,
        single: usize,
        z: &mut [f64],
        zg: &mut [f64],
    ) {
        let (r, nl) = (self.order.len(), w.nrows());
        let l = self.ch.l_dirty();
        // Per column `i` of L, the end of its non-zero rows among the single-branch ones.
        let l_end: Vec<usize> = (0..r)
            .map(|i| {
                if i + 1 >= single {
                    return single.max(i + 1);
                }
                (i + 1..single)
                    .rev()
                    .find(|&a| l[(a, i)] != 0.0)
                    .map_or(i + 1, |a| a + 1)
            })
            .collect();
        let forward = |b: &mut [f64]| {
            for i in 0..r {
                if b[i] == 0.0 {
                    continue;
                }
                let x = b[i] / l[(i, i)];
                b[i] = x;
                let lc = &l.as_slice()[i * r..(i + 1) * r];
                for a in i + 1..l_end[i] {
                    b[a] -= lc[a] * x;
                }
                for a in single.max(i + 1)..r {
                    b[a] -= lc[a] * x;
                }
            }
        };
        // `Wᵀ` in the elimination order, read a column of `W` (one joint) at a time.
        let mut ys = vec![0.0; r * nl];
        for (a, &i) in self.order.iter().enumerate() {
            for (q, x) in w.column(i).iter().enumerate() {
                ys[q * r + a] = *x;
            }
        }
        for c in ys.chunks_exact_mut(r) {
            forward(c);
        }
        let mut gp: Vec<f64> = self.order.iter().map(|&i| g[i]).collect();
        forward(&mut gp);
        let col = |q: usize| &ys[q * r..(q + 1) * r];
        // The non-zero columns, and per column the span of its non-zero single-branch rows.
        let nz: Vec<usize> = (0..nl)
            .filter(|&q| col(q).iter().any(|x| *x != 0.0))
            .collect();
        let span: Vec<(usize, usize)> = (0..nl)
            .map(|q| {
                let c = &col(q)[..single];
                match c.iter().position(|x| *x != 0.0) {
                    Some(lo) => (lo, c.iter().rposition(|x| *x != 0.0).map_or(lo, |h| h + 1)),
                    None => (0, 0),
                }
            })
            .collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        // The shared rows (every column may have them): one rank-1 update per row, the
        // row copied contiguous so that the update vectorises.
        let mut row = vec![0.0; nl];
        for a in single..r {
            for (q, x) in row.iter_mut().enumerate() {
                *x = ys[q * r + a];
            }
            for &q in &nz {
                let v = row[q];
                if v != 0.0 {
                    let out = &mut z[q * nl..q * nl + q + 1];
                    for (o, x) in out.iter_mut().zip(&row[..=q]) {
                        *o += x * v;
                    }
                }
            }
        }
        // The single-branch rows: only pairs of columns whose spans overlap.
        for (k, &q) in nz.iter().enumerate() {
            let cq = col(q);
            let (lq, hq) = span[q];
            if lq < hq {
                let out = &mut z[q * nl..(q + 1) * nl];
                for &p in &nz[..=k] {
                    let (lo, hi) = (span[p].0.max(lq), span[p].1.min(hq));
                    if lo < hi {
                        out[p] += dot(&col(p)[lo..hi], &cq[lo..hi]);
                    }
                }
            }
            zg[q] += dot(cq, &gp);
        }
    }

    /// `V⁻¹ rhs` (rhs and result in joint order).
    pub(super) fn solve(&self, rhs: &DVector<f64>) -> Vec<f64> {
        let r = self.order.len();
        let xp = self
            .ch
            .solve(&DVector::from_fn(r, |a, _| rhs[self.order[a]]));
        let mut x = vec![0.0; r];
        for (a, &i) in self.order.iter().enumerate() {
            x[i] = xp[a];
        }
        x
    }
}
