//! Perturbations scheduled by trial number (the paper's marker shift at
//! trial 500 and recalibrations at 800 and 1000 are one such schedule),
//! read from TOML as an array of tables:
//!
//! ```toml
//! [[perturbations]]
//! trial = 500                      # applied just before this trial (from 0)
//! kind = "marker_shift"
//! offset_m = [0.0, 0.0, 0.06]      # forearm frame, from the body file's marker
//!
//! [[perturbations]]
//! trial = 800
//! kind = "recalibration"
//! sigma_deg = 1.0                  # s.d. of each encoder offset
//! # seed = 7                       # optional: default derived from the run seed
//!
//! [[perturbations]]
//! trial = 300
//! kind = "visual_rotation"
//! angle_deg = 45.0                 # counter-clockwise about x0; 0 removes it
//!
//! [[perturbations]]
//! trial = 900
//! kind = "link_length"
//! link = "forearm"                 # or "upper_arm"
//! length_m = 0.16
//!
//! [[perturbations]]
//! trial = 950
//! kind = "camera_offset"
//! left_px = [3.0, 0.0]             # true principal-point shifts (u, v)
//! right_px = [0.0, -2.0]
//! ```
//!
//! Every error names the entry (`perturbations[2] (trial 800,
//! recalibration)`), the field, the allowed range and the value.

use autoreach_robot::body_file::toml_error;
use autoreach_robot::{Link, Perturbation};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A perturbation applied to the body just before a trial starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScheduledPerturbation {
    /// Index of the first trial that sees it.
    pub before_trial: u64,
    /// What changes.
    pub perturbation: Perturbation,
}

/// A schedule that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// Not TOML, or an entry that is not a table of known keys.
    #[error("perturbation schedule: {0}")]
    Parse(String),
    /// A value out of range, a missing field or a field of another kind.
    #[error("{entry}: {field} must be {requirement}, got {value}")]
    Invalid {
        /// `perturbations[i] (trial t, kind)`.
        entry: String,
        /// The field.
        field: String,
        /// The allowed range or rule.
        requirement: String,
        /// What was given.
        value: String,
    },
}

/// One `[[perturbations]]` table as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    trial: u64,
    kind: String,
    offset_m: Option<[f64; 3]>,
    angle_deg: Option<f64>,
    sigma_deg: Option<f64>,
    seed: Option<u64>,
    link: Option<String>,
    length_m: Option<f64>,
    left_px: Option<[f64; 2]>,
    right_px: Option<[f64; 2]>,
}

/// The kinds and the fields each one takes.
const KINDS: [(&str, &[&str]); 5] = [
    ("marker_shift", &["offset_m"]),
    ("visual_rotation", &["angle_deg"]),
    ("recalibration", &["sigma_deg", "seed"]),
    ("link_length", &["link", "length_m"]),
    ("camera_offset", &["left_px", "right_px"]),
];

/// The seed of a recalibration scheduled before trial `trial` of a run
/// seeded `run_seed` when the schedule gives none (the reaching
/// experiment's rule, so every seed of a study draws other offsets).
pub fn recalibration_seed(run_seed: u64, trial: u64) -> u64 {
    run_seed.wrapping_mul(1_000_003).wrapping_add(trial)
}

/// Reads the `perturbations` array of a TOML document (absent: empty).
/// Recalibrations without a `seed` get [`recalibration_seed`] of `run_seed`.
/// The schedule is returned in trial order (entries of one trial in file
/// order).
pub fn from_toml(text: &str, run_seed: u64) -> Result<Vec<ScheduledPerturbation>, ScheduleError> {
    let table: toml::Table =
        toml::from_str(text).map_err(|e| ScheduleError::Parse(toml_error(&e, text)))?;
    match table.get("perturbations") {
        None => Ok(Vec::new()),
        Some(v) => from_value(v.clone(), run_seed),
    }
}

/// Reads a schedule from the TOML value of a `perturbations` key.
pub fn from_value(
    value: toml::Value,
    run_seed: u64,
) -> Result<Vec<ScheduledPerturbation>, ScheduleError> {
    let raw: Vec<RawEntry> = value
        .try_into()
        .map_err(|e: toml::de::Error| ScheduleError::Parse(e.to_string()))?;
    let mut out = raw
        .into_iter()
        .enumerate()
        .map(|(i, r)| entry(i, r, run_seed))
        .collect::<Result<Vec<_>, _>>()?;
    out.sort_by_key(|p| p.before_trial);
    Ok(out)
}

fn entry(i: usize, r: RawEntry, run_seed: u64) -> Result<ScheduledPerturbation, ScheduleError> {
    let name = format!("perturbations[{i}] (trial {}, {})", r.trial, r.kind);
    let bad = |field: &str, requirement: &str, value: String| ScheduleError::Invalid {
        entry: name.clone(),
        field: field.into(),
        requirement: requirement.into(),
        value,
    };
    let Some((_, allowed)) = KINDS.iter().find(|(k, _)| *k == r.kind) else {
        let kinds: Vec<&str> = KINDS.iter().map(|k| k.0).collect();
        return Err(bad(
            "kind",
            &format!("one of {}", kinds.join(", ")),
            format!("{:?}", r.kind),
        ));
    };
    let given = [
        ("offset_m", r.offset_m.is_some()),
        ("angle_deg", r.angle_deg.is_some()),
        ("sigma_deg", r.sigma_deg.is_some()),
        ("seed", r.seed.is_some()),
        ("link", r.link.is_some()),
        ("length_m", r.length_m.is_some()),
        ("left_px", r.left_px.is_some()),
        ("right_px", r.right_px.is_some()),
    ];
    if let Some((f, _)) = given.iter().find(|(f, g)| *g && !allowed.contains(f)) {
        return Err(bad(
            f,
            &format!("absent for {} (it takes {})", r.kind, allowed.join(", ")),
            "a value".into(),
        ));
    }
    let need = |f: &str| bad(f, "given", "nothing".into());
    let finite = |f: &str, v: f64, lim: f64, unit: &str| {
        if v.is_finite() && v.abs() <= lim {
            Ok(v)
        } else {
            Err(bad(
                f,
                &format!("finite with |value| <= {lim} {unit}"),
                v.to_string(),
            ))
        }
    };
    let p = match r.kind.as_str() {
        "marker_shift" => {
            let o = r.offset_m.ok_or_else(|| need("offset_m"))?;
            for v in o {
                finite("offset_m", v, 1.0, "m")?;
            }
            Perturbation::MarkerShift(Vector3::from(o))
        }
        "visual_rotation" => {
            let a = r.angle_deg.ok_or_else(|| need("angle_deg"))?;
            Perturbation::VisualRotation(finite("angle_deg", a, 180.0, "deg")?.to_radians())
        }
        "recalibration" => {
            let s = r.sigma_deg.ok_or_else(|| need("sigma_deg"))?;
            if !(s.is_finite() && (0.0..=10.0).contains(&s)) {
                return Err(bad("sigma_deg", "in [0, 10] deg", s.to_string()));
            }
            Perturbation::Recalibration {
                seed: r.seed.unwrap_or(recalibration_seed(run_seed, r.trial)),
                sigma: s.to_radians(),
            }
        }
        "link_length" => {
            let link = match r.link.as_deref() {
                Some("forearm") => Link::Forearm,
                Some("upper_arm") => Link::UpperArm,
                Some(other) => {
                    return Err(bad(
                        "link",
                        "\"forearm\" or \"upper_arm\"",
                        format!("{other:?}"),
                    ))
                }
                None => return Err(need("link")),
            };
            let l = r.length_m.ok_or_else(|| need("length_m"))?;
            if !(l.is_finite() && l > 0.0 && l <= 1.0) {
                return Err(bad("length_m", "in (0, 1] m", l.to_string()));
            }
            Perturbation::LinkLength { link, length: l }
        }
        _ => {
            let l = r.left_px.unwrap_or([0.0, 0.0]);
            let rr = r.right_px.unwrap_or([0.0, 0.0]);
            for v in l {
                finite("left_px", v, 1000.0, "px")?;
            }
            for v in rr {
                finite("right_px", v, 1000.0, "px")?;
            }
            Perturbation::CameraOffset {
                left: Vector2::from(l),
                right: Vector2::from(rr),
            }
        }
    };
    p.validate()
        .map_err(|e| bad(e.field, e.requirement, e.value))?;
    Ok(ScheduledPerturbation {
        before_trial: r.trial,
        perturbation: p,
    })
}

/// The paper's schedule (section 6): the hand marker moved by `shift_m`
/// before trial `shift_at`, encoder recalibrations of s.d. `sigma_deg`
/// before each trial of `recalibrations`, seeds by [`recalibration_seed`].
pub fn paper(
    shift_at: u64,
    shift_m: [f64; 3],
    recalibrations: &[u64],
    sigma_deg: f64,
    run_seed: u64,
) -> Vec<ScheduledPerturbation> {
    let mut s = vec![ScheduledPerturbation {
        before_trial: shift_at,
        perturbation: Perturbation::MarkerShift(Vector3::from(shift_m)),
    }];
    s.extend(recalibrations.iter().map(|&t| ScheduledPerturbation {
        before_trial: t,
        perturbation: Perturbation::Recalibration {
            seed: recalibration_seed(run_seed, t),
            sigma: sigma_deg.to_radians(),
        },
    }));
    s.sort_by_key(|p| p.before_trial);
    s
}
