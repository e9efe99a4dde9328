//! `handsynth gen-data`: synthetic tasks, as the thesis's `gen_data` (App. D.3).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::ValueEnum;
use handsynth_kinematics::io::{self, thesis};
use handsynth_kinematics::{
    add_pose_noise, add_pose_noise_with_covariance, check_covariance, diagonal_pose_covariance,
    generate_task, inject_outliers, nominal_hand, random_subject, rng_for, set_pose_covariance,
    BranchChoice, GenOptions, KindChoice, OutlierKind, OutlierOptions, PoseCovariance,
    SubjectOptions, Task,
};

/// Output formats of `handsynth gen-data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One `handsynth.task/1` JSON file with the poses and the ground truth.
    Json,
    /// A folder in the thesis's text format (App. D.2): anglesTest.txt, axes.txt and one
    /// <finger>FK.txt per finger (the nail pose per frame).
    Thesis,
}

/// `--outlier-kind` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OutlierKindArg {
    /// The pose of a neighbouring finger in the same frame (a mistaken marker identity).
    Swap,
    /// The marker's other planar-pose minimum seen from a fixed camera (a P4P flip).
    Flip,
    /// A uniformly random rotation at a random position in the nails' bounding box.
    Random,
    /// Each outlier's kind drawn from the three.
    Mixed,
}

impl OutlierKindArg {
    fn choice(self) -> KindChoice {
        match self {
            OutlierKindArg::Swap => KindChoice::Only(OutlierKind::Swap),
            OutlierKindArg::Flip => KindChoice::Only(OutlierKind::Flip),
            OutlierKindArg::Random => KindChoice::Only(OutlierKind::Random),
            OutlierKindArg::Mixed => KindChoice::Mixed,
        }
    }
}

/// Generate a synthetic task: random or swept joint angles and the nail poses they give.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Generates a synthetic task as the thesis's gen_data does (thesis App. D.3): \
POSES configurations of the hand's 26 joints, drawn uniformly inside the joint ranges of Table \
2.3 (or in [-pi, pi] with --nolimits), or a smooth sweep of every joint from its lower to its \
upper limit (--smooth); with --zero the first pose has every angle zero. The nail pose of every \
finger is computed for each configuration by forward kinematics, and the model and angles are \
stored with the poses as the task's ground truth.\n\n\
With --subject, the model is a personalised hand drawn around the nominal one: every segment \
length scaled by its own factor in [1 - SCALE, 1 + SCALE], every axis tilted by up to TILT \
degrees in a random direction and moved off its nominal position by up to OFFSET mm. Without \
tilts and offsets the nominal hand's exactly parallel flexion axes and exactly concurrent wrist \
axes cannot be identified from nail poses, so a realistic test of synthesis needs --subject.\n\n\
The result is deterministic for a given --seed (ChaCha8; the subject and the angles use \
separate streams, so changing --poses does not change the subject).\n\n\
JSON output is one file; thesis output is a folder (created if missing) with the seven files of \
App. D.2. In the thesis format the FK files hold the nail pose alone, one 4x4 matrix per line, \
and axes.txt the axes in the configuration of the first pose.\n\n\
Noise: --pose-noise MM,DEG moves every nail pose in its own frame (measured = true * D) by \
independent normal rotation (DEG) and translation (MM) components; --pose-covariance FILE draws \
D from a full 6x6 covariance instead (a JSON array of 6 rows of 6 numbers, order wx wy wz vx vy \
vz, rad and mm). Either way every pose's covariance is written into the JSON task (the thesis \
format has no place for it), so that a solver can weigh the poses by it.\n\n\
Outliers: --outliers FRACTION replaces that fraction of the poses of --outlier-fingers N fingers \
drawn by the seed (or of the --outlier-branches named) by gross errors of --outlier-kind: swap \
(a neighbouring finger's pose in the same frame), flip (the square marker's other planar-pose \
minimum, its normal mirrored about the line of sight of a camera 400 mm from the nails' \
centroid along their mean normal), random (a uniform rotation at a position uniform in the \
nails' bounding box) or mixed. Frame 1 is never replaced unless --outliers-in-first-frame. The \
injected poses are listed in a sidecar, OUTPUT with its extension replaced by .outliers.json \
(task.json -> task.outliers.json; in the thesis format outliers.json inside the folder): \
{\"schema\": \"handsynth.outliers/1\", \"camera_mm\": [x, y, z], \"outliers\": [{\"branch\", \
\"frame_index\" (0-based), \"kind\", \"source_branch\" (swaps), \"rotation_deg\", \
\"translation_mm\" (how far from the pose replaced)}]}. The truth stays the clean one, and the \
clean poses are the same as without --outliers for the same seed.",
    after_help = "EXAMPLES:\n    \
handsynth gen-data --subject -o out/task.json\n    \
handsynth gen-data --poses 40 --zero --format thesis -o out/thesis40\n    \
handsynth gen-data --smooth --poses 101 -o sweep.json\n    \
handsynth gen-data --subject --tilt-deg 3 --offset-mm 1 --scale 0.1 --seed 7 -o s7.json\n    \
handsynth gen-data --model my_hand.urdf --poses 200 -o task.json\n    \
handsynth gen-data --subject --poses 40 --pose-noise 0.3,0.3 --outliers 0.1 --outlier-kind swap -o o.json\n    \
handsynth gen-data --subject --pose-covariance cov.json --outliers 0.2 --outlier-branches index,middle -o c.json"
)]
pub struct Args {
    /// Number of poses (frames).
    #[arg(short, long, default_value_t = handsynth_kinematics::gen::DEFAULT_POSES, value_name = "N")]
    pub poses: usize,
    /// The first pose has every joint angle zero.
    #[arg(short, long)]
    pub zero: bool,
    /// Ignore the joint limits: angles in the full range [-pi, pi].
    #[arg(short, long)]
    pub nolimits: bool,
    /// A smooth sweep from the lower to the upper limits instead of random angles.
    #[arg(short, long)]
    pub smooth: bool,
    /// Random seed.
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Draw a personalised subject around the model and use it as the ground truth.
    #[arg(long)]
    pub subject: bool,
    /// With --subject: largest axis tilt, degrees.
    #[arg(long, default_value_t = 5.0, value_name = "TILT", requires = "subject")]
    pub tilt_deg: f64,
    /// With --subject: largest axis offset off its position, mm.
    #[arg(
        long,
        default_value_t = 2.0,
        value_name = "OFFSET",
        requires = "subject"
    )]
    pub offset_mm: f64,
    /// With --subject: segment lengths are scaled by factors in [1 - SCALE, 1 + SCALE].
    #[arg(
        long,
        default_value_t = 0.15,
        value_name = "SCALE",
        requires = "subject"
    )]
    pub scale: f64,
    /// Start from this model (JSON or URDF) instead of the nominal hand.
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Measurement noise on every nail pose: standard deviations of each translation
    /// component (mm) and each rotation component (degrees), applied in the nail's frame
    /// (the truth stays noise-free).
    /// Each pose's covariance (diagonal: DEG in rad, squared; MM squared) is written too.
    #[arg(long, value_delimiter = ',', value_name = "MM,DEG")]
    pub pose_noise: Vec<f64>,
    /// Measurement noise drawn from this 6x6 covariance (JSON: 6 rows of 6 numbers, order
    /// wx wy wz vx vy vz, rad and mm), applied in the nail's frame and written as every
    /// pose's covariance.
    #[arg(long, value_name = "FILE", conflicts_with = "pose_noise")]
    pub pose_covariance: Option<PathBuf>,
    /// Replace this fraction (0 to 1) of the poses of the affected fingers by outliers.
    #[arg(long, value_name = "FRACTION")]
    pub outliers: Option<f64>,
    /// With --outliers: how many fingers (1 or 2) get outliers, drawn by the seed.
    #[arg(
        long,
        default_value_t = 1,
        value_name = "N",
        value_parser = clap::value_parser!(u8).range(1..=2),
        requires = "outliers",
        conflicts_with = "outlier_branches"
    )]
    pub outlier_fingers: u8,
    /// With --outliers: the fingers that get outliers, by name, instead of drawn ones.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "B,...",
        requires = "outliers"
    )]
    pub outlier_branches: Vec<String>,
    /// With --outliers: what replaces a pose.
    #[arg(long, value_enum, default_value = "mixed", requires = "outliers")]
    pub outlier_kind: OutlierKindArg,
    /// With --outliers: frame 1 (the solver's reference) may be replaced too.
    #[arg(long, requires = "outliers")]
    pub outliers_in_first_frame: bool,
    /// Output format.
    #[arg(long, value_enum, default_value = "json")]
    pub format: Format,
    /// Output file (json) or folder (thesis).
    #[arg(short, long, value_name = "PATH")]
    pub output: PathBuf,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.poses == 0 {
        bail!("--poses must be at least 1");
    }
    if !(args.scale.is_finite() && (0.0..1.0).contains(&args.scale)) {
        bail!("--scale {} must be in [0, 1)", args.scale);
    }
    let base = match &args.model {
        Some(p) => {
            io::read_model(p).with_context(|| format!("cannot load model {}", p.display()))?
        }
        None => nominal_hand(),
    };
    let model = if args.subject {
        let o = SubjectOptions {
            scale_min: 1.0 - args.scale,
            scale_max: 1.0 + args.scale,
            tilt_deg: args.tilt_deg,
            offset_mm: args.offset_mm,
        };
        let mut s = random_subject(&base, &o, &mut rng_for(args.seed, 1))?;
        s.name = format!(
            "subject seed {} (scale ±{}, tilt ≤{}°, offset ≤{} mm) around {}",
            args.seed, args.scale, args.tilt_deg, args.offset_mm, base.name
        );
        s
    } else {
        base
    };
    let opts = GenOptions {
        poses: args.poses,
        zero: args.zero,
        nolimits: args.nolimits,
        smooth: args.smooth,
    };
    let mut task = generate_task(&model, &opts, &mut rng_for(args.seed, 0));
    match args.pose_noise[..] {
        [] => {}
        [mm, deg] => {
            add_pose_noise(&mut task, mm, deg.to_radians(), &mut rng_for(args.seed, 2))
                .with_context(|| format!("--pose-noise {mm},{deg}"))?;
            if mm > 0.0 && deg > 0.0 {
                set_pose_covariance(&mut task, &diagonal_pose_covariance(mm, deg.to_radians()))
                    .with_context(|| format!("--pose-noise {mm},{deg}"))?;
            } else {
                eprintln!(
                    "note: --pose-noise {mm},{deg} has a zero standard deviation, so no \
                     covariances are written (a covariance must be positive definite)"
                );
            }
        }
        _ => bail!(
            "--pose-noise: {} values given, expected MM,DEG",
            args.pose_noise.len()
        ),
    }
    if let Some(path) = &args.pose_covariance {
        let c = read_covariance(path)?;
        add_pose_noise_with_covariance(&mut task, &c, &mut rng_for(args.seed, 2))
            .with_context(|| format!("--pose-covariance {}", path.display()))?;
    }
    let report = match args.outliers {
        Some(fraction) => {
            let branches = if args.outlier_branches.is_empty() {
                BranchChoice::Random(usize::from(args.outlier_fingers))
            } else {
                BranchChoice::Named(args.outlier_branches.clone())
            };
            let o = OutlierOptions {
                fraction,
                branches,
                kind: args.outlier_kind.choice(),
                first_frame: args.outliers_in_first_frame,
            };
            Some(
                inject_outliers(&mut task, &o, &mut rng_for(args.seed, 3))
                    .with_context(|| format!("--outliers {fraction}"))?,
            )
        }
        None => None,
    };
    write_task(&args, &task)?;
    if let Some(r) = &report {
        let side = outliers_path(&args.output, args.format);
        std::fs::write(&side, r.to_json())
            .with_context(|| format!("cannot write {}", side.display()))?;
        eprintln!(
            "injected {} outliers, listed in {}",
            r.outliers.len(),
            side.display()
        );
    }
    eprintln!(
        "wrote {} poses of {} branches ({} joints) to {}",
        task.n_frames(),
        task.branches.len(),
        model.dof(),
        args.output.display()
    );
    Ok(())
}

/// Writes the task in the chosen format.
fn write_task(args: &Args, task: &Task) -> anyhow::Result<()> {
    match args.format {
        Format::Json => io::write_task_json(&args.output, task)?,
        Format::Thesis => {
            thesis::write_thesis_dir(&args.output, task)?;
            if !task.covariances.is_empty() {
                eprintln!("note: the thesis format has no pose covariances; they are not written");
            }
        }
    }
    Ok(())
}

/// Where the outlier report goes: beside a JSON task with its extension replaced by
/// `.outliers.json`, or `outliers.json` inside a thesis folder.
pub fn outliers_path(output: &Path, format: Format) -> PathBuf {
    match format {
        Format::Json => output.with_extension("outliers.json"),
        Format::Thesis => output.join("outliers.json"),
    }
}

/// Reads and checks a `--pose-covariance` file: one 6x6 matrix as a JSON array of 6 rows of 6
/// numbers. Errors name the file.
fn read_covariance(path: &Path) -> anyhow::Result<PoseCovariance> {
    let text = io::read_text_limited(path, 1 << 20, "a pose covariance file")
        .with_context(|| format!("cannot read the pose covariance {}", path.display()))?;
    let c: PoseCovariance = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: expected a 6x6 covariance, a JSON array of 6 rows of 6 numbers",
            path.display()
        )
    })?;
    if let Err(m) = check_covariance(&c) {
        bail!("{}: {m}", path.display());
    }
    Ok(c)
}
