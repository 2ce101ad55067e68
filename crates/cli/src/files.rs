//! Reading the files that `--robot` and `--config` name, with errors that
//! name the file (shared by `run`, `experiment` and `reproduce`).

use std::path::Path;

use anyhow::{Context, Result};
use autoreach_robot::BodyDescription;
use autoreach_runtime::RunConfig;

/// The body file at `path`, or the embedded `james` without one.
pub fn body(path: Option<&Path>) -> Result<BodyDescription> {
    let Some(p) = path else {
        return Ok(BodyDescription::james());
    };
    let text =
        std::fs::read_to_string(p).with_context(|| format!("reading body file {}", p.display()))?;
    BodyDescription::from_toml(&text).with_context(|| format!("invalid body file {}", p.display()))
}

/// The configuration file at `path` (agent tables and schedule), or the
/// defaults without one.
pub fn config(path: Option<&Path>) -> Result<Option<RunConfig>> {
    let Some(p) = path else {
        return Ok(None);
    };
    let text =
        std::fs::read_to_string(p).with_context(|| format!("reading config {}", p.display()))?;
    RunConfig::from_toml(&text)
        .map(Some)
        .with_context(|| format!("invalid config {}", p.display()))
}
