//! A run's configuration file: the agent's configuration (every table of
//! [`AgentConfig`]) plus an optional `[[perturbations]]` schedule (see
//! [`crate::schedule`]), in one TOML document.

use autoreach_behavior::{AgentConfig, BehaviorError};
use autoreach_robot::body_file::toml_error;

use crate::schedule::{self, ScheduleError, ScheduledPerturbation};

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML at all.
    #[error("config file: {0}")]
    Parse(String),
    /// The agent's part is invalid.
    #[error(transparent)]
    Agent(#[from] BehaviorError),
    /// The schedule is invalid.
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
}

/// The parsed configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// The agent.
    pub agent: AgentConfig,
    /// The `perturbations` array as TOML text (empty: none). Kept as text
    /// because recalibrations without a seed draw theirs from each run's
    /// seed: [`RunConfig::schedule`] resolves it per run.
    pub schedule_toml: String,
}

impl RunConfig {
    /// Reads and validates a configuration (the schedule is checked once
    /// here, so [`RunConfig::schedule`] cannot fail later).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Parse(toml_error(&e, text)))?;
        let schedule_toml = match table.remove("perturbations") {
            None => String::new(),
            Some(v) => {
                // checked before it is written back as text, where a float
                // such as 5e-324 becomes 300-odd digits: a malformed array
                // of thousands of them is refused without that blow-up
                schedule::from_value(v.clone(), 0)?;
                let mut t = toml::Table::new();
                t.insert("perturbations".into(), v);
                toml::to_string(&t).map_err(|e| ConfigError::Parse(e.to_string()))?
            }
        };
        schedule::from_toml(&schedule_toml, 0)?;
        // Straight from the parsed tables: written back as text, a float
        // such as 1e308 becomes 300-odd digits, and parsing that again
        // took some 400 bytes of heap per byte of the file.
        let agent = AgentConfig::from_table(table)?;
        Ok(Self {
            agent,
            schedule_toml,
        })
    }

    /// The schedule of a run seeded `run_seed`.
    pub fn schedule(&self, run_seed: u64) -> Vec<ScheduledPerturbation> {
        // validated in from_toml: an error here cannot happen
        schedule::from_toml(&self.schedule_toml, run_seed).unwrap_or_default()
    }
}
