//! `handsynth dims`: system dimensions of the design equations (thesis §5.2, Table 5.2).

use std::fmt::Write as _;

use anyhow::bail;
use handsynth_synth::dims::tree_dims;

/// Print the dimensions of the synthesis problem for finger combinations (Table 5.2).
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Prints, for each combination of fingers, the number of branches b, unknown axes \
r, independent unknowns n_x0 and equations n_f0 at the minimal number of frames, all unknowns \
n_x and equations n_f, the minimal number of frames m (thesis eq. 5.3, needs 6b > r) and \
log10 of the Bézout bound D (eq. 5.5). Without options: the rows of the thesis's Table 5.2.",
    after_help = "EXAMPLES:\n    handsynth dims\n    handsynth dims -c 3 -f 4,4,5\n    handsynth dims -f 5 --common-solved -m 30"
)]
pub struct Args {
    /// Common joints.
    #[arg(short = 'c', long = "common", default_value_t = 3)]
    pub common: usize,
    /// Own joints per finger, comma separated (e.g. 4,4,5,5,5); default: Table 5.2's rows.
    #[arg(short = 'f', long = "finger", value_delimiter = ',')]
    pub finger: Vec<usize>,
    /// The common chain is already solved (not unknown).
    #[arg(long)]
    pub common_solved: bool,
    /// Number of frames (default: the minimal one).
    #[arg(short = 'm', long)]
    pub frames: Option<usize>,
}

/// Runs the command.
pub fn run(a: Args) -> anyhow::Result<()> {
    let rows: Vec<(Vec<usize>, bool)> = if a.finger.is_empty() {
        vec![
            (vec![4, 4, 5, 5, 5], false),
            (vec![5, 5, 5, 4], false),
            (vec![5, 5, 4, 4], false),
            (vec![5, 5, 4], false),
            (vec![5, 4, 4], false),
            (vec![4, 4], false),
            (vec![5], true),
            (vec![4], true),
        ]
    } else {
        if a.finger.contains(&0) {
            bail!("-f/--finger: every finger needs at least one joint");
        }
        vec![(a.finger.clone(), a.common_solved)]
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<16} {:>2} {:>3} {:>6} {:>6} {:>6} {:>6} {:>5} {:>9}",
        "fingers", "b", "r", "n_x0", "n_f0", "n_x", "n_f", "m", "log10 D"
    );
    for (v, solved) in rows {
        let d = tree_dims(a.common, solved, &v, a.frames);
        let name = format!(
            "({}){}",
            v.iter()
                .map(|n| format!("{n}R"))
                .collect::<Vec<_>>()
                .join(","),
            if solved { "*" } else { "" }
        );
        let m = d.min_frames.map_or("none".to_string(), |m| m.to_string());
        let _ = writeln!(
            s,
            "{name:<16} {:>2} {:>3} {:>6} {:>6} {:>6} {:>6} {:>5} {:>9.1}",
            d.branches, d.dof, d.nx0, d.nf0, d.nx, d.nf, m, d.log10_bezout
        );
    }
    let _ = writeln!(
        s,
        "* common chain already solved. n_x0/n_f0/n_x/n_f/D at m = {}.",
        a.frames.map_or("the minimal m".into(), |m| m.to_string())
    );
    super::write_output(None, &s)
}
