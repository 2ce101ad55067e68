//! Reading the files that `--robot` and `--config` name, with errors that
//! name the file (shared by `run`, `experiment` and `reproduce`). A file
//! that is not text is refused before parsing, with the offset of its first
//! binary byte, never quoted.

use std::path::Path;

use anyhow::{bail, Context, Result};

/// The text of the TOML file `p` (`what` names it in errors).
pub fn read_text(p: &Path, what: &str) -> Result<String> {
    let bytes = std::fs::read(p).with_context(|| format!("reading {what} {}", p.display()))?;
    // TOML allows tab, LF and CR among the control characters
    let binary = |b: u8| (b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r')) || b == 0x7f;
    if let Some(i) = bytes.iter().position(|&b| binary(b)) {
        bail!(
            "{what} {} is not a text file (byte 0x{:02x} at offset {i}); a TOML file is expected",
            p.display(),
            bytes[i]
        );
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{what} {} is not UTF-8 text (invalid byte at offset {}); a TOML file is expected",
            p.display(),
            e.utf8_error().valid_up_to()
        )
    })
}
use autoreach_robot::BodyDescription;
use autoreach_runtime::RunConfig;

/// The body file at `path`, or the embedded `james` without one.
pub fn body(path: Option<&Path>) -> Result<BodyDescription> {
    let Some(p) = path else {
        return Ok(BodyDescription::james());
    };
    let text = read_text(p, "body file")?;
    BodyDescription::from_toml(&text).with_context(|| format!("invalid body file {}", p.display()))
}

/// The configuration file at `path` (agent tables and schedule), or the
/// defaults without one.
pub fn config(path: Option<&Path>) -> Result<Option<RunConfig>> {
    let Some(p) = path else {
        return Ok(None);
    };
    let text = read_text(p, "config")?;
    RunConfig::from_toml(&text)
        .map(Some)
        .with_context(|| format!("invalid config {}", p.display()))
}
