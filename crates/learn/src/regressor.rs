//! The one trait every learner implements.

use nalgebra::DMatrix;

use crate::error::{LearnError, Result};

/// An online, spatially localised regressor (paper section 5: "fast, online
/// and spatially localized").
///
/// All inputs and outputs are in user units; normalisation by `norm_in` and
/// `norm_out` happens inside. Every method checks its arguments first and
/// returns a typed error, leaving the model unchanged, on a wrong dimension
/// or a non-finite value.
///
/// A prediction is `None` when no trustworthy receptive field is active
/// above the cutoff: the paper's "null output" (section 5.3), on which the
/// closed loop falls back to the initialization map.
pub trait OnlineRegressor: Send + Sync {
    /// Learner name (`rfwr`, `lwpr`).
    fn name(&self) -> &'static str;

    /// Input dimension.
    fn n_in(&self) -> usize;

    /// Output dimension.
    fn n_out(&self) -> usize;

    /// Number of receptive fields (summed over outputs where each output has
    /// its own set, as in LWPR).
    fn n_receptive_fields(&self) -> usize;

    /// Number of samples learned so far.
    fn n_updates(&self) -> u64;

    /// Learns one sample and returns the prediction the model made at `x`
    /// *before* learning it (prequential), `None` if it had none.
    fn update(&mut self, x: &[f64], y: &[f64]) -> Result<Option<Vec<f64>>>;

    /// Predicts y at x, or `None` (null output).
    fn predict(&self, x: &[f64]) -> Result<Option<Vec<f64>>>;

    /// Predicts y at x together with the analytic Jacobian d y / d x
    /// (n_out x n_in), or `None`.
    fn predict_with_jacobian(&self, x: &[f64]) -> Result<Option<(Vec<f64>, DMatrix<f64>)>>;

    /// Predicts y at x with a per-output confidence (one standard deviation of
    /// the prediction), where the method has one.
    fn predict_with_confidence(&self, x: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
        let _ = x;
        Err(LearnError::Unsupported {
            learner: self.name(),
            what: "confidence bounds",
        })
    }

    /// Memory held by the receptive fields, in bytes (heap payload).
    fn rf_bytes(&self) -> usize;
}
