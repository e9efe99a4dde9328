//! `handsynth solve`: dimensional synthesis of the hand from a task (thesis ch. 5, App. D.1).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{bail, Context};
use handsynth_kinematics::{io, nominal_hand, Task, Truth};
use handsynth_synth::noise::{noise_experiment, NoiseOptions, NoiseRun};
use handsynth_synth::prior::Variability;
use handsynth_synth::quality::{axis_errors, ParamKind};
use handsynth_synth::{
    solve, Control, JacobianMode, LinearSolver, SolveOptions, Stage, Termination,
};
use serde::Serialize;

/// Fit the joint axes of the hand model to measured nail poses.
#[derive(clap::Args, Debug)]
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
    pub data: PathBuf,
    /// Output folder.
    #[arg(short = 'o', long = "output")]
    pub out: PathBuf,
    /// Solver: lm (this page) or ga (`solve -S ga -h`).
    #[arg(short = 'S', long = "solver", default_value = "lm")]
    pub solver: String,
    /// Initial model (model JSON or URDF); default the nominal hand.
    #[arg(short = 'i', long = "init", value_name = "FILE")]
    pub init: Option<PathBuf>,
    /// Fingers to solve, comma separated (default: all in DATA).
    #[arg(
        short = 'f',
        long = "finger",
        value_delimiter = ',',
        value_name = "F,..."
    )]
    pub finger: Vec<String>,
    /// Number of common joints expected in the model (checked).
    #[arg(short = 'c', long = "common", hide_short_help = true)]
    pub common: Option<usize>,
    /// Stages before the joint solve, e.g. `index,middle;third`.
    ///
    /// Stages before the joint solve, `;`-separated lists of fingers, e.g.
    /// `index,middle;third`: each stage fits only its fingers' joints, then the joint solve
    /// fits them all.
    #[arg(short = 's', long = "step", hide_short_help = true)]
    pub step: Option<String>,
    /// LM tolerance (thesis -t).
    #[arg(short = 't', long = "tolerance", value_name = "TOL")]
    pub tolerance: Option<f64>,
    /// LM iteration limit per run (thesis -I).
    #[arg(short = 'I', long = "iterate", value_name = "N")]
    pub iterate: Option<usize>,
    /// Jacobian: analytic or fd.
    #[arg(long, default_value = "analytic", hide_short_help = true)]
    pub jacobian: String,
    /// Linear solver: schur (normal equations), schur-qr (orthogonal factorisations: the
    /// condition of J, not JᵀJ; for the minimal number of frames) or dense.
    #[arg(long, default_value = "schur", hide_short_help = true)]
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
    pub restart_scales: Option<String>,
    /// Prior weights of the LM runs in turn (default 1,0.1,0.01,0.001,0.0001,0).
    ///
    /// Prior weights toward the initial model, one LM run each, relaxed in this order
    /// (comma list; default 1,0.1,0.01,0.001,0.0001,0). convergence.png marks where each
    /// run starts and its weight.
    #[arg(long = "prior", value_delimiter = ',', value_name = "W,...")]
    pub prior: Vec<f64>,
    /// The prior runs pull every axis toward its initial line alike, instead of by the
    /// Gaussian prior of `--variability` (how a subject's hand differs from the initial
    /// model); at the minimal number of frames the exact fit nearest in plain axis distance
    /// is then returned.
    #[arg(long, hide_short_help = true)]
    pub plain_prior: bool,
    /// The pose noise (mm) that the variability prior stands for at weight 1 of `--prior`
    /// (at weight w: MM·√w; default 1).
    #[arg(long, value_name = "MM", hide_short_help = true)]
    pub prior_sigma: Option<f64>,
    /// Inner iterations: after every LM step each frame's angles are re-optimised with the
    /// axes held, by up to this many damped Gauss-Newton steps (0: off; default 10).
    #[arg(long, hide_short_help = true)]
    pub inner: Option<usize>,
    /// Weight of the joint-range penalty on the absolute angles implied by the relative ones
    /// (mm² per rad²; 0: off; default 100).
    #[arg(long, hide_short_help = true)]
    pub range_weight: Option<f64>,
    /// Slack added at both ends of every joint range before the penalty applies, rad.
    #[arg(long, hide_short_help = true)]
    pub range_slack: Option<f64>,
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
    pub hop_sizes: Vec<f64>,
    /// Plateau stop of the runs: a run ends when its cost fell by less than REDUCTION
    /// (relative) over its last WINDOW iterations (0,0: off; default 10,0.001; runs that
    /// finish a near-exact fit never use it).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "WINDOW,REDUCTION",
        hide_short_help = true
    )]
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
    pub prior_plateau: Vec<f64>,
    /// Smallest factor by which an accepted LM step lowers the damping (Nielsen's rule
    /// λ·max(X, 1 − (2ρ − 1)³)), in (0, 1); default 1/3. Measured: 0.1 with --prior
    /// 1,0.01,0.0001,0 is faster at 50 frames (1.55x lower total time over 20 subjects, all
    /// recovered) but recovers fewer subjects near the minimal number of frames.
    #[arg(long, value_name = "X", hide_short_help = true)]
    pub lambda_decrease: Option<f64>,
    /// Angle re-solves of the basin hopping start every joint of a frame from the same
    /// random point, instead of each finger's own joints from each point with the wrist
    /// held (the best start of each finger kept independently; the default).
    #[arg(long, hide_short_help = true)]
    pub whole_frame_starts: bool,
    /// At the minimal number of frames, stop at the first exact fit instead of running every
    /// attempt and returning the exact fit nearest the initial model.
    #[arg(long, hide_short_help = true)]
    pub first_exact: bool,
    /// At the minimal number of frames, run the attempts with the shaped pull only, not a
    /// second time with the plain pull (about half the time, fewer subjects recovered).
    #[arg(long, hide_short_help = true)]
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
    pub repetitions: usize,
    /// App. A: noise levels; level l of L uses the sigmas scaled by l/L.
    #[arg(long = "noise-levels", default_value_t = 5, hide_short_help = true)]
    pub noise_levels: usize,
    /// Seed of the restarts and of the noise experiments.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,
    /// Characteristic length weighing rotation against position errors, mm.
    #[arg(long, default_value_t = 50.0, hide_short_help = true)]
    pub rot_scale: f64,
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
    pub variability: Vec<f64>,
    /// Pose noise of the data, mm per translation component (the rotation's: this / ℓ,
    /// `--rot-scale`), for the predicted standard deviations and `--posterior`; default:
    /// estimated from the residual (impossible at the minimal number of frames).
    #[arg(long, value_name = "MM", hide_short_help = true)]
    pub pose_noise: Option<f64>,
    /// True model or task, to report axis errors against.
    ///
    /// Ground truth to report errors against: a model (JSON/URDF, in the data's frame, its
    /// reference configuration = frame 1), or a task JSON with a truth (its truth at that
    /// task's first frame: the same data's); default: DATA's embedded truth, if any.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
}

#[derive(Serialize)]
struct AxisReport {
    joint: String,
    direction_std_rad: Option<f64>,
    position_std_mm: Option<f64>,
    direction_error_rad: Option<f64>,
    position_error_mm: Option<f64>,
}

#[derive(Serialize)]
struct Summary {
    data: String,
    frames: usize,
    branches: Vec<String>,
    cost: f64,
    rms_position_mm: f64,
    rms_rotation_rad: f64,
    termination: Termination,
    iterations: usize,
    attempts: usize,
    exact_fits: usize,
    seconds: f64,
    stopped: bool,
    initial_rms_position_mm: f64,
    rank: usize,
    parameters: usize,
    condition: f64,
    residual_variance: f64,
    undetermined: Vec<handsynth_synth::quality::Undetermined>,
    axes: Vec<AxisReport>,
    frame_residuals_mm_rad: Vec<(f64, f64)>,
    /// The variability model that shaped the prior runs; null: the plain pull
    /// (`--plain-prior`).
    prior_variability: Option<Variability>,
    /// The other distinct exact fits (square data), written as `alternative_K.json`.
    alternatives: Vec<String>,
    /// "least squares" or "maximum a posteriori" (`--posterior`).
    estimate: &'static str,
    posterior: Option<PosteriorReport>,
    /// Why `--posterior` gave no fit (the least-squares one is written).
    #[serde(skip_serializing_if = "Option::is_none")]
    posterior_unavailable: Option<String>,
    /// The options the solve ran with (`handsynth_synth::SolveOptions`: the defaults and
    /// every option given), so that a fit can be reproduced from its summary.
    options: SolveOptions,
}

#[derive(Serialize)]
struct PosteriorReport {
    pose_noise_mm: f64,
    noise_given: bool,
    variability: Variability,
    iterations: usize,
    from_initial: bool,
    least_squares_cost: f64,
    least_squares_rms_position_mm: f64,
}

/// The fit written: the least-squares one or the maximum a posteriori one.
struct Fit<'a> {
    state: &'a handsynth_synth::State,
    model: &'a handsynth_kinematics::TreeModel,
    angles: &'a Vec<Vec<f64>>,
    identifiability: &'a handsynth_synth::quality::Identifiability,
    cost: f64,
    rms: (f64, f64),
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    if a.solver != "lm" {
        bail!(
            "-S {}: this command runs `lm`; the genetic algorithm has its own options",
            a.solver
        );
    }
    // A missing or unreadable DATA is named as such, not as bad data.
    if let Err(e) = std::fs::symlink_metadata(&a.data) {
        bail!("cannot read {}: {e}", a.data.display());
    }
    let mut task = io::read_task(&a.data)
        .with_context(|| format!("invalid task data in {}", a.data.display()))?;
    let data_truth = task.truth.clone();
    task = super::select_fingers(task, &a.finger)?;
    // Truth for errors (the task's own before any -f selection), read before the solve so
    // that a bad --truth file fails at once.
    let truth_axes = super::truth_axes(a.truth.as_deref(), &task.branches, data_truth.as_ref())?;
    let init = match &a.init {
        Some(p) => io::read_model(p).with_context(|| format!("invalid model {}", p.display()))?,
        None => nominal_hand(),
    };
    if let Some(c) = a.common {
        if c != init.common.len() {
            bail!(
                "-c {c}: the initial model has {} common joints",
                init.common.len()
            );
        }
    }
    let mut opts = SolveOptions {
        rot_scale: a.rot_scale,
        ..SolveOptions::default()
    };
    if let Some(t) = a.tolerance {
        opts.lm.tolerance = t;
    }
    if let Some(i) = a.iterate {
        opts.lm.max_iterations = i;
    }
    if let Some(v) = &a.restart_scales {
        opts.restart_scales = if v.trim() == "none" {
            Vec::new()
        } else {
            v.split(',')
                .map(|x| {
                    x.trim().parse::<f64>().map_err(|_| {
                        anyhow::anyhow!(
                            "--restart-scales {v}: `{x}` is not a number (expected S,... or none)"
                        )
                    })
                })
                .collect::<anyhow::Result<Vec<f64>>>()?
        };
    }
    if let Some(r) = a.restarts {
        opts.restarts = r;
    }
    if !a.prior.is_empty() {
        opts.prior_schedule = a.prior.clone();
    }
    if let Some(i) = a.inner {
        opts.lm.inner_iterations = i;
    }
    opts.lm.geodesic = a.geodesic;
    if let Some(w) = a.range_weight {
        opts.range_weight = w;
    }
    if let Some(s) = a.range_slack {
        opts.range_slack = s;
    }
    if let Some(n) = a.angle_starts {
        opts.angle_starts = n;
    }
    if let Some(n) = a.axis_hops {
        opts.axis_hops = n;
    }
    if !a.hop_sizes.is_empty() {
        opts.hop_sizes = a.hop_sizes.clone();
    }
    if let Some((w, r)) = plateau_arg("--plateau", &a.plateau)? {
        opts.lm.plateau_window = w;
        opts.lm.plateau_reduction = r;
    }
    if let Some((w, r)) = plateau_arg("--prior-plateau", &a.prior_plateau)? {
        opts.prior_plateau_window = w;
        opts.prior_plateau_reduction = r;
    }
    if let Some(x) = a.lambda_decrease {
        opts.lm.lambda_decrease = x;
    }
    if let Some(n) = a.pose_noise {
        if !(n.is_finite() && n > 0.0) {
            bail!("--pose-noise {n}: expected a positive number of mm");
        }
        opts.pose_noise = Some(n);
    }
    if a.plain_prior && !a.variability.is_empty() && !a.posterior {
        bail!("--variability shapes the prior runs (off with --plain-prior) and --posterior's prior: give --posterior too, or leave out --plain-prior");
    }
    if a.plain_prior && a.prior_sigma.is_some() {
        bail!("--prior-sigma is the variability prior's: it has no use with --plain-prior");
    }
    let var = variability_arg(&a.variability)?;
    opts.prior_shape = (!a.plain_prior).then_some(var);
    if let Some(x) = a.prior_sigma {
        if !(x.is_finite() && x > 0.0) {
            bail!("--prior-sigma {x}: expected a positive number of mm");
        }
        opts.prior_sigma = x;
    }
    if a.posterior {
        opts.posterior = Some(var);
    }
    opts.per_branch_starts = !a.whole_frame_starts;
    opts.nearest_exact = !a.first_exact;
    opts.square_plain_pull = !a.shaped_pull_only;
    opts.seed = a.seed;
    opts.validate()?;
    opts.lm.jacobian = match a.jacobian.as_str() {
        "analytic" => JacobianMode::Analytic,
        "fd" => JacobianMode::FiniteDifference,
        o => bail!("--jacobian {o}: expected analytic or fd"),
    };
    opts.lm.linear = match a.linear.as_str() {
        "schur" => LinearSolver::Schur,
        "dense" => LinearSolver::Dense,
        "schur-qr" => LinearSolver::SchurQr,
        o => bail!("--linear {o}: expected schur, schur-qr or dense"),
    };
    if let Some(s) = &a.step {
        opts.stages = s
            .split(';')
            .filter(|x| !x.trim().is_empty())
            .map(|x| Stage {
                branches: x.split(',').map(|b| b.trim().to_string()).collect(),
            })
            .collect();
    }
    let stop = super::stop_flag();
    let noise = NoiseOptions {
        rot: a.noise_rot,
        trans: a.noise_trans,
        angle: a.noise_angle,
        repetitions: a.repetitions,
        levels: a.noise_levels,
        seed: a.seed,
    };
    // A negative or NaN sigma is an error, not "no noise".
    noise.validate()?;
    // OUT is checked (and a staging folder beside it made) before the work starts; every
    // file is written into the staging folder, which replaces OUT as a whole at the end.
    let out_dir = super::OutDir::prepare(&a.out)?;
    let a = Args {
        out: out_dir.path().to_path_buf(),
        ..a
    };
    if noise.any() {
        return run_noise(&a, &task, &opts, &noise, &stop, out_dir);
    }
    let start = Instant::now();
    let mut bar: Option<indicatif::ProgressBar> = None;
    let mut log = String::from("attempt,run,iteration,cost,lambda,step_norm,accepted,seconds\n");
    let mut curve: Vec<(f64, f64)> = Vec::new();
    let mut marks: Vec<RunStart> = Vec::new();
    let mut progress = PlainProgress::for_stderr();
    let sol = solve(&task, &init, &opts, &mut |p| {
        if marks
            .last()
            .is_none_or(|m| (m.attempt, m.run) != (p.attempt, p.run))
        {
            marks.push(RunStart {
                seconds: start.elapsed().as_secs_f64(),
                attempt: p.attempt,
                run: p.run,
            });
        }
        let it = p.iteration;
        let _ = writeln!(
            log,
            "{},{},{},{:e},{:e},{:e},{},{:.6}",
            p.attempt,
            p.run,
            it.iteration,
            it.cost,
            it.lambda,
            it.step_norm,
            it.accepted,
            start.elapsed().as_secs_f64()
        );
        curve.push((start.elapsed().as_secs_f64(), it.cost.max(1e-300)));
        progress.tick(|| {
            format!(
                "solve: attempt {} run {} iteration {} cost {:.3e}",
                p.attempt + 1,
                p.run + 1,
                it.iteration,
                it.cost
            )
        });
        if bar.is_none() && !progress.plain() && start.elapsed().as_secs_f64() > 1.0 {
            let b = indicatif::ProgressBar::new_spinner();
            b.enable_steady_tick(std::time::Duration::from_millis(200));
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_message(format!(
                "attempt {} run {} iteration {} cost {:.3e}",
                p.attempt, p.run, it.iteration, it.cost
            ));
        }
        if stop.load(Ordering::SeqCst) {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .with_context(|| format!("cannot solve {}", a.data.display()))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let names = sol.problem.model.qualified_joint_names();
    // With --posterior the maximum a posteriori fit is the one written.
    let map = match &sol.posterior {
        Some(Ok(p)) => Some(p),
        _ => None,
    };
    let fit = match map {
        Some(p) => Fit {
            state: &p.state,
            model: &p.model,
            angles: &p.angles,
            identifiability: &p.identifiability,
            cost: p.cost,
            rms: p.rms,
        },
        None => Fit {
            state: &sol.state,
            model: &sol.model,
            angles: &sol.angles,
            identifiability: &sol.identifiability,
            cost: sol.cost,
            rms: sol.rms,
        },
    };
    let lines = fit.state.lines();
    let points: Vec<_> = fit.state.axes.iter().map(|x| x.point).collect();
    let errs = truth_axes
        .as_ref()
        .map(|t| axis_errors(&names, &lines, &points, t));
    let id = fit.identifiability;
    let axes = names
        .iter()
        .enumerate()
        .map(|(i, n)| AxisReport {
            joint: n.clone(),
            direction_std_rad: id.std_devs.get(i).and_then(|s| s.direction),
            position_std_mm: id.std_devs.get(i).and_then(|s| s.position),
            direction_error_rad: errs.as_ref().map(|e| e[i].direction),
            position_error_mm: errs.as_ref().map(|e| e[i].position),
        })
        .collect();
    let last = sol.runs.last();
    let alternatives: Vec<String> = (1..=sol.alternatives.len())
        .map(|k| format!("alternative_{k}.json"))
        .collect();
    let summary = Summary {
        prior_variability: opts.prior_shape,
        alternatives: alternatives.clone(),
        data: a.data.display().to_string(),
        frames: task.n_frames(),
        branches: task.branches.clone(),
        cost: fit.cost,
        rms_position_mm: fit.rms.0,
        rms_rotation_rad: fit.rms.1,
        termination: last.map_or(Termination::MaxIterations, |r| r.termination),
        iterations: sol.runs.iter().map(|r| r.iterations).sum(),
        attempts: sol.attempts,
        exact_fits: sol.exact_fits,
        seconds: sol.seconds,
        stopped: sol.stopped,
        initial_rms_position_mm: sol.initial.rms_position,
        rank: id.rank,
        parameters: id.parameters,
        condition: id.condition,
        residual_variance: id.residual_variance,
        undetermined: id.undetermined.clone(),
        axes,
        frame_residuals_mm_rad: sol.problem.frame_residuals(fit.state),
        estimate: if map.is_some() {
            "maximum a posteriori"
        } else {
            "least squares"
        },
        posterior: map.map(|p| PosteriorReport {
            pose_noise_mm: p.pose_noise,
            noise_given: p.noise_given,
            variability: p.variability,
            iterations: p.run.iterations,
            from_initial: p.from_initial,
            least_squares_cost: sol.cost,
            least_squares_rms_position_mm: sol.rms.0,
        }),
        posterior_unavailable: match &sol.posterior {
            Some(Err(why)) => Some(why.clone()),
            _ => None,
        },
        options: opts.clone(),
    };
    super::write_atomic(
        &a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    super::write_atomic(
        &a.out.join("model.json"),
        io::model_to_json(fit.model).as_bytes(),
    )?;
    match io::urdf::model_to_urdf(fit.model) {
        Ok(u) => super::write_atomic(&a.out.join("model.urdf"), u.as_bytes())?,
        Err(e) => eprintln!("warning: no model.urdf: {e}"),
    }
    match io::mjcf::model_to_mjcf(fit.model) {
        Ok(x) => super::write_atomic(&a.out.join("model.mjcf.xml"), x.as_bytes())?,
        Err(e) => eprintln!("warning: no model.mjcf.xml: {e}"),
    }
    for (name, alt) in alternatives.iter().zip(&sol.alternatives) {
        let m = handsynth_synth::fitted_model(&sol.problem, alt, &sol.initial);
        super::write_atomic(&a.out.join(name), io::model_to_json(&m).as_bytes())?;
    }
    let fitted = Task {
        truth: Some(Truth {
            model: fit.model.clone(),
            angles: fit.angles.clone(),
        }),
        ..task.clone()
    };
    io::thesis::write_thesis_dir(&a.out, &fitted)
        .with_context(|| format!("cannot write the thesis files in {}", a.out.display()))?;
    super::angles_out::write_fitted(&a.out, &fitted)?;
    super::write_atomic(&a.out.join("convergence.csv"), log.as_bytes())?;
    let weights = run_weights(&opts);
    if let Err(e) = plot(&a.out.join("convergence.png"), &curve, &marks, &weights) {
        eprintln!("warning: no convergence.png: {e}");
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} frames, fingers {}; cost {:.3e}, RMS nail error {:.3e} mm / {:.3e} rad; {:?} after {} iterations ({} attempt(s)) in {:.2} s{}",
        a.data.display(), task.n_frames(), task.branches.join(","), fit.cost, fit.rms.0, fit.rms.1,
        summary.termination, summary.iterations, sol.attempts, sol.seconds,
        if sol.stopped { " (stopped by Ctrl-C or SIGTERM: best so far written)" } else { "" }
    );
    if sol.exact_fits > 1 {
        let _ = writeln!(
            s,
            "the data admit at least {} distinct hands that fit them exactly (the minimal number of frames: the design equations are square); returned the one nearest the initial model{} (--first-exact: the first one found); the others: alternative_K.json",
            sol.exact_fits,
            if opts.prior_shape.is_some() {
                ", the most probable under the variability model"
            } else {
                " in axis distance (--plain-prior)"
            }
        );
    }
    if id.undetermined.is_empty() {
        let _ = writeln!(
            s,
            "all {} axis parameters are determined by the data (condition {:.2e})",
            id.parameters, id.condition
        );
    } else {
        let _ = writeln!(
            s,
            "the data does NOT determine {} of {} axis parameters (rank {}); their values below are the solver's choice (kept near the initial model), not measurements:",
            id.undetermined.len(), id.parameters, id.rank
        );
        for u in &id.undetermined {
            let what = match u.kind {
                ParamKind::Direction => "direction",
                ParamKind::Position => "position",
            };
            let _ = writeln!(s, "  {} {what}", u.joint);
        }
    }
    match (&sol.posterior, map) {
        (_, Some(p)) => {
            let _ = writeln!(
                s,
                "written: the maximum a posteriori fit under the variability prior (pose noise {:.3} mm, {}; {} iterations from the {}): RMS nail error {:.3e} mm (least squares: {:.3e} mm); the standard deviations in summary.json are posterior ones",
                p.pose_noise,
                if p.noise_given { "given" } else { "estimated from the residual" },
                p.run.iterations,
                if p.from_initial { "initial model" } else { "least-squares fit" },
                p.rms.0,
                sol.rms.0
            );
        }
        (Some(Err(why)), None) => {
            let _ = writeln!(
                s,
                "--posterior: no such fit ({why}); the least-squares fit is written"
            );
        }
        _ => {}
    }
    if let Some(e) = &errs {
        let md = e.iter().map(|x| x.direction).fold(0.0, f64::max);
        let mp = e.iter().map(|x| x.position).fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "against the truth: max direction error {md:.3e} rad, max position error {mp:.3e} mm"
        );
    }
    let out = out_dir.target().to_path_buf();
    let replaced = out_dir.commit()?;
    let _ = writeln!(s, "{}", wrote_line(&out, replaced));
    super::write_output(None, &s)?;
    if sol.stopped {
        return Err(super::Interrupted { out }.into());
    }
    Ok(())
}

/// Progress of a long run for a stderr that is not a terminal (a pipe, a log file): a plain
/// line every few seconds instead of a progress bar, whose redraws a log cannot hold. The
/// interval is 5 s, or `HANDSYNTH_PROGRESS_SECONDS` (0: every report).
pub(crate) struct PlainProgress {
    /// `None` on a terminal (the progress bar is drawn instead).
    every: Option<f64>,
    start: Instant,
    last: f64,
}

impl PlainProgress {
    /// Plain lines when stderr is not a terminal, else none.
    pub(crate) fn for_stderr() -> Self {
        use std::io::IsTerminal as _;
        let every = (!std::io::stderr().is_terminal()).then(progress_interval);
        Self {
            every,
            start: Instant::now(),
            last: 0.0,
        }
    }

    /// True when progress goes out as plain lines (stderr is not a terminal).
    pub(crate) fn plain(&self) -> bool {
        self.every.is_some()
    }

    /// Prints `what` with the elapsed seconds when the interval has passed since the last
    /// line (`what` is only formed then).
    pub(crate) fn tick(&mut self, what: impl FnOnce() -> String) {
        let Some(every) = self.every else { return };
        let t = self.start.elapsed().as_secs_f64();
        if t - self.last >= every {
            self.last = t;
            eprintln!("{}, {t:.1} s", what());
        }
    }
}

/// `HANDSYNTH_PROGRESS_SECONDS` (a non-negative number of seconds), else 5.
fn progress_interval() -> f64 {
    match std::env::var("HANDSYNTH_PROGRESS_SECONDS") {
        Ok(v) => match v.trim().parse::<f64>() {
            Ok(x) if x >= 0.0 && x.is_finite() => x,
            _ => {
                eprintln!(
                    "warning: HANDSYNTH_PROGRESS_SECONDS={v}: expected a non-negative number of seconds; using 5"
                );
                5.0
            }
        },
        Err(_) => 5.0,
    }
}

/// "wrote OUT", saying when a previous OUT was replaced (as a whole).
pub(crate) fn wrote_line(out: &Path, replaced: bool) -> String {
    if replaced {
        format!(
            "wrote {} (replacing its previous content as a whole)",
            out.display()
        )
    } else {
        format!("wrote {}", out.display())
    }
}

/// `--variability LEN,TILT,OFFSET[,ANGLE,BASE_ROT,BASE_MM]` (degrees for the angles).
fn variability_arg(v: &[f64]) -> anyhow::Result<Variability> {
    if v.is_empty() {
        return Ok(Variability::default());
    }
    let rad: Vec<f64> = v
        .iter()
        .enumerate()
        .map(|(i, x)| {
            if [1, 3, 4].contains(&i) {
                x.to_radians()
            } else {
                *x
            }
        })
        .collect();
    Variability::from_values(&rad).context("--variability")
}

/// Where an LM run starts in the convergence curve.
struct RunStart {
    /// Seconds since the solve started.
    seconds: f64,
    attempt: usize,
    run: usize,
}

/// The prior weight of each run of an attempt, in order, as the solver schedules them
/// (`handsynth_synth::solve`): every stage runs the whole prior schedule, the joint solve
/// after stages one run without the prior; runs after these are basin-hopping runs (no
/// prior).
fn run_weights(opts: &SolveOptions) -> Vec<f64> {
    let mut w = Vec::new();
    for _ in &opts.stages {
        w.extend_from_slice(&opts.prior_schedule);
    }
    if opts.stages.is_empty() {
        w.extend_from_slice(&opts.prior_schedule);
    } else {
        w.push(0.0);
    }
    w
}

/// convergence.png: log10 cost against time, a vertical dashed line where each run starts
/// (the prior schedule's runs jump in cost where the prior weakens, which is not a
/// divergence) and a legend entry per run of the schedule with its prior weight.
fn plot(
    path: &Path,
    curve: &[(f64, f64)],
    marks: &[RunStart],
    weights: &[f64],
) -> anyhow::Result<()> {
    use plotters::element::DashedPathElement;
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let tmax = curve.last().map_or(1.0, |c| c.0).max(1e-3);
    let lo = curve
        .iter()
        .map(|c| c.1.log10())
        .fold(f64::INFINITY, f64::min)
        .max(-30.0);
    let hi = curve
        .iter()
        .map(|c| c.1.log10())
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let attempts = marks.iter().map(|m| m.attempt + 1).max().unwrap_or(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            if attempts > 1 {
                format!("LM convergence ({attempts} attempts, runs in order)")
            } else {
                "LM convergence (runs in order)".to_string()
            },
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("log10 cost (mm²)")
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            curve.iter().map(|c| (c.0, c.1.log10().max(lo))),
            &BLUE,
        ))?
        .label("cost of each LM iteration")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    // One colour per run of the schedule; the basin-hopping runs after it share grey.
    let colour = |run: usize| -> RGBColor {
        if run >= weights.len() {
            return RGBColor(120, 120, 120);
        }
        let t = if weights.len() > 1 {
            run as f64 / (weights.len() - 1) as f64
        } else {
            0.0
        };
        // Red (strong prior) through orange to green (no prior).
        RGBColor(
            (220.0 - 180.0 * t) as u8,
            (40.0 + 120.0 * t) as u8,
            (40.0 + 20.0 * t) as u8,
        )
    };
    let mut labelled: Vec<usize> = Vec::new();
    for m in marks {
        let c = colour(m.run);
        let width = if m.run == 0 && m.attempt > 0 { 3 } else { 2 };
        let line = DashedPathElement::new(
            vec![(m.seconds, lo), (m.seconds, hi)],
            6,
            4,
            c.stroke_width(width),
        );
        let s = chart.draw_series(std::iter::once(line))?;
        let key = m.run.min(weights.len());
        if !labelled.contains(&key) {
            labelled.push(key);
            let label = match weights.get(m.run) {
                Some(w) => format!("run {} starts: prior weight {w}", m.run + 1),
                None => "basin-hopping run starts: no prior".to_string(),
            };
            s.label(label).legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 20, y)], 4, 3, c.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

/// App. A: the noise experiment (`--noise-*`), writes `noise.csv`, `noise.png`.
fn run_noise(
    a: &Args,
    task: &Task,
    opts: &SolveOptions,
    noise: &NoiseOptions,
    stop: &AtomicBool,
    out_dir: super::OutDir,
) -> anyhow::Result<()> {
    if task.truth.is_none() && !a.finger.is_empty() {
        bail!(
            "{}: the noise experiments (--noise-rot/--noise-trans/--noise-angle) start from the \
truth of the whole task, which -f does not carry over: run them without -f",
            a.data.display()
        );
    }
    if task.truth.is_none() {
        bail!(
            "{}: the noise experiments (--noise-rot/--noise-trans/--noise-angle) start from the \
truth, and this task has none (write it with `handsynth gen-data`, which embeds the truth)",
            a.data.display()
        );
    }
    let total = (noise.levels * noise.repetitions) as u64;
    let mut progress = PlainProgress::for_stderr();
    let bar = if progress.plain() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    let mut done = 0u64;
    // App. A measures the plain local solver: no inner iterations and no plateau stop
    // unless asked for.
    let mut lm = opts.lm.clone();
    if a.inner.is_none() {
        lm.inner_iterations = 0;
    }
    if a.plateau.is_empty() {
        lm.plateau_window = 0;
    }
    let runs = noise_experiment(task, &lm, opts.rot_scale, noise, &mut |_, _, r| {
        bar.inc(1);
        done += 1;
        progress.tick(|| {
            format!(
                "noise: {done}/{total} runs, level {} run {}: largest error {:.2e} rad {:.2e} mm",
                r.level, r.repetition, r.max_error.0, r.max_error.1
            )
        });
        bar.set_message(format!(
            "level {} run {}: {:.2e} rad {:.2e} mm",
            r.level, r.repetition, r.max_error.0, r.max_error.1
        ));
        if stop.load(Ordering::SeqCst) {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .with_context(|| format!("noise experiment on {}", a.data.display()))?;
    bar.finish_and_clear();
    let stopped = stop.load(Ordering::SeqCst);
    let mut csv = String::from(
        "level,repetition,sigma_rot_rad,sigma_trans_mm,sigma_angle_rad,initial_cost,final_cost,\
initial_max_dir_err_rad,initial_max_pos_err_mm,max_dir_err_rad,max_pos_err_mm,mean_dir_err_rad,\
mean_pos_err_mm,iterations,termination,seconds\n",
    );
    for r in &runs {
        let _ = writeln!(
            csv,
            "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{:?},{:.6}",
            r.level,
            r.repetition,
            r.sigmas.0,
            r.sigmas.1,
            r.sigmas.2,
            r.initial_cost,
            r.final_cost,
            r.initial_error.0,
            r.initial_error.1,
            r.max_error.0,
            r.max_error.1,
            r.mean_error.0,
            r.mean_error.1,
            r.iterations,
            r.termination,
            r.seconds
        );
    }
    super::write_atomic(&a.out.join("noise.csv"), csv.as_bytes())?;
    if let Err(e) = plot_noise(&a.out.join("noise.png"), &runs, noise.levels) {
        eprintln!("warning: no noise.png: {e}");
    }
    let mut s = String::new();
    for l in 1..=noise.levels {
        let at: Vec<&NoiseRun> = runs.iter().filter(|r| r.level == l).collect();
        if at.is_empty() {
            continue;
        }
        let n = at.len() as f64;
        let ok = at
            .iter()
            .filter(|r| r.max_error.0 < 1e-6 && r.max_error.1 < 1e-6)
            .count();
        let _ = writeln!(
            s,
            "level {l} (σ {:.3e} rad, {:.3e} mm, {:.3e} rad): back to the truth in {ok}/{}; mean of the largest axis error {:.3e} rad, {:.3e} mm",
            at[0].sigmas.0,
            at[0].sigmas.1,
            at[0].sigmas.2,
            at.len(),
            at.iter().map(|r| r.max_error.0).sum::<f64>() / n,
            at.iter().map(|r| r.max_error.1).sum::<f64>() / n,
        );
    }
    let out = out_dir.target().to_path_buf();
    let replaced = out_dir.commit()?;
    let _ = writeln!(s, "{}", wrote_line(&out, replaced));
    super::write_output(None, &s)?;
    if stopped {
        return Err(super::Interrupted { out }.into());
    }
    Ok(())
}

fn plot_noise(path: &Path, runs: &[NoiseRun], levels: usize) -> anyhow::Result<()> {
    use plotters::prelude::*;
    type Pick = fn(&NoiseRun) -> f64;
    let mean = |l: usize, f: Pick| {
        let v: Vec<f64> = runs.iter().filter(|r| r.level == l).map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let series: [(&str, Pick, RGBColor); 4] = [
        (
            "start: largest direction error (rad)",
            |r| r.initial_error.0,
            RGBColor(150, 150, 255),
        ),
        (
            "start: largest position error (mm)",
            |r| r.initial_error.1,
            RGBColor(255, 150, 150),
        ),
        (
            "end: largest direction error (rad)",
            |r| r.max_error.0,
            BLUE,
        ),
        ("end: largest position error (mm)", |r| r.max_error.1, RED),
    ];
    let pts: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, f, _)| {
            (1..=levels)
                .filter_map(|l| mean(l, *f).map(|m| (l as f64, m.max(1e-16).log10())))
                .collect()
        })
        .collect();
    let lo = pts
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min);
    let hi = pts
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo - 0.5, hi + 0.5)
    } else {
        (-17.0, 1.0)
    };
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Noise around the solution (thesis App. A)",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..(levels as f64 + 0.5), lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("noise level (sigmas × level / levels)")
        .y_desc("log10 mean of the largest axis error")
        .draw()?;
    for ((name, _, c), p) in series.iter().zip(&pts) {
        let c = *c;
        chart
            .draw_series(LineSeries::new(p.iter().copied(), c))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE)
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// A `WINDOW,REDUCTION` plateau option: none when not given.
fn plateau_arg(flag: &str, v: &[f64]) -> anyhow::Result<Option<(usize, f64)>> {
    match v {
        [] => Ok(None),
        [w, r] if *w >= 0.0 && w.fract() == 0.0 => Ok(Some((*w as usize, *r))),
        other => bail!(
            "{flag} {other:?}: expected WINDOW,REDUCTION (a whole number of iterations and a relative reduction in [0, 1))"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_weights_follow_the_schedule_and_stages() {
        let mut o = SolveOptions {
            prior_schedule: vec![1.0, 0.1, 0.0],
            ..SolveOptions::default()
        };
        assert_eq!(run_weights(&o), vec![1.0, 0.1, 0.0]);
        o.stages = vec![
            Stage {
                branches: vec!["index".into()],
            },
            Stage {
                branches: vec!["middle".into()],
            },
        ];
        assert_eq!(run_weights(&o), vec![1.0, 0.1, 0.0, 1.0, 0.1, 0.0, 0.0]);
    }

    #[test]
    fn convergence_plot_marks_every_run() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("c.png");
        let curve: Vec<(f64, f64)> = (0..30)
            .map(|i| (i as f64 * 0.1, 10f64.powi(-(i % 10))))
            .collect();
        let marks: Vec<RunStart> = (0..4)
            .map(|k| RunStart {
                seconds: k as f64 * 1.0,
                attempt: 0,
                run: k,
            })
            .collect();
        plot(&p, &curve, &marks, &[1.0, 0.01, 0.0]).expect("plot");
        let img = image::open(&p).expect("png").to_rgb8();
        // The dashed line of the second run (prior weight 0.01) at 1 s is drawn in its colour,
        // with gaps: some pixels of its column are, some are not.
        let (w, h) = img.dimensions();
        let coloured = |x: u32| {
            (0..h)
                .filter(|&y| {
                    let [r, g, b] = img.get_pixel(x, y).0.map(i32::from);
                    r > b + 40 && g > 40 && r > 60
                })
                .count()
        };
        let best = (0..w).map(coloured).max().unwrap_or(0);
        assert!(best > 50 && best < h as usize - 20, "{best}");
    }
}
