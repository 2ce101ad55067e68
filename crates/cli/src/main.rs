//! `autoreach`: the command-line front end. It parses, validates and
//! dispatches; the work lives in the library crates.

use anyhow::Result;
use clap::Parser;

/// A humanoid robot that learns to reach for what it sees, online.
#[derive(Debug, Parser)]
#[command(name = "autoreach", version, about)]
struct Cli {}

fn main() -> Result<()> {
    let _cli = Cli::parse();
    Ok(())
}
