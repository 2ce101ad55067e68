//! The one trait every learner implements.

use nalgebra::{DMatrix, SMatrix, SVector};

use crate::error::{check_sample_len, LearnError, Result};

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

    /// [`OnlineRegressor::update`] with the prediction before the update
    /// written into `before` (length n_out): `Ok(true)` with it written,
    /// `Ok(false)` if there was none (`before` unspecified; the sample is
    /// learned all the same). The same model afterwards, bit for bit. LWPR
    /// allocates nothing here; the default goes through `update`.
    fn update_into_slice(&mut self, x: &[f64], y: &[f64], before: &mut [f64]) -> Result<bool> {
        check_sample_len("before", before.len(), self.n_out())?;
        Ok(match self.update(x, y)? {
            Some(v) => {
                before.copy_from_slice(&v);
                true
            }
            None => false,
        })
    }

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

    /// [`OnlineRegressor::predict`] into `y` (length n_out): `Ok(true)` with
    /// y written, `Ok(false)` for the null output (y unspecified). The same
    /// numbers, bit for bit. RFWR and LWPR allocate nothing for small
    /// dimensions (n_in, n_out <= 16); the default goes through `predict`.
    fn predict_into_slice(&self, x: &[f64], y: &mut [f64]) -> Result<bool> {
        check_sample_len("y", y.len(), self.n_out())?;
        Ok(match self.predict(x)? {
            Some(v) => {
                y.copy_from_slice(&v);
                true
            }
            None => false,
        })
    }

    /// [`OnlineRegressor::predict_with_jacobian`] into `y` (n_out) and `jac`
    /// (n_out x n_in, column-major as nalgebra); `Ok(false)` for the null
    /// output. The same numbers, bit for bit. RFWR and LWPR allocate
    /// nothing for n_in, n_out <= 16; the default goes through
    /// `predict_with_jacobian`.
    fn jacobian_into_slice(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) -> Result<bool> {
        check_sample_len("y", y.len(), self.n_out())?;
        check_sample_len("jacobian", jac.len(), self.n_out() * self.n_in())?;
        Ok(match self.predict_with_jacobian(x)? {
            Some((v, j)) => {
                y.copy_from_slice(&v);
                jac.copy_from_slice(j.as_slice());
                true
            }
            None => false,
        })
    }

    /// [`OnlineRegressor::predict_into_slice`] with fixed-size nalgebra
    /// vectors (I = n_in, O = n_out, else a dimension error), for the small
    /// maps of the closed loop.
    fn predict_into<const I: usize, const O: usize>(
        &self,
        x: &SVector<f64, I>,
        y: &mut SVector<f64, O>,
    ) -> Result<bool>
    where
        Self: Sized,
    {
        self.predict_into_slice(x.as_slice(), y.as_mut_slice())
    }

    /// [`OnlineRegressor::jacobian_into_slice`] with fixed-size nalgebra
    /// types: y (O) and d y / d x (O x I).
    fn jacobian_into<const I: usize, const O: usize>(
        &self,
        x: &SVector<f64, I>,
        y: &mut SVector<f64, O>,
        jac: &mut SMatrix<f64, O, I>,
    ) -> Result<bool>
    where
        Self: Sized,
    {
        self.jacobian_into_slice(x.as_slice(), y.as_mut_slice(), jac.as_mut_slice())
    }
}
