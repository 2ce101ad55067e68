//! The update against traces recorded from the reference LWPR library.

use super::*;
use crate::workloads::SplitMix64;

/// One trace row: update count, fields, projections summed over fields,
/// the prediction at (0.1, -0.2, 0.3) (0 for none, as the library), and
/// field 1's M_11, alpha_11, h_11 and M_22.
type Row = [f64; 8];

/// Feeds the 3-input stream (splitmix64 seed 42; per sample x_1, x_2,
/// x_3 = range(-1, 1), then y = x_1 - x_2 x_3 + x_3 / 2 + 0.3 x_1^2 +
/// 0.01 (uniform() - 1/2)) and records a row every `every` updates.
fn run(params: Params, steps: usize, every: usize) -> Vec<Row> {
    let mut model = Lwpr::new(params).expect("valid params");
    let mut rng = SplitMix64::new(42);
    let mut rows = Vec::new();
    for t in 1..=steps {
        let x: Vec<f64> = (0..3).map(|_| rng.range(-1.0, 1.0)).collect();
        let y = x[0] - x[1] * x[2] + 0.5 * x[2] + 0.3 * x[0] * x[0] + 0.01 * (rng.uniform() - 0.5);
        model.update(&x, &[y]).expect("valid sample");
        if t % every != 0 {
            continue;
        }
        let sub = &model.subs[0];
        let pred = model
            .predict(&[0.1, -0.2, 0.3])
            .expect("valid x")
            .map_or(0.0, |v| v[0]);
        let m = &sub.fields[0].metric;
        rows.push([
            t as f64,
            sub.fields.len() as f64,
            sub.fields.iter().map(|f| f.n_reg).sum::<usize>() as f64,
            pred,
            m.m[0],
            m.alpha[0],
            m.h[0],
            m.m_at(1, 1),
        ]);
    }
    rows
}

fn parse(text: &str) -> Vec<Row> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|s| s.parse().expect("a number")).collect();
            v.try_into().expect("8 columns")
        })
        .collect()
}

/// The first 8000 updates reproduce the library's trace: counts
/// exactly, numbers within 1e-12 (relative above 1). The two differ
/// only in floating-point rounding (summation order, 1/W products for
/// divisions), measured at 2e-15 after 8000 updates. Measured before
/// the rules were adopted: mean_x starting at the centre moved the
/// prediction by 3e-11 after 300 updates, the meta-learning rules moved
/// alpha and h by up to 3e-4, a wrong error sum and the other pruning
/// rule changed the counts; so 1e-12 is far above rounding and below
/// the smallest departure seen.
fn check(params: Params, trace: &str) {
    let theirs = parse(trace);
    let ours = run(params, 8000, 50);
    assert_eq!(ours.len(), theirs.len());
    // The stream must exercise what the test is about.
    let last = theirs[theirs.len() - 1];
    assert!(last[2] > 2.0 * last[1], "no third projection was added");
    assert!(last[6] != 0.0, "meta learning did not run");
    for (a, b) in ours.iter().zip(&theirs) {
        assert_eq!(a[..3], b[..3], "update {}: counts", b[0]);
        for i in 3..8 {
            let tol = 1e-12 * b[i].abs().max(1.0);
            assert!(
                (a[i] - b[i]).abs() <= tol,
                "update {}, column {i}: {} vs the library's {}",
                b[0],
                a[i],
                b[i]
            );
        }
    }
}

fn meta() -> Params {
    Params {
        meta: true,
        ..Params::lwpr(3, 1)
    }
}

#[test]
fn diagonal_metric_with_meta_learning_follows_the_reference_library() {
    check(
        meta(),
        include_str!("../../tests/data/lwpr_reference_meta_diagonal.csv"),
    );
}

#[test]
fn full_metric_with_meta_learning_follows_the_reference_library() {
    let p = Params {
        metric: MetricKind::Full,
        ..meta()
    };
    check(
        p,
        include_str!("../../tests/data/lwpr_reference_meta_full.csv"),
    );
}

#[test]
fn pruning_follows_the_reference_library() {
    // w_prune 0.5 prunes 4 fields of 90 in this stream (the library's
    // field count 86 against 90 without pruning).
    let p = Params {
        w_prune: 0.5,
        ..meta()
    };
    check(
        p,
        include_str!("../../tests/data/lwpr_reference_meta_prune.csv"),
    );
}
