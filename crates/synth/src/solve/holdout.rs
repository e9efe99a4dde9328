//! Held-out validation over frames ([`SolveOptions::holdout_folds`]): how well each
//! candidate model predicts nail poses it was not fitted to.
//!
//! The frames after the first (the reference) are split into `k` folds by their index
//! (`j mod k`). For each fold, the candidate is refitted to the other frames (from its fit
//! to all of them, by LM with its own objective: no prior for the least-squares fit, the
//! variability prior for the maximum a posteriori fit; the initial model is not refitted: it
//! learnt nothing from the data), then every held-out frame's angles are re-solved with the
//! refitted axes held (inverse kinematics of that frame's nail poses) and its residual is
//! what the model could not predict. The score is the RMS over the held-out blocks of the
//! nail position (mm) and rotation (rad) errors. A fit that learnt the noise, not the hand,
//! predicts worse than one that did not: this is the check a user without ground truth has.
//!
//! The refits run to convergence (up to 100 LM iterations), never a few steps: a refit
//! stopped early stays near the full fit, which has seen the held-out frames, and predicts
//! them too well (measured, 40 noisy frames of the whole hand: capped at 10 iterations the
//! least-squares fit's score fell from 1.2-5.3 mm to 0.54-0.59 mm, below the MAP fit's, and
//! the validation chose the fit further from the truth on 2 of 3 subjects). Where the data
//! leave the least-squares fit ill-determined it may still be moving after 100 iterations
//! (one subject: 1.2 mm at 100, 17 mm at 200), so its figure is then a lower bound; the MAP
//! fit's converges (the same to the digits at 100 and 200).
//!
//! No validation when a fold's training frames are too few to determine the axes (fewer
//! than [`crate::dims::min_frames`]): there every fit is exact on its training frames and
//! the comparison says nothing about the hand.

use serde::Serialize;

use crate::lm::{levenberg_marquardt, Control, LmOptions};
use crate::problem::{Prior, Problem, State};
use crate::Error;

/// One candidate's held-out figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HoldoutScore {
    /// "least squares", "maximum a posteriori" or "initial model".
    pub fit: String,
    /// RMS nail position error over the held-out blocks, mm.
    pub rms_position_mm: f64,
    /// RMS nail rotation error over the held-out blocks, rad.
    pub rms_rotation_rad: f64,
    /// `√(position² + (ℓ rotation)²)`, mm: what the candidates are ranked by.
    pub score_mm: f64,
}

/// The held-out validation of a solve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Holdout {
    /// Number of folds.
    pub folds: usize,
    /// Frames held out over all folds (every frame after the first).
    pub frames: usize,
    /// Every candidate's figures, in the order least squares, maximum a posteriori (when
    /// made), initial model.
    pub scores: Vec<HoldoutScore>,
    /// The candidate that predicts best.
    pub best: String,
    /// Wall time, s.
    pub seconds: f64,
}

/// A candidate: its name, its fit to all frames, and how it is refitted (`None`: not at
/// all; `Some(prior)`: LM with that prior, `Some(None)`: without).
pub(super) struct Candidate<'a> {
    pub name: &'static str,
    pub state: &'a State,
    pub refit: Option<Option<&'a Prior>>,
}

/// Runs the validation of `candidates` on `problem` (its weights set, no range penalty).
pub(super) fn holdout(
    problem: &Problem,
    candidates: &[Candidate<'_>],
    folds: usize,
    lm: &LmOptions,
    stop: &mut dyn FnMut() -> bool,
) -> Result<Option<Holdout>, Error> {
    let start = std::time::Instant::now();
    let nf = problem.n_frames.saturating_sub(1);
    let k = folds.min(nf);
    // Each fold's training frames must determine the axes on their own.
    let train = problem.n_frames - nf.div_ceil(k.max(1));
    let needed = crate::dims::min_frames(problem.n_branches(), problem.n_free());
    if k < 2 || needed.is_none_or(|n| train < n) {
        return Ok(None);
    }
    let lm = LmOptions {
        inner_iterations: 0,
        max_iterations: lm.max_iterations.min(100),
        ..lm.clone()
    };
    let nb = problem.n_branches();
    let mut scores = Vec::new();
    for c in candidates {
        let (mut sp, mut sr, mut n) = (0.0, 0.0, 0usize);
        for fold in 0..k {
            if stop() {
                return Ok(None);
            }
            let held: Vec<usize> = (0..nf).filter(|j| j % k == fold).collect();
            let axes = match c.refit {
                None => c.state.axes.clone(),
                Some(prior) => {
                    let mut train = problem.clone();
                    let dropped: Vec<(usize, usize)> = held
                        .iter()
                        .flat_map(|&j| (0..nb).map(move |b| (b, j)))
                        .collect();
                    train.drop_observations(&dropped);
                    let (st, _) =
                        levenberg_marquardt(&train, c.state.clone(), prior, &lm, &mut |_| {
                            if stop() {
                                Control::Stop
                            } else {
                                Control::Continue
                            }
                        })?;
                    st.axes
                }
            };
            let predicted = problem.optimise_angles(
                State {
                    axes,
                    ..c.state.clone()
                },
                30,
            );
            let fr = problem.frame_residuals(&predicted);
            for &j in &held {
                let (p, r) = fr[j];
                sp += p * p;
                sr += r * r;
                n += 1;
            }
        }
        let n = n.max(1) as f64;
        let (p, r) = ((sp / n).sqrt(), (sr / n).sqrt());
        scores.push(HoldoutScore {
            fit: c.name.to_string(),
            rms_position_mm: p,
            rms_rotation_rad: r,
            score_mm: (p * p + (problem.rot_scale * r).powi(2)).sqrt(),
        });
    }
    let best = scores
        .iter()
        .min_by(|a, b| a.score_mm.total_cmp(&b.score_mm))
        .map(|s| s.fit.clone())
        .unwrap_or_default();
    Ok(Some(Holdout {
        folds: k,
        frames: nf,
        scores,
        best,
        seconds: start.elapsed().as_secs_f64(),
    }))
}
