//! The command line of `handsynth solve` (`-S lm`).
//!
//! Every field that is a solve option is named as the option is in the library
//! ([`handsynth_synth::OPTION_KEYS`]; `serde(rename)` where the flag's name differs) and is
//! serialised onto the library's defaults ([`super::options`]): a new option is one field
//! here. Fields that are not options, or need reading first, are `serde(skip)`.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use clap::builder::PossibleValuesParser;
use handsynth_synth::{JacobianMode, LinearSolver};
use serde::Serialize;

/// A finite number on the command line: clap refuses NaN and infinities as a usage error
/// before any work; serialised as the plain number.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Num(pub f64);

impl FromStr for Num {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Self(x)),
            Ok(_) => Err("not a finite number".into()),
            Err(e) => Err(e.to_string()),
        }
    }
}

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// Fit the joint axes of the hand model to measured nail poses.
#[derive(clap::Args, Debug, Serialize)]
#[command(
    long_about = "Reads DATA (a handsynth.task/1 JSON file or a thesis-format folder) and fits \
the joint axes of the initial model (the nominal hand, or --init FILE) to the relative nail \
displacements (design equations, thesis eq. 4.29) by a structured Levenberg-Marquardt: the \
per-frame joint angles are eliminated by a Schur complement and the reduced system for the axes \
is solved with faer. Default strategy: inverse-kinematics initialisation (base transform, marker \
mountings, angles of every frame), then LM runs with a prior toward the initial model relaxed \
step by step (weights 1, 0.1, 0.01, 0.001, 0.0001, 0; --prior), shaped by a model of how hands \
vary (--variability: the pull is weak where hands differ, as when a finger is longer, strong \
across; --plain-prior: every axis alike), inner iterations that \
re-optimise every frame's angles after each step (--inner), a joint-range penalty on the \
absolute angles the relative ones imply (--range-weight), then, while the fit is not exact \
(RMS above 1e-12 mm), basin hopping: every frame's angles re-solved with the axes held from \
--angle-starts random points in the joint ranges, the best kept, and another run, while that \
helps; then --axis-hops random perturbations of all axes (sized by the RMS error, \
--hop-sizes), each followed by the same re-solve and a run, kept when the cost drops. Runs end \
at a plateau (less than 0.1 % lower cost in 10 iterations; --plateau; the runs with the prior \
on: --prior-plateau), except those that finish a near-exact fit (RMS below 1e-6 mm). \
The angle re-solves start each finger's own joints from every random point with the wrist held \
and keep each finger's best (--whole-frame-starts: every joint from the same point). With \
--restarts N, up to N more attempts from perturbed angles; then, while no attempt fits exactly, \
the same again from the initial model scaled by 0.92, 1.08, 0.85 and 1.15 in turn, the lowest \
cost kept (--restart-scales; noisy data never fit exactly, so there they always run). At the \
minimal number of frames (square design equations, many exact solutions) every attempt runs and \
the exact fit nearest the initial model (the most probable under the variability model) is returned, with the number of distinct exact fits \
found (--first-exact: stop at the first); there every attempt also runs a second time with the plain pull \
(--shaped-pull-only: not).\n\n\
With --noise-rot/--noise-trans/--noise-angle (thesis App. A) it instead starts plain LM from \
the task's TRUTH perturbed by Gaussian noise, --repetitions runs at each of --noise-levels \
levels, and writes noise.csv and noise.png (final axis errors against the noise level).\n\n\
OUT receives model.json, model.urdf, model.mjcf.xml (MuJoCo), axes.txt, anglesTest.txt (thesis \
format, plus the data's <finger>FK.txt), angles.csv and angles.npz (joint angles per frame, rad), summary.json (with the options the solve ran with), convergence.csv and convergence.png (and, where several distinct \
hands fit the data exactly, the others as alternative_K.json). Parameters the data does not \
determine are reported as such, never as measured. OUT is checked before the solve starts, \
written as a whole (into a staging folder beside it, then moved into place; an existing OUT is \
replaced as a whole). Ctrl-C or SIGTERM stops and writes the best so far (exit status 130).",
    after_help = "EXAMPLE: handsynth solve task.json -o fit\n\
`handsynth solve --help` shows all options (the strategy's expert settings), examples and \
exit status; the GA's: `handsynth solve -S ga -h`.",
    after_long_help = "PROGRESS:\n    On a terminal, a progress bar. Otherwise (stderr piped or \
redirected) one line on stderr every 5 s: attempt, run, iteration, cost and elapsed seconds \
(noise experiment: runs done and their error). HANDSYNTH_PROGRESS_SECONDS sets the interval \
(0: every iteration).\n\n\
EXAMPLES:\n    \
handsynth gen-data --subject -o task.json && handsynth solve task.json -o fit\n    \
handsynth solve -f index,middle thesis_folder -o fit --truth truth.json\n    \
handsynth solve --jacobian fd --linear dense task.json -o fit_minpack\n\n\
EXIT STATUS:\n    0 solved, 1 bad data, too few frames or failure, 2 bad command line, 130 interrupted \
(Ctrl-C or SIGTERM; the best so far written)."
)]
pub struct Args {
    /// Task JSON or thesis-format folder.
    #[arg(value_name = "DATA")]
    #[serde(skip)]
    pub data: PathBuf,
    /// Output folder.
    #[arg(short = 'o', long = "output")]
    #[serde(skip)]
    pub out: PathBuf,
    /// Solver: lm (this page) or ga (`solve -S ga -h`).
    #[arg(short = 'S', long = "solver", default_value = "lm")]
    #[serde(skip)]
    pub solver: String,
    /// Initial model (model JSON or URDF); default the nominal hand.
    #[arg(short = 'i', long = "init", value_name = "FILE")]
    #[serde(skip)]
    pub init: Option<PathBuf>,
    /// Fingers to solve, comma separated (default: all in DATA).
    #[arg(
        short = 'f',
        long = "finger",
        value_delimiter = ',',
        value_name = "F,..."
    )]
    #[serde(skip)]
    pub finger: Vec<String>,
    /// Number of common joints expected in the model (checked).
    #[arg(short = 'c', long = "common", hide_short_help = true)]
    #[serde(skip)]
    pub common: Option<usize>,
    /// Stages before the joint solve, e.g. `index,middle;third`.
    ///
    /// Stages before the joint solve, `;`-separated lists of fingers, e.g.
    /// `index,middle;third`: each stage fits only its fingers' joints, then the joint solve
    /// fits them all.
    #[arg(short = 's', long = "step", hide_short_help = true)]
    #[serde(skip)]
    pub step: Option<String>,
    /// LM tolerance (thesis -t).
    #[arg(short = 't', long = "tolerance", value_name = "TOL")]
    pub tolerance: Option<Num>,
    /// LM iteration limit per run (thesis -I).
    #[arg(short = 'I', long = "iterate", value_name = "N")]
    #[serde(rename = "max_iterations")]
    pub iterate: Option<usize>,
    /// Jacobian: analytic or fd (finite differences, with --linear dense only).
    #[arg(
        long,
        default_value = "analytic",
        value_parser = PossibleValuesParser::new(JacobianMode::NAMES.map(|(n, _)| n)),
        hide_short_help = true
    )]
    pub jacobian: String,
    /// Linear solver: schur (normal equations), schur-qr (orthogonal factorisations: the
    /// condition of J, not JᵀJ; for the minimal number of frames) or dense.
    #[arg(
        long,
        default_value = "schur",
        value_parser = PossibleValuesParser::new(LinearSolver::NAMES.map(|(n, _)| n)),
        hide_short_help = true
    )]
    pub linear: String,
    /// Geodesic acceleration of every LM step (second-order correction; Schur solver only).
    #[arg(long, hide_short_help = true)]
    pub geodesic: bool,
    /// Restarts when the fit is not exact.
    #[arg(long = "restarts", value_name = "N")]
    pub restarts: Option<usize>,
    /// When no attempt fits exactly: the whole strategy again from the initial model scaled
    /// about its base origin by each factor in turn, the lowest cost kept (default
    /// 0.92,1.08,0.85,1.15; "none": no such attempts; noisy data never fit exactly, so there
    /// they always run).
    #[arg(long, value_name = "S,...|none", hide_short_help = true)]
    #[serde(skip)]
    pub restart_scales: Option<String>,
    /// Prior weights of the LM runs in turn (default 1,0.1,0.01,0.001,0.0001,0).
    ///
    /// Prior weights toward the initial model, one LM run each, relaxed in this order
    /// (comma list; default 1,0.1,0.01,0.001,0.0001,0). convergence.png marks where each
    /// run starts and its weight.
    #[arg(long = "prior", value_delimiter = ',', value_name = "W,...")]
    #[serde(rename = "prior_schedule")]
    pub prior: Vec<Num>,
    /// The prior runs pull every axis toward its initial line alike, instead of by the
    /// Gaussian prior of `--variability` (how a subject's hand differs from the initial
    /// model); at the minimal number of frames the exact fit nearest in plain axis distance
    /// is then returned.
    #[arg(long, hide_short_help = true)]
    pub plain_prior: bool,
    /// The pose noise (mm) that the variability prior stands for at weight 1 of `--prior`
    /// (at weight w: MM·√w; default 1).
    #[arg(long, value_name = "MM", hide_short_help = true)]
    pub prior_sigma: Option<Num>,
    /// Inner iterations: after every LM step each frame's angles are re-optimised with the
    /// axes held, by up to this many damped Gauss-Newton steps (0: off; default 10).
    #[arg(long, hide_short_help = true)]
    #[serde(rename = "inner_iterations")]
    pub inner: Option<usize>,
    /// Weight of the joint-range penalty on the absolute angles implied by the relative ones
    /// (mm² per rad²; 0: off; default 100).
    #[arg(long, hide_short_help = true)]
    pub range_weight: Option<Num>,
    /// Slack added at both ends of every joint range before the penalty applies, rad.
    #[arg(long, hide_short_help = true)]
    pub range_slack: Option<Num>,
    /// Basin hopping over the angles when the final fit is not exact: random starting
    /// points per frame for re-solving every frame's angles with the axes held (0: off;
    /// default 16).
    #[arg(long, value_name = "N", hide_short_help = true)]
    pub angle_starts: Option<usize>,
    /// Basin hopping over the axes: random perturbations of all axes tried after the angle
    /// hops (0: off; default 12).
    #[arg(long, value_name = "N", hide_short_help = true)]
    pub axis_hops: Option<usize>,
    /// Sizes of the axis perturbations, used in turn, as multiples of 20 rad per mm of the
    /// current RMS nail error (clamped to 1e-4..0.05 rad; positions: 30 mm per rad;
    /// default 1,0.3,3).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "X,...",
        hide_short_help = true
    )]
    pub hop_sizes: Vec<Num>,
    /// Plateau stop of the runs: a run ends when its cost fell by less than REDUCTION
    /// (relative) over its last WINDOW iterations (0,0: off; default 10,0.001; runs that
    /// finish a near-exact fit never use it).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "WINDOW,REDUCTION",
        hide_short_help = true
    )]
    #[serde(skip)]
    pub plateau: Vec<f64>,
    /// Plateau stop of the runs with the prior on (0,0: off; default 10,0.001 as
    /// --plateau; 3,0.01 is faster, measured to recover fewer subjects): they only steer
    /// toward the anatomical basin.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "WINDOW,REDUCTION",
        hide_short_help = true
    )]
    #[serde(skip)]
    pub prior_plateau: Vec<f64>,
    /// Smallest factor by which an accepted LM step lowers the damping (Nielsen's rule
    /// λ·max(X, 1 − (2ρ − 1)³)), in (0, 1); default 1/3. Measured: 0.1 with --prior
    /// 1,0.01,0.0001,0 is faster at 50 frames (1.55x lower total time over 20 subjects, all
    /// recovered) but recovers fewer subjects near the minimal number of frames.
    #[arg(long, value_name = "X", hide_short_help = true)]
    pub lambda_decrease: Option<Num>,
    /// Factor by which a rejected LM step first raises the damping (doubled at each further
    /// rejection in a row), above 1; default 2.
    #[arg(long, value_name = "X", hide_short_help = true)]
    pub lambda_increase: Option<Num>,
    /// Angle re-solves of the basin hopping start every joint of a frame from the same
    /// random point, instead of each finger's own joints from each point with the wrist
    /// held (the best start of each finger kept independently; the default).
    #[arg(long, hide_short_help = true)]
    #[serde(skip)]
    pub whole_frame_starts: bool,
    /// At the minimal number of frames, stop at the first exact fit instead of running every
    /// attempt and returning the exact fit nearest the initial model.
    #[arg(long, hide_short_help = true)]
    #[serde(skip)]
    pub first_exact: bool,
    /// At the minimal number of frames, run the attempts with the shaped pull only, not a
    /// second time with the plain pull (about half the time, fewer subjects recovered).
    #[arg(long, hide_short_help = true)]
    #[serde(skip)]
    pub shaped_pull_only: bool,
    /// Noise experiment (App. A): axis direction noise, rad.
    ///
    /// App. A noise experiment: standard deviation of the axis direction noise added to the
    /// TRUTH to start from, rad (needs a task with its truth).
    #[arg(
        short = 'n',
        long = "noise-rot",
        default_value_t = 0.0,
        value_name = "RAD"
    )]
    #[serde(skip)]
    pub noise_rot: f64,
    /// Noise experiment: axis position noise, mm.
    ///
    /// App. A: standard deviation of the axis position noise, mm.
    #[arg(
        short = 'N',
        long = "noise-trans",
        default_value_t = 0.0,
        value_name = "MM"
    )]
    #[serde(skip)]
    pub noise_trans: f64,
    /// Noise experiment: joint angle noise, rad.
    ///
    /// App. A: standard deviation of the joint angle noise, rad.
    #[arg(
        short = 'm',
        long = "noise-angle",
        default_value_t = 0.0,
        value_name = "RAD"
    )]
    #[serde(skip)]
    pub noise_angle: f64,
    /// Noise experiment: runs per noise level.
    ///
    /// App. A: runs per noise level (only with noise).
    #[arg(
        short = 'r',
        long = "repetitions",
        default_value_t = 10,
        value_name = "N"
    )]
    #[serde(skip)]
    pub repetitions: usize,
    /// App. A: noise levels; level l of L uses the sigmas scaled by l/L.
    #[arg(long = "noise-levels", default_value_t = 5, hide_short_help = true)]
    #[serde(skip)]
    pub noise_levels: usize,
    /// Seed of the restarts and of the noise experiments.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,
    /// Characteristic length weighing rotation against position errors, mm.
    #[arg(long, default_value_t = Num(50.0), hide_short_help = true)]
    pub rot_scale: Num,
    /// Write the maximum a posteriori fit (noisy data).
    ///
    /// For noisy data: after the fit, fit again under a Gaussian prior of how hands vary
    /// around the initial model (`--variability`) and write that maximum a posteriori fit,
    /// with posterior standard deviations, instead: where the data alone leave axes far
    /// outside the linear regime (nearly parallel flexion axes, a nearly concurrent wrist),
    /// the prior bounds them. The noise is `--pose-noise` or estimated from the residual.
    #[arg(long)]
    pub posterior: bool,
    /// How hands vary around the initial model, the shape of the prior runs' pull and the
    /// prior of `--posterior` (standard deviations): relative link length, axis tilt (deg
    /// per component), axis offset (mm per component), and optionally the frame-1 joint
    /// angles (deg), base rotation (deg) and base translation (mm) the initialisation
    /// estimates. Default: generic subjects (lengths ±15 %, tilts up to 5°,
    /// offsets up to 2 mm) and 11.5°, 5.7°, 10 mm.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LEN,TILT,OFFSET[,ANGLE,BASE_ROT,BASE_MM]",
        hide_short_help = true
    )]
    #[serde(skip)]
    pub variability: Vec<f64>,
    /// Pose noise of the data, mm per translation component (the rotation's: this / ℓ,
    /// `--rot-scale`), for the predicted standard deviations and `--posterior`; default:
    /// estimated from the residual (impossible at the minimal number of frames).
    #[arg(long, value_name = "MM", hide_short_help = true)]
    pub pose_noise: Option<Num>,
    /// Which frame the poses are in: auto (default), camera or model.
    ///
    /// Which frame the poses are in: auto (default) estimates the base for poses declared in
    /// a camera's frame and, for the rest (thesis folders included), takes the identity base
    /// unless the estimated one places the initial model's nails clearly nearer (under half
    /// the RMS error: poses in fact in another frame); camera always estimates the base
    /// transform from the model's frame to the data's; model takes the poses as in the
    /// model's own base frame.
    #[arg(
        long,
        value_name = "FRAME",
        default_value = "auto",
        value_parser = PossibleValuesParser::new(["auto", "model", "camera"])
    )]
    pub pose_frame: String,
    /// Robust loss on each pose's whitened residual (cauchy, huber, tukey), then the poses
    /// that fail the outlier test are left out (listed in summary.json); none (default):
    /// least squares, every pose kept, the covariances' chi-square check still reported. A
    /// single wrong nail pose is mostly absorbed by its frame's angles, so the test finds
    /// few (see the docs of handsynth_synth::robust).
    #[arg(
        long,
        value_name = "LOSS",
        default_value = "none",
        value_parser = PossibleValuesParser::new(["none", "cauchy", "huber", "tukey"]),
        hide_short_help = true
    )]
    pub robust_loss: String,
    /// Scale of the robust loss, standard deviations of a pose residual.
    #[arg(long, value_name = "A", hide_short_help = true)]
    pub robust_scale: Option<Num>,
    /// False-alarm probability of the per-pose outlier test (a clean pose is listed with
    /// this probability).
    #[arg(long, value_name = "P", hide_short_help = true)]
    pub outlier_level: Option<Num>,
    /// Folds of the held-out validation over frames: the least-squares fit, the maximum a
    /// posteriori fit (--posterior) and the initial model are each refitted without every
    /// K-th frame and scored by how well they predict those frames' nail poses (summary.json
    /// `holdout`); the better-predicting of the two fits is written. 0: off. Skipped when a
    /// fold's training frames are too few to determine the axes.
    #[arg(long, value_name = "K", hide_short_help = true)]
    pub holdout_folds: Option<usize>,
    /// Wall-clock limit of the whole solve, s: then it stops with the best result so far
    /// written and a note (exit status 0; 130 is kept for Ctrl-C and SIGTERM).
    #[arg(long, value_name = "S", hide_short_help = true)]
    pub max_seconds: Option<Num>,
    /// True model or task, to report axis errors against.
    ///
    /// Ground truth to report errors against: a model (JSON/URDF, in the data's frame, its
    /// reference configuration = frame 1), or a task JSON with a truth (its truth at that
    /// task's first frame: the same data's); default: DATA's embedded truth, if any.
    #[arg(long, value_name = "FILE")]
    #[serde(skip)]
    pub truth: Option<PathBuf>,
}
