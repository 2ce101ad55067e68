//! `autoreach run`: the lifelong reaching behaviour on the simulated body
//! toward random targets (paper section 6), with a progress bar, writing
//! `DIR/trials.csv` and `DIR/summary.json`.

use anyhow::{Context, Result};
use autoreach_behavior::{Agent, AgentConfig};
use autoreach_experiments::run::{self, RunSettings, Targets};
use autoreach_learn::LearnerKind;
use autoreach_robot::{Body, BodyDescription, SimHumanoid, JAMES_TOML};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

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
    /// Agent configuration (TOML); default: the paper's values.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Learner for every map (overrides the config's choice).
    #[arg(long)]
    learner: Option<LearnerKind>,
    /// Number of reaching trials.
    #[arg(long, default_value_t = 300)]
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
}

/// Run `autoreach run`.
pub fn run(args: RunArgs) -> Result<()> {
    let text = match &args.robot {
        None => JAMES_TOML.to_string(),
        Some(p) => std::fs::read_to_string(p)
            .with_context(|| format!("reading body file {}", p.display()))?,
    };
    let body = BodyDescription::from_toml(&text).context("invalid body file")?;
    let mut config = match &args.config {
        None => AgentConfig::default(),
        Some(p) => {
            let t = std::fs::read_to_string(p)
                .with_context(|| format!("reading agent config {}", p.display()))?;
            AgentConfig::from_toml(&t)
                .with_context(|| format!("invalid agent config {}", p.display()))?
        }
    };
    if let Some(k) = args.learner {
        config = config.with_learner(k);
    }
    let mut sim = SimHumanoid::new(body, args.seed);
    let mut agent = Agent::new(config, &sim.info(), args.seed).context("building the agent")?;
    let settings = RunSettings {
        trials: args.trials,
        // a stream of its own, apart from the body's and the agent's
        seed: args.seed ^ 0x7461_7267_6574,
        targets: match args.targets {
            TargetArg::Reaching => Targets::Reaching,
            TargetArg::ReachableSpace => Targets::ReachableSpace,
        },
        ..RunSettings::default()
    };
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(args.trials)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {msg} [{elapsed_precise}]")
            .context("progress template")?,
    );
    let (rows, mut summary) = run::run(&mut sim, &mut agent, &settings, |_, rows| {
        let ok = rows.iter().filter(|r| r.success).count();
        bar.set_message(format!("success {:.3}", ok as f64 / rows.len() as f64));
        bar.inc(1);
    })?;
    bar.finish();
    summary.seed = args.seed;
    run::write_outputs(&args.out, &rows, &summary)?;
    println!(
        "{} trials, success {:.3}, by block {:?}; ballistic error px by block {:?}; wall {:.1} s, tick p50 {:.1} us p99 {:.1} us; wrote {}",
        summary.trials,
        summary.success_rate,
        summary.success_rate_by_block,
        summary
            .ballistic_error_px_by_block
            .iter()
            .map(|v| v.map(|x| (x * 10.0).round() / 10.0))
            .collect::<Vec<_>>(),
        summary.wall_s,
        summary.tick_us_p50,
        summary.tick_us_p99,
        args.out.display()
    );
    Ok(())
}
