//! The hybrid genetic algorithm of thesis §5.3.2-5.3.3 and App. B: a global search over real
//! vectors, each individual optionally moved to its local minimum before it is ranked.
//!
//! The engine is generic over a [`GaProblem`]; [`MechanismGa`] adapts it to the design
//! equations of any tree.
//!
//! # Determinism
//! Every random draw comes from a ChaCha8 stream seeded by `(seed, generation, island, purpose)`
//! and the breeding of a generation is sequential; only the evaluation (error and local
//! search, pure functions of one individual) runs in parallel, and its results are gathered
//! in order. A run is therefore bit-identical whatever the number of threads, and a run
//! resumed from a checkpoint continues exactly as if it had not stopped.

mod archive;
mod engine;
mod hybrid;
mod mechanism;
mod operators;
mod options;
mod resume;
mod state;

pub use archive::{Archive, ArchivedSolution};
pub use engine::{
    breed_island, checkpoint_due, end_generation, init_island, resume, run, start_state,
    termination, GaObserver, GaOutcome, GaTermination,
};
pub use hybrid::{
    solve_hybrid, thread_pool, ArchivedHybridSolution, HybridInit, HybridObserver, HybridOptions,
    HybridOutcome, HybridProblem, HybridSolution, OnGeneration, SetupError, SetupStage,
};
pub use mechanism::{lm_seed, MechanismGa, RandomBox};
pub use options::{FitnessMode, GaOptions, Variant};
pub use state::{GaState, GenerationStats, Individual, CHECKPOINT_SCHEMA};

use core::ops::Range;
use rand_chacha::ChaCha8Rng;

/// What the GA needs to know of a problem.
///
/// Implementations must be pure: the same input gives the same output, on any thread.
pub trait GaProblem: Sync {
    /// Length of an individual's vector.
    fn dim(&self) -> usize;

    /// The chromosomes: ranges of the vector that crossover swaps and mutation perturbs as a
    /// whole (thesis App. B.1: one per joint axis, one per joint's angles across frames).
    fn chromosomes(&self) -> Vec<Range<usize>>;

    /// A random individual (the initial population).
    fn random_individual(&self, rng: &mut ChaCha8Rng) -> Vec<f64>;

    /// A given individual for slot `k` of island `island`'s initial population, used
    /// instead of a random one (default: none).
    fn initial_individual(&self, island: usize, k: usize) -> Option<Vec<f64>> {
        let _ = (island, k);
        None
    }

    /// The summed error of eq. (5.7); 0 at an exact solution.
    fn error(&self, x: &[f64]) -> f64;

    /// Says what is wrong with an individual read from a checkpoint, beyond its length and
    /// finiteness (which the engine checks): e.g. a mechanism's axis direction that is not a
    /// unit vector. Every individual the engine itself produces passes. Default: nothing.
    fn check(&self, x: &[f64]) -> Result<(), String> {
        let _ = x;
        Ok(())
    }

    /// Moves `x` towards its local minimum with at most `max_iterations` iterations and returns
    /// its error (the hybrid, thesis §5.3.3). The default does nothing.
    fn local_search(&self, x: &mut Vec<f64>, max_iterations: usize) -> f64 {
        let _ = max_iterations;
        self.error(x)
    }

    /// Puts `x` back on the problem's manifold after crossover or mutation (e.g. renormalises
    /// Plücker lines). The default does nothing.
    fn repair(&self, x: &mut [f64]) {
        let _ = x;
    }

    /// A fresh random value for chromosome `c`, used by the "reset" half of mutations (a
    /// jump out of the current basin). `None` (the default) means Gaussian mutation only.
    fn random_chromosome(&self, c: usize, rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        let _ = (c, rng);
        None
    }

    /// The standard deviation of a mutation of chromosome `c` (default 1).
    fn mutation_scale(&self, c: usize) -> f64 {
        let _ = c;
        1.0
    }

    /// A distance between two solutions used to tell distinct solutions apart in the archive
    /// (for mechanisms: the largest axis distance). Default: the largest component difference.
    fn solution_distance(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
pub(crate) mod tests_support {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A seeded generator for tests.
    pub fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }
}
