//! The models the agent's controllers consult: [`Models`] holds the four
//! learned maps and the [`Strategy`] that says whether they are used and
//! trained (the paper's agent) or the nominal model stands in for the
//! forward and inverse maps and nothing learns (the analytic baseline,
//! [`crate::Agent::analytic`]). The only place that tells the two apart.

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::adapt::MapAdapter;
use crate::analytic::NominalModel;
use crate::closed_loop::{ClosedLoopController, InitMap, InverseMap, Source};
use crate::config::MapsConfig;
use crate::error::Result;
use crate::map::Map;
use crate::open_loop::{ForwardModel, InversionStatus, Inverter};
use crate::reachable::ReachableMap;
use crate::residual::{Corrected, Residual};
use crate::trial::AllMapStats;

/// Learned maps or the nominal model.
#[derive(Debug, Clone)]
pub(crate) enum Strategy {
    /// The learned maps answer and learn (the paper).
    Learned,
    /// The nominal model answers for the forward and inverse maps; no map
    /// learns or is used.
    Nominal(Box<NominalModel>),
}

/// Serialised as the `Option<NominalModel>` it replaced (checkpoints).
impl Serialize for Strategy {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Strategy::Learned => None::<&NominalModel>,
            Strategy::Nominal(m) => Some(&**m),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Strategy {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(match Option::<NominalModel>::deserialize(d)? {
            Some(m) => Strategy::Nominal(Box::new(m)),
            None => Strategy::Learned,
        })
    }
}

/// The four maps and the strategy that uses them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Models {
    /// The arm-head forward map `q_head = fwd(q_arm)`.
    pub(crate) forward: Map<4, 3>,
    /// The visuo-arm inverse map.
    pub(crate) inverse: InverseMap,
    /// The initialization map.
    pub(crate) init: InitMap,
    /// The reachable-space map.
    pub(crate) reachable: ReachableMap,
    /// The forward map's fast global correction (option).
    pub(crate) residual: Option<Residual>,
    strategy: Strategy,
}

impl Models {
    /// Empty learned maps; `ones`: the entries of the all-ones fall-back.
    /// `residual`: the forward map's correction, none for none.
    pub(crate) fn new(m: &MapsConfig, ones: f64, residual: Option<Residual>) -> Result<Self> {
        Ok(Self {
            forward: Map::new(&m.forward, "forward")?,
            inverse: InverseMap::new(&m.inverse)?,
            init: InitMap::new(&m.init, ones)?,
            reachable: ReachableMap::new(&m.reachable)?,
            residual,
            strategy: Strategy::Learned,
        })
    }

    /// From now on `model` answers and nothing learns.
    pub(crate) fn use_nominal(&mut self, model: NominalModel) {
        self.strategy = Strategy::Nominal(Box::new(model));
    }

    /// The nominal model, under that strategy.
    pub(crate) fn nominal(&self) -> Option<&NominalModel> {
        match &self.strategy {
            Strategy::Learned => None,
            Strategy::Nominal(m) => Some(m),
        }
    }

    /// Whether the maps learn.
    pub(crate) fn learns(&self) -> bool {
        matches!(self.strategy, Strategy::Learned)
    }

    /// `f` of the forward model `fwd(q_arm) -> q_head` in use (the
    /// learned map with its correction, if any, or the nominal model).
    pub(crate) fn with_forward<R>(&self, f: impl FnOnce(&dyn ForwardModel) -> R) -> R {
        match (&self.strategy, &self.residual) {
            (Strategy::Learned, Some(residual)) => f(&Corrected {
                map: &self.forward,
                residual,
            }),
            (Strategy::Learned, None) => f(&self.forward),
            (Strategy::Nominal(m), _) => f(&**m),
        }
    }

    /// Eq. 3's posture for head target `q_head` from arm posture `q_c`
    /// before clamping: (posture, alpha, inversion status). `qs`: the
    /// noisy synergy q~S, `seed`: the synergy without noise (a second warm
    /// start), `alpha`: alpha(N) for the forward map's samples. Learned:
    /// `alpha q~S + (1 - alpha) q^N`, q~S alone without a map or an
    /// answer. Nominal: the model's inversion alone (alpha 0), the
    /// synergy where it has none.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn open_loop_posture(
        &self,
        inverter: &Inverter,
        qs: Vector4<f64>,
        seed: Vector4<f64>,
        alpha: f64,
        q_head: &Vector3<f64>,
        q_c: &Vector4<f64>,
        lo: &Vector4<f64>,
        hi: &Vector4<f64>,
    ) -> (Vector4<f64>, f64, Option<InversionStatus>) {
        match &self.strategy {
            Strategy::Nominal(m) => {
                match inverter.invert_seeded(&**m, q_head, q_c, lo, hi, &[seed]) {
                    Some(inv) => (inv.q, 0.0, Some(inv.status)),
                    None => (seed, 1.0, None),
                }
            }
            Strategy::Learned if self.forward.n_updates() == 0 => (qs, 1.0, None),
            Strategy::Learned => {
                match self.with_forward(|f| inverter.invert_seeded(f, q_head, q_c, lo, hi, &[seed]))
                {
                    Some(inv) => (qs * alpha + inv.q * (1.0 - alpha), alpha, Some(inv.status)),
                    None => (qs, 1.0, None),
                }
            }
        }
    }

    /// Eq. 9 (or 10) for visual error `x` with the learned maps, or the
    /// nominal law.
    pub(crate) fn closed_loop_command(
        &self,
        closed: &ClosedLoopController,
        stalled: bool,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        x: &Vector3<f64>,
    ) -> (Vector4<f64>, Source) {
        match &self.strategy {
            Strategy::Learned if stalled => closed.init_command(&self.init, q_arm, x),
            Strategy::Learned => closed.command(&self.inverse, &self.init, q_arm, q_head, x),
            Strategy::Nominal(m) => closed.nominal_command(m, q_arm, q_head, x),
        }
    }

    /// The hand fixated at arm and head encoders `(q_arm, q_head)`: the
    /// forward map (after `adapt`, if on) and, when `reachable`, the
    /// reachable map learn; the nominal model only answers. Returns the
    /// forward model's error before the update (mean absolute over the 3
    /// head joints, deg), `None` without a prediction.
    pub(crate) fn learn_fixated_hand(
        &mut self,
        adapt: Option<&mut MapAdapter>,
        norm_out: &[f64],
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        reachable: bool,
    ) -> Option<f64> {
        let prior = match &self.strategy {
            Strategy::Nominal(m) => m.head_for_arm(q_arm),
            Strategy::Learned => {
                // a keeping correction leaves the map only what it does
                // not take itself
                let target = match &self.residual {
                    Some(r) => r.map_target(q_arm, q_head),
                    None => *q_head,
                };
                if let Some(a) = adapt {
                    a.before_update(&mut self.forward, q_arm, &target, norm_out);
                }
                let prior = self.forward.update(q_arm, &target).ok().flatten();
                if reachable {
                    let _ = self.reachable.train(q_head, true);
                }
                match (&mut self.residual, prior) {
                    // the correction learns the map's error, and the
                    // robot's prior is the corrected one
                    (Some(r), Some(p)) => {
                        let used = if r.active() { p + r.value(q_arm) } else { p };
                        r.update(q_arm, &(q_head - p));
                        Some(used)
                    }
                    _ => prior,
                }
            }
        };
        prior.map(|p| {
            p.iter()
                .zip(q_head.iter())
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                .to_degrees()
                / 3.0
        })
    }

    /// A pair of frames (section 5.3): the inverse map (when `inverse`,
    /// after `adapt`, if on) learns that moving the arm by `dq` from
    /// `(q_arm, q_head)` moved the hand by `dx`, the initialization map
    /// when `|dx|` exceeds
    /// `broyden_min_dx` (px). Learner errors skip the sample.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn learn_pair(
        &mut self,
        inverse: bool,
        adapt: Option<&mut MapAdapter>,
        norm_out: &[f64],
        broyden_min_dx: f64,
        q_arm: &Vector4<f64>,
        q_head: &Vector3<f64>,
        dx: &Vector3<f64>,
        dq: &Vector4<f64>,
    ) {
        if !self.learns() {
            return;
        }
        if inverse {
            if let Some(a) = adapt {
                let input = crate::closed_loop::inverse_input(q_arm, q_head, dx);
                a.before_update(&mut self.inverse.model, &input, dq, norm_out);
            }
            let _ = self.inverse.train(q_arm, q_head, dx, dq);
        }
        if dx.norm() > broyden_min_dx {
            let _ = self.init.train(q_arm, dx, dq);
        }
    }

    /// A target at head configuration `q_head` shown out of reach: the
    /// reachable map learns `(q_head, 0)`.
    pub(crate) fn learn_unreachable(&mut self, q_head: &Vector3<f64>) -> bool {
        self.learns() && self.reachable.train(q_head, false).is_ok()
    }

    /// Samples and receptive fields of every map.
    pub(crate) fn stats(&self) -> AllMapStats {
        AllMapStats {
            forward: self.forward.stats(),
            inverse: self.inverse.model.stats(),
            init: self.init.model.stats(),
            reachable: self.reachable.model.stats(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use autoreach_robot::BodyDescription;

    #[test]
    fn the_strategy_serialises_as_the_option_it_replaced() {
        let model = NominalModel::new(BodyDescription::james());
        let cases = [
            (Strategy::Learned, None),
            (Strategy::Nominal(Box::new(model.clone())), Some(model)),
        ];
        for (s, o) in cases {
            let bytes = postcard::to_allocvec(&s).expect("postcard");
            assert_eq!(bytes, postcard::to_allocvec(&o).expect("postcard"));
            let json = serde_json::to_string(&s).expect("json");
            assert_eq!(json, serde_json::to_string(&o).expect("json"));
            let back: Strategy = postcard::from_bytes(&bytes).expect("decodes");
            let back = match back {
                Strategy::Learned => None,
                Strategy::Nominal(m) => Some(*m),
            };
            assert_eq!(back, o);
        }
    }
}
