//! Resumable experiments: an experiment for one seed is a plain
//! state machine ([`Job`]) that advances one unit (a trial, a probe
//! iteration) per [`Job::step`]; [`drive`] steps it to the end and, with a
//! [`Checkpointer`], writes the whole state after every N units. The state
//! holds everything the continuation depends on (body, agent, RNG states,
//! target sampler, the records so far), so a job loaded from its checkpoint
//! continues exactly as the uninterrupted one would.

use serde::de::DeserializeOwned;
use serde::Serialize;

use autoreach_runtime::checkpoint::{CheckpointError, Checkpointer};

/// One experiment for one seed as a resumable state machine.
pub trait Job: Serialize + DeserializeOwned {
    /// Why a step failed.
    type Error: From<CheckpointError>;
    /// Checkpoint kind tag: a file of another kind is refused on load.
    const KIND: &'static str;

    /// Units done so far.
    fn done(&self) -> u64;

    /// Units in all.
    fn total(&self) -> u64;

    /// One unit of work; never called once `done() == total()`.
    fn step(&mut self) -> Result<(), Self::Error>;

    /// Checks a job decoded from a checkpoint before it continues (its
    /// agent: [`autoreach_behavior::Agent::check`]); an edited file that
    /// passed its checksum is refused here rather than panicking later.
    fn check(&self) -> Result<(), String>;
}

/// Steps `job` to its end, checkpointing with `ckpt` whenever one is due
/// and calling `progress(done, total)` after each unit.
pub fn drive<J: Job>(
    mut job: J,
    ckpt: Option<&Checkpointer>,
    progress: &dyn Fn(u64, u64),
) -> Result<J, J::Error> {
    while job.done() < job.total() {
        job.step()?;
        progress(job.done(), job.total());
        if let Some(c) = ckpt {
            if c.due(job.done()) && job.done() < job.total() {
                c.save(J::KIND, &job)?;
            }
        }
    }
    Ok(job)
}

/// Loads a job of type `J` from `ckpt`'s file, checked ([`Job::check`]).
pub fn load<J: Job>(ckpt: &Checkpointer) -> Result<J, CheckpointError> {
    let job: J = ckpt.load(J::KIND)?;
    job.check().map_err(|detail| CheckpointError::Corrupt {
        path: ckpt.path().to_path_buf(),
        detail,
    })?;
    Ok(job)
}
