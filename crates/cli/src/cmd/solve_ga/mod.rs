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
use handsynth_kinematics::{io, nominal_hand};
mod outputs;

use outputs::write_outputs;
pub use outputs::GaResult;

use handsynth_synth::ga::{
    FitnessMode, GaOptions, GaState, GenerationStats, HybridInit, HybridObserver, HybridOptions,
    HybridProblem, SetupStage, Variant,
};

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
pub(crate) fn parse_duration(s: &str) -> Result<Duration, String> {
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

/// One GA run's inputs, whichever front-end gives them: `handsynth solve -S ga` reads them
/// from its command line ([`Args::run`]); `handsynth demo --ga` sets them on the library's
/// defaults ([`HybridOptions::default`]).
#[derive(Clone, Debug)]
pub struct GaRun {
    /// Task JSON or thesis-format folder.
    pub data: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Fingers of the data to fit (all when empty).
    pub finger: Vec<String>,
    /// The start: `random`, `nominal` or a model file.
    pub init: String,
    /// Number of common joints expected in the model (checked).
    pub common: Option<usize>,
    /// The checkpoint file; `None`: `OUT/checkpoint.json`.
    pub checkpoint: Option<PathBuf>,
    /// A fresh run may replace an earlier run's checkpoint.
    pub overwrite: bool,
    /// True model or task to report the solutions' errors against.
    pub truth: Option<PathBuf>,
    /// The search (its `checkpoint` is set from [`GaRun::checkpoint`]; `resume` continues
    /// the checkpoint's run).
    pub options: HybridOptions,
}

impl Args {
    /// The run this command line asks for.
    pub fn run(&self) -> GaRun {
        GaRun {
            data: self.data.clone(),
            out: self.out.clone(),
            finger: self.finger.clone(),
            init: self.init.clone(),
            common: self.common,
            checkpoint: self.checkpoint.clone(),
            overwrite: self.overwrite,
            truth: self.truth.clone(),
            options: hybrid_options(self),
        }
    }
}

/// `handsynth solve -S ga` with parsed arguments: searches, writes every output into
/// `a.out` and prints the summary.
pub fn execute(a: &Args) -> anyhow::Result<GaResult> {
    if a.solver != "ga" {
        bail!("-S {}: expected ga", a.solver);
    }
    execute_run(&a.run())
}

/// Runs the GA search `a` describes: searches, writes every output into `a.out` and prints
/// the summary.
pub fn execute_run(a: &GaRun) -> anyhow::Result<GaResult> {
    // A missing or unreadable DATA is named as such, not as bad data.
    if let Err(e) = std::fs::symlink_metadata(&a.data) {
        bail!("cannot read {}: {e}", a.data.display());
    }
    let original = io::read_task(&a.data)
        .with_context(|| format!("invalid task data in {}", a.data.display()))?;
    let task = super::select_fingers(original.clone(), &a.finger)?;
    let init = match a.init.as_str() {
        "random" => HybridInit::Random,
        "nominal" => HybridInit::Model(nominal_hand()),
        p => HybridInit::Model(
            io::read_model(Path::new(p)).with_context(|| format!("invalid --init model {p}"))?,
        ),
    };
    if let Some(c) = a.common {
        let have = init
            .model()
            .map_or_else(|| nominal_hand().common.len(), |m| m.common.len());
        if c != have {
            bail!("-c {c}: the model has {have} common joints");
        }
    }
    let ck = a
        .checkpoint
        .clone()
        .unwrap_or_else(|| a.out.join("checkpoint.json"));
    let opts = HybridOptions {
        checkpoint: Some(ck.clone()),
        ..a.options.clone()
    };
    let resume_run = opts.resume;
    let hybrid = HybridProblem::new(&task, &init, &opts).map_err(|e| {
        let data = a.data.display();
        let what = match e.stage {
            SetupStage::Topology => format!("the model lacks fingers of {data}"),
            SetupStage::Equations => format!("cannot set up the design equations for {data}"),
            SetupStage::Frames => format!("{data} has too few frames"),
            SetupStage::Reference => format!("cannot place the reference model on {data}"),
        };
        anyhow::Error::new(e.source).context(what)
    })?;
    let stop = super::stop_flag();
    // The one check of GA options (the checkpoint's go through it too, on resume).
    opts.validate()
        .context("invalid GA options on the command line")?;
    // OUT and the checkpoint are checked before any search (the LM seed included).
    let out_dir = super::OutDir::prepare(&a.out)?;
    if !resume_run && ck.exists() && !a.overwrite {
        bail!(
            "{}: a checkpoint of an earlier run is there; --resume continues that run, \
--overwrite starts a new one and replaces it",
            ck.display()
        );
    }
    let resume = if resume_run {
        Some(GaState::load(&ck).with_context(|| format!("cannot resume from {}", ck.display()))?)
    } else {
        None
    };
    probe_checkpoint(&ck)?;
    let start = Instant::now();
    let mut observer = Observer::new(opts.ga.generations);
    // Synthesis I's whole default strategy from the anatomical model seeds the GA (a failed
    // seed is a warning); then the search, inside a pool of --threads.
    let outcome = hybrid
        .run(&opts, resume, &stop, &mut observer)
        .with_context(|| format!("the GA failed on {}", a.data.display()))?;
    let bar = observer.bar;
    bar.finish_and_clear();
    // Every result goes into the staging folder, moved into place as a whole; the final
    // checkpoint, when it lives in OUT, goes with them.
    let staged = GaRun {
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
    let (result, mut text) = write_outputs(&staged, &task, &original, &hybrid, &outcome, start)?;
    let replaced = out_dir.commit()?;
    let _ = writeln!(text, "{}", super::solve::wrote_line(&a.out, replaced));
    super::write_output(None, &text)?;
    Ok(result)
}

/// The hybrid GA's options of the command line (the checkpoint file set by the run).
fn hybrid_options(a: &Args) -> HybridOptions {
    let d = HybridOptions::default();
    let ga = GaOptions {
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
        ..d.ga
    };
    HybridOptions {
        ga,
        prior: a.prior,
        rot_scale: a.rot_scale,
        solutions: a.solutions,
        lm_seed: !a.no_lm_seed,
        checkpoint: None,
        resume: a.resume,
        threads: a.threads.unwrap_or(0),
        ..d
    }
}

/// The command line's view of a run: the LM seed's messages on stderr (a failed seed is a
/// warning, the GA starts without it), and a progress bar on a terminal or a plain line
/// every few seconds otherwise.
struct Observer {
    generations: u64,
    bar: indicatif::ProgressBar,
    progress: super::solve::PlainProgress,
}

impl Observer {
    fn new(generations: u64) -> Self {
        let progress = super::solve::PlainProgress::for_stderr();
        let bar = if progress.plain() {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new(generations)
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} gen {pos}/{len} [{elapsed_precise}] {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        Self {
            generations,
            bar,
            progress,
        }
    }
}

impl HybridObserver for Observer {
    fn lm_seed_started(&mut self) {
        eprintln!("seeding: Synthesis I's default LM strategy from the --init model");
    }

    fn lm_seed_done(&mut self, sol: &handsynth_synth::Solution) {
        eprintln!(
            "seeding: LM fit at RMS {:.3e} mm in {:.1} s",
            sol.rms.0, sol.seconds
        );
    }

    fn lm_seed_failed(&mut self, e: &handsynth_synth::Error) -> bool {
        eprintln!("warning: the LM seed failed ({e}); the GA starts without it");
        true
    }

    fn generation(&mut self, s: &GenerationStats) -> bool {
        self.bar.set_position(s.generation);
        let generations = self.generations;
        self.progress.tick(|| {
            format!(
                "ga: generation {}/{}, best error {:.3e}, best fitness {:.3e}, {} distinct solution(s)",
                s.generation, generations, s.best_error, s.best_fitness, s.archived
            )
        });
        self.bar.set_message(format!(
            "best fitness {:.3e}, {} distinct solution(s)",
            s.best_fitness, s.archived
        ));
        true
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
