//! The archive of distinct exact solutions found by a run.

use serde::{Deserialize, Serialize};

use super::{GaProblem, Individual};

/// One distinct solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArchivedSolution {
    /// The best representative found of this solution.
    pub individual: Individual,
    /// Generation at which it was first found.
    pub found_at: u64,
    /// How many times an individual landed on it.
    pub hits: u64,
}

/// Exact solutions (fitness at or above the target), clustered: two are one solution when
/// their [`GaProblem::solution_distance`] is below the tolerance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Archive {
    /// The distinct solutions, in the order found.
    pub solutions: Vec<ArchivedSolution>,
}

impl Archive {
    /// Adds `ind` (already known to be exact) found at `generation`.
    pub fn insert<P: GaProblem + ?Sized>(
        &mut self,
        problem: &P,
        ind: &Individual,
        generation: u64,
        tolerance: f64,
    ) {
        for s in &mut self.solutions {
            if problem.solution_distance(&s.individual.x, &ind.x) < tolerance {
                s.hits += 1;
                if ind.error < s.individual.error {
                    s.individual = ind.clone();
                }
                return;
            }
        }
        self.solutions.push(ArchivedSolution {
            individual: ind.clone(),
            found_at: generation,
            hits: 1,
        });
    }

    /// Number of distinct solutions.
    pub fn len(&self) -> usize {
        self.solutions.len()
    }

    /// True when nothing was archived.
    pub fn is_empty(&self) -> bool {
        self.solutions.is_empty()
    }
}
