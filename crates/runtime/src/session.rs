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
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use autoreach_behavior::Agent;
use autoreach_robot::Body;

use crate::checkpoint::{frame, write_atomic, Checkpointer};
use crate::lifelong::{
    encode_run_state, next_trial, summarise, RunCheckpoint, RunError, RunProgress, RunSummary,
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

    /// Handed to the system (a killed process loses nothing of it).
    fn flush(&mut self) -> Result<(), RunError> {
        self.out.flush().map_err(|e| io(&self.path, e))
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

/// One checkpoint for the writer: `trials.csv` (flushed, to be synced
/// first: the checkpoint points into it), the file, the job label and the
/// encoded state.
struct WriteJob {
    rows: File,
    path: PathBuf,
    job: String,
    payload: Vec<u8>,
}

/// Writes checkpoints on a thread of its own, so that the disk waits of
/// one (three fsyncs, several ms each on a busy disk) overlap the trials
/// after it; the run's thread only encodes the state. A checkpoint that
/// falls due while the previous one is still being written is skipped
/// (the next due one is written), so the run never waits for the disk and
/// the checkpoint on disk is always whole and at most one write behind (a
/// kill resumes from it to the same outputs). The last checkpoint of a
/// stopped run is always written, and waited for.
struct Writer {
    tx: Option<SyncSender<WriteJob>>,
    thread: Option<JoinHandle<Result<(), RunError>>>,
    /// A write is queued or under way.
    busy: Arc<AtomicBool>,
    /// A write failed: the thread has ended with the error.
    failed: Arc<AtomicBool>,
}

impl Writer {
    fn start() -> Result<Self, RunError> {
        let (tx, rx) = sync_channel::<WriteJob>(1);
        let busy = Arc::new(AtomicBool::new(false));
        let failed = Arc::new(AtomicBool::new(false));
        let (b, f) = (Arc::clone(&busy), Arc::clone(&failed));
        let thread = std::thread::Builder::new()
            .name("checkpoint-writer".into())
            .spawn(move || {
                for j in rx {
                    let written = j
                        .rows
                        .sync_data()
                        .map_err(|e| io(&j.path, e))
                        .and_then(|()| {
                            let bytes = frame(&j.path, RunCheckpoint::KIND, &j.job, &j.payload)?;
                            write_atomic(&j.path, &bytes).map_err(RunError::from)
                        });
                    if written.is_err() {
                        f.store(true, Ordering::Release);
                        return written;
                    }
                    b.store(false, Ordering::Release);
                }
                Ok(())
            })
            .map_err(|e| io(Path::new("checkpoint writer thread"), e))?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            busy,
            failed,
        })
    }

    /// Whether to hand over a checkpoint now: no write under way (so the
    /// state is encoded only when it will be written), or a write failed
    /// (so [`Writer::submit`] reports it at once).
    fn ready(&self) -> bool {
        !self.busy.load(Ordering::Acquire) || self.failed.load(Ordering::Acquire)
    }

    /// Hands a checkpoint to the thread; the error of an earlier write,
    /// if one failed.
    fn submit(&mut self, job: WriteJob) -> Result<(), RunError> {
        if self.failed.load(Ordering::Acquire) {
            return self.finish();
        }
        self.busy.store(true, Ordering::Release);
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(job).is_ok());
        if sent {
            Ok(())
        } else {
            // the thread ended early: only an error ends it
            self.finish()
        }
    }

    /// Waits until every handed-over checkpoint is on disk.
    fn finish(&mut self) -> Result<(), RunError> {
        self.tx = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(io(
                Path::new("checkpoint writer thread"),
                "the writer panicked",
            )),
            None => Ok(()),
        }
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        // a run that fails still leaves no write half done behind it
        let _ = self.finish();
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
    let mut writer = Writer::start()?;
    let checkpoint =
        |rows: &mut RowFile, writer: &mut Writer, body: &B, agent: &Agent, p: &RunProgress| {
            rows.flush()?;
            let mut p = p.clone();
            p.csv_len = rows.len;
            p.wall_s_before += wall.elapsed().as_secs_f64();
            let (job, payload) = encode_run_state(&ckpt, body, agent, &p)?;
            let file = rows
                .out
                .get_ref()
                .try_clone()
                .map_err(|e| io(&rows.path, e))?;
            writer.submit(WriteJob {
                rows: file,
                path: ckpt.path().to_path_buf(),
                job,
                payload,
            })
        };
    while !progress.finished() {
        let row = next_trial(body, agent, progress, &mut ticks)?;
        rows.append(&row)?;
        progress.csv_len = rows.len;
        on_trial(&row, &progress.totals, body, agent);
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            checkpoint(&mut rows, &mut writer, body, agent, progress)?;
            writer.finish()?;
            return Ok(Ending::Stopped {
                trials: progress.trials_done(),
            });
        }
        if every > 0 && ckpt.due(progress.trials_done()) && !progress.finished() && writer.ready() {
            checkpoint(&mut rows, &mut writer, body, agent, progress)?;
        }
    }
    // no checkpoint write may land after the run has removed the file
    writer.finish()?;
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
