//! Checkpoints of long runs (docs/design.md, section Determinism and
//! checkpoints): any serde state written atomically as one self-checking
//! file, and read back as exactly that state or a typed error naming the
//! file.
//!
//! File layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 16 | magic `autoreach-ckpt\0\0` ([`MAGIC`]) |
//! | 4 | format version ([`FORMAT_VERSION`]) |
//! | 2 + n | length and UTF-8 text of the *kind* tag (what state this is, e.g. `run`) |
//! | 2 + m | length and UTF-8 text of the *job* label (whose state: e.g. `experiment reaching-lwpr seed 1, learner lwpr`; empty: none) |
//! | 8 | payload length |
//! | 8 | FNV-1a 64 checksum of the payload |
//! | rest | the state, postcard-encoded |
//!
//! Writing goes to a temporary file in the same directory, which is synced,
//! renamed over the target and the directory synced: a reader sees the old
//! checkpoint or the new one, never a mixture, whenever the writer is
//! killed. A foreign file, another version, a different kind or job, a
//! truncated or corrupted file is a [`CheckpointError`], never a panic;
//! no error quotes more than a short, escaped excerpt of the file.
//!
//! The run loop ([`crate::lifelong::run_resumable`]) checkpoints through
//! [`Checkpointer`]; experiments with state of their own can do the same
//! with their own kind tag.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// First bytes of every checkpoint.
pub const MAGIC: &[u8; 16] = b"autoreach-ckpt\0\0";

/// Version of the layout and of the states' encoding. Bump it whenever a
/// checkpointed type changes shape: postcard is not self-describing, so an
/// old file would otherwise decode into garbage or fail obscurely.
/// History: 1, the first; 2, the agent holds the analytic baseline's model;
/// 3, run checkpoints hold the body's state as bytes of its own and rows
/// with optional ground truth.
/// 4, sensing latency and actuator dynamics (body, simulator and agent).
/// 5, the header names the job (experiment, seed, learner) the state
/// belongs to, run settings derive the trial time limit, and the
/// initialization map keeps its latest Broyden estimate.
/// 6, change-aware forgetting: the agent's config and detectors, alarm
/// counts in the rows and totals.
/// 7, RFWR fields remember when they were last updated (the cap on fields
/// replaces the oldest).
/// 8, the rotation experiment keeps where its target stood after training.
/// 9, learner parameters and map configs hold `regress_on`.
/// 10, full distance metrics store M, alpha, b and h as upper triangles.
/// 11, the gaze controller may hold a learned image Jacobian map and the
/// agent's config a fifth map (`maps.gaze`); the experiments include
/// `rotation-sweep`.
/// 12, the agent's maps may hold the forward map's correction
/// (`adapt.residual_forgetting`).
/// 13, a trial may sample a missed ballistic motion
/// (`adapt.ballistic_sample_px`: two more phases).
/// 14, a reach may go on with the initialization map when it stalls
/// (`closed_loop.stall_s`; the trial keeps its best error).
/// 15, the forward map's correction may be quadratic
/// (`adapt.residual_degree`).
/// 16, the agent's config says whether a failed reach's hand labels the
/// reachable-space map, and rows record the trial's 0-label.
/// 17, the gaze controller tracks a fixation's progress and may be
/// backing a stalled neck joint off its limit.
pub const FORMAT_VERSION: u32 = 17;

/// Longest excerpt of a file's own bytes an error quotes.
const EXCERPT: usize = 60;

/// `bytes` as text for an error: lossy UTF-8, control characters escaped,
/// at most 60 characters (an ellipsis marks a cut).
pub fn excerpt(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if i == EXCERPT {
            out.push_str("...");
            break;
        }
        out.extend(c.escape_debug());
    }
    out
}

/// Header bytes before the kind text.
const FIXED_HEAD: usize = 16 + 4 + 2;

/// Why a checkpoint could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// No checkpoint at the path.
    #[error("no checkpoint at {}", path.display())]
    Missing {
        /// The file looked for.
        path: PathBuf,
    },
    /// Reading or writing failed (the system error is part of the
    /// message, not a separate cause: it is printed once).
    #[error("checkpoint {}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The system error.
        error: std::io::Error,
    },
    /// Not an autoreach checkpoint (wrong magic bytes).
    #[error("{} is not an autoreach checkpoint (unknown file header)", path.display())]
    Foreign {
        /// The file.
        path: PathBuf,
    },
    /// Written by another format version.
    #[error(
        "checkpoint {} was written by format version {found}; this build reads format version {expected} only",
        path.display()
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u32,
        /// The version this build reads.
        expected: u32,
    },
    /// Holds another kind of state.
    #[error("checkpoint {} holds a `{found}` state, expected `{expected}`", path.display())]
    Kind {
        /// The file.
        path: PathBuf,
        /// Its kind tag.
        found: String,
        /// The kind asked for.
        expected: String,
    },
    /// Holds the state of another job (another experiment, seed or
    /// learner): continuing it here would mix two runs.
    #[error(
        "checkpoint {} holds the state of job `{found}`, not of `{expected}` expected here",
        path.display()
    )]
    Job {
        /// The file.
        path: PathBuf,
        /// Its job label (an escaped excerpt).
        found: String,
        /// The job asked for.
        expected: String,
    },
    /// Shorter than its header says.
    #[error("checkpoint {} is truncated: {detail}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What is missing.
        detail: String,
    },
    /// Checksum mismatch or undecodable payload.
    #[error("checkpoint {} is corrupt: {detail}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The state could not be encoded.
    #[error("encoding checkpoint {}: {detail}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's message.
        detail: String,
    },
}

/// FNV-1a, 64 bit: detects corruption (not tampering).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Encodes `state` as a checkpoint of kind `kind` with no job label (the
/// file's bytes); `path` only names the file in errors.
pub fn encode<T: Serialize + ?Sized>(
    path: &Path,
    kind: &str,
    state: &T,
) -> Result<Vec<u8>, CheckpointError> {
    encode_for(path, kind, "", state)
}

/// Encodes `state` as a checkpoint of kind `kind` belonging to job `job`.
pub fn encode_for<T: Serialize + ?Sized>(
    path: &Path,
    kind: &str,
    job: &str,
    state: &T,
) -> Result<Vec<u8>, CheckpointError> {
    frame(path, kind, job, &payload(path, state)?)
}

/// `state` encoded as a checkpoint's payload (postcard), to [`frame`];
/// `path` names the file in errors.
pub fn payload<T: Serialize + ?Sized>(path: &Path, state: &T) -> Result<Vec<u8>, CheckpointError> {
    postcard::to_allocvec(state).map_err(|e| CheckpointError::Encode {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })
}

/// The checkpoint file's bytes around an already encoded `payload`
/// (header, length, checksum): the part of [`encode_for`] that does not
/// read the state, so it can run on another thread.
pub fn frame(
    path: &Path,
    kind: &str,
    job: &str,
    payload: &[u8],
) -> Result<Vec<u8>, CheckpointError> {
    let enc = |detail: String| CheckpointError::Encode {
        path: path.to_path_buf(),
        detail,
    };
    let kind_len = u16::try_from(kind.len()).map_err(|_| enc("kind tag too long".into()))?;
    let job_len = u16::try_from(job.len()).map_err(|_| enc("job label too long".into()))?;
    let mut out = Vec::with_capacity(FIXED_HEAD + kind.len() + 2 + job.len() + 16 + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&kind_len.to_le_bytes());
    out.extend_from_slice(kind.as_bytes());
    out.extend_from_slice(&job_len.to_le_bytes());
    out.extend_from_slice(job.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a64(payload).to_le_bytes());
    out.extend_from_slice(payload);
    Ok(out)
}

/// Decodes checkpoint bytes of kind `kind`, whatever job they belong to;
/// `path` names the file in errors.
pub fn decode<T: DeserializeOwned>(
    path: &Path,
    kind: &str,
    bytes: &[u8],
) -> Result<T, CheckpointError> {
    decode_inner(path, kind, None, bytes)
}

/// Decodes checkpoint bytes of kind `kind` that must belong to job `job`.
pub fn decode_for<T: DeserializeOwned>(
    path: &Path,
    kind: &str,
    job: &str,
    bytes: &[u8],
) -> Result<T, CheckpointError> {
    decode_inner(path, kind, Some(job), bytes)
}

fn decode_inner<T: DeserializeOwned>(
    path: &Path,
    kind: &str,
    job: Option<&str>,
    bytes: &[u8],
) -> Result<T, CheckpointError> {
    let p = || path.to_path_buf();
    let truncated = |detail: &str| CheckpointError::Truncated {
        path: p(),
        detail: format!("{detail} ({} bytes in the file)", bytes.len()),
    };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        // a prefix of the magic is a truncated checkpoint, anything else foreign
        if !bytes.is_empty() && MAGIC.starts_with(bytes) {
            return Err(truncated("header cut short"));
        }
        return Err(CheckpointError::Foreign { path: p() });
    }
    if bytes.len() < FIXED_HEAD {
        return Err(truncated("header cut short"));
    }
    let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let version = u32_at(16);
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: p(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let kind_len = usize::from(u16_at(20));
    let kind_end = FIXED_HEAD + kind_len;
    if bytes.len() < kind_end + 2 {
        return Err(truncated("header cut short"));
    }
    let found = &bytes[FIXED_HEAD..kind_end];
    if found != kind.as_bytes() {
        return Err(CheckpointError::Kind {
            path: p(),
            found: excerpt(found),
            expected: kind.to_string(),
        });
    }
    let job_len = usize::from(u16_at(kind_end));
    let body = kind_end + 2 + job_len;
    if bytes.len() < body + 16 {
        return Err(truncated("header cut short"));
    }
    let found = &bytes[kind_end + 2..body];
    if let Some(job) = job {
        if found != job.as_bytes() {
            return Err(CheckpointError::Job {
                path: p(),
                found: excerpt(found),
                expected: job.to_string(),
            });
        }
    }
    let len = u64_at(body);
    let sum = u64_at(body + 8);
    let payload = &bytes[body + 16..];
    if (payload.len() as u64) < len {
        return Err(truncated(&format!(
            "payload has {} of {len} bytes",
            payload.len()
        )));
    }
    if payload.len() as u64 > len {
        return Err(CheckpointError::Corrupt {
            path: p(),
            detail: format!(
                "{} bytes after the {len}-byte payload",
                payload.len() as u64 - len
            ),
        });
    }
    if fnv1a64(payload) != sum {
        return Err(CheckpointError::Corrupt {
            path: p(),
            detail: "payload checksum mismatch".into(),
        });
    }
    postcard::from_bytes(payload).map_err(|e| CheckpointError::Corrupt {
        path: p(),
        detail: format!("payload does not decode: {e}"),
    })
}

/// Writes `bytes` to `path` atomically: a temporary file in the same
/// directory, fsync, rename over `path`, fsync of the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let io = |error| CheckpointError::Io {
        path: path.to_path_buf(),
        error,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "checkpoint".into());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        // the rename itself is durable once the directory is synced (Unix)
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Encodes `state` and writes it atomically to `path`.
pub fn save<T: Serialize + ?Sized>(
    path: &Path,
    kind: &str,
    state: &T,
) -> Result<(), CheckpointError> {
    write_atomic(path, &encode(path, kind, state)?)
}

/// Encodes `state` as job `job`'s and writes it atomically to `path`.
pub fn save_for<T: Serialize + ?Sized>(
    path: &Path,
    kind: &str,
    job: &str,
    state: &T,
) -> Result<(), CheckpointError> {
    write_atomic(path, &encode_for(path, kind, job, state)?)
}

fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    std::fs::read(path).map_err(|error| {
        if error.kind() == std::io::ErrorKind::NotFound {
            CheckpointError::Missing {
                path: path.to_path_buf(),
            }
        } else {
            CheckpointError::Io {
                path: path.to_path_buf(),
                error,
            }
        }
    })
}

/// Reads the checkpoint of kind `kind` at `path`, whatever its job.
pub fn load<T: DeserializeOwned>(path: &Path, kind: &str) -> Result<T, CheckpointError> {
    decode(path, kind, &read(path)?)
}

/// Reads the checkpoint of kind `kind` at `path`, refusing one that does
/// not belong to job `job`.
pub fn load_for<T: DeserializeOwned>(
    path: &Path,
    kind: &str,
    job: &str,
) -> Result<T, CheckpointError> {
    decode_for(path, kind, job, &read(path)?)
}

/// Where and how often a loop checkpoints: one file, replaced every
/// `every` units of progress (trials for the run loop), optionally
/// labelled with the job it belongs to (then a file of another job is
/// refused on load).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Checkpointer {
    path: PathBuf,
    every: u64,
    job: Option<String>,
}

/// File name of a run's checkpoint in its output directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";

impl Checkpointer {
    /// Checkpoints to `path` every `every` units (0: never).
    pub fn new(path: impl Into<PathBuf>, every: u64) -> Self {
        Self {
            path: path.into(),
            every,
            job: None,
        }
    }

    /// The same checkpointer for job `job`: saves carry the label, loads
    /// refuse a file with another.
    pub fn for_job(mut self, job: impl Into<String>) -> Self {
        self.job = Some(job.into());
        self
    }

    /// The job label, if any.
    pub fn job(&self) -> Option<&str> {
        self.job.as_deref()
    }

    /// Checkpoints to `dir/`[`CHECKPOINT_FILE`] every `every` units.
    pub fn in_dir(dir: &Path, every: u64) -> Self {
        Self::new(dir.join(CHECKPOINT_FILE), every)
    }

    /// The checkpoint file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The period (0: never).
    pub fn every(&self) -> u64 {
        self.every
    }

    /// Whether a checkpoint is due after `done` units.
    pub fn due(&self, done: u64) -> bool {
        self.every > 0 && done > 0 && done.is_multiple_of(self.every)
    }

    /// Writes `state` as kind `kind` (atomically).
    pub fn save<T: Serialize + ?Sized>(
        &self,
        kind: &str,
        state: &T,
    ) -> Result<(), CheckpointError> {
        save_for(&self.path, kind, self.job().unwrap_or(""), state)
    }

    /// Reads the state of kind `kind` (of this checkpointer's job, if it
    /// has one).
    pub fn load<T: DeserializeOwned>(&self, kind: &str) -> Result<T, CheckpointError> {
        match self.job() {
            Some(job) => load_for(&self.path, kind, job),
            None => load(&self.path, kind),
        }
    }
}
