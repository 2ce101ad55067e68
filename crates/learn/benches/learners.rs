//! Criterion benches of one `update` and one `predict` call of each learner,
//! on a model already trained on a whole workload (so the receptive-field
//! count is the one the benchmark CLI reports): `cross2d_c` seed 1 and the
//! 10-input `robot10x4` stream seed 1. Calls cycle over the workload's
//! samples; the model keeps learning during the update bench, which is what
//! an online learner does.

use std::hint::black_box;

use autoreach_learn::workloads::{self, Sample, Workload};
use autoreach_learn::{LearnerKind, Lwpr, OnlineRegressor, Params, Rfwr};
use criterion::{criterion_group, criterion_main, Criterion};

/// Each learner: name, default parameters, constructor.
type Learner = (
    &'static str,
    fn(usize, usize) -> Params,
    fn(Params) -> Box<dyn OnlineRegressor>,
);

fn learners() -> Vec<Learner> {
    vec![
        ("rfwr", Params::rfwr, |p| {
            Box::new(Rfwr::new(p).expect("valid RFWR parameters"))
        }),
        ("lwpr", Params::lwpr, |p| {
            Box::new(Lwpr::new(p).expect("valid LWPR parameters"))
        }),
    ]
}

fn trained(learner: &Learner, wl: &Workload) -> Box<dyn OnlineRegressor> {
    let (name, defaults, build) = learner;
    let kind: LearnerKind = name.parse().expect("a learner name");
    let params = (wl.tune)(kind, defaults(wl.train[0].0.len(), wl.train[0].1.len()));
    let mut model = build(params);
    for (x, y) in &wl.train {
        model.update(x, y).expect("update");
    }
    model
}

fn bench_workload(c: &mut Criterion, wl: &Workload) {
    // Predict on the test set where there is one, else on the stream.
    let queries: &[Sample] = if wl.test.is_empty() {
        &wl.train
    } else {
        &wl.test
    };
    for learner in learners() {
        let mut model = trained(&learner, wl);
        let mut group = c.benchmark_group(format!("{}/{}", wl.name, learner.0));
        let mut i = 0;
        group.bench_function("update", |b| {
            b.iter(|| {
                let (x, y) = &wl.train[i % wl.train.len()];
                i += 1;
                black_box(model.update(black_box(x), black_box(y)).expect("update"))
            })
        });
        let mut j = 0;
        group.bench_function("predict", |b| {
            b.iter(|| {
                let (x, _) = &queries[j % queries.len()];
                j += 1;
                black_box(model.predict(black_box(x)).expect("predict"))
            })
        });
        group.finish();
    }
}

fn benches(c: &mut Criterion) {
    bench_workload(c, &workloads::cross2d_c(1));
    bench_workload(c, &workloads::robot_stream(1));
}

criterion_group!(learner_benches, benches);
criterion_main!(learner_benches);
