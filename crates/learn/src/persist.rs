//! Save and load: human-readable JSON and compact postcard, each a small
//! header (format tag, format version, learner name) followed by the model.
//! A file of another version, of another learner, or garbage is a typed error.

use std::path::Path;

use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Tag at the head of every model file.
pub const FORMAT_TAG: &str = "autoreach-learn";
/// Version of the model file layout written by this build.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
    learner: String,
}

#[derive(Serialize)]
struct FileRef<'a, T> {
    format: &'static str,
    version: u32,
    learner: &'static str,
    model: &'a T,
}

/// Save and load for a learner. `check` validates a decoded model so that
/// an inconsistent file (lengths that do not match, say) is an error rather
/// than a later panic.
pub trait Persist: Serialize + DeserializeOwned + Sized {
    /// Learner name written into the header.
    const LEARNER: &'static str;

    /// Structural check of a decoded model.
    fn check(&self) -> std::result::Result<(), String>;

    /// The model as pretty JSON.
    fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(&file_ref(self)).map_err(|e| LearnError::Malformed {
            format: "json",
            reason: e.to_string(),
        })
    }

    /// The model as postcard bytes.
    fn to_postcard(&self) -> Result<Vec<u8>> {
        postcard::to_allocvec(&file_ref(self)).map_err(|e| LearnError::Malformed {
            format: "postcard",
            reason: e.to_string(),
        })
    }

    /// Decodes a model written by [`Persist::to_json`].
    fn from_json(text: &str) -> Result<Self> {
        let bad = |reason: String| LearnError::Malformed {
            format: "json",
            reason,
        };
        let mut value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        let header: Header =
            serde_json::from_value(value.clone()).map_err(|e| bad(format!("header: {e}")))?;
        check_header(&header, Self::LEARNER)?;
        let model = value
            .get_mut("model")
            .map(serde_json::Value::take)
            .ok_or_else(|| bad("missing field `model`".into()))?;
        let model: Self = serde_json::from_value(model).map_err(|e| bad(e.to_string()))?;
        model.check().map_err(bad)?;
        Ok(model)
    }

    /// Decodes a model written by [`Persist::to_postcard`].
    fn from_postcard(bytes: &[u8]) -> Result<Self> {
        let bad = |reason: String| LearnError::Malformed {
            format: "postcard",
            reason,
        };
        let (header, rest): (Header, _) =
            postcard::take_from_bytes(bytes).map_err(|e| bad(format!("header: {e}")))?;
        check_header(&header, Self::LEARNER)?;
        let (model, rest): (Self, _) =
            postcard::take_from_bytes(rest).map_err(|e| bad(e.to_string()))?;
        if !rest.is_empty() {
            return Err(bad(format!("{} trailing bytes", rest.len())));
        }
        model.check().map_err(bad)?;
        Ok(model)
    }

    /// Writes the model to `path`: JSON if the extension is `json`, postcard
    /// otherwise.
    fn save(&self, path: &Path) -> Result<()> {
        let bytes = if is_json(path) {
            self.to_json()?.into_bytes()
        } else {
            self.to_postcard()?
        };
        std::fs::write(path, bytes).map_err(|e| io_error("write", path, e))
    }

    /// Reads a model from `path`, JSON or postcard (told apart by content).
    fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| io_error("read", path, e))?;
        if bytes.first() == Some(&b'{') {
            let text = std::str::from_utf8(&bytes).map_err(|e| LearnError::Malformed {
                format: "json",
                reason: e.to_string(),
            })?;
            Self::from_json(text)
        } else {
            Self::from_postcard(&bytes)
        }
    }
}

fn file_ref<T: Persist>(model: &T) -> FileRef<'_, T> {
    FileRef {
        format: FORMAT_TAG,
        version: FORMAT_VERSION,
        learner: T::LEARNER,
        model,
    }
}

fn check_header(h: &Header, learner: &'static str) -> Result<()> {
    if h.format != FORMAT_TAG {
        return Err(LearnError::Malformed {
            format: "model",
            reason: format!("format tag is `{}`, expected `{FORMAT_TAG}`", h.format),
        });
    }
    if h.version != FORMAT_VERSION {
        return Err(LearnError::Version {
            found: h.version,
            expected: FORMAT_VERSION,
        });
    }
    if h.learner != learner {
        return Err(LearnError::WrongLearner {
            found: h.learner.clone(),
            expected: learner,
        });
    }
    Ok(())
}

fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

fn io_error(action: &'static str, path: &Path, e: std::io::Error) -> LearnError {
    LearnError::Io {
        action,
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}
