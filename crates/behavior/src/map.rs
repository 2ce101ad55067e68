//! [`Map`]: a learner typed by its dimensions, for the agent's four maps
//! (forward 4 -> 3, inverse 10 -> 4, initialization 4 -> 12, reachable
//! 3 -> 1). Inputs and outputs are fixed-size nalgebra vectors, so a tick
//! never converts vector -> slice -> `Vec` -> vector; predictions and
//! Jacobians go through the learners' `*_into` methods, which allocate
//! nothing for these small dimensions (RFWR, LWPR). Serialised as the
//! learner itself: checkpoints are unchanged by the wrapper.

use autoreach_learn::{LearnError, Learner, OnlineRegressor};
use nalgebra::{SMatrix, SVector, Vector4};
use serde::{Deserialize, Serialize};

use crate::config::MapConfig;
use crate::error::{BehaviorError, Result};
use crate::open_loop::{Eval, ForwardModel};
use crate::trial::MapStats;

/// A learner mapping `I` inputs to `O` outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Map<const I: usize, const O: usize> {
    learner: Learner,
}

impl<const I: usize, const O: usize> Map<I, O> {
    /// An empty map with the learner `c` describes; `name` (`forward`,
    /// `inverse`, `init`, `reachable`) goes into errors. A configuration
    /// of other dimensions than `I -> O` is a [`BehaviorError::Length`].
    pub fn new(c: &MapConfig, name: &'static str) -> Result<Self> {
        for (what, got, expected) in [
            ("norm_in", c.norm_in.len(), I),
            ("norm_out", c.norm_out.len(), O),
        ] {
            if got != expected {
                return Err(BehaviorError::Length {
                    name: format!("maps.{name}.{what}"),
                    expected,
                    got,
                });
            }
        }
        let learner = Learner::new(c.learner, c.params())
            .map_err(|source| BehaviorError::Learner { map: name, source })?;
        Ok(Self { learner })
    }

    /// The learner.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// The learner, mutable (e.g. to make its fields forget).
    pub fn learner_mut(&mut self) -> &mut Learner {
        &mut self.learner
    }

    /// Samples learned.
    pub fn n_updates(&self) -> u64 {
        self.learner.n_updates()
    }

    /// Samples and receptive fields.
    pub fn stats(&self) -> MapStats {
        MapStats {
            samples: self.learner.n_updates(),
            receptive_fields: self.learner.n_receptive_fields(),
        }
    }

    /// The prediction at `x`, `None` for the null output or a learner
    /// error (values unchecked: callers that need them finite say so).
    pub fn predict(&self, x: &SVector<f64, I>) -> Option<SVector<f64, O>> {
        let mut y = SVector::zeros();
        match self.learner.predict_into(x, &mut y) {
            Ok(true) => Some(y),
            _ => None,
        }
    }

    /// The prediction at `x` and its Jacobian `d y / d x` (O x I), `None`
    /// for the null output or a learner error.
    pub fn jacobian(&self, x: &SVector<f64, I>) -> Option<(SVector<f64, O>, SMatrix<f64, O, I>)> {
        let mut y = SVector::zeros();
        let mut j = SMatrix::zeros();
        match self.learner.jacobian_into(x, &mut y, &mut j) {
            Ok(true) => Some((y, j)),
            _ => None,
        }
    }

    /// Learns `(x, y)`; returns the prediction made at `x` before
    /// (prequential), `None` if it had none.
    pub fn update(
        &mut self,
        x: &SVector<f64, I>,
        y: &SVector<f64, O>,
    ) -> std::result::Result<Option<SVector<f64, O>>, LearnError> {
        let prior = self.learner.update(x.as_slice(), y.as_slice())?;
        Ok(prior
            .filter(|p| p.len() == O)
            .map(|p| SVector::from_column_slice(&p)))
    }
}

/// The arm-head forward map as the open loop inverts it (eqs. 4-5).
impl ForwardModel for Map<4, 3> {
    fn forward_with_jacobian(&self, q: &[f64]) -> Option<Eval> {
        if q.len() != 4 {
            return None;
        }
        self.jacobian(&Vector4::from_column_slice(q))
            .filter(|(y, _)| y.iter().all(|v| v.is_finite()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MapsConfig;
    use nalgebra::{Vector3, Vector4};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_map_answers_and_serialises_as_its_learner() {
        let mut m = Map::<4, 3>::new(&MapsConfig::default().forward, "forward").expect("map");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut priors = 0;
        for _ in 0..400 {
            let q = Vector4::from_fn(|_, _| rng.random_range(-0.2..0.2));
            let y = Vector3::new(q[0] + q[1], q[2] * q[3], q[0] - q[2]);
            // the prequential prior is the learner's own, bit for bit
            let mut twin = m.learner().clone();
            let prior = m.update(&q, &y).expect("finite");
            let expected = twin.update(q.as_slice(), y.as_slice()).expect("finite");
            priors += usize::from(prior.is_some());
            assert_eq!(prior.map(|p| p.as_slice().to_vec()), expected);
        }
        assert!(priors > 100, "{priors} priors");
        let x = Vector4::new(0.05, -0.1, 0.02, 0.1);
        let (y, j) = m.jacobian(&x).expect("trained");
        let (y_l, j_l) = m
            .learner()
            .predict_with_jacobian(x.as_slice())
            .expect("valid")
            .expect("trained");
        assert_eq!(y.as_slice(), &y_l[..]);
        assert_eq!(j.as_slice(), j_l.as_slice());
        assert_eq!(m.predict(&x).expect("trained").as_slice(), &y_l[..]);
        // checkpoints: the wrapper adds nothing to either format
        let bytes = postcard::to_allocvec(&m).expect("postcard");
        assert_eq!(bytes, postcard::to_allocvec(m.learner()).expect("postcard"));
        let json = serde_json::to_string(&m).expect("json");
        assert_eq!(json, serde_json::to_string(m.learner()).expect("json"));
        let back: Map<4, 3> = postcard::from_bytes(&bytes).expect("decodes");
        assert_eq!(back.predict(&x), m.predict(&x));
    }

    #[test]
    fn a_configuration_of_other_dimensions_is_a_typed_error() {
        let e = Map::<3, 1>::new(&MapsConfig::default().forward, "reachable").expect_err("4 -> 3");
        assert_eq!(
            e.to_string(),
            "maps.reachable.norm_in must have 3 elements, got 4"
        );
    }
}
