//! `handsynth`: personalised kinematic hand models from camera images.
//!
//! Each subcommand lives in its own module under `cmd/`; this file only declares the
//! [`Command`] enum and dispatches. Exit status: 0 finished, 1 an error (reported with its
//! full cause chain), 2 a bad command line (clap), 130 ([`cmd::EXIT_INTERRUPTED`]) a run
//! stopped by Ctrl-C, SIGTERM or SIGHUP after writing its best result so far.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// The command line.
#[derive(Parser, Debug)]
#[command(
    name = "handsynth",
    version,
    about = "Personalised kinematic hand models from camera images",
    long_about = "handsynth builds a personalised kinematic model of a human hand: an anatomical \
hand model (a tree of 26 revolute joints: 3 wrist joints shared by five finger chains of \
4, 4, 5, 5 and 5 joints), tracking of square markers glued on the fingernails, and \
dimensional kinematic synthesis that fits the joint axes to the measured nail poses.\n\n\
Units everywhere are millimetres and radians. Joint order everywhere: the common wrist \
joints (FE, AA, PS), then index, middle, third, fourth and thumb, each proximal to distal.",
    after_help = "EXAMPLES:\n    \
handsynth model --format urdf -o hand.urdf\n    \
handsynth gen-data --subject -o out/task.json\n    \
handsynth inspect out/task.json\n\n\
Run `handsynth <COMMAND> --help` for the manual of each command."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands. Add one variant and one dispatch line per command.
// Parsed once per process: the size of the largest variant's options does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
enum Command {
    Model(cmd::model::Args),
    GenData(cmd::gen_data::Args),
    Inspect(cmd::inspect::Args),
    Detect(cmd::detect::Args),
    Track(cmd::track::Args),
    Render(cmd::render::Args),
    RenderSequence(cmd::render_sequence::Args),
    SimulatePose(cmd::simulate_pose::Args),
    View(cmd::view::Args),
    Solve(cmd::solve::Args),
    Dims(cmd::dims::Args),
    Demo(cmd::demo::Args),
    Markers(cmd::markers::Args),
    Mocap(cmd::mocap::Args),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Model(a) => cmd::model::run(a),
        Command::GenData(a) => cmd::gen_data::run(a),
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Detect(a) => cmd::detect::run(a),
        Command::Track(a) => cmd::track::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::RenderSequence(a) => cmd::render_sequence::run(a),
        Command::SimulatePose(a) => cmd::simulate_pose::run(a),
        Command::View(a) => cmd::view::run(a),
        Command::Solve(a) => cmd::solve::run(a),
        Command::Dims(a) => cmd::dims::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Markers(a) => cmd::markers::run(a),
        Command::Mocap(a) => cmd::mocap::run(a),
    }
}

fn main() -> ExitCode {
    // `solve -S ga` has the GA's own options (thesis App. D.1.2): it is parsed separately
    // (cmd/solve_ga/). A short name means the same under both solvers; the thesis's GA
    // short names that the LM uses otherwise are long-only there.
    let argv: Vec<String> = std::env::args().collect();
    let result =
        if argv.get(1).map(String::as_str) == Some("solve") && cmd::solve_ga::selects_ga(&argv) {
            cmd::solve_ga::run_from(&argv[1..])
        } else {
            run(Cli::parse())
        };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.chain().any(|c| c.is::<cmd::Interrupted>()) => {
            eprintln!("{e}");
            ExitCode::from(cmd::EXIT_INTERRUPTED)
        }
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
