//! Serde adapter for [`Learner`] fields: as itself in human-readable
//! formats, as its JSON text in binary ones. `Learner` is an adjacently
//! tagged enum, which postcard cannot deserialise (no identifiers), and the
//! agent must checkpoint with postcard; the JSON keeps floats exact
//! (`float_roundtrip`).

use autoreach_learn::Learner;
use serde::{de::Error as _, ser::Error as _, Deserialize, Deserializer, Serialize, Serializer};

pub(crate) fn serialize<S: Serializer>(l: &Learner, s: S) -> Result<S::Ok, S::Error> {
    if s.is_human_readable() {
        l.serialize(s)
    } else {
        serde_json::to_string(l)
            .map_err(S::Error::custom)?
            .serialize(s)
    }
}

pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Learner, D::Error> {
    if d.is_human_readable() {
        Learner::deserialize(d)
    } else {
        let text = String::deserialize(d)?;
        serde_json::from_str(&text).map_err(D::Error::custom)
    }
}
