//! [`Learner`]: any of the crate's learners behind one concrete, serialisable
//! type, for code that picks the method at run time (per map, from a config
//! file) and must save it with the rest of its state.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::issgpr::{Issgpr, IssgprParams};
use crate::lwpr::Lwpr;
use crate::params::Params;
use crate::persist::{self, Persist};
use crate::regressor::OnlineRegressor;
use crate::rfwr::Rfwr;

/// Which learning method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LearnerKind {
    /// Receptive Field Weighted Regression, the paper's learner.
    #[default]
    Rfwr,
    /// Locally Weighted Projection Regression.
    Lwpr,
    /// Incremental Sparse Spectrum Gaussian Process Regression.
    Issgpr,
}

impl LearnerKind {
    /// All kinds, in a stable order.
    pub const ALL: [LearnerKind; 3] = [LearnerKind::Rfwr, LearnerKind::Lwpr, LearnerKind::Issgpr];

    /// Lower-case name (`rfwr`, `lwpr`, `issgpr`).
    pub fn name(self) -> &'static str {
        match self {
            LearnerKind::Rfwr => "rfwr",
            LearnerKind::Lwpr => "lwpr",
            LearnerKind::Issgpr => "issgpr",
        }
    }

    /// The reference defaults of this method.
    pub fn default_params(self, n_in: usize, n_out: usize) -> Params {
        match self {
            LearnerKind::Rfwr => Params::rfwr(n_in, n_out),
            LearnerKind::Lwpr => Params::lwpr(n_in, n_out),
            LearnerKind::Issgpr => Params::issgpr(n_in, n_out),
        }
    }
}

impl std::fmt::Display for LearnerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for LearnerKind {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                format!("learner must be one of {}, got `{s}`", names.join(", "))
            })
    }
}

/// A learner of any kind.
#[derive(Debug, Clone, Serialize, Deserialize)]
// Externally tagged: postcard cannot decode internally or adjacently tagged enums.
#[serde(rename_all = "snake_case")]
pub enum Learner {
    /// An RFWR model.
    Rfwr(Rfwr),
    /// An LWPR model.
    Lwpr(Lwpr),
    /// An ISSGPR model.
    Issgpr(Issgpr),
}

impl Learner {
    /// A new learner of `kind` with `params` (validated).
    pub fn new(kind: LearnerKind, params: Params) -> Result<Self> {
        Ok(match kind {
            LearnerKind::Rfwr => Learner::Rfwr(Rfwr::new(params)?),
            LearnerKind::Lwpr => Learner::Lwpr(Lwpr::new(params)?),
            LearnerKind::Issgpr => {
                Learner::Issgpr(Issgpr::new(IssgprParams::from_params(&params)?)?)
            }
        })
    }

    /// Its kind.
    pub fn kind(&self) -> LearnerKind {
        match self {
            Learner::Rfwr(_) => LearnerKind::Rfwr,
            Learner::Lwpr(_) => LearnerKind::Lwpr,
            Learner::Issgpr(_) => LearnerKind::Issgpr,
        }
    }

    /// [`Rfwr::forget_active`]: forget faster in the fields active at x.
    /// LWPR and ISSGPR: an `Unsupported` error.
    pub fn forget_active(&mut self, x: &[f64], factor: f64) -> Result<usize> {
        match self {
            Learner::Rfwr(m) => m.forget_active(x, factor),
            other => Err(LearnError::Unsupported {
                learner: other.kind().name(),
                what: "forget_active",
            }),
        }
    }

    /// [`Rfwr::support`]: the largest activation of a trustworthy field at
    /// x. LWPR and ISSGPR: an `Unsupported` error.
    pub fn support(&self, x: &[f64]) -> Result<f64> {
        match self {
            Learner::Rfwr(m) => m.support(x),
            other => Err(LearnError::Unsupported {
                learner: other.kind().name(),
                what: "support",
            }),
        }
    }

    fn inner(&self) -> &dyn OnlineRegressor {
        match self {
            Learner::Rfwr(m) => m,
            Learner::Lwpr(m) => m,
            Learner::Issgpr(m) => m,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn OnlineRegressor {
        match self {
            Learner::Rfwr(m) => m,
            Learner::Lwpr(m) => m,
            Learner::Issgpr(m) => m,
        }
    }
}

impl OnlineRegressor for Learner {
    fn name(&self) -> &'static str {
        self.inner().name()
    }
    fn n_in(&self) -> usize {
        self.inner().n_in()
    }
    fn n_out(&self) -> usize {
        self.inner().n_out()
    }
    fn n_receptive_fields(&self) -> usize {
        self.inner().n_receptive_fields()
    }
    fn n_updates(&self) -> u64 {
        self.inner().n_updates()
    }
    fn update(&mut self, x: &[f64], y: &[f64]) -> Result<Option<Vec<f64>>> {
        self.inner_mut().update(x, y)
    }
    fn update_into_slice(&mut self, x: &[f64], y: &[f64], before: &mut [f64]) -> Result<bool> {
        self.inner_mut().update_into_slice(x, y, before)
    }
    fn predict(&self, x: &[f64]) -> Result<Option<Vec<f64>>> {
        self.inner().predict(x)
    }
    fn predict_with_jacobian(&self, x: &[f64]) -> Result<Option<(Vec<f64>, DMatrix<f64>)>> {
        self.inner().predict_with_jacobian(x)
    }
    fn predict_with_confidence(&self, x: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
        self.inner().predict_with_confidence(x)
    }
    fn rf_bytes(&self) -> usize {
        self.inner().rf_bytes()
    }
    fn predict_into_slice(&self, x: &[f64], y: &mut [f64]) -> Result<bool> {
        self.inner().predict_into_slice(x, y)
    }
    fn jacobian_into_slice(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) -> Result<bool> {
        self.inner().jacobian_into_slice(x, y, jac)
    }
}

/// A `Learner` is saved as the learner it holds (header `rfwr` or `lwpr`),
/// so that `Rfwr::load` and `Lwpr::load` read its files, and it loads the
/// files of either; files of the older `any` layout (the enum itself) load
/// too.
impl Persist for Learner {
    const LEARNER: &'static str = "any";

    fn check(&self) -> std::result::Result<(), String> {
        match self {
            Learner::Rfwr(m) => m.check(),
            Learner::Lwpr(m) => m.check(),
            Learner::Issgpr(m) => m.check(),
        }
    }

    fn to_json(&self) -> Result<String> {
        match self {
            Learner::Rfwr(m) => m.to_json(),
            Learner::Lwpr(m) => m.to_json(),
            Learner::Issgpr(m) => m.to_json(),
        }
    }

    fn to_postcard(&self) -> Result<Vec<u8>> {
        match self {
            Learner::Rfwr(m) => m.to_postcard(),
            Learner::Lwpr(m) => m.to_postcard(),
            Learner::Issgpr(m) => m.to_postcard(),
        }
    }

    fn from_json(text: &str) -> Result<Self> {
        let (header, model) = persist::json_parts(text)?;
        persist::check_format(&header, true)?;
        match header.learner.as_str() {
            Rfwr::LEARNER => persist::decode_json_model(model).map(Learner::Rfwr),
            Lwpr::LEARNER => persist::decode_json_model(model).map(Learner::Lwpr),
            Issgpr::LEARNER => persist::decode_json_model(model).map(Learner::Issgpr),
            Self::LEARNER => persist::decode_json_model(model),
            other => Err(wrong_learner(other)),
        }
    }

    fn from_postcard(bytes: &[u8]) -> Result<Self> {
        let (header, rest) = persist::postcard_parts(bytes)?;
        persist::check_format(&header, false)?;
        match header.learner.as_str() {
            Rfwr::LEARNER => persist::decode_postcard_model(rest).map(Learner::Rfwr),
            Lwpr::LEARNER => persist::decode_postcard_model(rest).map(Learner::Lwpr),
            Issgpr::LEARNER => persist::decode_postcard_model(rest).map(Learner::Issgpr),
            Self::LEARNER => persist::decode_postcard_model(rest),
            other => Err(wrong_learner(other)),
        }
    }
}

fn wrong_learner(found: &str) -> LearnError {
    LearnError::WrongLearner {
        found: found.to_string(),
        expected: "rfwr, lwpr or issgpr",
    }
}
