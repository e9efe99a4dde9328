//! The default solving strategy.
//!
//! 1. [`initialise`](crate::initialise) from the initial model (base transform, marker
//!    mountings, inverse-kinematics angles of every frame).
//! 2. Optional stages (thesis §5.2.1, `--step`): each stage solves the listed branches with
//!    the axes fixed by earlier stages held; then the whole tree together, from the staged
//!    solution and without prior.
//! 3. In every stage, Levenberg-Marquardt with a prior pulling the axes toward the initial
//!    model, relaxed step by step (`prior_schedule`, default `1, 0.1, 0.01, 0.001, 0.0001,
//!    0`: a weight of 1 is `m − 1` frames' worth of data per axis, i.e. the whole data set).
//!    The prior keeps the first iterations, when the angles are still those of the nominal
//!    hand, from running to a far-away exact solution; the last step has no prior, so an
//!    exact solution of the data is exact. The pull is by default the Gaussian prior of a
//!    model of how hands vary ([`SolveOptions::prior_shape`], [`crate::prior`]): weak
//!    along the directions in which a subject's hand differs from the initial one (a
//!    longer link moves every distal axis together; the initialisation's frame-1 angles and
//!    base may be off), strong across them; `prior_shape = None` pulls every axis toward
//!    its initial line alike (it recovers fewer subjects at the minimal number of frames,
//!    the same at 50). The runs with the prior on end at their own
//!    plateau (`prior_plateau_window`/`prior_plateau_reduction`, default as the others':
//!    less than 0.1 % in 10 iterations; 1 % in 3 is faster, see the measurement at
//!    [`SolveOptions::prior_plateau_window`]).
//!    The shorter schedule `1, 0.01, 0.0001, 0` with `lm.lambda_decrease` 0.1 is faster at
//!    50 frames but recovers fewer subjects near the minimal number of frames, so it is an
//!    option, not the default (BENCHMARKS.md).
//! 4. While the prior is on, every LM step is followed by *inner iterations*
//!    (`lm.inner_iterations`, default 10; the last, prior-free run has none):
//!    each frame's angles re-optimised with the axes held (as Ceres's inner iterations, a
//!    nonlinear variable projection). Measured: with a strong prior the joint problem crawls
//!    for hundreds of iterations because a few frames' angle sub-problems are far from
//!    linear (the wrist flexion nearly parallel to every finger's flexion makes each
//!    frame's angles ill-conditioned); with inner iterations the same stage converges in
//!    about 30 iterations.
//! 5. A joint-range penalty ([`Problem::set_relative_limits`], `range_weight`, default 100
//!    mm² per rad²) on the absolute angles `c_i + Δθ_ji`, whose frame-1 values `c_i` are
//!    extra unknowns (shared by all frames, so they join the axes in the reduced system and
//!    the Gauss-Newton model of the penalty is exact). The nearly planar finger chains have
//!    exact alternative solutions whose angles spread over more than the joint's range
//!    (measured on single fingers: PIP spreads of 137 % of the range); the penalty rules
//!    them out and is zero for any hand moving within its ranges.
//! 6. When the final RMS nail error is above `accept_rms`, up to `restarts` more runs from
//!    the inverse-kinematics angles perturbed by `restart_sigma` (rad), keeping the best
//!    (default 0: measured, restarts from the same local minimum's neighbourhood did not
//!    reach the subject).
//! 7. Basin hopping ([`hop`], `angle_starts` default 16, `axis_hops` default 12): when
//!    the final run is still above `accept_rms`, every frame's angles are re-solved with
//!    the axes held from that many random points in the ranges (best kept; by default
//!    each finger's own joints from every point with the wrist held, each finger's best
//!    kept independently: [`Problem::optimise_angles_split`]) and the run is
//!    repeated while that helps; then random perturbations of all axes (`hop_sizes` times a
//!    size proportional to the RMS error), each
//!    followed by the same angle re-solve and a run, kept when the cost drops. Why: most
//!    local minima of the joint problem hold a few frames in a wrong
//!    basin of their inverse kinematics; the rest lie within about 0.01 rad and 0.2 mm of
//!    the subject. See BENCHMARKS.md for the recovery rates with and without it. Runs end
//!    at a plateau (`lm.plateau_window`/`plateau_reduction`, default less than 0.1 % in 10
//!    iterations), except those that finish a near-exact fit (RMS ≤ 1e-6 mm): the next hop
//!    replaces a run creeping along a plateau (measured: ~40 % of all iterations were such
//!    runs).
//! 8. While no attempt fits to `accept_rms` (nor, when the noise level is known from
//!    `pose_noise` or the task's covariances and no `posterior` is asked for, to the noise:
//!    such a fit also skips step 7): steps 1 and 3-7 again from the initial model
//!    scaled about its base origin by each of `restart_scales` in turn (default 0.92, 1.08,
//!    0.85, 1.15: a uniformly smaller or larger hand), the lowest cost kept: real hands
//!    differ from the nominal one's lengths by about ±15 %, and some subjects are reached
//!    only from a scaled start.
//! 9. At the minimal number of frames (square design equations, many exact solutions) the
//!    attempts of step 8 all run even after an exact fit, and the exact fit nearest the
//!    initial model is returned (`nearest_exact`; [`Solution::exact_fits`] says how many
//!    distinct ones were found): with the shaped prior the nearest by its Mahalanobis
//!    distance (the most probable hand under the variability model), with the plain one by
//!    `√Σ (ℓ θ)² + d²` over the axes. With the shaped prior every attempt there also runs a
//!    second time with the plain pull (`square_plain_pull`, its random draws those of a
//!    plain-pull solve alone), and the choice is among the exact fits of both: the two
//!    pulls relax toward different exact fits, and each finds subjects the other misses.

use std::time::Instant;

use handsynth_kinematics::{PoseFrame, Task, TreeModel};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::dims::min_frames;
use crate::init::{initialise, Initial};
use crate::lm::{Control, Iteration, LmSummary};
use crate::prior::Variability;
use crate::problem::{Problem, State};
use crate::quality::{identifiability_with, Identifiability};
use crate::Error;

mod holdout;
mod hops;
mod keys;
mod options;
mod posterior;
mod prior_path;
mod robust_rounds;

pub use holdout::{Holdout, HoldoutScore};
pub use hops::hop;
pub use keys::{finite_number, OptionKey, OPTION_KEYS};
pub use options::{PoseFrameChoice, SolveOptions, Stage};
use posterior::posterior_fit;
use prior_path::{attempt, variability_prior, PriorPath};
pub use robust_rounds::{Outlier, RobustReport};

/// Progress reported to the observer of [`solve`].
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    /// Attempt (0 = first, then restarts).
    pub attempt: usize,
    /// Run within the attempt (stage and prior step).
    pub run: usize,
    /// The iteration.
    pub iteration: &'a Iteration,
}

/// The fitted mechanism and how it was found.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The problem (model restricted to the task's branches).
    pub problem: Problem,
    /// The unknowns at the end.
    pub state: State,
    /// The fitted model in the data's frame, reference configuration = frame 1, tools =
    /// the marker poses of frame 1, limits those of the initial model shifted by its
    /// frame-1 angles.
    pub model: TreeModel,
    /// Angles of every frame (frame 1: zeros) relative to frame 1.
    pub angles: Vec<Vec<f64>>,
    /// The initialisation.
    pub initial: Initial,
    /// Every LM run, in order (of the attempt kept).
    pub runs: Vec<LmSummary>,
    /// Number of attempts made (1 + the restarts and scaled attempts used).
    pub attempts: usize,
    /// Final cost `½ Σ r²` (no prior).
    pub cost: f64,
    /// RMS nail position (mm) and rotation (rad) error over all observed blocks.
    pub rms: (f64, f64),
    /// Wall time, s.
    pub seconds: f64,
    /// True when the observer stopped the solve.
    pub stopped: bool,
    /// Identifiability and predicted standard deviations.
    pub identifiability: Identifiability,
    /// Distinct exact fits (RMS at most `accept_rms`) among the attempts made: more than one
    /// means the data admit several hands ([`SolveOptions::nearest_exact`]); then the one
    /// nearest the initial model is returned.
    pub exact_fits: usize,
    /// The other distinct exact fits (`exact_fits − 1` of them where the returned fit is
    /// exact), in the order found: other hands that fit the data just as well.
    pub alternatives: Vec<State>,
    /// The maximum a posteriori fit ([`SolveOptions::posterior`]), or why there is none.
    pub posterior: Option<Result<PosteriorFit, String>>,
    /// The robust estimation's findings ([`SolveOptions::robust`]): the outliers left out,
    /// the noise level and the covariances' check. `None` when it was off.
    pub robust: Option<RobustReport>,
    /// The held-out validation of the least-squares fit, the maximum a posteriori fit (when
    /// made) and the initial model ([`SolveOptions::holdout_folds`]); `None` when off, when
    /// the solve was stopped, or when a fold's training frames are too few to determine the
    /// axes.
    pub holdout: Option<Holdout>,
}

/// Which estimate [`Solution::fit`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Estimate {
    /// The least-squares fit ([`Solution::state`]).
    #[serde(rename = "least squares")]
    LeastSquares,
    /// The maximum a posteriori fit ([`Solution::posterior`]).
    #[serde(rename = "maximum a posteriori")]
    MaximumAPosteriori,
}

impl Estimate {
    /// "least squares" or "maximum a posteriori".
    pub fn name(self) -> &'static str {
        match self {
            Estimate::LeastSquares => "least squares",
            Estimate::MaximumAPosteriori => "maximum a posteriori",
        }
    }
}

/// The answer of a solve, borrowed from its [`Solution`]: the maximum a posteriori fit where
/// one was asked for ([`SolveOptions::posterior`]) and made, unless the held-out validation
/// found the least-squares fit to predict better; else the least-squares fit.
#[derive(Clone, Copy, Debug)]
pub struct Fit<'a> {
    /// Which one it is.
    pub estimate: Estimate,
    /// Its unknowns.
    pub state: &'a State,
    /// The fitted model.
    pub model: &'a TreeModel,
    /// Per frame (frame 1 first, zeros), the relative joint angles.
    pub angles: &'a [Vec<f64>],
    /// What the data determine (posterior standard deviations for the MAP fit).
    pub identifiability: &'a Identifiability,
    /// Data cost `½ Σ r²`.
    pub cost: f64,
    /// RMS nail position (mm) and rotation (rad) error.
    pub rms: (f64, f64),
    /// The MAP fit's details, for [`Estimate::MaximumAPosteriori`].
    pub posterior: Option<&'a PosteriorFit>,
}

impl Solution {
    /// The answer: the maximum a posteriori fit when it was made, else the least-squares
    /// fit (the other one stays beside it in the solution).
    ///
    /// With a held-out validation ([`Solution::holdout`]) the one of the two that predicts
    /// the held-out frames better.
    pub fn fit(&self) -> Fit<'_> {
        let least_squares_predicts_better = self.holdout.as_ref().is_some_and(|h| {
            let score = |name: &str| h.scores.iter().find(|s| s.fit == name).map(|s| s.score_mm);
            matches!(
                (score(Estimate::LeastSquares.name()), score(Estimate::MaximumAPosteriori.name())),
                (Some(a), Some(b)) if a < b
            )
        });
        match &self.posterior {
            Some(Ok(p)) if !least_squares_predicts_better => Fit {
                estimate: Estimate::MaximumAPosteriori,
                state: &p.state,
                model: &p.model,
                angles: &p.angles,
                identifiability: &p.identifiability,
                cost: p.cost,
                rms: p.rms,
                posterior: Some(p),
            },
            _ => Fit {
                estimate: Estimate::LeastSquares,
                state: &self.state,
                model: &self.model,
                angles: &self.angles,
                identifiability: &self.identifiability,
                cost: self.cost,
                rms: self.rms,
                posterior: None,
            },
        }
    }

    /// Why the maximum a posteriori fit asked for was not made; `None` when it was, or was
    /// not asked for.
    pub fn posterior_unavailable(&self) -> Option<&str> {
        match &self.posterior {
            Some(Err(why)) => Some(why),
            _ => None,
        }
    }
}

/// The maximum a posteriori fit under the variability prior ([`SolveOptions::posterior`]).
#[derive(Clone, Debug)]
pub struct PosteriorFit {
    /// The fitted model (as [`Solution::model`]).
    pub model: TreeModel,
    /// Its unknowns.
    pub state: State,
    /// Per frame (frame 1 first, zeros), the relative joint angles.
    pub angles: Vec<Vec<f64>>,
    /// Data cost `½ Σ r²` at the fit (no prior).
    pub cost: f64,
    /// RMS nail position (mm) and rotation (rad) error.
    pub rms: (f64, f64),
    /// What the data determine, and the posterior standard deviations.
    pub identifiability: Identifiability,
    /// The pose noise used, mm.
    pub pose_noise: f64,
    /// Whether it was given ([`SolveOptions::pose_noise`]) rather than estimated.
    pub noise_given: bool,
    /// The prior's model.
    pub variability: Variability,
    /// The LM run that gave the fit.
    pub run: LmSummary,
    /// Whether that run started from the initial model (the prior's centre) rather than
    /// from a least-squares fit (the returned one and the other attempts'; all are run, the
    /// lowest posterior cost is kept).
    pub from_initial: bool,
}

/// Are the design equations of `problem` square (Table 5.2's independent equations `n_f⁰`,
/// 6 per branch and relative frame, no more than its independent unknowns `n_x⁰`, 4 per
/// axis plus one angle per joint and relative frame: [`crate::dims`])? Then they have many isolated exact solutions (Table 5.2's Bézout bound); with
/// more equations than unknowns a generic data set has only its own.
pub fn is_square(problem: &Problem) -> bool {
    let chains: Vec<usize> = problem.chains.iter().map(Vec::len).collect();
    let d = crate::dims::dims(&chains, problem.n_free(), Some(problem.n_frames));
    d.nf0 <= d.nx0
}

/// The outcome of lowest cost (the first of equal ones).
fn lowest_cost<T>(
    outcomes: &[(State, Vec<LmSummary>, f64, f64, T)],
) -> Option<&(State, Vec<LmSummary>, f64, f64, T)> {
    outcomes
        .iter()
        .reduce(|best, o| if o.2 < best.2 { o } else { best })
}

/// Two fits whose axes all agree within this (rad, mm) count as one.
const SAME_FIT: f64 = 1e-4;

/// Distance of the axes of `st` from the reference lines `reference` (near the points
/// `near`): `√Σ (ℓ θ)² + d²` over the axes, θ the angle and d the distance near the point.
fn axis_distance(
    problem: &Problem,
    st: &State,
    reference: &[handsynth_dualquat::Line],
    near: &[handsynth_dualquat::nalgebra::Vector3<f64>],
) -> f64 {
    let names = problem.model.qualified_joint_names();
    crate::quality::axis_errors(&names, &st.lines(), near, reference)
        .iter()
        .map(|e| (problem.rot_scale * e.direction).powi(2) + e.position.powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Do the axes of `a` and `b` agree within [`SAME_FIT`]?
fn same_fit(problem: &Problem, a: &State, b: &State) -> bool {
    let names = problem.model.qualified_joint_names();
    let near: Vec<_> = a.axes.iter().map(|x| x.point).collect();
    crate::quality::axis_errors(&names, &a.lines(), &near, &b.lines())
        .iter()
        .all(|e| e.direction <= SAME_FIT && e.position <= SAME_FIT)
}

fn rms(p: &Problem, st: &State) -> (f64, f64) {
    let fr = p.frame_residuals(st);
    let n = fr.len().max(1) as f64;
    (
        (fr.iter().map(|x| x.0 * x.0).sum::<f64>() / n).sqrt(),
        (fr.iter().map(|x| x.1 * x.1).sum::<f64>() / n).sqrt(),
    )
}

/// Checks there are enough frames (thesis eq. 5.3) for the free axes of `problem`.
pub fn check_frames(problem: &Problem) -> Result<(), Error> {
    let b = problem.n_branches();
    let r = problem.n_free();
    let have = problem.n_frames;
    match min_frames(b, r) {
        None => Err(Error::NeverDetermined {
            branches: b,
            dof: r,
        }),
        Some(needed) if have < needed => Err(Error::TooFewFrames {
            branches: b,
            dof: r,
            needed,
            have,
        }),
        Some(_) => Ok(()),
    }
}

/// Fits the axes of `init` (its topology, its axes as the starting point) to `task`.
/// `observer` sees every LM iteration and may stop the solve (the best result so far is
/// returned, with `stopped` set).
///
/// With [`SolveOptions::robust`] (the default) every pose residual is whitened by its
/// covariance where the task gives one, and after the strategy's fit the poses that fail
/// the outlier test ([`crate::robust`]) are left out and the strategy runs again without
/// them ([`Solution::robust`] lists them).
pub fn solve(
    task: &Task,
    init: &TreeModel,
    opts: &SolveOptions,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Solution, Error> {
    let start = Instant::now();
    opts.validate()?;
    // The time limit stops the solve as its observer would.
    let observer = &mut |p: &Progress| match opts.max_seconds {
        Some(t) if start.elapsed().as_secs_f64() > t => Control::Stop,
        _ => observer(p),
    };
    let mut task = task.clone();
    task.pose_frame = match opts.pose_frame {
        PoseFrameChoice::Auto => auto_pose_frame(&task, init, opts.rot_scale)?,
        choice => choice.resolve(),
    };
    let whitening = crate::robust::whitening(&task, opts.rot_scale);
    let mut sol = solve_plain(&task, init, opts, &whitening, observer)?;
    robust_rounds::reject_outliers(&task, init, opts, &whitening, &mut sol, observer)?;
    sol.seconds = start.elapsed().as_secs_f64();
    Ok(sol)
}

/// The frame `PoseFrameChoice::Auto` takes `task`'s poses in. Poses declared in a camera's
/// frame (tracked data) get the estimated base. Poses declared in the model's frame (the
/// default, and all a thesis folder can say) keep the identity base unless the estimated
/// one places the initial model's nails clearly nearer the measured ones (its RMS nail
/// position error after inverse kinematics, over every frame, below half the identity's),
/// as for poses that are in fact in another frame. The estimate comes from the frame-1 nail
/// poses of a hand that is not the subject's, so on model-frame data it can fit slightly
/// better by the design equations' cost and still start the runs in a wrong basin
/// (measured: generic subjects at 50 frames; comparing that cost lost one in four).
fn auto_pose_frame(task: &Task, init: &TreeModel, rot_scale: f64) -> Result<PoseFrame, Error> {
    if task.pose_frame == PoseFrame::Camera {
        return Ok(PoseFrame::Camera);
    }
    let rms = |frame: PoseFrame| -> Result<f64, Error> {
        let mut t = task.clone();
        t.pose_frame = frame;
        Ok(initialise(init, &t, rot_scale)?.rms_position)
    };
    let identity = rms(PoseFrame::Model)?;
    let estimated = rms(PoseFrame::Camera)?;
    Ok(if estimated < 0.5 * identity {
        PoseFrame::Camera
    } else {
        PoseFrame::Model
    })
}

/// The strategy on `task` as given (every pose kept), its blocks weighted by `whitening`.
fn solve_plain(
    task: &Task,
    init: &TreeModel,
    opts: &SolveOptions,
    whitening: &crate::robust::Whitening,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Solution, Error> {
    let start = Instant::now();
    let mut problem = Problem::new(init, task, opts.rot_scale)?;
    problem.set_weights(whitening.matrices.clone());
    check_frames(&problem)?;
    if opts.range_weight > 0.0 {
        let (lo, hi) = problem.model.limits();
        problem.set_relative_limits(Some((
            lo.iter().map(|l| l - opts.range_slack).collect(),
            hi.iter().map(|h| h + opts.range_slack).collect(),
            opts.range_weight,
        )));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let normal = Normal::new(0.0, opts.restart_sigma.max(1e-300))
        .map_err(|e| Error::InvalidOptions(e.to_string()))?;
    // Every attempt's outcome (state, runs, cost, RMS nail error, initialisation).
    let mut outcomes: Vec<(State, Vec<LmSummary>, f64, f64, Initial)> = Vec::new();
    // Square design equations have many exact solutions: every attempt runs.
    let square = opts.nearest_exact && is_square(&problem);
    let mut attempts = 0;
    let mut stopped = false;
    let scales: Vec<f64> = std::iter::once(1.0)
        .chain(opts.restart_scales.iter().copied())
        .collect();
    // The pulls of the attempts: the one asked for, and at square data the plain one too
    // (`square_plain_pull`).
    let mut shapes = vec![opts.prior_shape.as_ref()];
    if square && opts.square_plain_pull && opts.prior_shape.is_some() {
        shapes.push(None);
    }
    let passes: Vec<(bool, Option<&Variability>, f64)> = shapes
        .iter()
        .flat_map(|sh| {
            scales
                .iter()
                .enumerate()
                .map(move |(k, &sc)| (k == 0, *sh, sc))
        })
        .collect();
    // The noise level the data are known to have (a given pose noise, else the
    // covariances'), for the early end of the attempts and the hops. With `posterior` too:
    // its fit starts from the least-squares fit and from the initial model (the prior's
    // centre) whatever the attempts (measured, 300 noisy frames with covariances: every
    // attempt run, 757 s, of which the MAP fit's LM 4.5 s).
    let noise_level = opts.pose_noise.or(whitening.pose_noise());
    // Each attempt's pull; the first (the initial model as given, the pull asked for) also
    // picks among exact fits.
    let mut pulls: Vec<PriorPath> = Vec::new();
    'scales: for (first_of_pull, shape, scale) in passes {
        if first_of_pull {
            // Each pull's attempts draw the same random numbers as a solve with that pull
            // alone: the second pull's attempts are those of a plain-pull solve.
            rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
        }
        // The initial model at this scale (1: as given; a real hand's lengths differ from
        // the nominal one's by about ±15 %).
        let scaled_init;
        let init_s = if scale == 1.0 {
            init
        } else {
            scaled_init = init.scaled(scale);
            &scaled_init
        };
        let initial = initialise(init_s, task, opts.rot_scale)?;
        let scaled_model;
        let model_s = if scale == 1.0 {
            &problem.model
        } else {
            scaled_model = problem.model.scaled(scale);
            &scaled_model
        };
        pulls.push(PriorPath::new(model_s, &initial, shape)?);
        let pull = &pulls[pulls.len() - 1];
        for a in 0..=opts.restarts {
            let st0 = if a == 0 {
                initial.state.clone()
            } else {
                let mut s = initial.state.clone();
                for f in &mut s.angles {
                    for x in f.iter_mut() {
                        *x += normal.sample(&mut rng);
                    }
                }
                s
            };
            let attempt_no = attempts;
            attempts += 1;
            let mut obs = |run: usize, it: &Iteration| {
                observer(&Progress {
                    attempt: attempt_no,
                    run,
                    iteration: it,
                })
            };
            let (st, runs, stop) = attempt(&mut problem, st0, pull, opts, &mut obs)?;
            // Basin hopping looks for a lower minimum; a fit already at the known noise level
            // has none to find that the data could tell apart.
            let fitted_to_noise = || {
                noise_level.is_some_and(|n| at_noise_level(&problem, &st, n, opts.rank_tolerance))
            };
            let (st, runs, stop) = if stop {
                (st, runs, true)
            } else if fitted_to_noise() {
                (st, runs, false)
            } else {
                hop(&problem, st, runs, opts, &mut rng, &mut obs)?
            };
            let c = problem.cost(&st, None);
            let e = rms(&problem, &st).0;
            outcomes.push((st, runs, c, e, initial.clone()));
            if stop {
                stopped = true;
                break 'scales;
            }
            if !square && lowest_cost(&outcomes).is_some_and(|o| o.3 <= opts.accept_rms) {
                break 'scales;
            }
            // Noisy data with a known noise level: a fit whose residual is that of the noise
            // explains the data as well as any could, so no further attempt can change the
            // answer by more than the noise does.
            if let (false, Some(sigma), Some(best)) = (square, noise_level, lowest_cost(&outcomes))
            {
                if at_noise_level(&problem, &best.0, sigma, opts.rank_tolerance) {
                    break 'scales;
                }
            }
        }
    }
    // Distinct exact fits; on square data the one nearest the (unscaled) initial model is
    // returned, otherwise (or when stopped) the lowest cost.
    let exact: Vec<_> = outcomes.iter().filter(|o| o.3 <= opts.accept_rms).collect();
    let mut distinct: Vec<&State> = Vec::new();
    for o in &exact {
        if !distinct.iter().any(|d| same_fit(&problem, d, &o.0)) {
            distinct.push(&o.0);
        }
    }
    let exact_fits = distinct.len();
    let nearest = match pulls.first() {
        Some(pull) if square && !stopped => {
            let mut best: Option<(f64, _)> = None;
            for o in &exact {
                let d = pull.distance(&problem, &o.0);
                if best.as_ref().is_none_or(|b| d < b.0) {
                    best = Some((d, *o));
                }
            }
            best.map(|b| b.1)
        }
        _ => None,
    };
    let Some((state, runs, cost, _, initial)) = nearest.or(lowest_cost(&outcomes)).cloned() else {
        return Err(Error::Numerical("no attempt was made".into()));
    };
    let alternatives: Vec<State> = distinct
        .iter()
        .filter(|d| !same_fit(&problem, d, &state))
        .map(|d| (*d).clone())
        .collect();

    // Identifiability is about what the data determine: without the range penalty (and
    // its offsets).
    let offsets = state.offsets.clone();
    problem.set_limits(None);
    // Covariances given: their noise level, unless one is given.
    let noise = opts.pose_noise.or(whitening.pose_noise());
    let ident = identifiability_with(&problem, &state, opts.rank_tolerance, noise);
    let mut model = fitted_model(&problem, &state, &initial);
    if offsets.len() == problem.n_joints() {
        // The range penalty's frame-1 angles: limits relative to the reference (frame 1).
        let (lo, hi) = problem.model.limits();
        for (i, j) in model.joints_mut().enumerate() {
            j.lower = lo[i] - offsets[i];
            j.upper = hi[i] - offsets[i];
        }
    }
    let posterior = match opts.posterior {
        Some(var) if !stopped => {
            // The other attempts' fits are starting points too (at the minimal number of
            // frames, other exact fits of the data).
            let others: Vec<State> = outcomes
                .iter()
                .map(|o| o.0.clone())
                .filter(|s| *s != state)
                .collect();
            Some(posterior_fit(
                &problem,
                &state,
                &others,
                &outcomes[0].4,
                &initial,
                &ident,
                var,
                opts,
            )?)
        }
        Some(_) => Some(Err("the solve was stopped".to_string())),
        None => None,
    };
    // The held-out validation of the candidates (not when stopped, nor past the time limit).
    let holdout = match opts.holdout_folds {
        k if k >= 2 && !stopped => {
            let map_prior = match &posterior {
                Some(Ok(p)) => Some(
                    variability_prior(&problem.model, &outcomes[0].4, &p.variability)?
                        .scaled(p.pose_noise),
                ),
                _ => None,
            };
            let mut candidates = vec![holdout::Candidate {
                name: Estimate::LeastSquares.name(),
                state: &state,
                refit: Some(None),
            }];
            if let (Some(Ok(p)), Some(prior)) = (&posterior, &map_prior) {
                candidates.push(holdout::Candidate {
                    name: Estimate::MaximumAPosteriori.name(),
                    state: &p.state,
                    refit: Some(Some(prior)),
                });
            }
            // The initial model as given (unscaled): the hand the user would have without
            // the personalisation.
            candidates.push(holdout::Candidate {
                name: "initial model",
                state: &outcomes[0].4.state,
                refit: None,
            });
            let mut late = || {
                opts.max_seconds
                    .is_some_and(|t| start.elapsed().as_secs_f64() > t)
            };
            holdout::holdout(&problem, &candidates, k, &opts.lm, &mut late)?
        }
        _ => None,
    };
    let angles = relative_angles(&problem, &state);
    let rms = rms(&problem, &state);
    Ok(Solution {
        holdout,
        model,
        angles,
        runs,
        attempts,
        cost,
        rms,
        seconds: start.elapsed().as_secs_f64(),
        stopped,
        identifiability: ident,
        exact_fits,
        alternatives,
        posterior,
        state,
        initial,
        problem,
        robust: None,
    })
}
/// Whether the residual of `st` is that of pose noise `sigma` (mm): its noise estimate on
/// the degrees of freedom of the standard deviations (no range penalty) is within the 99 %
/// quantile of the chi-square law at `sigma`.
fn at_noise_level(problem: &Problem, st: &State, sigma: f64, rank_tolerance: f64) -> bool {
    let mut p = problem.clone();
    p.set_limits(None);
    let id = identifiability_with(&p, st, rank_tolerance, None);
    let nu = id.residual_dof;
    nu > 0.5
        && id.estimated_variance > 0.0
        && id.estimated_variance * nu <= sigma * sigma * crate::robust::chi2_quantile(nu, 0.99)
}

/// Per frame (frame 1 first, zeros), the angles of `st` relative to frame 1.
fn relative_angles(problem: &Problem, st: &State) -> Vec<Vec<f64>> {
    let mut angles = vec![vec![0.0; problem.n_joints()]];
    angles.extend(st.angles.iter().cloned());
    angles
}

/// The fitted model: the problem's topology with the solved axes, tools = marker poses of
/// frame 1, limits shifted by the initial frame-1 angles.
pub fn fitted_model(problem: &Problem, st: &State, initial: &Initial) -> TreeModel {
    let mut m = problem
        .model
        .with_axes(&st.lines())
        .unwrap_or_else(|| problem.model.clone());
    if let Some(q1) = initial.angles.first() {
        for (j, &t) in m.joints_mut().zip(q1) {
            j.lower -= t;
            j.upper -= t;
        }
    }
    for (k, b) in m.branches.iter_mut().enumerate() {
        b.tool = problem.first_pose(k);
    }
    m.name = format!("{} (fitted)", m.name);
    m
}
