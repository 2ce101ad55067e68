//! [`Setup`]: the world an experiment runs in — the simulated body, the
//! agent's configuration and, optionally, a perturbation schedule of the
//! user's in place of the experiment's own (`experiment NAME --robot FILE
//! --config FILE`).

use autoreach_behavior::analytic::NominalModel;
use autoreach_behavior::{Agent, AgentConfig};
use autoreach_learn::LearnerKind;
use autoreach_robot::{Body, BodyDescription, SimHumanoid};
use autoreach_runtime::{schedule, RunError, ScheduledPerturbation};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// Body, agent and schedule of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    /// The simulated body. Default: the embedded `james`.
    pub body: BodyDescription,
    /// The agent's configuration. Default: the paper's values.
    pub agent: AgentConfig,
    /// A `[[perturbations]]` schedule as TOML text that replaces the
    /// experiment's own (empty: the experiment's own, e.g. the paper's
    /// marker shift and recalibrations in `reaching`). Text, because
    /// recalibrations without a seed draw theirs from each run's seed.
    pub schedule_toml: String,
}

impl Default for Setup {
    fn default() -> Self {
        Self {
            body: BodyDescription::james(),
            agent: AgentConfig::default(),
            schedule_toml: String::new(),
        }
    }
}

impl Setup {
    /// What the agent's configuration changes from the default, leaf by
    /// leaf: dotted keys (`maps.reachable.init_d`) and their values, as
    /// `metrics.json` and the report state them. Empty for the default.
    pub fn agent_changes(&self) -> BTreeMap<String, Value> {
        let mut out = BTreeMap::new();
        if let (Ok(ours), Ok(default)) = (
            serde_json::to_value(&self.agent),
            serde_json::to_value(AgentConfig::default()),
        ) {
            diff("", &ours, &default, &mut out);
        }
        out
    }

    /// The user's schedule for a run seeded `seed`, if one was given.
    pub fn schedule(&self, seed: u64) -> Result<Option<Vec<ScheduledPerturbation>>, RunError> {
        if self.schedule_toml.trim().is_empty() {
            return Ok(None);
        }
        schedule::from_toml(&self.schedule_toml, seed)
            .map(Some)
            .map_err(|e| RunError::Schedule(e.to_string()))
    }

    /// A fresh simulated body and agent for `seed`: learned maps (all of
    /// `learner` if given), or the analytic baseline built from the body's
    /// nominal description when `analytic`.
    pub fn fresh(
        &self,
        learner: Option<LearnerKind>,
        analytic: bool,
        seed: u64,
    ) -> Result<(SimHumanoid, Agent), RunError> {
        let sim = SimHumanoid::new(self.body.clone(), seed);
        let config = match learner {
            Some(l) => self.agent.clone().with_learner(l),
            None => self.agent.clone(),
        };
        let agent = if analytic {
            let model = NominalModel::new(sim.nominal().clone());
            Agent::analytic(config, &sim.info(), model, seed)
        } else {
            Agent::new(config, &sim.info(), seed)
        }
        .map_err(RunError::Agent)?;
        Ok((sim, agent))
    }
}

/// The leaves of `ours` that differ from `default` into `out`, under
/// `prefix`. Objects are compared key by key; anything else (numbers,
/// arrays, an option set where the default has none) as a whole.
fn diff(prefix: &str, ours: &Value, default: &Value, out: &mut BTreeMap<String, Value>) {
    match (ours, default) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in a {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                diff(&key, v, b.get(k).unwrap_or(&Value::Null), out);
            }
        }
        _ if ours != default => {
            out.insert(prefix.to_string(), ours.clone());
        }
        _ => {}
    }
}
