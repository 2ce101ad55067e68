//! Save and load: human-readable JSON and compact postcard, each a small
//! header (format tag, format version, learner name) followed by the model.
//! A file of another version, of another learner, or garbage is a typed error.

use std::path::Path;

use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Tag at the head of every model file.
pub const FORMAT_TAG: &str = "autoreach-learn";
/// Version of the model file layout written by this build. History: 1, the
/// first; 2, RFWR's receptive fields hold `last_update` (the cap on fields);
/// 3, the parameters hold `regress_on`; 4, a full metric stores M, alpha,
/// b and h as their upper triangles (older JSON files are converted).
pub const FORMAT_VERSION: u32 = 4;

/// The header of a model file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Header {
    pub(crate) format: String,
    pub(crate) version: u32,
    pub(crate) learner: String,
}

#[derive(Serialize)]
struct FileRef<'a, T> {
    format: &'static str,
    pub(crate) version: u32,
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

    /// Decodes a model written by [`Persist::to_json`] (a leading UTF-8
    /// byte-order mark is allowed).
    fn from_json(text: &str) -> Result<Self> {
        let (header, model) = json_parts(text)?;
        check_header(&header, Self::LEARNER, true)?;
        decode_json_model(model)
    }

    /// Decodes a model written by [`Persist::to_postcard`].
    fn from_postcard(bytes: &[u8]) -> Result<Self> {
        let (header, rest) = postcard_parts(bytes)?;
        check_header(&header, Self::LEARNER, false)?;
        decode_postcard_model(rest)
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
        if is_json_bytes(&bytes) {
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

/// Checks loaded numbers for [`Persist::check`]: the first value of `values`
/// failing `ok` is an error naming where (`at`), the item, its allowed
/// `range` and the value.
pub(crate) fn check_values(
    at: &str,
    name: &str,
    range: &str,
    values: &[f64],
    ok: impl Fn(f64) -> bool,
) -> std::result::Result<(), String> {
    match values.iter().position(|&v| !ok(v)) {
        None => Ok(()),
        Some(i) if values.len() == 1 => {
            Err(format!("{at}: {name} must be {range}, got {}", values[i]))
        }
        Some(i) => Err(format!(
            "{at}: {name}[{i}] must be {range}, got {}",
            values[i]
        )),
    }
}

/// Finite and >= 0.
pub(crate) fn non_negative(v: f64) -> bool {
    v >= 0.0 && v.is_finite()
}

/// In (0, 1].
pub(crate) fn unit_interval(v: f64) -> bool {
    v > 0.0 && v <= 1.0
}

/// JSON, not postcard: after an optional UTF-8 byte-order mark and
/// whitespace, `{`. (A postcard file starts with the length of the format
/// tag, byte 15.)
fn is_json_bytes(bytes: &[u8]) -> bool {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    bytes
        .iter()
        .find(|b| !b.is_ascii_whitespace())
        .is_some_and(|&b| b == b'{')
}

fn bad_json(reason: String) -> LearnError {
    LearnError::Malformed {
        format: "json",
        reason,
    }
}

fn bad_postcard(reason: String) -> LearnError {
    LearnError::Malformed {
        format: "postcard",
        reason,
    }
}

/// The header and the model of a JSON file, whose top level must have
/// exactly the keys `format`, `version`, `learner` and `model`.
pub(crate) fn json_parts(text: &str) -> Result<(Header, serde_json::Value)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad_json(e.to_string()))?;
    let obj = value
        .as_object_mut()
        .ok_or_else(|| bad_json("the top level is not an object".into()))?;
    if let Some(k) = obj
        .keys()
        .find(|k| !["format", "version", "learner", "model"].contains(&k.as_str()))
    {
        return Err(bad_json(format!(
            "unknown field `{k}` at the top level, expected `format`, `version`, `learner`, `model`"
        )));
    }
    let model = obj
        .remove("model")
        .ok_or_else(|| bad_json("missing field `model`".into()))?;
    let header: Header =
        serde_json::from_value(value).map_err(|e| bad_json(format!("header: {e}")))?;
    Ok((header, model))
}

/// Decodes and checks a model from its JSON value.
pub(crate) fn decode_json_model<T: Persist>(model: serde_json::Value) -> Result<T> {
    let model: T = serde_json::from_value(model).map_err(|e| bad_json(e.to_string()))?;
    model.check().map_err(bad_json)?;
    Ok(model)
}

/// The header of a postcard file and the bytes after it.
pub(crate) fn postcard_parts(bytes: &[u8]) -> Result<(Header, &[u8])> {
    postcard::take_from_bytes(bytes).map_err(|e| bad_postcard(format!("header: {e}")))
}

/// Decodes and checks a model from the postcard bytes after the header.
pub(crate) fn decode_postcard_model<T: Persist>(rest: &[u8]) -> Result<T> {
    let (model, rest): (T, _) =
        postcard::take_from_bytes(rest).map_err(|e| bad_postcard(e.to_string()))?;
    if !rest.is_empty() {
        return Err(bad_postcard(format!("{} trailing bytes", rest.len())));
    }
    model.check().map_err(bad_postcard)?;
    Ok(model)
}

fn file_ref<T: Persist>(model: &T) -> FileRef<'_, T> {
    FileRef {
        format: FORMAT_TAG,
        version: FORMAT_VERSION,
        learner: T::LEARNER,
        model,
    }
}

/// The oldest layout a JSON file may have: JSON is self-describing, so
/// version 1 files load (their RFWR fields count as last updated at update
/// 0). A postcard file must be of [`FORMAT_VERSION`] exactly.
pub const OLDEST_JSON_VERSION: u32 = 1;

/// The format tag and version of a header; `json`: the file is JSON.
pub(crate) fn check_format(h: &Header, json: bool) -> Result<()> {
    if h.format != FORMAT_TAG {
        return Err(LearnError::Malformed {
            format: "model",
            reason: format!("format tag is `{}`, expected `{FORMAT_TAG}`", h.format),
        });
    }
    let readable = h.version == FORMAT_VERSION
        || (json && (OLDEST_JSON_VERSION..FORMAT_VERSION).contains(&h.version));
    if !readable {
        return Err(LearnError::Version {
            found: h.version,
            expected: FORMAT_VERSION,
        });
    }
    Ok(())
}

fn check_header(h: &Header, learner: &'static str, json: bool) -> Result<()> {
    check_format(h, json)?;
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
