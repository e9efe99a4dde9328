//! Minimum-cost assignment of tracks to candidates (the Hungarian method, Kuhn–Munkres with
//! potentials, O(n³)). Hand-written: the problems here are a handful of tracks against a
//! handful of candidates, and the crates that offer it want integer weights.

/// Cost of leaving a track without a candidate; larger than any gated pair's cost, so the
/// optimum matches as many tracks as the gates allow and then minimises the summed cost.
pub const UNMATCHED_COST: f64 = 100.0;
const FORBIDDEN: f64 = 1e9;

/// For each of `rows` tracks, the candidate (of `cols`) it is assigned, or `None`.
/// `cost(r, c)` is `None` for a pair outside the gate. The assignment minimises the sum of
/// the pair costs plus [`UNMATCHED_COST`] per unmatched track; no candidate serves two tracks.
pub fn assign(
    rows: usize,
    cols: usize,
    cost: impl Fn(usize, usize) -> Option<f64>,
) -> Vec<Option<usize>> {
    // Square problem: rows = tracks + one dummy per candidate, columns = candidates + one
    // "unmatched" column per track.
    let n = rows + cols;
    let c = |i: usize, j: usize| -> f64 {
        match (i < rows, j < cols) {
            (true, true) => cost(i, j).filter(|v| v.is_finite()).unwrap_or(FORBIDDEN),
            (true, false) => {
                if j - cols == i {
                    UNMATCHED_COST
                } else {
                    FORBIDDEN
                }
            }
            (false, _) => 0.0,
        }
    };
    let col_of = hungarian(n, c);
    (0..rows)
        .map(|r| {
            let j = col_of[r];
            (j < cols && c(r, j) < FORBIDDEN).then_some(j)
        })
        .collect()
}

/// Minimum-cost perfect matching of an `n x n` cost matrix: the column of each row.
fn hungarian(n: usize, cost: impl Fn(usize, usize) -> f64) -> Vec<usize> {
    let inf = f64::INFINITY;
    // 1-based, index 0 is the virtual start column.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; n + 1];
    let mut row_of = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0;
        let mut minv = vec![inf; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = inf;
            let mut j1 = 0;
            for j in 1..=n {
                if used[j] {
                    continue;
                }
                let cur = cost(i0 - 1, j - 1) - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut col_of = vec![0usize; n];
    for j in 1..=n {
        if row_of[j] > 0 {
            col_of[row_of[j] - 1] = j - 1;
        }
    }
    col_of
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for k in 0..=p.len() {
                let mut q = p.clone();
                q.insert(k, n - 1);
                out.push(q);
            }
        }
        out
    }

    #[test]
    fn hungarian_matches_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in 1..=6 {
            for _ in 0..20 {
                let m: Vec<f64> = (0..n * n).map(|_| rng.random_range(0.0..10.0)).collect();
                let got = hungarian(n, |i, j| m[i * n + j]);
                let total = |p: &[usize]| (0..n).map(|i| m[i * n + p[i]]).sum::<f64>();
                let best = permutations(n)
                    .iter()
                    .map(|p| total(p))
                    .fold(f64::INFINITY, f64::min);
                assert!((total(&got) - best).abs() < 1e-9, "n {n}");
            }
        }
    }

    #[test]
    fn greedy_trap_and_gates() {
        // Greedy would give candidate 0 to track 0 (cost 1) and leave track 1 with 10; the
        // optimum crosses over.
        let m = [[1.0, 2.0], [1.5, 10.0]];
        assert_eq!(assign(2, 2, |r, c| Some(m[r][c])), vec![Some(1), Some(0)]);
        // Gated-out pairs are never used; a track with no admissible candidate is unmatched.
        let got = assign(3, 2, |r, c| (r != 2 && r == c).then_some(0.5));
        assert_eq!(got, vec![Some(0), Some(1), None]);
        assert_eq!(assign(2, 0, |_, _| Some(0.0)), vec![None, None]);
    }
}
