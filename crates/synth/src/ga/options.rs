//! GA options with the thesis's defaults (App. B Table B.1, App. D.1.2).

use serde::{Deserialize, Serialize};
use std::time::Duration;

use crate::Error;

/// How fitness is computed from the summed error `e`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FitnessMode {
    /// `1 / e` (thesis eq. 5.9, Alg. 3; the solver's `-i`).
    Inverse,
    /// `e_worst − e` within the generation plus a small floor (the thesis's "linear
    /// maximization"): selection pressure independent of the error's scale.
    Linear,
}

/// Which breeding scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// Fitness-proportional selection (Alg. 2), gene-swap crossover (Alg. 4), mutation,
    /// elitism.
    Genetic,
    /// Differential evolution `v = a + F (b − c)` with per-chromosome binomial crossover
    /// (the solver's `-E`).
    Differential,
}

/// Options of a GA run. Defaults follow App. D.1.2 where it gives one and Table B.1
/// otherwise; each field says which.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaOptions {
    /// Individuals per island (D.1.2 `-p`, default 1000; Table B.1 used 2500).
    pub population: usize,
    /// Generation limit (D.1.2 `-g`, Table B.1: 1000).
    pub generations: u64,
    /// Fraction of each island copied unchanged into the next generation (Table B.1: 0.05).
    pub elite_fraction: f64,
    /// Probability that a selected pair is crossed over (D.1.2 `-C`, Table B.1: 0.10); with
    /// [`Variant::Differential`], the per-chromosome crossover probability CR.
    pub crossover_rate: f64,
    /// Probability that a child is mutated (D.1.2 `-m`, Table B.1: 0.50); with
    /// [`Variant::Differential`], the differential weight F.
    pub mutation_rate: f64,
    /// Standard deviation of a mutation, times [`super::GaProblem::mutation_scale`].
    pub mutation_sigma: f64,
    /// Fitness mode (D.1.2 `-i` selects [`FitnessMode::Inverse`]).
    pub fitness: FitnessMode,
    /// Fitness at which a run has found a solution (thesis §5.4: 1e12). D.1.2's `-F`.
    pub target_fitness: f64,
    /// Stop as soon as the target is reached (otherwise run on to collect more solutions).
    pub stop_at_target: bool,
    /// Move every individual to its local minimum before ranking (D.1.2 `-N`).
    pub local_search: bool,
    /// Cap on local-search iterations per individual.
    pub local_iterations: usize,
    /// Breeding scheme (D.1.2 `-E` selects [`Variant::Differential`]).
    pub variant: Variant,
    /// Number of islands (D.1.2 `-A`, default 1).
    pub islands: usize,
    /// Fraction of an island's best sent to the next island every generation (D.1.2 `-M`,
    /// default 0.01; at least one individual when positive).
    pub migration_rate: f64,
    /// Wall-clock limit (D.1.2 `-T`, hours there).
    pub time_limit: Option<Duration>,
    /// Seed of every random stream.
    pub seed: u64,
    /// Checkpoint every this many generations (0: never by count).
    pub checkpoint_every_generations: u64,
    /// Checkpoint when this long has passed since the last one.
    pub checkpoint_every: Option<Duration>,
    /// Two archived solutions closer than this (in [`super::GaProblem::solution_distance`])
    /// are the same solution.
    pub archive_tolerance: f64,
}

impl Default for GaOptions {
    fn default() -> Self {
        Self {
            population: 1000,
            generations: 1000,
            elite_fraction: 0.05,
            crossover_rate: 0.10,
            mutation_rate: 0.50,
            mutation_sigma: 0.1,
            fitness: FitnessMode::Inverse,
            target_fitness: 1e12,
            stop_at_target: true,
            local_search: false,
            local_iterations: 50,
            variant: Variant::Genetic,
            islands: 1,
            migration_rate: 0.01,
            time_limit: None,
            seed: 0,
            checkpoint_every_generations: 10,
            checkpoint_every: Some(Duration::from_secs(60)),
            archive_tolerance: 1e-3,
        }
    }
}

impl GaOptions {
    /// Refuses options that cannot run. The one check of GA options wherever they come from:
    /// the command line, Python, and the options stored in a checkpoint (checked again on
    /// resume, see [`super::run`]). NaN fails every range check.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |what: String| Err(Error::InvalidOptions(what));
        if self.population < 4 {
            return bad(format!(
                "population must be at least 4 (breeding picks 3 others), got {}",
                self.population
            ));
        }
        if self.islands == 0 {
            return bad("islands: at least one island, got 0".to_string());
        }
        for (v, name) in [
            (self.elite_fraction, "eliteness"),
            (self.crossover_rate, "crossover rate"),
            (self.migration_rate, "migration rate"),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} must lie in [0, 1], got {v}"));
            }
        }
        if !(self.mutation_rate >= 0.0 && self.mutation_rate.is_finite()) {
            return bad(format!(
                "mutation rate must be a finite non-negative number, got {}",
                self.mutation_rate
            ));
        }
        if !(self.mutation_sigma > 0.0 && self.mutation_sigma.is_finite()) {
            return bad(format!(
                "mutation sigma must be a positive finite number, got {}",
                self.mutation_sigma
            ));
        }
        if !(self.target_fitness > 0.0 && self.target_fitness.is_finite()) {
            return bad(format!(
                "fitness target must be a positive finite number, got {}",
                self.target_fitness
            ));
        }
        if !(self.archive_tolerance >= 0.0 && self.archive_tolerance.is_finite()) {
            return bad(format!(
                "distinct-solution tolerance must be a finite non-negative number, got {}",
                self.archive_tolerance
            ));
        }
        Ok(())
    }

    /// Number of elites kept per island.
    pub fn n_elites(&self) -> usize {
        ((self.elite_fraction * self.population as f64).ceil() as usize).min(self.population)
    }

    /// Number of migrants per island per generation.
    pub fn n_migrants(&self) -> usize {
        if self.migration_rate <= 0.0 || self.islands < 2 {
            0
        } else {
            ((self.migration_rate * self.population as f64).round() as usize).max(1)
        }
    }
}
