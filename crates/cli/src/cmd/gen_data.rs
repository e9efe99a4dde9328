//! `handsynth gen-data`: synthetic tasks, as the thesis's `gen_data` (App. D.3).

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::ValueEnum;
use handsynth_kinematics::io::{self, thesis};
use handsynth_kinematics::{
    add_pose_noise, generate_task, nominal_hand, random_subject, rng_for, GenOptions,
    SubjectOptions,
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
and axes.txt the axes in the configuration of the first pose.",
    after_help = "EXAMPLES:\n    \
handsynth gen-data --subject -o out/task.json\n    \
handsynth gen-data --poses 40 --zero --format thesis -o out/thesis40\n    \
handsynth gen-data --smooth --poses 101 -o sweep.json\n    \
handsynth gen-data --subject --tilt-deg 3 --offset-mm 1 --scale 0.1 --seed 7 -o s7.json\n    \
handsynth gen-data --model my_hand.urdf --poses 200 -o task.json"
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
    #[arg(long, value_delimiter = ',', value_name = "MM,DEG")]
    pub pose_noise: Vec<f64>,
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
        [mm, deg] => add_pose_noise(&mut task, mm, deg.to_radians(), &mut rng_for(args.seed, 2))
            .with_context(|| format!("--pose-noise {mm},{deg}"))?,
        _ => bail!(
            "--pose-noise: {} values given, expected MM,DEG",
            args.pose_noise.len()
        ),
    }
    match args.format {
        Format::Json => io::write_task_json(&args.output, &task)?,
        Format::Thesis => {
            thesis::write_thesis_dir(&args.output, &task)?;
        }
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
