//! `handsynth model`: print or export the nominal hand, or a loaded model.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::ValueEnum;
use handsynth_kinematics::io::{self, mjcf, urdf};
use handsynth_kinematics::{branch_dh, nominal_hand, TreeModel};

/// Output formats of `handsynth model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// The project's JSON model (`handsynth.model/1`): topology, joint names, axes, limits,
    /// tools and, for information, each finger chain's D-H parameters.
    Json,
    /// URDF (metres, radians), for ROS, pybullet, MuJoCo, Drake: links with visual and
    /// collision geometry and inertias, ROS-safe names.
    Urdf,
    /// MJCF for MuJoCo (metres, radians): bodies with hinge joints on the model's axes,
    /// limits, capsule/box geometry with inertias, and a site at each nail frame.
    Mjcf,
    /// A D-H table per branch chain (textbook D-H, thesis eq. 2.1), for reading.
    Dh,
}

/// Print or export a kinematic tree model.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Prints a kinematic tree model in the chosen format, to standard output or to \
FILE.\n\n\
MODEL is a model file (`handsynth.model/1` JSON, or URDF when its name ends in .urdf) or a task \
file whose ground truth is printed. Without MODEL, the nominal anatomical hand is used: wrist FE, \
AA, PS shared by index (4 joints), middle (4), third (5), fourth (5) and thumb (5), 26 joints, \
read from thesis Tables 2.2-2.6 as documented in docs/THESIS-MAP.md.\n\n\
JSON is the project's own format and reads back exactly. URDF is written in metres (the model \
is in mm) with a fixed `<finger>_nail` link per branch at the nail pose; names are ROS safe \
(`index_MCP_FE`). URDF and MJCF carry simple geometry (capsules along the bones, a box for the \
palm, an 8 mm marker square on each nail) and the inertias of that geometry at 1100 kg/m^3 \
(docs/MODELS-OUT.md); MJCF (MuJoCo) has a hinge per joint on its fitted axis, the joint limits, \
and a site `<finger>_nail` at each nail frame. The D-H table gives, \
per branch chain (wrist joints, then the finger's), theta, d, alpha, a of \
T_i = Z(theta_i + q_i, d_i) X(alpha_i, a_i), with the base G and tool H; the D-H parameters \
are extracted from the axes by the common-normal construction and are for information only.",
    after_help = "EXAMPLES:\n    \
handsynth model                           # the nominal hand, JSON, on stdout\n    \
handsynth model --format urdf -o hand.urdf\n    \
handsynth model --format mjcf -o hand.mjcf.xml   # for MuJoCo\n    \
handsynth model --format dh               # D-H table of every finger chain\n    \
handsynth model hand.urdf --format json   # a URDF model as JSON\n    \
handsynth model out/task.json --format dh # a synthetic task's true subject"
)]
pub struct Args {
    /// Model to print: a `handsynth.model/1` JSON file, a URDF file (`.urdf`), or a task JSON
    /// with a truth. Default: the nominal hand.
    #[arg(value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value = "json")]
    pub format: Format,
    /// Write to this file instead of standard output.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let model = match &args.model {
        Some(p) => {
            io::read_model(p).with_context(|| format!("cannot load model {}", p.display()))?
        }
        None => nominal_hand(),
    };
    let text = match args.format {
        Format::Json => io::model_to_json(&model),
        Format::Urdf => urdf::model_to_urdf(&model)? + "\n",
        Format::Mjcf => mjcf::model_to_mjcf(&model)?,
        Format::Dh => dh_table(&model),
    };
    super::write_output(args.output.as_deref(), &text)
}

fn pose_text(q: &handsynth_dualquat::DualQuat) -> String {
    let t = q.translation();
    let (r, p, y) = q.rotation().euler_angles();
    format!(
        "xyz = ({:.4}, {:.4}, {:.4}) mm, rpy = ({:.6}, {:.6}, {:.6}) rad",
        t.x, t.y, t.z, r, p, y
    )
}

/// The D-H table of every branch chain.
pub fn dh_table(model: &TreeModel) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {}: D-H parameters, T_i = Z(theta_i + q_i, d_i) X(alpha_i, a_i)",
        model.name
    );
    let _ = writeln!(s, "# lengths mm, angles rad; D(q) = G T_1 ... T_n H");
    for k in 0..model.n_branches() {
        let c = branch_dh(model, k);
        let b = &model.branches[k];
        let names = model
            .common
            .iter()
            .map(|j| format!("common/{}", j.name))
            .chain(b.joints.iter().map(|j| format!("{}/{}", b.name, j.name)));
        let _ = writeln!(s, "\n[{}]", b.name);
        let _ = writeln!(s, "G: {}", pose_text(&c.base));
        let _ = writeln!(
            s,
            "{:<20} {:>12} {:>12} {:>12} {:>12}",
            "joint", "theta", "d", "alpha", "a"
        );
        for (n, l) in names.zip(&c.links) {
            let _ = writeln!(
                s,
                "{:<20} {:>12.6} {:>12.4} {:>12.6} {:>12.4}",
                n, l.theta, l.d, l.alpha, l.a
            );
        }
        let _ = writeln!(s, "H: {}", pose_text(&c.tool));
    }
    s
}
