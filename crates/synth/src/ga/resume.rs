//! Continuing from a checkpoint: the stored state checked and its errors recomputed.

use std::path::Path;

use super::engine::{sanitize, sort_population};
use super::{GaOptions, GaProblem, GaState, Individual};
use crate::Error;

/// A state read from a checkpoint, made safe to continue: its structure and options are
/// checked ([`GaState::check_structure`], after the limits of this call are merged in), its
/// individuals must fit `problem` ([`GaProblem::check`]), and no stored error is trusted:
/// each is recomputed from the genes (identical for a checkpoint this engine wrote), the
/// islands re-sorted, the best re-derived, and an archived solution whose genes are not
/// exact refused.
pub(super) fn resume_state<P: GaProblem + ?Sized>(
    problem: &P,
    options: &GaOptions,
    mut s: GaState,
    checkpoint: Option<&Path>,
) -> Result<GaState, Error> {
    let bad = |message: String| Error::Checkpoint {
        path: checkpoint.map_or_else(|| "(resumed state)".into(), Path::to_path_buf),
        message,
    };
    if s.dim != problem.dim() {
        return Err(bad(format!(
            "it holds individuals of length {}, this problem has {} (another task, finger \
selection or model?)",
            s.dim,
            problem.dim()
        )));
    }
    s.options.generations = options.generations;
    s.options.time_limit = options.time_limit;
    s.options.stop_at_target = options.stop_at_target;
    s.options.checkpoint_every_generations = options.checkpoint_every_generations;
    s.options.checkpoint_every = options.checkpoint_every;
    s.check_structure().map_err(bad)?;
    let rescore = |ind: &mut Individual, at: &dyn Fn() -> String| -> Result<(), Error> {
        problem
            .check(&ind.x)
            .map_err(|m| bad(format!("{}: {m}", at())))?;
        ind.error = sanitize(problem.error(&ind.x));
        Ok(())
    };
    for (i, isl) in s.islands.iter_mut().enumerate() {
        for (k, ind) in isl.iter_mut().enumerate() {
            rescore(ind, &|| format!("island {i}, individual {k}"))?;
        }
        sort_population(isl);
    }
    rescore(&mut s.best, &|| "best".to_string())?;
    let threshold = 1.0 / s.options.target_fitness;
    for (j, a) in s.archive.solutions.iter_mut().enumerate() {
        rescore(&mut a.individual, &|| format!("archive solution {j}"))?;
        if a.individual.error > threshold {
            return Err(bad(format!(
                "archive solution {j}: its genes give the error {:e}, above the exact-solution \
threshold {threshold:e} (1 / target fitness): not an exact solution",
                a.individual.error
            )));
        }
    }
    if let Some(b) = s
        .islands
        .iter()
        .filter_map(|i| i.first())
        .min_by(|a, b| a.error.total_cmp(&b.error))
    {
        if b.error < s.best.error {
            s.best = b.clone();
        }
    }
    Ok(s)
}
