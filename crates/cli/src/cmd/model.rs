//! `handsynth model`: print or export the nominal hand, or a loaded model.

use std::path::PathBuf;

use clap::ValueEnum;

/// Output formats of `handsynth model`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Format {
    /// The project's JSON model (`handsynth.model/1`).
    Json,
}

/// Print or export a kinematic tree model.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Prints the nominal anatomical hand (thesis Tables 2.2-2.6), or the model in \
MODEL, in the chosen format: to standard output, or to FILE with -o.",
    after_help = "EXAMPLES:\n    \
handsynth model                       # the nominal hand as JSON on stdout\n    \
handsynth model -o hand.json"
)]
pub struct Args {
    /// Output format.
    #[arg(long, value_enum, default_value = "json")]
    pub format: Format,
    /// Write to this file instead of standard output.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let model = handsynth_kinematics::nominal_hand();
    let text = match args.format {
        Format::Json => serde_json::to_string_pretty(&model)?,
    };
    super::write_output(args.output.as_deref(), &(text + "\n"))
}
