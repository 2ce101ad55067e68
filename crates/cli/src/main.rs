//! `autoreach`: the command-line front end. It parses, validates and
//! dispatches; the work lives in the library crates.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bench;
mod experiment_cmd;
mod files;
mod robot_cmd;
mod run_cmd;

/// A humanoid robot that learns to reach for what it sees, online.
#[derive(Debug, Parser)]
#[command(name = "autoreach", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect a body description and what the robot sees.
    Robot(robot_cmd::RobotArgs),
    /// Learn to reach: the lifelong behaviour toward random targets.
    Run(run_cmd::RunArgs),
    /// Run one experiment of the paper's section 6 (report, figures, data).
    Experiment(experiment_cmd::ExperimentArgs),
    /// Redo the paper's section 6: every experiment, report.html, figures.
    Reproduce(experiment_cmd::ReproduceArgs),
    /// Benchmarks: the learners on the built-in workloads (the reference
    /// LWPR library's test streams and a robot-like map) or on your own
    /// CSV data; a table, or JSON lines with --json.
    #[command(
        long_about = "Benchmarks: a table on stdout, or one JSON object per line with --json.\n\nExamples:\n  autoreach bench learners                      the built-in workloads, seeds 1..5\n  autoreach bench learners --json               the same as JSON lines\n  autoreach bench learners --train a.csv --test b.csv --inputs 2\n                                                your own data (see bench learners --help)"
    )]
    Bench {
        /// What to benchmark.
        #[command(subcommand)]
        target: bench::BenchTarget,
    },
}

/// Errors are printed as their chain of causes (`error: a: b`), never with
/// a backtrace: they are the user's input, not the program's bug.
fn main() -> std::process::ExitCode {
    match dispatch(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Robot(args) => robot_cmd::run(args),
        Command::Run(args) => run_cmd::run(args),
        Command::Experiment(args) => experiment_cmd::experiment(args),
        Command::Reproduce(args) => experiment_cmd::reproduce(args),
        Command::Bench { target } => bench::run(target),
    }
}
