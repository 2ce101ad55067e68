//! `autoreach experiment NAME` and `autoreach reproduce`: parse,
//! set up progress bars, dispatch to `autoreach_experiments::reproduce`.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{Context, Result};

use crate::files;
use autoreach_experiments::reproduce::{self, ExperimentName, Options, Progress};
use autoreach_experiments::setup::Setup;
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// Arguments of `autoreach experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    // the help lists the registry's experiments
    #[arg(required_unless_present = "resume", help = name_help(), long_help = name_long_help())]
    name: Option<String>,
    /// Output folder (created if missing).
    #[arg(long, default_value = "experiment-out", conflicts_with = "resume")]
    out: PathBuf,
    /// Seed of the body, the agent and the targets.
    #[arg(long, default_value_t = 1, conflicts_with = "resume")]
    seed: u64,
    #[command(flatten)]
    run: RunArgs,
}

/// The short help of `experiment NAME` (`-h`): the registry's names.
fn name_help() -> String {
    let names: Vec<&str> = ExperimentName::ALL.iter().map(|e| e.name()).collect();
    format!(
        "The experiment, one of {}; not needed with --resume (the checkpoint names it)",
        names.join(", ")
    )
}

/// The long help of `experiment NAME` (`--help`): each registered
/// experiment with what it reproduces.
fn name_long_help() -> String {
    let mut text =
        "The experiment; not needed with --resume (the checkpoint names it):".to_string();
    for e in ExperimentName::ALL {
        text.push_str(&format!("\n  {:16} {}", e.name(), e.help()));
    }
    text
}

/// Options shared by `experiment` and `reproduce`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Body file (TOML) of the simulated robot; default: the embedded
    /// `james` body.
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    robot: Option<PathBuf>,
    /// Configuration file (TOML): the agent's tables and, optionally, a
    /// `[[perturbations]]` schedule that replaces each experiment's own.
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    config: Option<PathBuf>,
    /// The shrunken protocols (CI): every trial number scaled by 1/4.
    #[arg(long, conflicts_with = "resume")]
    quick: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Checkpoint every experiment after every N units (trials, test
    /// iterations) into OUT/checkpoints/ (0: never, the default); removed
    /// once the outputs are written. With --resume: the new period, kept
    /// by later resumes (default: the checkpointed run's).
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u64>,
    /// Continue the checkpointed run in DIR, outputs to DIR: the outputs
    /// are the same as an uninterrupted run's. Its options come from the
    /// checkpoint, so the flags that would set them (--out, --seed,
    /// --seeds, --quick, --robot, --config) are refused; --checkpoint-every
    /// and --quiet apply.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
}

/// Arguments of `autoreach reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "reproduce-out", conflicts_with = "resume")]
    out: PathBuf,
    /// Number of seeds (1..=K), run in parallel; figures show mean and
    /// s.d. bands over them.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000),
          conflicts_with = "resume")]
    seeds: u64,
    #[command(flatten)]
    run: RunArgs,
}

/// Runs `autoreach experiment`.
pub fn experiment(args: ExperimentArgs) -> Result<()> {
    let name = args
        .name
        .as_deref()
        .map(ExperimentName::parse)
        .transpose()?;
    if let Some(dir) = &args.run.resume {
        let opts = resumed_options(dir, args.run.checkpoint_every)?;
        if let Some(n) = name {
            if opts.experiments != [n] {
                anyhow::bail!(
                    "{} holds a checkpoint of {}, not of experiment {}",
                    dir.display(),
                    opts.experiments
                        .iter()
                        .map(|e| e.name())
                        .collect::<Vec<_>>()
                        .join(", "),
                    n.name()
                );
            }
        }
        return go(opts, args.run.quiet, true);
    }
    let Some(name) = name else {
        anyhow::bail!("an experiment name or --resume DIR is needed");
    };
    go(
        Options {
            out: args.out,
            experiments: vec![name],
            seeds: vec![args.seed],
            quick: args.run.quick,
            checkpoint_every: args.run.checkpoint_every.unwrap_or(0),
            setup: setup(&args.run)?,
        },
        args.run.quiet,
        false,
    )
}

/// The options of the run checkpointed in `dir`, with a new checkpoint
/// period if one was given.
fn resumed_options(dir: &std::path::Path, every: Option<u64>) -> Result<Options> {
    let mut opts = reproduce::checkpointed_options(dir)?;
    if let Some(n) = every {
        opts.checkpoint_every = n;
    }
    Ok(opts)
}

/// The body, agent and schedule of `--robot` and `--config`.
fn setup(args: &RunArgs) -> Result<Setup> {
    let mut s = Setup {
        body: files::body(args.robot.as_deref())?,
        ..Setup::default()
    };
    if let Some(c) = files::config(args.config.as_deref())? {
        s.agent = c.agent;
        s.schedule_toml = c.schedule_toml;
    }
    Ok(s)
}

/// Runs `autoreach reproduce`.
pub fn reproduce(args: ReproduceArgs) -> Result<()> {
    if let Some(dir) = &args.run.resume {
        let opts = resumed_options(dir, args.run.checkpoint_every)?;
        return go(opts, args.run.quiet, true);
    }
    go(
        Options {
            out: args.out,
            experiments: ExperimentName::reproduced(),
            seeds: (1..=args.seeds).collect(),
            quick: args.run.quick,
            checkpoint_every: args.run.checkpoint_every.unwrap_or(0),
            setup: setup(&args.run)?,
        },
        args.run.quiet,
        false,
    )
}

fn go(opts: Options, quiet: bool, resume: bool) -> Result<()> {
    let multi = MultiProgress::new();
    if quiet {
        multi.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let style = ProgressStyle::with_template(
        "{prefix:>18} {bar:40} {pos}/{len} trials [{elapsed_precise}]",
    )
    .context("progress template")?;
    let mut bars = HashMap::new();
    for &e in &opts.experiments {
        for &s in &opts.seeds {
            let b = multi.add(ProgressBar::new(e.total_units(opts.quick)));
            b.set_style(style.clone());
            b.set_prefix(format!("{} seed {s}", e.name()));
            bars.insert((e.name(), s), b);
        }
    }
    let bars = Mutex::new(bars);
    // without a terminal the bars are invisible: a line per finished job
    // tells a log that the run is alive
    let lines = !quiet && !std::io::stderr().is_terminal();
    let on_progress = |p: Progress| {
        if let Ok(b) = bars.lock() {
            if let Some(bar) = b.get(&(p.experiment.name(), p.seed)) {
                bar.set_position(p.done);
                if p.done == p.total && !bar.is_finished() {
                    bar.finish();
                    if lines {
                        eprintln!("finished {} seed {}", p.experiment.name(), p.seed);
                    }
                }
            }
        }
    };
    let outcome = if resume {
        reproduce::resume_with(&opts.out, Some(opts.checkpoint_every), &on_progress)
    } else {
        reproduce::reproduce(&opts, &on_progress)
    }
    .with_context(|| format!("experiments into {}", opts.out.display()))?;
    for (k, v) in &outcome.metrics {
        println!("{k} = {}", reproduce::fmt_value(*v));
    }
    for k in &outcome.not_measured {
        println!("{k}: not yet measured");
    }
    println!(
        "wrote {} (report.html, metrics.json, figures/, data/) in {:.1} s",
        opts.out.display(),
        outcome.wall_s
    );
    Ok(())
}
