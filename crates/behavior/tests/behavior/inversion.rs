//! The inversion of eqs. 4-5 with a perfect forward map: the simulator's
//! ground-truth arm-head kinematics wrapped as an `OnlineRegressor`.

use autoreach_behavior::config::OpenLoopConfig;
use autoreach_behavior::open_loop::{InversionStatus, Inverter, Synergies};
use autoreach_learn::{OnlineRegressor, Result as LearnResult};
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{Body, BodyDescription, SimHumanoid};
use nalgebra::{DMatrix, Vector3, Vector4};

/// Ground truth `q_head = fwd(q_arm)`: the head encoders that fixate the
/// hand marker, with a central-difference Jacobian.
struct TrueForward {
    body: BodyDescription,
}

impl TrueForward {
    fn eval(&self, q: &[f64]) -> Option<Vector3<f64>> {
        let motor = self.body.decode_arm(&Vector4::from_column_slice(q));
        let p = self.body.marker_position(&motor);
        let h = self.body.head.fixate(&p).ok()?;
        Some(self.body.encode_head(&h))
    }
}

impl OnlineRegressor for TrueForward {
    fn name(&self) -> &'static str {
        "truth"
    }
    fn n_in(&self) -> usize {
        4
    }
    fn n_out(&self) -> usize {
        3
    }
    fn n_receptive_fields(&self) -> usize {
        0
    }
    fn n_updates(&self) -> u64 {
        1_000_000
    }
    fn update(&mut self, _x: &[f64], _y: &[f64]) -> LearnResult<Option<Vec<f64>>> {
        Ok(None)
    }
    fn predict(&self, x: &[f64]) -> LearnResult<Option<Vec<f64>>> {
        Ok(self.eval(x).map(|y| y.as_slice().to_vec()))
    }
    fn predict_with_jacobian(&self, x: &[f64]) -> LearnResult<Option<(Vec<f64>, DMatrix<f64>)>> {
        let Some(y) = self.eval(x) else {
            return Ok(None);
        };
        let h = 1e-6;
        let mut j = DMatrix::zeros(3, 4);
        for i in 0..4 {
            let (mut a, mut b) = (x.to_vec(), x.to_vec());
            a[i] += h;
            b[i] -= h;
            let (Some(ya), Some(yb)) = (self.eval(&a), self.eval(&b)) else {
                return Ok(None);
            };
            for k in 0..3 {
                j[(k, i)] = (ya[k] - yb[k]) / (2.0 * h);
            }
        }
        Ok(Some((y.as_slice().to_vec(), j)))
    }
    fn rf_bytes(&self) -> usize {
        0
    }
}

fn setup() -> (
    TrueForward,
    Inverter,
    Vector4<f64>,
    Vector4<f64>,
    Vector4<f64>,
) {
    let sim = SimHumanoid::james(0);
    let info = sim.info();
    let lo = Vector4::from_fn(|i, _| info.arm_ranges[i].min());
    let hi = Vector4::from_fn(|i, _| info.arm_ranges[i].max());
    let q_c = Vector4::new(-30f64, 30.0, 0.0, 50.0).map(f64::to_radians);
    let map = TrueForward {
        body: sim.description().clone(),
    };
    (map, Inverter::new(&OpenLoopConfig::default()), q_c, lo, hi)
}

fn inside(q: &Vector4<f64>, lo: &Vector4<f64>, hi: &Vector4<f64>) -> bool {
    (0..4).all(|i| q[i] >= lo[i] && q[i] <= hi[i])
}

/// Iteration budget: warm start + closest point + ALM outer x inner.
fn budget(inv: &Inverter) -> usize {
    inv.warm_iterations + inv.max_inner * (inv.max_outer + 1)
}

#[test]
fn perfect_map_inversion_hits_the_table1_targets_within_eps() {
    let (map, inv, q_c, lo, hi) = setup();
    let body = map.body.clone();
    let reacher = Reacher::new(&body, ReachOptions::default());
    let info = SimHumanoid::james(0).info();
    let synergies = Synergies::new(&OpenLoopConfig::default(), &info);
    for (k, target) in body.task.ballistic_probes.iter().enumerate() {
        // as the agent does: the nearest synergy is a second warm start
        let seed = synergies.nearest(target);
        let r = inv
            .invert_seeded(&map, target, &q_c, &lo, &hi, &[seed])
            .expect("the true map is never null here");
        assert!(
            inside(&r.q, &lo, &hi),
            "target {k} outside the joint box: {:?}",
            r.q
        );
        assert!(r.iterations <= budget(&inv));
        let ik = reacher.reach_head(target);
        if ik.residual > 1e-3 {
            // Table 1's 8th configuration is 3.4 mm beyond the folded arm
            // (elbow at its limit): no exact solution, the closest point
            assert!(
                matches!(r.status, InversionStatus::Relaxed(_)),
                "target {k}: {r:?}"
            );
            continue;
        }
        // eq. 5 with the solver's stopping slack (Exact means <= 1.05 eps)
        assert_eq!(r.status, InversionStatus::Exact, "target {k}: {r:?}");
        assert!(r.residual <= 1.05e-4, "target {k}: {}", r.residual);
        // eq. 4: no farther from q_C than the ground-truth IK's own posture
        // (some other solution); 2% slack for the eps-ball tolerance
        let d = (r.q - q_c).norm();
        let d_ik = (ik.q_arm - q_c).norm();
        assert!(
            d <= 1.02 * d_ik + 1e-3,
            "target {k}: |q - q_C| {d} vs IK {d_ik}"
        );
    }
}

#[test]
fn unreachable_target_returns_the_closest_point_in_bounded_iterations() {
    let (map, inv, q_c, lo, hi) = setup();
    let body = map.body.clone();
    // vergence -12 deg (encoder): fixating about 0.5 m away, beyond the arm
    let target = Vector3::new(-12f64, 40.0, 0.0).map(f64::to_radians);
    let reacher = Reacher::new(&body, ReachOptions::default());
    assert!(!reacher.reach_head(&target).reachable);
    let r = inv.invert(&map, &target, &q_c, &lo, &hi).expect("solution");
    let InversionStatus::Relaxed(eps) = r.status else {
        panic!("unreachable target reported exact: {r:?}");
    };
    assert!(eps > 1e-4 && (eps - r.residual).abs() < 1e-12);
    assert!(inside(&r.q, &lo, &hi));
    assert!(r.iterations <= budget(&inv), "{} iterations", r.iterations);
    // a local minimum of the distance over the box: no posture within 0.05
    // rad (on a deterministic grid of directions) is closer by more than
    // 1e-4 rad of head angle (the solver's tolerance scale)
    for a in 0..3u32 {
        for b in 0..3u32 {
            for c in 0..3u32 {
                for d in 0..3u32 {
                    let step = Vector4::new(
                        f64::from(a) - 1.0,
                        f64::from(b) - 1.0,
                        f64::from(c) - 1.0,
                        f64::from(d) - 1.0,
                    ) * 0.05;
                    let q = Vector4::from_fn(|i, _| (r.q[i] + step[i]).clamp(lo[i], hi[i]));
                    if let Some(y) = map.eval(q.as_slice()) {
                        let res = (y - target).norm();
                        assert!(
                            res > r.residual - 1e-4,
                            "closer at {q:?}: {res} < {}",
                            r.residual
                        );
                    }
                }
            }
        }
    }
}
