//! `handsynth solve -S ga`: the hybrid genetic algorithm (thesis §5.3.2-5.4, App. B, D.1.2).
//!
//! The thesis's two solvers give some short options different meanings (`-t` is the LM
//! tolerance but the GA's threading switch, `-i` the LM's initial model but the GA's inverse
//! fitness, `-N` and `-m` noise options of the LM but the GA's MINPACK and mutation
//! switches). Here every short option of `handsynth solve` means one thing: `-i` is the
//! initial model under both solvers, and the GA's threading, MINPACK, mutation and inverse
//! switches are long-only (`--threaded`, `--minpack`, `--mutation`, `--inverse`). The LM's
//! `-t`, `-N` and `-m` have no GA counterpart and are refused under `-S ga` with the long
//! option meant (docs/THESIS-MAP.md). `handsynth solve` reads its command line with the
//! LM's options unless `-S ga` is given, in which case it is read with [`Args`] below (see
//! `main.rs`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Parser;
use handsynth_kinematics::{io, nominal_hand, Task, TreeModel, Truth};
use handsynth_synth::ga::{
    lm_seed, run, FitnessMode, GaOptions, GaOutcome, GaState, MechanismGa, RandomBox, Variant,
};
use handsynth_synth::init::initialise;
use handsynth_synth::quality::axis_errors;
use handsynth_synth::{check_frames, fitted_model, LmOptions, Prior, Problem};
use serde::Serialize;

/// `handsynth solve -S ga`: find exact solutions of the design equations by a hybrid GA.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "handsynth solve -S ga",
    bin_name = "handsynth solve",
    about = "Global search for every mechanism that moves like the data (hybrid GA)",
    long_about = "Searches for exact solutions of the design equations (thesis eq. 4.29) with \
the hybrid genetic algorithm of thesis §5.3.3 and App. B: individuals are real vectors (each \
joint axis as a direction and a point, each joint's angles across the frames), bred by \
fitness-proportional selection, gene-swap crossover, mutation and elitism (or differential \
evolution with -E), on one or more islands, each individual moved to its local minimum by \
Levenberg-Marquardt before it is ranked (--minpack, on by default here; --pure turns it off).\n\n\
Without an anatomical start (--init random, the default) the search finds mechanisms that \
move exactly like the data but need not look like a hand (thesis Fig. 5.2); --init nominal or \
--init FILE seeds part of the population from that model and pulls the local search toward \
it with a prior (--prior) relaxed to zero, which picks the anatomical solution.\n\n\
For a given --seed the result is identical whatever the number of threads. The whole state is \
checkpointed atomically (every --checkpoint-every generations, every minute, at the end and on \
Ctrl-C or SIGTERM); --resume continues a run from its checkpoint exactly as if it had not \
stopped. A fresh run refuses to replace an existing checkpoint unless --overwrite is given. A \
checkpoint is checked in full on --resume (its options as the command line's, the counts and \
lengths of its individuals, unit axis directions) and its stored errors are recomputed from \
the genes; an edited or foreign one is refused with the place of the fault.\n\n\
OUT is checked before the search starts. During the run it holds the live checkpoint; the \
results are written into a staging folder beside OUT and moved into place as a whole at the \
end (an existing OUT is replaced as a whole, the final checkpoint with it).\n\n\
OUT receives model.json, model.urdf, axes.txt, anglesTest.txt, angles.csv and angles.npz (the \
best solution's), summary.json, fitness.csv and fitness.png (best and mean fitness per generation, thesis \
Fig. 5.1), checkpoint.json and solutions/ (the --solutions K best distinct exact solutions, \
JSON, URDF and solution_K.angles.csv/.npz, with their distance from the nominal hand).",
    after_help = "EXAMPLE: handsynth solve -S ga task.json -o ga_out -T 10m -i nominal\n\
`handsynth solve -S ga --help` shows all options, examples and exit status.\n\
The thesis's GA flags -t -N -m -i: --threaded --minpack --mutation --inverse.",
    after_long_help = "SHORT FLAGS:\n    Every short flag of `handsynth solve` means one thing \
under -S lm and -S ga: -i is the initial model (--init), and the thesis's GA switches -t, -N, -m \
and -i are long-only (--threaded, --minpack, --mutation, --inverse). The LM's -t (--tolerance), \
-N (--noise-trans) and -m (--noise-angle) have no GA counterpart and are refused here.\n\n\
PROGRESS:\n    On a terminal, a progress bar. Otherwise (stderr piped or redirected) one line on \
stderr every 5 s: generation, best error and fitness, distinct solutions, elapsed seconds. \
HANDSYNTH_PROGRESS_SECONDS sets the interval (0: every generation).\n\n\
EXAMPLES:\n    \
handsynth gen-data --subject --poses 27 -o task.json\n    \
handsynth solve -S ga task.json -o ga_out -T 10m --seed 3 --solutions 5\n    \
handsynth solve -S ga task.json -o ga_out --resume\n    \
handsynth solve -S ga -f index,middle task.json -o im --keep-going -g 50\n\n\
EXIT STATUS:\n    0 finished (target reached or a limit hit), 1 bad data or failure, 2 bad command line, \
130 interrupted (Ctrl-C or SIGTERM; the best so far and the checkpoint written)."
)]
pub struct Args {
    /// Task JSON or thesis-format folder.
    #[arg(value_name = "DATA")]
    pub data: PathBuf,
    /// Output folder.
    #[arg(short = 'o', long = "output")]
    pub out: PathBuf,
    /// Solver: ga (this page) or lm (`solve -h`).
    #[arg(short = 'S', long = "solver")]
    pub solver: String,
    /// Fingers to solve, comma separated (default: all in DATA).
    #[arg(
        short = 'f',
        long = "finger",
        value_delimiter = ',',
        value_name = "F,..."
    )]
    pub finger: Vec<String>,
    /// Common degrees of freedom (checked against the model).
    #[arg(short = 'c', long = "common", hide_short_help = true)]
    pub common: Option<usize>,
    /// Accepted for compatibility with the thesis's solver; stages are an LM option.
    #[arg(short = 's', long = "step", hide_short_help = true)]
    pub step: Option<String>,
    /// Threading (thesis `-t`; long-only here: `-t` is the LM tolerance); threading is
    /// always on here, see --threads.
    #[arg(long = "threaded", hide_short_help = true)]
    pub threaded: bool,
    /// Threads (default: all cores; the result does not depend on it).
    ///
    /// Threads for the evaluation (default: all cores). The result does not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Move every individual to its local minimum with LM before ranking (thesis `-N`;
    /// long-only here: `-N` is the LM's --noise-trans; the default here).
    #[arg(long = "minpack", hide_short_help = true)]
    pub minpack: bool,
    /// Pure GA: no local search (turns --minpack off).
    #[arg(long, conflicts_with = "minpack")]
    pub pure: bool,
    /// LM iterations per individual and generation.
    #[arg(long, default_value_t = 60, hide_short_help = true)]
    pub local_iterations: usize,
    /// Inverse fitness 1/error (thesis `-i`; long-only here: `-i` is --init; the default
    /// here).
    #[arg(long = "inverse", hide_short_help = true)]
    pub inverse: bool,
    /// Linear fitness (worst error − error) instead of the inverse.
    #[arg(long, conflicts_with = "inverse", hide_short_help = true)]
    pub linear: bool,
    /// Differential evolution (thesis `-E`).
    ///
    /// Differential evolution instead of the GA's crossover and mutation (thesis `-E`).
    #[arg(short = 'E', long = "differential")]
    pub differential: bool,
    /// Population per island (thesis `-p`).
    ///
    /// Population per island (thesis `-p`; its default was 1000 for a GA whose local search
    /// took seconds; with the hybrid and this LM a small population is faster).
    #[arg(short = 'p', long = "popsize", default_value_t = 20, value_name = "N")]
    pub popsize: usize,
    /// Crossover rate (thesis `-C`; with -E: CR).
    ///
    /// Crossover rate (thesis `-C`, Table B.1); with -E the crossover probability CR.
    #[arg(
        short = 'C',
        long = "crossover",
        default_value_t = 0.1,
        value_name = "X"
    )]
    pub crossover: f64,
    /// Mutation rate (thesis `-m`, long-only here; with -E: F).
    ///
    /// Mutation rate (thesis `-m`, Table B.1; long-only here: `-m` is the LM's
    /// --noise-angle); with -E the differential weight F.
    #[arg(long = "mutation", default_value_t = 0.5, value_name = "X")]
    pub mutation: f64,
    /// Migration rate between islands (thesis `-M`).
    #[arg(
        short = 'M',
        long = "migration",
        default_value_t = 0.01,
        hide_short_help = true
    )]
    pub migration: f64,
    /// Number of islands (thesis `-A`).
    #[arg(
        short = 'A',
        long = "archipelago",
        default_value_t = 1,
        value_name = "N"
    )]
    pub archipelago: usize,
    /// Generation limit (thesis `-g`).
    #[arg(
        short = 'g',
        long = "generations",
        default_value_t = 1000,
        value_name = "N"
    )]
    pub generations: u64,
    /// Fitness target (thesis `-F`; a solution has fitness above it).
    #[arg(
        short = 'F',
        long = "fitness",
        default_value_t = 1e12,
        hide_short_help = true
    )]
    pub fitness: f64,
    /// Time limit: hours (thesis `-T`), or 90s, 10m, 2h.
    ///
    /// Time limit: hours as the thesis's `-T` (e.g. `0.5`), or with a unit: `90s`, `10m`, `2h`.
    #[arg(short = 'T', long = "time-limit", value_parser = parse_duration, value_name = "TIME")]
    pub time_limit: Option<Duration>,
    /// Eliteness: fraction copied unchanged (Table B.1).
    #[arg(long, default_value_t = 0.05, hide_short_help = true)]
    pub elite: f64,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub seed: u64,
    /// Start: random, nominal or a model file (JSON/URDF).
    ///
    /// Starting point: `random` (no anatomical knowledge: axes and angles drawn in a box
    /// around the data), `nominal` (the built-in hand), or a model file (JSON or URDF).
    #[arg(short = 'i', long, default_value = "random", value_name = "START")]
    pub init: String,
    /// Prior weight toward the --init model in the local search (relaxed to zero within each
    /// polish); 0 disables it. Only with --init nominal or FILE.
    #[arg(long, default_value_t = 1.0, hide_short_help = true)]
    pub prior: f64,
    /// Do not seed the population with Synthesis I's default LM fit from the --init model
    /// (by default, with --init nominal or FILE, `solve -S lm`'s whole strategy runs first
    /// and its result joins the seeds).
    #[arg(long, hide_short_help = true)]
    pub no_lm_seed: bool,
    /// Checkpoint file (default OUT/checkpoint.json).
    #[arg(long, hide_short_help = true)]
    pub checkpoint: Option<PathBuf>,
    /// Checkpoint every this many generations.
    #[arg(long, default_value_t = 5, hide_short_help = true)]
    pub checkpoint_every: u64,
    /// Continue the run saved in the checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Start a new run, replacing an existing checkpoint.
    ///
    /// Start a new run even though the checkpoint file exists, replacing it (without this a
    /// fresh run refuses to: --resume continues the saved run).
    #[arg(long, conflicts_with = "resume")]
    pub overwrite: bool,
    /// The K best distinct exact solutions to write to OUT/solutions/.
    #[arg(long, default_value_t = 5, value_name = "K")]
    pub solutions: usize,
    /// Keep searching after the target to collect solutions.
    ///
    /// Keep searching after the target is reached (to collect distinct solutions) until a
    /// limit.
    #[arg(long)]
    pub keep_going: bool,
    /// Two exact solutions whose axes differ by less than this (mm, directions weighed by
    /// --rot-scale) are the same solution.
    #[arg(long, default_value_t = 1e-3, hide_short_help = true)]
    pub distinct_tol: f64,
    /// mm per rad weighing rotation against position residuals.
    #[arg(long, default_value_t = 50.0, hide_short_help = true)]
    pub rot_scale: f64,
    /// A model file of the true hand, to report errors against.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// The LM's `-t/--tolerance`, refused here (the GA's local search has no tolerance).
    #[arg(short = 't', long = "tolerance", hide = true, value_name = "TOL")]
    pub lm_tolerance: Option<String>,
    /// The LM's `-N/--noise-trans`, refused here.
    #[arg(short = 'N', long = "noise-trans", hide = true, value_name = "MM")]
    pub lm_noise_trans: Option<String>,
    /// The LM's `-m/--noise-angle`, refused here.
    #[arg(short = 'm', long = "noise-angle", hide = true, value_name = "RAD")]
    pub lm_noise_angle: Option<String>,
}

impl Args {
    /// The LM-only options given on a GA command line, refused with what they mean and the
    /// long flag of the GA's thesis namesake.
    pub fn lm_only_options(&self) -> Option<String> {
        let mut why = Vec::new();
        if let Some(v) = &self.lm_tolerance {
            why.push(format!(
                "-t/--tolerance {v} is the LM's tolerance (solve -S lm); the GA's local search \
has no tolerance (it runs --local-iterations LM iterations per individual), and the thesis's GA \
threading switch -t is --threaded here"
            ));
        }
        if let Some(v) = &self.lm_noise_trans {
            why.push(format!(
                "-N/--noise-trans {v} is the LM noise experiment's position noise (solve -S lm); \
the thesis's GA switch -N (local search by MINPACK) is --minpack here, on by default"
            ));
        }
        if let Some(v) = &self.lm_noise_angle {
            why.push(format!(
                "-m/--noise-angle {v} is the LM noise experiment's angle noise (solve -S lm); \
the thesis's GA mutation rate -m is --mutation here"
            ));
        }
        (!why.is_empty()).then(|| why.join("\n"))
    }
}

/// `90s`, `10m`, `2h`, or a bare number of hours (the thesis's `-T`).
fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let (num, mult) = match s.chars().last() {
        Some('s') => (&s[..s.len() - 1], 1.0),
        Some('m') => (&s[..s.len() - 1], 60.0),
        Some('h') => (&s[..s.len() - 1], 3600.0),
        _ => (s, 3600.0),
    };
    let v: f64 = num.trim().parse().map_err(|_| {
        format!("`{s}`: expected hours (0.5) or a number with s, m or h (90s, 10m, 2h)")
    })?;
    if !(v >= 0.0 && v.is_finite()) {
        return Err(format!(
            "`{s}`: the time limit must be a non-negative number"
        ));
    }
    Ok(Duration::from_secs_f64(v * mult))
}

/// True when a `solve` command line selects the GA (`-S ga`, `-Sga`, `--solver ga`,
/// `--solver=ga`).
pub fn selects_ga(args: &[String]) -> bool {
    args.windows(2)
        .any(|w| (w[0] == "-S" || w[0] == "--solver") && w[1] == "ga")
        || args.iter().any(|a| a == "-Sga" || a == "--solver=ga")
}

#[derive(Serialize)]
struct SolutionReport {
    rank: usize,
    error: f64,
    fitness: f64,
    found_at_generation: u64,
    hits: u64,
    /// RMS over axes of the direction difference from the nominal hand, deg.
    nominal_direction_rms_deg: f64,
    /// RMS over axes of the position difference from the nominal hand near its joints, mm.
    nominal_position_rms_mm: f64,
    /// Max axis errors against the truth, when known.
    truth_max_direction_rad: Option<f64>,
    truth_max_position_mm: Option<f64>,
}

#[derive(Serialize)]
struct Summary {
    data: String,
    frames: usize,
    branches: Vec<String>,
    termination: handsynth_synth::ga::GaTermination,
    generations: u64,
    seconds: f64,
    best_error: f64,
    best_fitness: f64,
    target_fitness: f64,
    distinct_solutions: usize,
    options: GaOptions,
    solutions: Vec<SolutionReport>,
}

/// Runs `handsynth solve -S ga` on the process's command line (`argv[1] == "solve"`).
pub fn run_from(argv: &[String]) -> anyhow::Result<()> {
    let a = match Args::try_parse_from(argv) {
        Ok(a) => a,
        Err(e) => e.exit(),
    };
    if let Some(why) = a.lm_only_options() {
        use clap::CommandFactory as _;
        Args::command()
            .error(clap::error::ErrorKind::ArgumentConflict, why)
            .exit();
    }
    let r = execute(&a)?;
    if r.termination == handsynth_synth::ga::GaTermination::Interrupted {
        return Err(super::Interrupted { out: a.out }.into());
    }
    Ok(())
}

/// The best solution of a GA run, in the data's frame at its first frame's configuration.
pub struct GaResult {
    /// Qualified joint names.
    pub names: Vec<String>,
    /// Fitted axes.
    pub lines: Vec<handsynth_dualquat::Line>,
    /// The fitted axes' anchor points (near the joints), mm.
    pub points: Vec<nalgebra::Vector3<f64>>,
    /// Design-equation error of the best individual.
    pub best_error: f64,
    /// Its inverse fitness.
    pub best_fitness: f64,
    /// Generations run.
    pub generations: u64,
    /// Search time, s.
    pub seconds: f64,
    /// Why it stopped.
    pub termination: handsynth_synth::ga::GaTermination,
    /// Distinct exact solutions found.
    pub distinct_solutions: usize,
}

/// `handsynth solve -S ga` with parsed arguments: searches, writes every output into
/// `a.out` and prints the summary. `handsynth demo --ga` calls it too.
pub fn execute(a: &Args) -> anyhow::Result<GaResult> {
    if a.solver != "ga" {
        bail!("-S {}: expected ga", a.solver);
    }
    // A missing or unreadable DATA is named as such, not as bad data.
    if let Err(e) = std::fs::symlink_metadata(&a.data) {
        bail!("cannot read {}: {e}", a.data.display());
    }
    let original = io::read_task(&a.data)
        .with_context(|| format!("invalid task data in {}", a.data.display()))?;
    let task = super::select_fingers(original.clone(), &a.finger)?;
    let names: Vec<&str> = task.branches.iter().map(String::as_str).collect();
    let anatomical: Option<TreeModel> = match a.init.as_str() {
        "random" => None,
        "nominal" => Some(nominal_hand()),
        p => Some(
            io::read_model(Path::new(p)).with_context(|| format!("invalid --init model {p}"))?,
        ),
    };
    let topology = anatomical.clone().unwrap_or_else(nominal_hand);
    if let Some(c) = a.common {
        if c != topology.common.len() {
            bail!(
                "-c {c}: the model has {} common joints",
                topology.common.len()
            );
        }
    }
    let topology = topology
        .select_branches(&names)
        .with_context(|| format!("the model lacks fingers of {}", a.data.display()))?;
    let problem = Problem::new(&topology, &task, a.rot_scale).with_context(|| {
        format!(
            "cannot set up the design equations for {}",
            a.data.display()
        )
    })?;
    check_frames(&problem).with_context(|| format!("{} has too few frames", a.data.display()))?;
    // The nominal (or --init) model moved onto the data: the reference for the
    // anthropomorphism score, the seeds and the prior.
    let reference = initialise(anatomical.as_ref().unwrap_or(&topology), &task, a.rot_scale)
        .with_context(|| format!("cannot place the reference model on {}", a.data.display()))?;
    let prior = (anatomical.is_some() && a.prior > 0.0)
        .then(|| Prior::new(reference.state.axes.clone(), a.prior));
    let stop = super::stop_flag();
    let opts = ga_options(a);
    // The one check of GA options (the checkpoint's go through it too, on resume).
    opts.validate()
        .context("invalid GA options on the command line")?;
    // OUT and the checkpoint are checked before any search (the LM seed included).
    let out_dir = super::OutDir::prepare(&a.out)?;
    let ck = a
        .checkpoint
        .clone()
        .unwrap_or_else(|| a.out.join("checkpoint.json"));
    if !a.resume && ck.exists() && !a.overwrite {
        bail!(
            "{}: a checkpoint of an earlier run is there; --resume continues that run, \
--overwrite starts a new one and replaces it",
            ck.display()
        );
    }
    let resume = if a.resume {
        Some(GaState::load(&ck).with_context(|| format!("cannot resume from {}", ck.display()))?)
    } else {
        None
    };
    probe_checkpoint(&ck)?;
    // Synthesis I's whole default strategy (prior path, basin hopping) from the anatomical
    // model, with this run's seed: its fit joins the seeds, so the GA starts from the best
    // that LM finds (a resumed run already has its population).
    let mut exact = Vec::new();
    if let (Some(init), false, false) = (anatomical.as_ref(), a.no_lm_seed, a.resume) {
        eprintln!("seeding: Synthesis I's default LM strategy from the --init model");
        match lm_seed(&task, init, a.seed, &stop) {
            Ok(sol) => {
                eprintln!(
                    "seeding: LM fit at RMS {:.3e} mm in {:.1} s",
                    sol.rms.0, sol.seconds
                );
                exact.push(sol.state);
            }
            Err(e) => eprintln!("warning: the LM seed failed ({e}); the GA starts without it"),
        }
    }
    let mut ga = MechanismGa::new(
        &problem,
        prior.as_ref(),
        LmOptions::default(),
        RandomBox::around(&problem),
    );
    if anatomical.is_some() {
        ga = ga
            .with_seeds(vec![reference.state.clone()], 0.5, 0.02)
            .with_exact_seeds(exact)
            .with_prior_schedule(vec![a.prior, a.prior * 1e-2, 0.0]);
    }
    let threads = a.threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let start = Instant::now();
    let mut progress = super::solve::PlainProgress::for_stderr();
    let bar = if progress.plain() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(opts.generations)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} gen {pos}/{len} [{elapsed_precise}] {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let outcome: GaOutcome = pool
        .install(|| {
            run(&ga, &opts, resume, Some(&ck), &stop, &mut |s| {
                bar.set_position(s.generation);
                progress.tick(|| {
                    format!(
                        "ga: generation {}/{}, best error {:.3e}, best fitness {:.3e}, {} distinct solution(s)",
                        s.generation, opts.generations, s.best_error, s.best_fitness, s.archived
                    )
                });
                bar.set_message(format!(
                    "best fitness {:.3e}, {} distinct solution(s)",
                    s.best_fitness, s.archived
                ));
                true
            })
        })
        .with_context(|| format!("the GA failed on {}", a.data.display()))?;
    bar.finish_and_clear();
    // Every result goes into the staging folder, moved into place as a whole; the final
    // checkpoint, when it lives in OUT, goes with them.
    let staged = Args {
        out: out_dir.path().to_path_buf(),
        ..a.clone()
    };
    if let Some(rel) = inside(&ck, &a.out) {
        let dst = staged.out.join(rel);
        if let Some(d) = dst.parent() {
            std::fs::create_dir_all(d)
                .with_context(|| format!("cannot create folder {}", d.display()))?;
        }
        std::fs::copy(&ck, &dst)
            .with_context(|| format!("cannot copy {} to {}", ck.display(), dst.display()))?;
    }
    let (result, mut text) = write_outputs(
        &staged, &task, &original, &problem, &ga, &reference, &outcome, start,
    )?;
    let replaced = out_dir.commit()?;
    let _ = writeln!(text, "{}", super::solve::wrote_line(&a.out, replaced));
    super::write_output(None, &text)?;
    Ok(result)
}

/// The GA options of the command line.
fn ga_options(a: &Args) -> GaOptions {
    GaOptions {
        population: a.popsize,
        generations: a.generations,
        elite_fraction: a.elite,
        crossover_rate: a.crossover,
        mutation_rate: a.mutation,
        fitness: if a.linear {
            FitnessMode::Linear
        } else {
            FitnessMode::Inverse
        },
        target_fitness: a.fitness,
        stop_at_target: !a.keep_going,
        local_search: !a.pure,
        local_iterations: a.local_iterations,
        variant: if a.differential {
            Variant::Differential
        } else {
            Variant::Genetic
        },
        islands: a.archipelago,
        migration_rate: a.migration,
        time_limit: a.time_limit,
        seed: a.seed,
        checkpoint_every_generations: a.checkpoint_every,
        checkpoint_every: Some(Duration::from_secs(60)),
        archive_tolerance: a.distinct_tol,
        ..GaOptions::default()
    }
}

/// Checks before the search that the checkpoint can be written where it goes (its folder
/// created, a file written and removed there), so that the first save cannot fail.
fn probe_checkpoint(ck: &Path) -> anyhow::Result<()> {
    if ck.is_dir() {
        bail!("checkpoint {}: is a folder, not a file", ck.display());
    }
    if let Some(d) = ck.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| {
            format!(
                "checkpoint {}: cannot create its folder {}",
                ck.display(),
                d.display()
            )
        })?;
    }
    let probe = ck.with_extension("tmp");
    std::fs::write(&probe, b"")
        .with_context(|| format!("checkpoint {}: cannot write there", ck.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// `path`'s place relative to the folder `dir` when it lies inside it (however either is
/// spelled: both resolved), else `None`.
fn inside(path: &Path, dir: &Path) -> Option<PathBuf> {
    let parent = std::fs::canonicalize(path.parent()?).ok()?;
    let dir = std::fs::canonicalize(dir).ok()?;
    Some(parent.strip_prefix(&dir).ok()?.join(path.file_name()?))
}

#[allow(clippy::too_many_arguments)]
fn write_outputs(
    a: &Args,
    task: &Task,
    original: &Task,
    problem: &Problem,
    ga: &MechanismGa<'_>,
    reference: &handsynth_synth::Initial,
    outcome: &GaOutcome,
    start: Instant,
) -> anyhow::Result<(GaResult, String)> {
    let st = &outcome.state;
    let best = ga.decode(&st.best.x);
    let model = fitted_model(problem, &best, reference);
    super::write_atomic(
        &a.out.join("model.json"),
        io::model_to_json(&model).as_bytes(),
    )?;
    match io::urdf::model_to_urdf(&model) {
        Ok(u) => super::write_atomic(&a.out.join("model.urdf"), u.as_bytes())?,
        Err(e) => eprintln!("warning: no model.urdf: {e}"),
    }
    let mut angles = vec![vec![0.0; problem.n_joints()]];
    angles.extend(best.angles.iter().cloned());
    let fitted = Task {
        truth: Some(Truth {
            model: model.clone(),
            angles,
        }),
        ..task.clone()
    };
    io::thesis::write_thesis_dir(&a.out, &fitted)
        .with_context(|| format!("cannot write the thesis files in {}", a.out.display()))?;
    super::angles_out::write_fitted(&a.out, &fitted)?;
    // Fitness history (thesis Fig. 5.1).
    let mut csv =
        String::from("generation,best_fitness,mean_fitness,best_error,archived,seconds\n");
    for h in &st.history {
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{:e},{},{:.3}",
            h.generation, h.best_fitness, h.mean_fitness, h.best_error, h.archived, h.elapsed_secs
        );
    }
    super::write_atomic(&a.out.join("fitness.csv"), csv.as_bytes())?;
    if let Err(e) = plot_fitness(&a.out.join("fitness.png"), st) {
        eprintln!("warning: no fitness.png: {e}");
    }
    // Distinct solutions, best first.
    let truth = super::truth_axes(a.truth.as_deref(), &task.branches, original.truth.as_ref())?;
    let names = problem.model.qualified_joint_names();
    let nominal_lines = reference.state.lines();
    let nominal_points: Vec<_> = reference.state.axes.iter().map(|x| x.point).collect();
    let mut sols: Vec<_> = st.archive.solutions.iter().collect();
    sols.sort_by(|x, y| x.individual.error.total_cmp(&y.individual.error));
    let sol_dir = a.out.join("solutions");
    std::fs::create_dir_all(&sol_dir)
        .with_context(|| format!("cannot create folder {}", sol_dir.display()))?;
    let mut reports = Vec::new();
    for (i, s) in sols.iter().enumerate() {
        let stt = ga.decode(&s.individual.x);
        let lines = stt.lines();
        let points: Vec<_> = stt.axes.iter().map(|x| x.point).collect();
        let e_nom = axis_errors(&names, &nominal_lines, &nominal_points, &lines);
        let rms = |f: &dyn Fn(&handsynth_synth::quality::AxisError) -> f64| {
            (e_nom.iter().map(|e| f(e).powi(2)).sum::<f64>() / e_nom.len().max(1) as f64).sqrt()
        };
        let te = truth
            .as_ref()
            .map(|t| axis_errors(&names, &lines, &points, t));
        reports.push(SolutionReport {
            rank: i + 1,
            error: s.individual.error,
            fitness: s.individual.inverse_fitness(),
            found_at_generation: s.found_at,
            hits: s.hits,
            nominal_direction_rms_deg: rms(&|e| e.direction).to_degrees(),
            nominal_position_rms_mm: rms(&|e| e.position),
            truth_max_direction_rad: te
                .as_ref()
                .map(|e| e.iter().map(|x| x.direction).fold(0.0, f64::max)),
            truth_max_position_mm: te
                .as_ref()
                .map(|e| e.iter().map(|x| x.position).fold(0.0, f64::max)),
        });
        if i < a.solutions {
            let m = fitted_model(problem, &stt, reference);
            let stem = sol_dir.join(format!("solution_{:02}", i + 1));
            super::write_atomic(
                &stem.with_extension("json"),
                io::model_to_json(&m).as_bytes(),
            )?;
            if let Ok(u) = io::urdf::model_to_urdf(&m) {
                super::write_atomic(&stem.with_extension("urdf"), u.as_bytes())?;
            }
            let mut q = vec![vec![0.0; problem.n_joints()]];
            q.extend(stt.angles.iter().cloned());
            let prefix = format!("solution_{:02}.", i + 1);
            super::angles_out::write_angles(&sol_dir, &prefix, &m, &q, task)?;
        }
    }
    let summary = Summary {
        data: a.data.display().to_string(),
        frames: task.n_frames(),
        branches: task.branches.clone(),
        termination: outcome.termination,
        generations: st.generation,
        seconds: st.elapsed_secs,
        best_error: st.best.error,
        best_fitness: st.best.inverse_fitness(),
        target_fitness: st.options.target_fitness,
        distinct_solutions: st.archive.len(),
        options: st.options.clone(),
        solutions: reports,
    };
    super::write_atomic(
        &a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} frames, fingers {}; {:?} after {} generations in {:.1} s (this call {:.1} s); best fitness {:.3e} (target {:.1e})",
        a.data.display(),
        task.n_frames(),
        task.branches.join(","),
        outcome.termination,
        st.generation,
        st.elapsed_secs,
        start.elapsed().as_secs_f64(),
        st.best.inverse_fitness(),
        st.options.target_fitness
    );
    let _ = writeln!(s, "{} distinct exact solution(s)", st.archive.len());
    for r in summary.solutions.iter().take(a.solutions.max(1)) {
        let _ = write!(
            s,
            "  #{}: error {:.2e}; from the nominal hand {:.1} deg / {:.1} mm RMS",
            r.rank, r.error, r.nominal_direction_rms_deg, r.nominal_position_rms_mm
        );
        if let (Some(d), Some(p)) = (r.truth_max_direction_rad, r.truth_max_position_mm) {
            let _ = write!(s, "; from the truth max {d:.2e} rad / {p:.2e} mm");
        }
        let _ = writeln!(s);
    }
    Ok((
        GaResult {
            names,
            lines: best.lines(),
            points: best.axes.iter().map(|x| x.point).collect(),
            best_error: st.best.error,
            best_fitness: st.best.inverse_fitness(),
            generations: st.generation,
            seconds: st.elapsed_secs,
            termination: outcome.termination,
            distinct_solutions: st.archive.len(),
        },
        s,
    ))
}

fn plot_fitness(path: &Path, st: &GaState) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let pts = |f: &dyn Fn(&handsynth_synth::ga::GenerationStats) -> f64| -> Vec<(f64, f64)> {
        st.history
            .iter()
            .map(|h| (h.generation as f64, f(h).max(1e-300).log10().min(300.0)))
            .collect()
    };
    let best = pts(&|h| h.best_fitness);
    let mean = pts(&|h| h.mean_fitness);
    let gmax = (st.generation as f64).max(1.0);
    let all = best.iter().chain(&mean).map(|p| p.1);
    let lo = all.clone().fold(f64::INFINITY, f64::min);
    let hi = all.fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 13.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption("Hybrid GA convergence", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..gmax, lo..hi.max(12.5))?;
    chart
        .configure_mesh()
        .x_desc("generation")
        .y_desc("log10 fitness")
        .draw()?;
    chart
        .draw_series(LineSeries::new(best, &BLUE))?
        .label("best")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(LineSeries::new(mean, &RED))?
        .label("mean")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    let target = st.options.target_fitness.log10();
    chart.draw_series(LineSeries::new(
        vec![(0.0, target), (gmax, target)],
        BLACK.mix(0.4),
    ))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations() {
        assert_eq!(parse_duration("90s").ok(), Some(Duration::from_secs(90)));
        assert_eq!(parse_duration("10m").ok(), Some(Duration::from_secs(600)));
        assert_eq!(parse_duration("0.5").ok(), Some(Duration::from_secs(1800)));
        assert_eq!(parse_duration("2h").ok(), Some(Duration::from_secs(7200)));
        assert!(parse_duration("soon").is_err());
        assert!(parse_duration("-1").is_err());
    }

    #[test]
    fn detects_ga() {
        let v = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        assert!(selects_ga(&v("solve -S ga x -o y")));
        assert!(selects_ga(&v("solve --solver=ga x -o y")));
        assert!(selects_ga(&v("solve -Sga x")));
        assert!(!selects_ga(&v("solve -S lm x -o y")));
        assert!(!selects_ga(&v("solve x -o ga")));
    }
}
