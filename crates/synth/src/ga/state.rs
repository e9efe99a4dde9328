//! The whole state of a GA run, as written to a checkpoint.

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::{Archive, GaOptions};
use crate::Error;

/// Schema tag of checkpoint files.
pub const CHECKPOINT_SCHEMA: &str = "handsynth.ga-checkpoint/1";

/// One member of the population.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    /// The vector.
    pub x: Vec<f64>,
    /// Its summed error (eq. 5.7), after local search when the run is hybrid.
    pub error: f64,
}

impl Individual {
    /// Inverse fitness `1/e` (eq. 5.9), `f64::MAX` at `e = 0` (kept finite so that it can be
    /// written to JSON).
    pub fn inverse_fitness(&self) -> f64 {
        if self.error > 0.0 {
            (1.0 / self.error).min(f64::MAX)
        } else {
            f64::MAX
        }
    }
}

/// What one generation looked like (the convergence plot, thesis Fig. 5.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    /// Generation number, from 0 (the initial population).
    pub generation: u64,
    /// Best inverse fitness over all islands.
    pub best_fitness: f64,
    /// Mean inverse fitness over all islands.
    pub mean_fitness: f64,
    /// Best error.
    pub best_error: f64,
    /// Distinct exact solutions archived so far.
    pub archived: usize,
    /// Wall-clock seconds since the run began (summed over resumptions).
    pub elapsed_secs: f64,
}

/// Everything needed to continue a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaState {
    /// Always [`CHECKPOINT_SCHEMA`].
    pub schema: String,
    /// The options of the run (a resumed run keeps them, except time and generation limits).
    pub options: GaOptions,
    /// Length of an individual, to refuse a checkpoint of another problem.
    pub dim: usize,
    /// The last completed generation.
    pub generation: u64,
    /// Populations, one per island, each sorted by error.
    pub islands: Vec<Vec<Individual>>,
    /// The best individual ever seen.
    pub best: Individual,
    /// Per-generation statistics.
    pub history: Vec<GenerationStats>,
    /// Distinct exact solutions.
    pub archive: Archive,
    /// Seconds of work done so far.
    pub elapsed_secs: f64,
}

impl GaState {
    /// Writes the state atomically: to a temporary file in the same folder, flushed, then
    /// renamed over `path`, so a crash leaves either the old or the new checkpoint.
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        let err = |e: String| Error::Checkpoint {
            path: path.to_path_buf(),
            message: e,
        };
        let text = serde_json::to_vec(self).map_err(|e| err(e.to_string()))?;
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
        let tmp = path.with_extension("tmp");
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp).map_err(|e| err(e.to_string()))?;
            f.write_all(&text).map_err(|e| err(e.to_string()))?;
            f.sync_all().map_err(|e| err(e.to_string()))?;
        }
        std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))?;
        if let Some(d) = dir {
            // Persist the rename itself; failure to open a folder is not fatal.
            if let Ok(f) = std::fs::File::open(d) {
                let _ = f.sync_all();
            }
        }
        Ok(())
    }

    /// Reads a checkpoint written by [`GaState::save`].
    pub fn load(path: &Path) -> Result<Self, Error> {
        let err = |e: String| Error::Checkpoint {
            path: path.to_path_buf(),
            message: e,
        };
        let text = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        let s: GaState = serde_json::from_slice(&text).map_err(|e| err(e.to_string()))?;
        if s.schema != CHECKPOINT_SCHEMA {
            return Err(err(format!(
                "schema `{}`, expected `{CHECKPOINT_SCHEMA}`",
                s.schema
            )));
        }
        s.check_structure().map_err(err)?;
        Ok(s)
    }

    /// Checks that the state is one a run can continue from, whatever wrote it: its options
    /// pass [`GaOptions::validate`]; it holds `options.islands` islands of
    /// `options.population` individuals; every individual (the population, the best, the
    /// archive) has `dim` finite genes and a non-negative error; the counters are in range.
    /// What needs the problem (its dimension, degenerate genes, the errors recomputed from
    /// the genes) is checked by [`super::run`] on resume. The message locates the fault.
    pub fn check_structure(&self) -> Result<(), String> {
        self.options
            .validate()
            .map_err(|e| format!("options: {e}"))?;
        let o = &self.options;
        if self.dim == 0 {
            return Err("dim is 0: an individual needs at least one gene".to_string());
        }
        if self.islands.len() != o.islands {
            return Err(format!(
                "options.islands is {} but the checkpoint holds {} island(s)",
                o.islands,
                self.islands.len()
            ));
        }
        for (i, isl) in self.islands.iter().enumerate() {
            if isl.len() != o.population {
                return Err(format!(
                    "island {i} holds {} individual(s), options.population is {}",
                    isl.len(),
                    o.population
                ));
            }
            for (k, ind) in isl.iter().enumerate() {
                check_individual(ind, self.dim)
                    .map_err(|m| format!("island {i}, individual {k}: {m}"))?;
            }
        }
        check_individual(&self.best, self.dim).map_err(|m| format!("best: {m}"))?;
        for (j, a) in self.archive.solutions.iter().enumerate() {
            check_individual(&a.individual, self.dim)
                .map_err(|m| format!("archive solution {j}: {m}"))?;
            if a.found_at > self.generation {
                return Err(format!(
                    "archive solution {j}: found at generation {}, after the checkpoint's generation {}",
                    a.found_at, self.generation
                ));
            }
        }
        if self.generation == u64::MAX {
            return Err("generation is at the largest representable value".to_string());
        }
        if !(self.elapsed_secs.is_finite() && self.elapsed_secs >= 0.0) {
            return Err(format!(
                "elapsed_secs must be a finite non-negative number, got {}",
                self.elapsed_secs
            ));
        }
        for (j, h) in self.history.iter().enumerate() {
            if h.generation > self.generation {
                return Err(format!(
                    "history entry {j}: generation {} is after the checkpoint's generation {}",
                    h.generation, self.generation
                ));
            }
            for (v, name) in [
                (h.best_fitness, "best_fitness"),
                (h.mean_fitness, "mean_fitness"),
                (h.best_error, "best_error"),
                (h.elapsed_secs, "elapsed_secs"),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "history entry {j}: {name} must be a finite non-negative number, got {v}"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// An individual's genes: `dim` finite numbers; its error non-negative.
fn check_individual(ind: &Individual, dim: usize) -> Result<(), String> {
    if ind.x.len() != dim {
        return Err(format!(
            "{} gene(s), the checkpoint's dim is {dim}",
            ind.x.len()
        ));
    }
    if let Some(g) = ind.x.iter().position(|v| !v.is_finite()) {
        return Err(format!("gene {g} is {}, not a finite number", ind.x[g]));
    }
    if !(ind.error >= 0.0) {
        return Err(format!("error {} is negative", ind.error));
    }
    Ok(())
}
