//! The maximum a posteriori fit after the plain one.

use crate::init::Initial;
use crate::lm::{levenberg_marquardt, Control, LmOptions, LmSummary};
use crate::prior::Variability;
use crate::problem::{Problem, State};
use crate::quality::Identifiability;
use crate::Error;

use super::prior_path::variability_prior;
use super::{fitted_model, relative_angles, rms, PosteriorFit, SolveOptions};

/// The maximum a posteriori fit from the plain fit `state` ([`SolveOptions::posterior`]):
/// the prior centred on the initial model as initialised (`unscaled`: base and frame-1
/// angles), the pose noise given or estimated by `ident`. `Ok(Err(why))` where it cannot be
/// formed (no noise estimate at the minimal number of frames, noise-free data).
#[allow(clippy::too_many_arguments)]
pub(super) fn posterior_fit(
    problem: &Problem,
    state: &State,
    others: &[State],
    unscaled: &Initial,
    initial: &Initial,
    ident: &Identifiability,
    var: Variability,
    opts: &SolveOptions,
) -> Result<Result<PosteriorFit, String>, Error> {
    let noise = match opts.pose_noise {
        Some(n) => n,
        None if ident.residual_variance > 0.0 => ident.residual_variance.sqrt(),
        None => {
            return Ok(Err(
                "the pose noise cannot be estimated at the minimal number of frames (the data are fitted exactly): give it".into(),
            ))
        }
    };
    // Below this the data are exact to rounding: the prior would weigh nothing.
    if noise <= 1e-9 {
        return Ok(Err(format!(
            "the data are fitted exactly (pose noise {noise:.1e} mm): the fit is its own maximum a posteriori estimate"
        )));
    }
    let prior = variability_prior(&problem.model, unscaled, &var)?.scaled(noise);
    let lm = LmOptions {
        inner_iterations: 0,
        ..opts.lm.clone()
    };
    // The posterior objective has local minima too: from the least-squares fit, from the
    // initial model (the prior's centre) and from the other attempts' fits, the lowest
    // kept. Measured (0.2 mm / 0.2°, 20 subjects; BENCHMARKS.md): at m = 50, from the
    // least-squares fit alone one subject's fit ended in another basin (direction errors 7
    // times the predicted σ), from the centre it did not.
    let mut best: Option<(State, LmSummary, f64, bool)> = None;
    let starts = std::iter::once((false, state.clone()))
        .chain(std::iter::once((true, unscaled.state.clone())))
        .chain(others.iter().map(|s| (false, s.clone())));
    for (from_initial, start) in starts {
        let (st, run) = levenberg_marquardt(problem, start, Some(&prior), &lm, &mut |_| {
            Control::Continue
        })?;
        let c = problem.cost(&st, Some(&prior));
        if best.as_ref().is_none_or(|b| c < b.2) {
            best = Some((st, run, c, from_initial));
        }
    }
    let Some((map, run, _, from_initial)) = best else {
        return Err(Error::Numerical("no posterior run".into()));
    };
    let identifiability =
        crate::quality::posterior(problem, &map, opts.rank_tolerance, noise, &prior);
    Ok(Ok(PosteriorFit {
        model: fitted_model(problem, &map, initial),
        cost: problem.cost(&map, None),
        rms: rms(problem, &map),
        angles: relative_angles(problem, &map),
        state: map,
        identifiability,
        pose_noise: noise,
        noise_given: opts.pose_noise.is_some(),
        variability: var,
        run,
        from_initial,
    }))
}
