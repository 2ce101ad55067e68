//! Change-aware forgetting (`adapt.enabled`) on the quick `reaching`
//! protocol (300 trials, the 6 cm marker shift before trial 125,
//! recalibrations before 200 and 250), realistic default world, seed 1.

use autoreach_experiments::job::Job;
use autoreach_experiments::reaching::{ReachingJob, ReachingRecords, ReachingSettings};
use autoreach_experiments::stats::mean;

fn run(adapt: bool) -> ReachingRecords {
    let mut s = ReachingSettings::quick();
    s.setup.agent.adapt.enabled = adapt;
    // the quick shift comes at trial 125, before the default warm-up of
    // 200 forward-map samples ends: scaled by 1/4 like the trials
    s.setup.agent.adapt.forward.detector.warmup = 50.0;
    // and the threshold of ChangeParams' own default (8): the default 12
    // guards 1200 unperturbed trials, a quarter of them need less
    s.setup.agent.adapt.forward.detector.threshold = 8.0;
    let mut job = ReachingJob::new(&s, 1).expect("job");
    while job.done() < job.total() {
        job.step().expect("trial");
    }
    job.records()
}

#[test]
fn the_detectors_find_the_marker_shift_and_the_maps_relearn_faster() {
    let (off, on) = (run(false), run(true));
    let shift = on.settings.shift_at;
    // off: no detector, no alarm columns
    assert_eq!(off.alarms_before(on.settings.trials), None);
    // no alarm of either map before the shift: the errors of a map that
    // learns on an unchanged body are not evidence of a change
    assert_eq!(on.alarms_before(shift), Some([0, 0]));
    // the forward map's detector finds the shift within 20 trials (its
    // errors grow several fold: 3 capped samples pass the threshold 8; on
    // this seed the first alarm comes 15-20 trials after it, since the
    // shift's error depends on where the targets fall)
    let fwd_after = |t: u64| on.alarms_before(t).expect("on")[0];
    assert!(fwd_after(shift + 20) >= 1, "no alarm after the shift");
    // the trials before the shift are unchanged: no alarm, no forgetting
    assert_eq!(on.trials[..shift as usize], off.trials[..shift as usize]);
    // and the ballistic error from 25 trials after the shift on (once the
    // detector has fired, through both recalibrations) is lower with the
    // option on: relearning is faster. Over the last 50 trials alone one
    // seed's few samples can go either way (here 6.8 px off, 7.1 on)
    let late = |r: &ReachingRecords| {
        let v: Vec<f64> = r.trials[shift as usize + 25..]
            .iter()
            .filter_map(|t| t.ballistic_error_px)
            .collect();
        mean(&v).expect("ballistic errors")
    };
    let (a, b) = (late(&off), late(&on));
    assert!(
        b < a,
        "mean ballistic error from 25 trials after the shift: off {a:.2} px, on {b:.2} px"
    );
}
