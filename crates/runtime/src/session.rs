//! A lifelong run written to a folder as it goes: `trials.csv` gets each
//! row as the trial ends (appended and flushed, never held in memory),
//! `checkpoint.bin` holds only what is needed to continue (agent, body
//! state, loop state, the length of `trials.csv` it covers), and
//! `summary.json`, written last and atomically, marks the folder as
//! holding a complete run. So a run of any length costs memory bounded by
//! the maps, a checkpoint costs the same at trial 10 as at trial 10^6, and
//! a killed run resumes to the same files.
//!
//! Before the first trial the folder is created, a stale `summary.json`
//! (of an earlier run) removed and `trials.csv` opened with its header: an
//! unwritable folder fails at once, not after the last trial.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use autoreach_behavior::Agent;
use autoreach_robot::Body;

use crate::checkpoint::{write_atomic, Checkpointer};
use crate::lifelong::{
    next_trial, save_checkpoint, summarise, RunCheckpoint, RunError, RunProgress, RunSummary,
    TickHistogram, Totals, TrialRow,
};

/// File names inside a run folder.
pub const TRIALS_CSV: &str = "trials.csv";
/// The summary, written last: its presence marks a complete run.
pub const SUMMARY_JSON: &str = "summary.json";

/// How a run into a folder ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// Every trial done; `summary.json` written, the checkpoint removed.
    Finished(RunSummary),
    /// Stopped on request after this many trials, with a checkpoint to
    /// resume from (`summary.json` not written).
    Stopped {
        /// Trials done.
        trials: u64,
    },
}

fn io(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// The header line of `trials.csv` (the field names of [`TrialRow`]).
fn header() -> Result<Vec<u8>, RunError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(TrialRow::default())
        .map_err(|e| io(Path::new(TRIALS_CSV), e))?;
    let bytes = w.into_inner().map_err(|e| io(Path::new(TRIALS_CSV), e))?;
    let end = bytes
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |i| i + 1);
    Ok(bytes[..end].to_vec())
}

/// `trials.csv`, appended row by row.
struct RowFile {
    path: PathBuf,
    out: BufWriter<File>,
    len: u64,
}

impl RowFile {
    /// A new file with the header only (any earlier file replaced).
    fn create(dir: &Path) -> Result<Self, RunError> {
        let path = dir.join(TRIALS_CSV);
        let mut f = File::create(&path).map_err(|e| io(&path, e))?;
        let h = header()?;
        f.write_all(&h).map_err(|e| io(&path, e))?;
        Ok(Self {
            path,
            out: BufWriter::new(f),
            len: h.len() as u64,
        })
    }

    /// The file of a checkpointed run, cut back to the `len` bytes the
    /// checkpoint covers (rows written after it are written again).
    fn reopen(dir: &Path, len: u64) -> Result<Self, RunError> {
        let path = dir.join(TRIALS_CSV);
        let mut f = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| io(&path, e))?;
        let have = f.metadata().map_err(|e| io(&path, e))?.len();
        if have < len {
            return Err(io(
                &path,
                format!("holds {have} bytes, fewer than the {len} its checkpoint covers"),
            ));
        }
        f.set_len(len).map_err(|e| io(&path, e))?;
        f.seek(SeekFrom::End(0)).map_err(|e| io(&path, e))?;
        Ok(Self {
            path,
            out: BufWriter::new(f),
            len,
        })
    }

    fn append(&mut self, r: &TrialRow) -> Result<(), RunError> {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::with_capacity(256));
        w.serialize(r).map_err(|e| io(&self.path, e))?;
        let bytes = w.into_inner().map_err(|e| io(&self.path, e))?;
        self.out.write_all(&bytes).map_err(|e| io(&self.path, e))?;
        self.len += bytes.len() as u64;
        Ok(())
    }

    /// Flushed and on disk: what a checkpoint may point at.
    fn sync(&mut self) -> Result<(), RunError> {
        self.out.flush().map_err(|e| io(&self.path, e))?;
        self.out
            .get_ref()
            .sync_data()
            .map_err(|e| io(&self.path, e))
    }
}

/// Removes the temporary files that killed checkpoint writers left behind.
fn remove_stale_temporaries(dir: &Path, ckpt: &Checkpointer) {
    let Some(name) = ckpt.path().file_name().and_then(|n| n.to_str()) else {
        return;
    };
    let prefix = format!(".{name}.tmp-");
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name()
                .to_str()
                .is_some_and(|n| n.starts_with(&prefix))
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// A run into folder `dir`: fresh (`resume` false: `progress` is a new
/// [`RunProgress::streaming`] run) or continuing the run checkpointed there.
/// Checkpoints after every `every` trials (0: only when stopped); `stop`,
/// when set, ends the run cleanly after the current trial with a
/// checkpoint. `on_trial` sees each row, the totals so far, the body and
/// the agent (to probe them between trials).
#[allow(clippy::too_many_arguments)] // the run's parts, each needed
pub fn run_in_dir<B: Body + ?Sized>(
    body: &mut B,
    agent: &mut Agent,
    progress: &mut RunProgress,
    dir: &Path,
    resume: bool,
    every: u64,
    stop: Option<&AtomicBool>,
    mut on_trial: impl FnMut(&TrialRow, &Totals, &B, &Agent),
) -> Result<Ending, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let ckpt = Checkpointer::in_dir(dir, every);
    remove_stale_temporaries(dir, &ckpt);
    let summary_path = dir.join(SUMMARY_JSON);
    let mut rows = if resume {
        RowFile::reopen(dir, progress.csv_len)?
    } else {
        if summary_path.exists() {
            std::fs::remove_file(&summary_path).map_err(|e| io(&summary_path, e))?;
        }
        let f = RowFile::create(dir)?;
        progress.csv_len = f.len;
        f
    };
    let mut ticks = TickHistogram::default();
    let wall = Instant::now();
    let checkpoint = |rows: &mut RowFile, body: &B, agent: &Agent, p: &RunProgress| {
        rows.sync()?;
        let mut p = p.clone();
        p.csv_len = rows.len;
        p.wall_s_before += wall.elapsed().as_secs_f64();
        save_checkpoint(&ckpt, body, agent, &p).map_err(RunError::from)
    };
    while !progress.finished() {
        let row = next_trial(body, agent, progress, &mut ticks)?;
        rows.append(&row)?;
        progress.csv_len = rows.len;
        on_trial(&row, &progress.totals, body, agent);
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            checkpoint(&mut rows, body, agent, progress)?;
            return Ok(Ending::Stopped {
                trials: progress.trials_done(),
            });
        }
        if every > 0 && ckpt.due(progress.trials_done()) && !progress.finished() {
            checkpoint(&mut rows, body, agent, progress)?;
        }
    }
    rows.sync()?;
    let wall_s = progress.wall_s_before + wall.elapsed().as_secs_f64();
    let summary = summarise(progress, wall_s, &ticks, body.time());
    let text = serde_json::to_string_pretty(&summary).map_err(|e| io(&summary_path, e))?;
    write_atomic(&summary_path, (text + "\n").as_bytes()).map_err(RunError::from)?;
    if ckpt.path().exists() {
        std::fs::remove_file(ckpt.path()).map_err(|e| io(ckpt.path(), e))?;
    }
    Ok(Ending::Finished(summary))
}

/// The checkpoint of the run in `dir`, its body state restored into `body`:
/// the agent and the progress to hand to [`run_in_dir`] with `resume`.
pub fn load_checkpoint<B: Body + ?Sized>(
    dir: &Path,
    body: &mut B,
) -> Result<(Agent, RunProgress), RunError> {
    RunCheckpoint::load(&Checkpointer::in_dir(dir, 0))?.restore(body)
}
