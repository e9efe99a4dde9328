//! The options, stop reasons and summary of a Levenberg-Marquardt run.

use serde::{Deserialize, Serialize};

use crate::Error;

/// How the Jacobian is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum JacobianMode {
    /// Exact derivatives (problem module docs).
    #[default]
    Analytic,
    /// Forward differences, one residual evaluation per unknown (MINPACK `lmdif`).
    #[serde(rename = "fd")]
    FiniteDifference,
}

/// How the damped normal equations are solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LinearSolver {
    /// Eliminate the per-frame angles (Schur complement), solve the reduced axis system.
    #[default]
    Schur,
    /// The whole system at once (Cholesky of `JᵀJ + λD`; with finite differences a QR of the
    /// damped Jacobian, as MINPACK).
    Dense,
    /// The Schur elimination done with orthogonal factorisations instead of normal equations
    /// ("square-root" bundle adjustment): per frame a QR of the damped rows `[J_θ J_a r]`
    /// eliminates the angles, and the stacked reduced rows are solved by QR. The condition
    /// number is that of `J`, not of `JᵀJ`: at the minimal number of frames (a square
    /// system, condition ~1e7) the normal equations cannot resolve the weakest directions in
    /// double precision and LM crawls near the solution; this path does not. About 2-3 times
    /// the work of `Schur` per step.
    #[serde(rename = "schur-qr")]
    SchurQr,
}

impl JacobianMode {
    /// Every mode with its name (as in options files, on the command line and in Python).
    pub const NAMES: [(&'static str, JacobianMode); 2] = [
        ("analytic", JacobianMode::Analytic),
        ("fd", JacobianMode::FiniteDifference),
    ];

    /// The name of the mode.
    pub fn name(self) -> &'static str {
        name_of(&Self::NAMES, self)
    }
}

impl LinearSolver {
    /// Every solver with its name (as in options files, on the command line and in Python).
    pub const NAMES: [(&'static str, LinearSolver); 3] = [
        ("schur", LinearSolver::Schur),
        ("schur-qr", LinearSolver::SchurQr),
        ("dense", LinearSolver::Dense),
    ];

    /// The name of the solver.
    pub fn name(self) -> &'static str {
        name_of(&Self::NAMES, self)
    }
}

/// The name of `v` in `table` (every variant is listed).
fn name_of<T: PartialEq + Copy>(table: &[(&'static str, T)], v: T) -> &'static str {
    table.iter().find(|(_, x)| *x == v).map_or("", |(n, _)| *n)
}

/// The value named `s` in `table`, or an error naming `what` and the choices.
fn parse_named<T: Copy>(what: &str, table: &[(&'static str, T)], s: &str) -> Result<T, Error> {
    table
        .iter()
        .find(|(n, _)| *n == s)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<String> = table.iter().map(|(n, _)| format!("\"{n}\"")).collect();
            Error::InvalidOptions(format!(
                "{what}: expected {}, got \"{s}\"",
                names.join(" or ")
            ))
        })
}

impl std::str::FromStr for JacobianMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        parse_named("jacobian", &Self::NAMES, s)
    }
}

impl std::str::FromStr for LinearSolver {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        parse_named("linear", &Self::NAMES, s)
    }
}

impl std::fmt::Display for JacobianMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::fmt::Display for LinearSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Options of one Levenberg-Marquardt run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmOptions {
    /// `-t`: stop when the relative reduction of the cost (actual and predicted) or the
    /// relative step is below this.
    pub tolerance: f64,
    /// `-I`: iteration limit.
    pub max_iterations: usize,
    /// Jacobian.
    pub jacobian: JacobianMode,
    /// Linear solver.
    pub linear: LinearSolver,
    /// Initial damping factor λ (relative to the diagonal).
    pub initial_lambda: f64,
    /// Stop when the cost (½ Σ r², mm²) falls below this.
    pub cost_floor: f64,
    /// Inner iterations (as Ceres's `use_inner_iterations`, a nonlinear variable
    /// projection): after every step, each frame's angles are re-optimised with the axes
    /// held, by up to this many damped Gauss-Newton iterations per frame (frames in
    /// parallel). 0: off. This keeps the angles at their optimum for the current axes, so
    /// the outer iteration effectively minimises over the axes alone, whose basin is much
    /// larger than the joint problem's.
    #[serde(default)]
    pub inner_iterations: usize,
    /// Hold the angles: steps move the axes only.
    #[serde(default)]
    pub fix_angles: bool,
    /// Geodesic acceleration (Transtrum & Sethna, 2012): add to every step `v` the
    /// second-order correction `a/2`, `a` solving the same damped system with the residuals'
    /// second directional derivative along `v` (one finite difference, one extra residual
    /// evaluation per step), and reject steps with `2‖a‖/‖v‖ > 0.75`. It lets LM follow
    /// narrow curved valleys and converge where the Jacobian is nearly singular. Schur
    /// solver only.
    #[serde(default)]
    pub geodesic: bool,
    /// Plateau stop: end the run (as [`Termination::SmallReduction`]) when the cost fell by
    /// less than `plateau_reduction` (relative) over the last `plateau_window` iterations.
    /// 0: off. The solve's basin hopping ends runs this way: a run that creeps
    /// along a plateau is better replaced by the next hop (measured: ~40 % of a solve's
    /// iterations were 200-iteration runs that lowered the cost by less than 1 %).
    #[serde(default)]
    pub plateau_window: usize,
    /// See `plateau_window`.
    #[serde(default)]
    pub plateau_reduction: f64,
    /// Smallest factor by which an accepted step lowers the damping λ (Nielsen's rule
    /// `λ ← λ · max(this, 1 − (2ρ − 1)³)`, ρ the ratio of actual to predicted reduction;
    /// the classic value and the default is 1/3). A smaller factor (0.1) shortens the hops
    /// and scaled attempts of a solve, not its prior-free final runs; with the shorter prior
    /// schedule it is faster at 50 frames but recovers fewer subjects near the minimal number
    /// of frames (BENCHMARKS.md, "Synthesis: recovery from the nominal hand").
    #[serde(default = "default_lambda_decrease")]
    pub lambda_decrease: f64,
    /// Factor by which the first rejected step after an accepted one raises the damping λ;
    /// each further rejection in a row doubles the factor (Nielsen's rule `λ ← λ ν, ν ← 2ν`).
    /// The classic value and the default is 2; a larger one gives up sooner on a step size
    /// that the cost refuses (fewer rejected trials, a coarser λ).
    #[serde(default = "default_lambda_increase")]
    pub lambda_increase: f64,
}

fn default_lambda_decrease() -> f64 {
    1.0 / 3.0
}

fn default_lambda_increase() -> f64 {
    2.0
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 200,
            jacobian: JacobianMode::Analytic,
            linear: LinearSolver::Schur,
            initial_lambda: 1e-3,
            cost_floor: 1e-24,
            inner_iterations: 0,
            fix_angles: false,
            geodesic: false,
            plateau_window: 0,
            plateau_reduction: 0.0,
            lambda_decrease: default_lambda_decrease(),
            lambda_increase: default_lambda_increase(),
        }
    }
}

impl LmOptions {
    /// The thesis's MINPACK settings: finite differences, dense QR, MINPACK's default
    /// tolerance `sqrt(ε) ≈ 1.49e-8` and `100 (n + 1)` evaluations (here as iterations).
    pub fn thesis() -> Self {
        Self {
            tolerance: 1.49012e-8,
            max_iterations: 100,
            jacobian: JacobianMode::FiniteDifference,
            linear: LinearSolver::Dense,
            ..Self::default()
        }
    }

    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "tolerance must be in (0, 1), got {}",
                self.tolerance
            )));
        }
        if self.max_iterations == 0 {
            return Err(Error::InvalidOptions(
                "the iteration limit must be at least 1 (max_iterations)".into(),
            ));
        }
        if !(self.initial_lambda > 0.0 && self.initial_lambda.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "initial damping must be positive, got {} (initial_lambda)",
                self.initial_lambda
            )));
        }
        if !(0.0..1.0).contains(&self.plateau_reduction) {
            return Err(Error::InvalidOptions(format!(
                "the plateau reduction must be in [0, 1), got {} (plateau_reduction)",
                self.plateau_reduction
            )));
        }
        if !(self.lambda_decrease > 0.0 && self.lambda_decrease < 1.0) {
            return Err(Error::InvalidOptions(format!(
                "the damping decrease factor must be in (0, 1), got {} (lambda_decrease)",
                self.lambda_decrease
            )));
        }
        if !(self.lambda_increase > 1.0 && self.lambda_increase.is_finite()) {
            return Err(Error::InvalidOptions(format!(
                "the damping increase factor must be a finite number above 1, got {} (lambda_increase)",
                self.lambda_increase
            )));
        }
        if !(self.cost_floor >= 0.0) {
            return Err(Error::InvalidOptions(format!(
                "cost_floor must be non-negative, got {}",
                self.cost_floor
            )));
        }
        if self.jacobian == JacobianMode::FiniteDifference && self.linear != LinearSolver::Dense {
            return Err(Error::InvalidOptions(format!(
                "the finite-difference Jacobian (jacobian \"fd\") is only available with the dense solver (linear \"dense\"), not with \"{}\"",
                self.linear
            )));
        }
        Ok(())
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The cost fell below `cost_floor` (an exact solution).
    SmallCost,
    /// Relative reduction of the cost below the tolerance.
    SmallReduction,
    /// Relative step below the tolerance.
    SmallStep,
    /// The iteration limit was reached.
    MaxIterations,
    /// No step reduced the cost even with very large damping.
    Stalled,
    /// The observer asked to stop.
    Stopped,
}

impl Termination {
    /// True for the outcomes that mean "at a minimum".
    pub fn converged(self) -> bool {
        matches!(
            self,
            Termination::SmallCost | Termination::SmallReduction | Termination::SmallStep
        )
    }
}

/// One iteration, as passed to the observer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Iteration {
    /// Iteration number (1-based).
    pub iteration: usize,
    /// Cost `½ Σ r²` after the iteration.
    pub cost: f64,
    /// Damping after the iteration.
    pub lambda: f64,
    /// Norm of the accepted step (0 when rejected).
    pub step_norm: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Seconds since the start of the run.
    pub seconds: f64,
}

/// What the observer tells the solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop now, keeping the best state so far.
    Stop,
}

/// The outcome of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmSummary {
    /// Iterations done.
    pub iterations: usize,
    /// Cost at the start.
    pub initial_cost: f64,
    /// Cost at the end.
    pub final_cost: f64,
    /// Why it stopped.
    pub termination: Termination,
    /// Wall time, s.
    pub seconds: f64,
    /// Every iteration.
    pub history: Vec<Iteration>,
}
