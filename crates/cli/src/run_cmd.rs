//! `autoreach run`: the lifelong reaching behaviour on the simulated body
//! toward random targets (paper section 6), with a progress bar, writing
//! `DIR/trials.csv` and `DIR/summary.json`.
//!
//! With `--checkpoint-every N` the whole run is written atomically to
//! `DIR/checkpoint.bin` after every N trials; `--resume DIR` continues it
//! from there (arguments come from the checkpoint) to the same final files
//! as an uninterrupted run, wall-clock fields of the summary excepted.

use anyhow::{Context, Result};

use crate::files;
use autoreach_behavior::{Agent, AgentConfig};
use autoreach_learn::LearnerKind;
use autoreach_robot::{Body, SimHumanoid};
use autoreach_runtime::checkpoint::Checkpointer;
use autoreach_runtime::lifelong::{RunCheckpoint, RunProgress, RunSettings, Targets};
use autoreach_runtime::session::{self, Ending};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Target distribution on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum TargetArg {
    /// The paper's reaching box, reachable targets only.
    Reaching,
    /// The reachable-space box, reachable or not.
    ReachableSpace,
}

/// Arguments of `autoreach run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Body file (TOML); default: the embedded `james` body.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Configuration file (TOML): the agent's tables (default: the paper's
    /// values) and, optionally, a `[[perturbations]]` schedule.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Learner for every map, overriding the config's choice: rfwr (the
    /// paper's), lwpr or issgpr.
    #[arg(long, value_name = "rfwr|lwpr|issgpr")]
    learner: Option<LearnerKind>,
    /// Number of reaching trials (at least 1).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..))]
    trials: u64,
    /// Seed of the body, the agent and the targets.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where targets are drawn.
    #[arg(long, value_enum, default_value = "reaching")]
    targets: TargetArg,
    /// Output folder (created if missing).
    #[arg(long, default_value = "run-out")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Write a checkpoint to OUT/checkpoint.bin after every N trials (0:
    /// never, the default); one that falls due while the previous one is
    /// still being written is skipped, so the run never waits for the disk.
    /// With --resume: the new period, kept by later resumes (default: the
    /// checkpointed run's).
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u64>,
    /// Continue the run checkpointed in DIR, outputs to DIR. Its arguments
    /// come from the checkpoint, so the flags that would set them (--robot,
    /// --config, --learner, --trials, --seed, --targets, --out) are
    /// refused; --checkpoint-every and --quiet apply.
    #[arg(
        long,
        value_name = "DIR",
        conflicts_with_all = ["robot", "config", "learner", "trials", "seed", "targets", "out"]
    )]
    resume: Option<PathBuf>,
}

/// What the CLI keeps with a checkpointed run (`RunProgress::meta`, JSON).
#[derive(Debug, Serialize, Deserialize)]
struct Meta {
    /// `--seed`.
    seed: u64,
    /// `--checkpoint-every`.
    checkpoint_every: u64,
}

/// A fresh run from the arguments: body, agent and loop state.
fn fresh(args: &RunArgs) -> Result<(SimHumanoid, Agent, RunProgress)> {
    let body = files::body(args.robot.as_deref())?;
    let (mut config, perturbations) = match files::config(args.config.as_deref())? {
        None => (AgentConfig::default(), Vec::new()),
        Some(c) => {
            let s = c.schedule(args.seed);
            (c.agent, s)
        }
    };
    if let Some(k) = args.learner {
        config = config.with_learner(k);
    }
    let sim = SimHumanoid::new(body, args.seed);
    let agent = Agent::new(config, &sim.info(), args.seed).context("building the agent")?;
    let settings = RunSettings {
        trials: args.trials,
        seed: args.seed,
        targets: match args.targets {
            TargetArg::Reaching => Targets::Reaching,
            TargetArg::ReachableSpace => Targets::ReachableSpace,
        },
        perturbations,
        ..RunSettings::default()
    };
    let mut progress = RunProgress::streaming(settings, sim.time());
    progress.meta = serde_json::to_string(&Meta {
        seed: args.seed,
        checkpoint_every: args.checkpoint_every.unwrap_or(0),
    })?;
    Ok((sim, agent, progress))
}

/// Run `autoreach run`.
pub fn run(args: RunArgs) -> Result<()> {
    let resume = args.resume.is_some();
    let (out, mut sim, mut agent, mut progress, meta) = match &args.resume {
        None => {
            let (sim, agent, progress) = fresh(&args)?;
            let meta: Meta = serde_json::from_str(&progress.meta)?;
            (args.out.clone(), sim, agent, progress, meta)
        }
        Some(dir) => {
            let c = RunCheckpoint::load(&Checkpointer::in_dir(dir, 0))?;
            let meta: Meta = serde_json::from_str(&c.progress.meta).with_context(|| {
                format!(
                    "checkpoint {} was not written by `autoreach run`",
                    Checkpointer::in_dir(dir, 0).path().display()
                )
            })?;
            // the body's own state comes back from the checkpoint
            let mut sim = SimHumanoid::james(0);
            let (agent, progress) = c.restore(&mut sim)?;
            (dir.clone(), sim, agent, progress, meta)
        }
    };
    let every = args.checkpoint_every.unwrap_or(meta.checkpoint_every);
    // a new period is kept by the checkpoints this run writes
    progress.meta = serde_json::to_string(&Meta {
        checkpoint_every: every,
        ..meta
    })?;
    let trials = progress.settings.trials;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(trials)
    };
    bar.set_position(progress.trials_done());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {msg} [{elapsed_precise}]")
            .context("progress template")?,
    );
    // Ctrl-C ends the run after the current trial with a checkpoint
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let ending = session::run_in_dir(
        &mut sim,
        &mut agent,
        &mut progress,
        &out,
        resume,
        every,
        Some(&stop),
        |_, totals, _, _| {
            bar.set_message(format!("success {:.3}", totals.success_rate()));
            bar.inc(1);
        },
    )?;
    bar.finish();
    let summary = match ending {
        Ending::Finished(s) => s,
        Ending::Stopped { trials } => anyhow::bail!(
            "interrupted after {trials} of {} trials, checkpoint written: continue with `autoreach run --resume {}`",
            progress.settings.trials,
            out.display()
        ),
    };
    let blocks = |v: &[Option<f64>]| {
        elided(
            v.iter()
                .map(|x| x.map_or("-".to_string(), |x| format!("{x:.1}")))
                .collect(),
        )
    };
    let line = format!(
        "{} trials, success {:.3}; success by block of {}: {}; ballistic error px by block: {}; wall {:.1} s, tick p50 {:.1} us p99 {:.1} us (agent {:.1}, body {:.1}); wrote {}",
        summary.trials,
        summary.success_rate,
        summary.block,
        elided(
            summary
                .success_rate_by_block
                .iter()
                .map(|x| format!("{x:.2}"))
                .collect()
        ),
        blocks(&summary.ballistic_error_px_by_block),
        summary.wall_s,
        summary.tick_us_p50,
        summary.tick_us_p99,
        summary.agent_us_p99,
        summary.body_us_p99,
        out.display()
    );
    // a closed stdout (`| head -0`) is not an error of the run
    let _ = writeln!(std::io::stdout(), "{line}");
    if summary.success_rate == 0.0 {
        anyhow::bail!(
            "no trial of {} reached its target: check the body file with `autoreach robot check` (reachable box, gaze and encoder signs) and the config",
            summary.trials
        );
    }
    Ok(())
}

/// The blocks of a long run, first and last ones only: a million trials are
/// 20 000 blocks, and the line is a summary (every block is in
/// summary.json).
fn elided(items: Vec<String>) -> String {
    const HEAD: usize = 4;
    const TAIL: usize = 8;
    if items.len() <= HEAD + TAIL + 1 {
        return items.join(" ");
    }
    format!(
        "{} ... ({} more in summary.json) ... {}",
        items[..HEAD].join(" "),
        items.len() - HEAD - TAIL,
        items[items.len() - TAIL..].join(" ")
    )
}
