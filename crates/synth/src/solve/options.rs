//! The options of the default strategy and their defaults.

use serde::{Deserialize, Serialize};

use crate::lm::LmOptions;
use crate::prior::Variability;
use crate::Error;

/// One stage: the branches it solves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// Branch names.
    pub branches: Vec<String>,
}

/// Options of [`solve`](super::solve()).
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
    /// turn ([`TreeModel::scaled`](handsynth_kinematics::TreeModel::scaled)); the lowest cost wins. Empty: none.
    /// When the noise level is known (`pose_noise`, or the task's covariances) the attempts
    /// also end once the best fit's residual is that of the noise (its chi-square within
    /// the 99 % quantile), and such a fit skips the basin hopping: noisy data fitted to
    /// their noise need neither (with `posterior` too: its fit starts from the
    /// least-squares fit and from the initial model whatever the attempts).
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
    /// the relative ones ([`Problem::set_relative_limits`](crate::Problem::set_relative_limits)); 0: off. It picks, among the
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
    /// polish the whole frame ([`Problem::optimise_angles_split`](crate::Problem::optimise_angles_split)); false: whole-frame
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
    /// When the design equations are square ([`is_square`](super::is_square): the minimal number of frames
    /// of Table 5.2 when it divides evenly, e.g. 27 for the hand, 45 for index+middle; they
    /// then have many isolated exact solutions), run every attempt even after an exact fit and return
    /// the exact fit nearest the initial model (the anatomical choice among them; with
    /// `prior_shape` by its Mahalanobis distance);
    /// [`Solution::exact_fits`](super::Solution::exact_fits) counts the distinct ones found. Elsewhere (more frames than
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
    /// standard deviations ([`Solution::posterior`](super::Solution::posterior)): for noisy data, where the data alone
    /// leave the weakest axes far outside the linear regime. `None`: not done.
    #[serde(default)]
    pub posterior: Option<Variability>,
    /// The pose noise, mm per translation component (`/ ℓ` per rotation component), for the
    /// predicted standard deviations and the posterior: `None` estimates it from the
    /// residual, which the minimal number of frames does not allow.
    #[serde(default)]
    pub pose_noise: Option<f64>,
    /// Wall-clock limit of the whole solve, s: past it the solve stops as when its observer
    /// asks to (the best fit so far, [`Solution::stopped`](super::Solution::stopped) set).
    /// `None`: none.
    #[serde(default)]
    pub max_seconds: Option<f64>,
    /// Which frame the data's poses are in ([`PoseFrameChoice`]): by default (`Auto`),
    /// the base transform from the model's frame to the data's is estimated for poses
    /// declared in a camera's frame and, for poses declared in the model's, the identity
    /// unless the estimate places the initial model's nails clearly nearer, so poses in a
    /// camera's (or any other) frame fit as well as poses in the model's own.
    #[serde(default)]
    pub pose_frame: PoseFrameChoice,
    /// Folds of the held-out validation over frames ([`crate::solve::Holdout`]): the
    /// least-squares fit, the maximum a posteriori fit and the initial model each refitted
    /// without every `k`-th frame and scored by how well they predict those frames; the
    /// answer ([`crate::Solution::fit`]) is the better-predicting of the two fits. 0 or 1:
    /// off.
    #[serde(default = "default_holdout_folds")]
    pub holdout_folds: usize,
    /// Robust estimation: the loss on each pose's whitened residual and the outlier test
    /// ([`crate::robust`]). `None`: plain least squares, every pose kept.
    #[serde(default = "default_robust")]
    pub robust: Option<crate::robust::RobustOptions>,
}

/// Which frame the data's poses are in, for the initialisation's base transform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PoseFrameChoice {
    /// Poses declared in a camera's frame get the estimated base; poses declared in the
    /// model's frame (the default) keep the identity base unless the estimated one places
    /// the initial model's nails clearly nearer the measured ones (RMS nail position error
    /// after inverse kinematics under half the identity's), as for poses that are in fact
    /// in another frame.
    #[default]
    Auto,
    /// The poses are in the model's base frame: the base is the identity.
    Model,
    /// The poses are in an unknown frame (a camera's): the base is estimated.
    Camera,
}

impl PoseFrameChoice {
    /// The frame the initialisation assumes for `task`'s poses (`Auto` as `Camera`; the
    /// solve itself chooses between the two for `Auto`).
    pub fn resolve(self) -> handsynth_kinematics::PoseFrame {
        match self {
            Self::Model => handsynth_kinematics::PoseFrame::Model,
            Self::Auto | Self::Camera => handsynth_kinematics::PoseFrame::Camera,
        }
    }
}

fn default_holdout_folds() -> usize {
    5
}

fn default_robust() -> Option<crate::robust::RobustOptions> {
    Some(crate::robust::RobustOptions::default())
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

/// The default plateau stop of the solve's runs ([`LmOptions::plateau_window`]): less than
/// 0.1 % in 10 iterations.
const PLATEAU_WINDOW: usize = 10;
const PLATEAU_REDUCTION: f64 = 1e-3;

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
            max_seconds: None,
            pose_frame: PoseFrameChoice::Auto,
            holdout_folds: default_holdout_folds(),
            robust: default_robust(),
        }
    }
}

impl SolveOptions {
    /// Checks the numbers and every rule between options (those of [`LmOptions::validate`]
    /// too); the messages name the fields.
    pub fn validate(&self) -> Result<(), Error> {
        self.lm.validate()?;
        if let Some(r) = &self.robust {
            r.validate()?;
        }
        if let Some(n) = self.pose_noise.filter(|n| !(n.is_finite() && *n > 0.0)) {
            return Err(Error::InvalidOptions(format!(
                "pose noise must be a positive number of mm, got {n} (pose_noise)"
            )));
        }
        if let Some(t) = self.max_seconds.filter(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(Error::InvalidOptions(format!(
                "the time limit must be a positive number of seconds, got {t} (max_seconds)"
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
                "the shaped prior's sigma must be a positive number of mm, got {} (prior_sigma)",
                self.prior_sigma
            )));
        }
        if self.prior_shape.is_none() && self.prior_sigma != default_prior_sigma() {
            return Err(Error::InvalidOptions(format!(
                "prior_sigma {} is the variability prior's: it has no use with plain_prior (the plain pull)",
                self.prior_sigma
            )));
        }
        if !(self.rot_scale > 0.0 && self.rot_scale.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "rotation scale must be positive, got {} (rot_scale)",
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
                "the prior schedule needs at least one finite, non-negative weight (prior_schedule)".into(),
            ));
        }
        if !(self.restart_sigma >= 0.0 && self.accept_rms >= 0.0) {
            return Err(Error::InvalidOptions(
                "restart_sigma and accept_rms must be non-negative".into(),
            ));
        }
        if !(self.range_weight >= 0.0 && self.range_weight.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "joint-range weight must be finite and non-negative, got {} (range_weight)",
                self.range_weight
            )));
        }
        if !(self.range_slack >= 0.0 && self.range_slack.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "joint-range slack must be finite and non-negative, got {} (range_slack, rad)",
                self.range_slack
            )));
        }
        if !(self.prior_tolerance >= 0.0 && self.prior_tolerance < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "prior-run tolerance must be in [0, 1), got {} (prior_tolerance)",
                self.prior_tolerance
            )));
        }
        if self.hop_sizes.iter().any(|h| !(*h > 0.0 && h.is_finite()))
            || (self.axis_hops > 0 && self.hop_sizes.is_empty())
        {
            return Err(Error::InvalidOptions(
                "axis hop sizes must be finite and positive, at least one when hopping (hop_sizes, axis_hops)".into(),
            ));
        }
        if let Some(x) = self
            .restart_scales
            .iter()
            .find(|x| !(**x > 0.0 && x.is_finite()))
        {
            return Err(Error::InvalidOptions(format!(
                "restart scales must be finite and positive, got {x} (restart_scales)"
            )));
        }
        if !(0.0..1.0).contains(&self.prior_plateau_reduction) {
            return Err(Error::InvalidOptions(format!(
                "the prior runs' plateau reduction must be in [0, 1), got {} (prior_plateau_reduction)",
                self.prior_plateau_reduction
            )));
        }
        if !(self.rank_tolerance > 0.0 && self.rank_tolerance < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "rank_tolerance must be in (0, 1), got {}",
                self.rank_tolerance
            )));
        }
        Ok(())
    }
}
