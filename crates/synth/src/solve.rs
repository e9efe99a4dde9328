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
//! 8. While no attempt fits to `accept_rms`: steps 1 and 3-7 again from the initial model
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

use handsynth_kinematics::{Task, TreeModel};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::dims::min_frames;
use crate::init::{initialise, Initial};
use crate::lm::{levenberg_marquardt, Control, Iteration, LmOptions, LmSummary};
use crate::prior::{variability_covariance, Variability};
use crate::problem::{Prior, Problem, State};
use crate::quality::{identifiability_with, Identifiability};
use crate::Error;

/// One stage: the branches it solves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// Branch names.
    pub branches: Vec<String>,
}

/// Options of [`solve`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolveOptions {
    /// Each LM run.
    pub lm: LmOptions,
    /// `ℓ`, mm per rad, weighing rotation against position errors.
    pub rot_scale: f64,
    /// Prior weights, one LM run each.
    pub prior_schedule: Vec<f64>,
    /// The shape of the prior runs' pull toward the initial model: the Gaussian prior of
    /// this variability model ([`crate::prior`]: how a subject's link lengths, axis tilts
    /// and offsets differ from the initial model's, and how far the initialisation's
    /// frame-1 angles and base transform may be off), at weight `w` of `prior_schedule` as
    /// if the nail poses had noise `prior_sigma · √w` mm. The pull is then weak along the
    /// directions in which hands differ (a longer finger moves all its distal axes
    /// together) and strong across them. `None`: the plain pull, every axis toward its
    /// initial line by its direction (× ℓ) and position differences, all alike. The shaped
    /// pull recovers more subjects at the minimal number of frames and solves more in the
    /// first attempt (BENCHMARKS.md, docs/BENCHMARKS-HISTORY.md).
    #[serde(default = "default_prior_shape")]
    pub prior_shape: Option<Variability>,
    /// See `prior_shape`: the pose noise (mm) that the shaped prior at weight 1 stands for.
    #[serde(default = "default_prior_sigma")]
    pub prior_sigma: f64,
    /// Stages before the joint solve; empty: all at once.
    pub stages: Vec<Stage>,
    /// Extra runs from perturbed angles when the fit is poor.
    pub restarts: usize,
    /// Further attempts when every attempt so far ended above `accept_rms`: the whole
    /// strategy again from the initial model scaled about its base origin by each factor in
    /// turn ([`TreeModel::scaled`]); the lowest cost wins. Empty: none.
    #[serde(default = "default_restart_scales")]
    pub restart_scales: Vec<f64>,
    /// Standard deviation of the restart perturbation, rad.
    pub restart_sigma: f64,
    /// RMS nail position error (mm) below which a run is accepted without restarts or
    /// hops. Default 1e-12: at the minimal number of frames the Jacobian is nearly singular,
    /// and fits at 1e-7 and 2e-11 mm RMS were measured 1e-3 rad and 4.5e-6 mm away from the
    /// subject (the hops' fresh runs finish the convergence; exact fits end near 5e-14 mm).
    pub accept_rms: f64,
    /// Seed of the restart perturbations.
    pub seed: u64,
    /// Relative eigenvalue below which a direction counts as undetermined.
    pub rank_tolerance: f64,
    /// Weight (mm² per rad²) of the joint-range penalty on the absolute angles implied by
    /// the relative ones ([`Problem::set_relative_limits`]); 0: off. It picks, among the
    /// exact solutions, those that move within the initial model's ranges.
    #[serde(default)]
    pub range_weight: f64,
    /// Slack (rad) added on both sides of every range before the penalty applies.
    #[serde(default)]
    pub range_slack: f64,
    /// Convergence tolerance of the runs with the prior on (the larger of this and
    /// `lm.tolerance`): those runs only steer toward the anatomical basin, so they need not
    /// converge to 1e-10.
    #[serde(default = "default_prior_tolerance")]
    pub prior_tolerance: f64,
    /// Basin hopping over the angles: random starting points (uniform in the joint ranges)
    /// tried per frame when the final run ends above `accept_rms` (`hop`); 0: off.
    #[serde(default = "default_angle_starts")]
    pub angle_starts: usize,
    /// Basin hopping over the axes: random perturbations of every axis tried when the
    /// angle hops no longer help (`hop`); 0: off.
    #[serde(default = "default_axis_hops")]
    pub axis_hops: usize,
    /// Sizes of the axis perturbations, used in turn, as multiples of `20 rad/mm` times the
    /// current RMS nail error (clamped to [1e-4, 0.05] rad); positions move `30 mm` per rad.
    #[serde(default = "default_hop_sizes")]
    pub hop_sizes: Vec<f64>,
    /// Angle re-solves start every branch's own joints from each random point with the
    /// shared (wrist) joints held, the best start of each branch kept independently, then
    /// polish the whole frame ([`Problem::optimise_angles_split`]); false: whole-frame
    /// starts (every joint from the same random point).
    #[serde(default = "default_true")]
    pub per_branch_starts: bool,
    /// Plateau stop of the runs with the prior on (those only steer toward the anatomical
    /// basin): a run ends when its cost fell by less than `prior_plateau_reduction` over
    /// its last `prior_plateau_window` iterations (0: off). Default the same as the
    /// prior-free runs' (`lm.plateau_window` / `lm.plateau_reduction`: 0.1 % in 10).
    /// The prior runs reach their plateau within a few iterations and then creep; a
    /// looser stop (1 % in 3) makes a solve faster but recovers fewer subjects, so it is
    /// not the default.
    #[serde(default = "default_prior_plateau_window")]
    pub prior_plateau_window: usize,
    /// See `prior_plateau_window`.
    #[serde(default = "default_prior_plateau_reduction")]
    pub prior_plateau_reduction: f64,
    /// When the design equations are square ([`is_square`]: the minimal number of frames
    /// of Table 5.2 when it divides evenly, e.g. 27 for the hand, 45 for index+middle; they
    /// then have many isolated exact solutions), run every attempt even after an exact fit and return
    /// the exact fit nearest the initial model (the anatomical choice among them; with
    /// `prior_shape` by its Mahalanobis distance);
    /// [`Solution::exact_fits`] counts the distinct ones found. Elsewhere (more frames than
    /// the minimum) the first exact fit ends the solve. Where the data admit another exact
    /// hand, the subject is usually the one nearer the initial model.
    #[serde(default = "default_true")]
    pub nearest_exact: bool,
    /// At square data with the shaped pull (`nearest_exact` and `prior_shape` set), run
    /// every attempt a second time with the plain pull, pooling their exact fits for the
    /// choice (by the shaped prior's Mahalanobis distance). The two pulls relax toward
    /// different exact fits, and at the minimal number of frames each finds subjects the
    /// other misses (the two lose largely different subjects in the recovery benchmark).
    /// Twice the attempts (the time of a square solve about doubles); elsewhere nothing
    /// changes.
    #[serde(default = "default_true")]
    pub square_plain_pull: bool,
    /// After the fit, also the maximum a posteriori fit under the Gaussian prior of this
    /// variability model around the initial model ([`crate::prior`]), with its posterior
    /// standard deviations ([`Solution::posterior`]): for noisy data, where the data alone
    /// leave the weakest axes far outside the linear regime. `None`: not done.
    #[serde(default)]
    pub posterior: Option<Variability>,
    /// The pose noise, mm per translation component (`/ ℓ` per rotation component), for the
    /// predicted standard deviations and the posterior: `None` estimates it from the
    /// residual, which the minimal number of frames does not allow.
    #[serde(default)]
    pub pose_noise: Option<f64>,
}

fn default_true() -> bool {
    true
}

fn default_prior_plateau_window() -> usize {
    PLATEAU_WINDOW
}

fn default_prior_plateau_reduction() -> f64 {
    PLATEAU_REDUCTION
}

fn default_prior_shape() -> Option<Variability> {
    Some(Variability::default())
}

fn default_prior_sigma() -> f64 {
    1.0
}

fn default_prior_tolerance() -> f64 {
    1e-10
}

/// Uniformly smaller and larger hands, nearest first: some subjects whose first attempt ends
/// in a local minimum are reached only from ±15 %.
fn default_restart_scales() -> Vec<f64> {
    vec![0.92, 1.08, 0.85, 1.15]
}

fn default_angle_starts() -> usize {
    16
}

fn default_axis_hops() -> usize {
    12
}

fn default_hop_sizes() -> Vec<f64> {
    vec![1.0, 0.3, 3.0]
}

/// RMS nail error (mm) under which an axis hop counts as finishing a convergence
/// ([`hop`]), with its own budget of `FINISHING_HOPS`.
const NEAR_EXACT_RMS: f64 = 1e-6;

/// The default plateau stop of the solve's runs ([`LmOptions::plateau_window`]): less than
/// 0.1 % in 10 iterations.
const PLATEAU_WINDOW: usize = 10;
const PLATEAU_REDUCTION: f64 = 1e-3;

/// Hops allowed from near-exact fits, besides `axis_hops`.
const FINISHING_HOPS: usize = 20;

/// Axis hop size per mm of RMS nail error (rad/mm), before `hop_sizes` and clamped to
/// [1e-4, 0.05] rad.
const HOP_RAD_PER_MM: f64 = 20.0;

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            lm: LmOptions {
                inner_iterations: 10,
                plateau_window: PLATEAU_WINDOW,
                plateau_reduction: PLATEAU_REDUCTION,
                ..LmOptions::default()
            },
            rot_scale: 50.0,
            prior_schedule: vec![1.0, 1e-1, 1e-2, 1e-3, 1e-4, 0.0],
            prior_shape: default_prior_shape(),
            prior_sigma: default_prior_sigma(),
            stages: Vec::new(),
            restarts: 0,
            restart_scales: default_restart_scales(),
            restart_sigma: 0.05,
            accept_rms: 1e-12,
            seed: 1,
            rank_tolerance: 1e-10,
            range_weight: 1e2,
            range_slack: 0.0,
            prior_tolerance: default_prior_tolerance(),
            angle_starts: default_angle_starts(),
            axis_hops: default_axis_hops(),
            hop_sizes: default_hop_sizes(),
            per_branch_starts: true,
            prior_plateau_window: default_prior_plateau_window(),
            prior_plateau_reduction: default_prior_plateau_reduction(),
            nearest_exact: true,
            square_plain_pull: true,
            posterior: None,
            pose_noise: None,
        }
    }
}

impl SolveOptions {
    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), Error> {
        self.lm.validate()?;
        if let Some(n) = self.pose_noise.filter(|n| !(n.is_finite() && *n > 0.0)) {
            return Err(Error::InvalidOptions(format!(
                "pose noise must be a positive number of mm, got {n}"
            )));
        }
        if let Some(v) = &self.posterior {
            v.validate()?;
        }
        if let Some(v) = &self.prior_shape {
            v.validate()?;
        }
        if !(self.prior_sigma.is_finite() && self.prior_sigma > 0.0) {
            return Err(Error::InvalidOptions(format!(
                "the shaped prior's sigma must be a positive number of mm, got {}",
                self.prior_sigma
            )));
        }
        if !(self.rot_scale > 0.0 && self.rot_scale.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "rotation scale must be positive, got {}",
                self.rot_scale
            )));
        }
        if self.prior_schedule.is_empty()
            || self
                .prior_schedule
                .iter()
                .any(|w| !(*w >= 0.0 && w.is_finite()))
        {
            return Err(Error::InvalidOptions(
                "the prior schedule needs at least one finite, non-negative weight".into(),
            ));
        }
        if !(self.restart_sigma >= 0.0 && self.accept_rms >= 0.0) {
            return Err(Error::InvalidOptions(
                "restart sigma and acceptance RMS must be non-negative".into(),
            ));
        }
        if !(self.range_weight >= 0.0 && self.range_weight.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "joint-range weight must be finite and non-negative, got {}",
                self.range_weight
            )));
        }
        if !(self.range_slack >= 0.0 && self.range_slack.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "joint-range slack must be finite and non-negative (rad), got {}",
                self.range_slack
            )));
        }
        if !(self.prior_tolerance >= 0.0 && self.prior_tolerance < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "prior-run tolerance must be in [0, 1), got {}",
                self.prior_tolerance
            )));
        }
        if self.hop_sizes.iter().any(|h| !(*h > 0.0 && h.is_finite()))
            || (self.axis_hops > 0 && self.hop_sizes.is_empty())
        {
            return Err(Error::InvalidOptions(
                "axis hop sizes must be finite and positive, at least one when hopping".into(),
            ));
        }
        if let Some(x) = self
            .restart_scales
            .iter()
            .find(|x| !(**x > 0.0 && x.is_finite()))
        {
            return Err(Error::InvalidOptions(format!(
                "restart scales must be finite and positive, got {x}"
            )));
        }
        if !(0.0..1.0).contains(&self.prior_plateau_reduction) {
            return Err(Error::InvalidOptions(format!(
                "the prior runs' plateau reduction must be in [0, 1), got {}",
                self.prior_plateau_reduction
            )));
        }
        if !(self.rank_tolerance > 0.0 && self.rank_tolerance < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "rank tolerance must be in (0, 1), got {}",
                self.rank_tolerance
            )));
        }
        Ok(())
    }
}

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

/// The variability model's Gaussian prior around the initialisation `initial` of `model`
/// ([`variability_covariance`] at its base and frame-1 angles), for a pose noise of 1 mm
/// ([`Prior::scaled`] gives any other).
fn variability_prior(
    model: &TreeModel,
    initial: &Initial,
    var: &Variability,
) -> Result<Prior, Error> {
    let q1 = initial
        .angles
        .first()
        .ok_or_else(|| Error::Numerical("initialisation without frame-1 angles".into()))?;
    let (centre, cov) = variability_covariance(model, &initial.base, q1, var)?;
    Prior::gaussian(centre, &cov, 1.0)
}

/// The prior runs' pull toward the initial model ([`SolveOptions::prior_shape`]).
enum PriorPath {
    /// Every axis toward its initial line, all alike.
    Plain(Vec<crate::Axis>),
    /// The variability model's Gaussian prior for a pose noise of 1 mm ([`variability_prior`]).
    Shaped(Prior),
}

impl PriorPath {
    /// The pull for the initialisation `initial` of `model` (the problem's topology, at the
    /// attempt's scale).
    fn new(
        model: &TreeModel,
        initial: &Initial,
        shape: Option<&Variability>,
    ) -> Result<Self, Error> {
        Ok(match shape {
            None => Self::Plain(initial.state.axes.clone()),
            Some(var) => Self::Shaped(variability_prior(model, initial, var)?),
        })
    }

    /// The prior at schedule weight `w` (at 0 a prior that weighs nothing).
    fn at(&self, w: f64, sigma: f64) -> Prior {
        match self {
            Self::Plain(axes) => Prior::new(axes.clone(), w),
            Self::Shaped(unit) if w <= 0.0 => Prior::new(unit.axes.clone(), 0.0),
            Self::Shaped(unit) => unit.scaled(sigma * w.sqrt()),
        }
    }

    /// How far the axes of `st` are from the initial model, for the choice among exact fits
    /// ([`SolveOptions::nearest_exact`]): the plain pull's `√Σ (ℓ θ)² + d²`, the shaped
    /// one's Mahalanobis distance (the subject's most probable one under the prior).
    fn distance(&self, problem: &Problem, st: &State) -> f64 {
        match self {
            Self::Plain(axes) => {
                let reference: Vec<_> = axes.iter().map(crate::Axis::line).collect();
                let near: Vec<_> = axes.iter().map(|a| a.point).collect();
                axis_distance(problem, st, &reference, &near)
            }
            Self::Shaped(unit) => problem
                .gaussian_rows(st, Some(unit))
                .map_or(0.0, |(r, _)| r.iter().map(|x| x * x).sum::<f64>().sqrt()),
        }
    }
}

/// Runs one attempt (stages, then the whole tree) from `st`.
fn attempt(
    problem: &mut Problem,
    st: State,
    pull: &PriorPath,
    opts: &SolveOptions,
    observer: &mut dyn FnMut(usize, &Iteration) -> Control,
) -> Result<(State, Vec<LmSummary>, bool), Error> {
    let r = problem.n_joints();
    let nb = problem.n_branches();
    let mut fixed = vec![false; r];
    let mut st = st;
    let mut runs = Vec::new();
    let mut stages: Vec<Vec<bool>> = Vec::new();
    for s in &opts.stages {
        let mut act = vec![false; nb];
        for name in &s.branches {
            let k = problem.model.branch_index(name).ok_or_else(|| {
                Error::InvalidOptions(format!("stage names unknown branch `{name}`"))
            })?;
            act[k] = true;
        }
        stages.push(act);
    }
    stages.push(vec![true; nb]);
    let n_stages = stages.len();
    let mut run_no = 0;
    for (si, act) in stages.into_iter().enumerate() {
        let last = si + 1 == n_stages;
        let mut free = vec![false; r];
        for k in (0..nb).filter(|&k| act[k]) {
            for &i in &problem.chains[k] {
                free[i] = last || !fixed[i];
            }
        }
        problem.set_active(act.clone());
        problem.set_free(free.clone());
        // After stages, the joint solve starts from their solution: no pull back to the
        // initial model.
        let schedule = if last && n_stages > 1 {
            vec![0.0]
        } else {
            opts.prior_schedule.clone()
        };
        for &w in &schedule {
            let prior = pull.at(w, opts.prior_sigma);
            let rn = run_no;
            // Inner iterations only while the prior holds the axes: without it they hurt
            // the final convergence (measured: from the truth perturbed by 0.003 rad /
            // 0.17 mm, plain LM returned 9/9 runs to the truth, with inner iterations 1/9).
            let lm = LmOptions {
                inner_iterations: if w > 0.0 { opts.lm.inner_iterations } else { 0 },
                tolerance: if w > 0.0 {
                    opts.lm.tolerance.max(opts.prior_tolerance)
                } else {
                    opts.lm.tolerance
                },
                plateau_window: if w > 0.0 {
                    opts.prior_plateau_window
                } else {
                    opts.lm.plateau_window
                },
                plateau_reduction: if w > 0.0 {
                    opts.prior_plateau_reduction
                } else {
                    opts.lm.plateau_reduction
                },
                ..opts.lm.clone()
            };
            let (s2, sum) =
                levenberg_marquardt(problem, st, Some(&prior), &lm, &mut |it| observer(rn, it))?;
            run_no += 1;
            st = s2;
            let stopped = sum.termination == crate::Termination::Stopped;
            runs.push(sum);
            if stopped {
                problem.set_active(vec![true; nb]);
                problem.set_free(vec![true; r]);
                return Ok((st, runs, true));
            }
        }
        for (f, x) in fixed.iter_mut().zip(&free) {
            *f |= *x;
        }
    }
    problem.set_active(vec![true; nb]);
    problem.set_free(vec![true; r]);
    Ok((st, runs, false))
}

/// Random starting angles for every frame: uniform in the joint ranges, as angles relative to
/// frame 1 (whose absolute angles are the range penalty's offsets when it is on).
fn random_starts(
    problem: &Problem,
    st: &State,
    count: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Vec<Vec<f64>> {
    use rand::Rng;
    let (lo, hi) = problem.model.limits();
    let r = problem.n_joints();
    (0..count)
        .map(|_| {
            (0..r)
                .map(|i| {
                    let (a, b) = (lo[i].min(hi[i]), lo[i].max(hi[i]));
                    let c = st.offsets.get(i).copied().unwrap_or(0.5 * (a + b));
                    if b > a {
                        rng.random_range(a..=b) - c
                    } else {
                        a - c
                    }
                })
                .collect()
        })
        .collect()
}

/// Basin hopping after the final run, while the fit is above `accept_rms`.
///
/// The local minima the prior-free run stops in are of two kinds. (1) Some frames' angles sit in a wrong basin of that frame's inverse
/// kinematics (nearly planar fingers have several), and the axes bend to fit them; a
/// multi-start re-solve of every frame's angles with the axes held (`angle_starts` random
/// points in the ranges per frame, the best kept, so the cost never rises) followed by
/// another run escapes them. Even on the true model, one LM from mid-range left 2 of 50
/// frames in such a basin. (2) Minima of the axes themselves, often within 0.01 rad and
/// 0.2 mm of the subject: a random perturbation of every axis (uniform, up to `20 rad/mm`
/// times the RMS nail error times `hop_sizes` in turn, clamped to [1e-4, 0.05] rad; 30 mm
/// per rad for positions), angles re-solved as in (1), and a run; kept when it lowers
/// the cost (up to `axis_hops` tries, each followed by (1) again when it helped).
/// `observer` sees every iteration (with the number of the hop's run) and may stop the
/// search; the third value is then true.
pub fn hop(
    problem: &Problem,
    st: State,
    runs: Vec<LmSummary>,
    opts: &SolveOptions,
    rng: &mut rand_chacha::ChaCha8Rng,
    observer: &mut dyn FnMut(usize, &Iteration) -> Control,
) -> Result<(State, Vec<LmSummary>, bool), Error> {
    let mut h = Hopper {
        problem,
        opts,
        lm: LmOptions {
            inner_iterations: 0,
            ..opts.lm.clone()
        },
        runs,
        stopped: false,
        rng,
        observer,
    };
    if h.done(&st) || (opts.angle_starts == 0 && opts.axis_hops == 0) {
        return Ok((st, h.runs, false));
    }
    let st = h.angle_rounds(st)?;
    let st = h.axis_hops(st)?;
    Ok((st, h.runs, h.stopped))
}

/// The state of [`hop`].
struct Hopper<'a> {
    problem: &'a Problem,
    opts: &'a SolveOptions,
    lm: LmOptions,
    runs: Vec<LmSummary>,
    stopped: bool,
    rng: &'a mut rand_chacha::ChaCha8Rng,
    observer: &'a mut dyn FnMut(usize, &Iteration) -> Control,
}

impl Hopper<'_> {
    fn done(&self, st: &State) -> bool {
        rms(self.problem, st).0 <= self.opts.accept_rms
    }

    /// One prior-free run from `cand` (its summary kept), with or without the plateau
    /// stop: the state and its cost.
    fn run(&mut self, cand: State, plateau: bool) -> Result<(State, f64), Error> {
        let rn = self.runs.len();
        let obs = &mut *self.observer;
        let lm = LmOptions {
            plateau_window: if plateau { self.lm.plateau_window } else { 0 },
            ..self.lm.clone()
        };
        let (s2, sum) = levenberg_marquardt(self.problem, cand, None, &lm, &mut |it| obs(rn, it))?;
        let c = sum.final_cost;
        self.stopped |= sum.termination == crate::Termination::Stopped;
        self.runs.push(sum);
        Ok((s2, c))
    }

    /// Axis hops (kind 2 of [`hop`]) and finishing hops, each followed by angle hops when
    /// it helped.
    fn axis_hops(&mut self, mut st: State) -> Result<State, Error> {
        use rand::Rng;
        // Hops from a near-exact fit (RMS ≤ 1e-6 mm) finish a convergence that the nearly
        // singular Jacobian of a (nearly) square system makes slow; they have their own budget.
        let (mut hops, mut finishing) = (0, 0);
        for k in 0.. {
            let err = rms(self.problem, &st).0;
            if err <= self.opts.accept_rms || self.stopped {
                break;
            }
            if err <= NEAR_EXACT_RMS {
                if finishing >= FINISHING_HOPS || self.opts.axis_hops == 0 {
                    break;
                }
                finishing += 1;
            } else {
                if hops >= self.opts.axis_hops {
                    break;
                }
                hops += 1;
            }
            let c0 = self.problem.cost(&st, None);
            // Measured at the axis minima: the worst axis error is 15-30 rad per mm of the RMS
            // nail error; the hop is scaled to it.
            let base = (HOP_RAD_PER_MM * err).clamp(1e-4, 0.05);
            let size = base * self.opts.hop_sizes[k % self.opts.hop_sizes.len()];
            let mut cand = st.clone();
            for (a, free) in cand.axes.iter_mut().zip(&self.problem.free) {
                if *free {
                    let d = [
                        self.rng.random_range(-size..size),
                        self.rng.random_range(-size..size),
                        30.0 * self.rng.random_range(-size..size),
                        30.0 * self.rng.random_range(-size..size),
                    ];
                    *a = a.retract(&d);
                }
            }
            let starts = random_starts(self.problem, &cand, self.opts.angle_starts, self.rng);
            let cand =
                self.problem
                    .optimise_angles_split(cand, &starts, 100, self.opts.per_branch_starts);
            // From a near-exact fit the run must finish a slow convergence: no plateau stop
            // (measured at m = 27: with it, 3 of 8 recovered subjects ended at 1e-7 mm RMS).
            let (s2, c1) = self.run(cand, err > NEAR_EXACT_RMS)?;
            if c1 < c0 {
                st = self.angle_rounds(s2)?;
            }
        }
        Ok(st)
    }

    /// Angle hops (kind 1 of [`hop`]) until a round no longer lowers the cost by 0.1 %.
    fn angle_rounds(&mut self, mut st: State) -> Result<State, Error> {
        if self.opts.angle_starts == 0 {
            return Ok(st);
        }
        for _ in 0..20 {
            // A near-exact fit has no frame in a wrong basin left to move (measured: three
            // rounds from 9e-13 mm RMS in a row that changed nothing, 0.3 s at m = 50).
            if rms(self.problem, &st).0 <= NEAR_EXACT_RMS || self.stopped {
                break;
            }
            let c0 = self.problem.cost(&st, None);
            let starts = random_starts(self.problem, &st, self.opts.angle_starts, self.rng);
            let cand = self.problem.optimise_angles_split(
                st.clone(),
                &starts,
                100,
                self.opts.per_branch_starts,
            );
            let (s2, c1) = self.run(cand, true)?;
            if c1 < c0 {
                st = s2;
            }
            if !(c1 < 0.999 * c0) {
                break;
            }
        }
        Ok(st)
    }
}

/// Fits the axes of `init` (its topology, its axes as the starting point) to `task`.
/// `observer` sees every LM iteration and may stop the solve (the best result so far is
/// returned, with `stopped` set).
pub fn solve(
    task: &Task,
    init: &TreeModel,
    opts: &SolveOptions,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Solution, Error> {
    let start = Instant::now();
    opts.validate()?;
    let mut problem = Problem::new(init, task, opts.rot_scale)?;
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
            let (st, runs, stop) = if stop {
                (st, runs, true)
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
    let ident = identifiability_with(&problem, &state, opts.rank_tolerance, opts.pose_noise);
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
    let angles = relative_angles(&problem, &state);
    let rms = rms(&problem, &state);
    Ok(Solution {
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
    })
}

/// The maximum a posteriori fit from the plain fit `state` ([`SolveOptions::posterior`]):
/// the prior centred on the initial model as initialised (`unscaled`: base and frame-1
/// angles), the pose noise given or estimated by `ident`. `Ok(Err(why))` where it cannot be
/// formed (no noise estimate at the minimal number of frames, noise-free data).
#[allow(clippy::too_many_arguments)]
fn posterior_fit(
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
