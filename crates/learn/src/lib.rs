//! # autoreach-learn
//!
//! Online locally weighted regression for robot learning, the learners on
//! which every map of autoreach stands (Jamone et al. 2012, section 5: the
//! arm-head forward map, the visuo-arm inverse map, the initialization map and
//! the reachable-space map).
//!
//! - [`Rfwr`]: Receptive Field Weighted Regression (Schaal & Atkeson 1998),
//!   the learner the paper used; receptive fields shared across outputs.
//! - [`Lwpr`]: Locally Weighted Projection Regression (Vijayakumar, D'Souza &
//!   Schaal 2005); incremental PLS per field, one field set per output,
//!   confidence bounds.
//! - [`Issgpr`]: Incremental Sparse Spectrum Gaussian Process Regression
//!   (Gijsberts & Metta 2013); random Fourier features, a fixed O(D^2)
//!   update, exact Jacobian and predictive variance.
//!
//! All three implement [`OnlineRegressor`]: `update(x, y)` returns the prediction
//! made before the update, `predict(x)` returns `None` when no trustworthy
//! receptive field is active (the paper's "null output"), and
//! `predict_with_jacobian(x)` gives the analytic d y / d x. All save and
//! load as JSON or postcard through [`Persist`]. Parameters live in one
//! [`Params`] struct with each reference's defaults.
//!
//! Learn a 2-D function, predict, save and load:
//!
//! ```
//! use autoreach_learn::{Learner, LearnerKind, OnlineRegressor, Params, Persist};
//! # fn main() -> Result<(), autoreach_learn::LearnError> {
//! let f = |a: f64, b: f64| a * b + a.sin();
//! let params = Params::lwpr(2, 1).with_init_d(4.0);
//! let mut model = Learner::new(LearnerKind::Lwpr, params)?;
//! for i in 0..4000 {
//!     let (a, b) = ((i % 63) as f64 / 31.0 - 1.0, (i % 37) as f64 / 18.0 - 1.0);
//!     model.update(&[a, b], &[f(a, b)])?;
//! }
//! let y = model.predict(&[0.3, -0.2])?.expect("inside the data");
//! assert!((y[0] - f(0.3, -0.2)).abs() < 0.05);
//! let path = std::env::temp_dir().join("autoreach-learn-front-page.json");
//! model.save(&path)?;
//! assert_eq!(Learner::load(&path)?.predict(&[0.3, -0.2])?, Some(y));
//! # Ok(()) }
//! ```
//!
//! `examples/learn_csv.rs` learns a CSV file of your own (`cargo run
//! --release -p autoreach-learn --example learn_csv -- data.csv 2`).
//!
//! [`ChangeDetector`] (module `change`) tells from a learner's own
//! prediction errors that the function it tracks changed, for change-aware
//! forgetting with [`Rfwr::forget_active`].
//!
//! [`mod@bench`] is the evaluation harness of `autoreach bench learners`: a
//! learner trained and scored (nMSE, CPU time per call) on a built-in
//! workload or on CSV data, with a parameter file merged over its defaults.
//!
//! Modules: `params` (parameters and their ranges), `kernel` and `metric`
//! (activation, distance metric and its gradient adaptation, shared),
//! `rfwr`, `lwpr` (a folder: receptive field, per-output fields, update,
//! query, files), `issgpr` (the learners), `persist` (file formats), `error`,
//! `workloads` and `csv_data` (benchmark data), `bench`.
// Small dense linear algebra reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod change;
pub mod csv_data;
mod error;
mod issgpr;
mod kernel;
mod learner;
mod lwpr;
mod metric;
mod params;
mod persist;
mod regressor;
mod rfwr;
pub mod workloads;

pub use change::{ChangeDetector, ChangeParams, Verdict};
pub use error::{LearnError, Result};
pub use issgpr::{Issgpr, IssgprParams};
pub use learner::{Learner, LearnerKind};
pub use lwpr::Lwpr;
pub use params::{Kernel, MetricKind, Params};
pub use persist::{Persist, FORMAT_TAG, FORMAT_VERSION, OLDEST_JSON_VERSION};
pub use regressor::OnlineRegressor;
pub use rfwr::Rfwr;
