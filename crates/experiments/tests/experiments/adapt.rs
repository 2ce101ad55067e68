//! Change-aware forgetting (`adapt.enabled`) on the quick `reaching`
//! protocol (300 trials, the 6 cm marker shift before trial 125,
//! recalibrations before 200 and 250), realistic default world, seed 1.

use autoreach_behavior::AgentConfig;
use autoreach_experiments::job::Job;
use autoreach_experiments::reaching::{ReachingJob, ReachingRecords, ReachingSettings};
use autoreach_experiments::stats::mean;

/// The records of a whole job on seed 1.
fn records(s: &ReachingSettings) -> ReachingRecords {
    let mut job = ReachingJob::new(s, 1).expect("job");
    while job.done() < job.total() {
        job.step().expect("trial");
    }
    job.records()
}

fn run(adapt: bool) -> ReachingRecords {
    let mut s = ReachingSettings::quick();
    s.setup.agent.adapt.enabled = adapt;
    // the quick shift comes at trial 125, before the default warm-up of
    // 200 forward-map samples ends: scaled by 1/4 like the trials
    s.setup.agent.adapt.forward.detector.warmup = 50.0;
    // and the threshold of ChangeParams' own default (8): the default 12
    // guards 1200 unperturbed trials, a quarter of them need less
    s.setup.agent.adapt.forward.detector.threshold = 8.0;
    records(&s)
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

/// `trials` trials of the run loop in the realistic default world, seed 1,
/// the 6 cm marker shift before trial 500, the agent's config set by
/// `configure`: each trial's forward-map prior error (deg).
fn forward_errors(trials: u64, configure: impl Fn(&mut AgentConfig)) -> Vec<Option<f64>> {
    use autoreach_behavior::Agent;
    use autoreach_robot::{Body, SimHumanoid};
    use autoreach_runtime::lifelong::{next_trial, RunProgress, RunSettings};
    let mut config = AgentConfig::default();
    configure(&mut config);
    let mut body = SimHumanoid::james(1);
    let mut agent = Agent::new(config, &body.info(), 1).expect("agent");
    let schedule =
        "[[perturbations]]\ntrial = 500\nkind = \"marker_shift\"\noffset_m = [0.0, 0.0, 0.06]\n";
    let settings = RunSettings {
        trials,
        seed: 1,
        perturbations: autoreach_runtime::schedule::from_toml(schedule, 1).expect("schedule"),
        ..RunSettings::default()
    };
    let mut p = RunProgress::new(settings, body.time());
    (0..trials)
        .map(|_| {
            next_trial(&mut body, &mut agent, &mut p, &mut Default::default())
                .expect("trial")
                .fwd_error_before_update_deg
        })
        .collect()
}

/// The mean of the errors there are.
fn mean_of(v: &[Option<f64>]) -> f64 {
    mean(&v.iter().flatten().copied().collect::<Vec<_>>()).expect("errors")
}

#[test]
fn the_forward_correction_takes_the_marker_shift_faster_than_the_map() {
    let off = forward_errors(550, |_| {});
    let on = forward_errors(550, |c| c.adapt.residual_forgetting = Some(0.95));
    // mean prior error over trials `r`, off and on
    let window = |r: std::ops::Range<usize>| (mean_of(&off[r.clone()]), mean_of(&on[r]));
    // before the shift the gate keeps the correction mostly out of use:
    // the last 100 trials' error within 25% of the map's alone (measured
    // 0.43 against 0.39 deg: now and then the gate lets a fit to the
    // young map's structure in)
    let (a, b) = window(400..500);
    assert!(
        b < 1.25 * a,
        "before the shift: off {a:.2} deg, on {b:.2} deg"
    );
    // the 50 trials after it: the correction learns the shift's smooth
    // part within a few dozen trials, the map's fields one sample each
    // (measured 1.58 against 2.62 deg; 0.8 leaves room for another
    // stream of targets)
    let (a, b) = window(500..550);
    assert!(
        b < 0.8 * a,
        "after the shift: off {a:.2} deg, on {b:.2} deg"
    );
}

#[test]
fn a_quadratic_correction_that_keeps_its_part_leaves_the_map_less_to_relearn() {
    // the lifelong config's correction (forgetting 0.97, the quadratic
    // terms, the map learning what the correction leaves) against the
    // affine one that hands its part back, both with the same forgetting
    let handing_back = forward_errors(650, |c| c.adapt.residual_forgetting = Some(0.97));
    let keeping = forward_errors(650, |c| {
        c.adapt.residual_forgetting = Some(0.97);
        c.adapt.residual_degree = 2;
        c.adapt.residual_keep = true;
    });
    let w = |r: std::ops::Range<usize>| (mean_of(&handing_back[r.clone()]), mean_of(&keeping[r]));
    // before the shift both are mostly out of use; the keeping one, when
    // the gate lets it in, moves the map's targets a little (measured 0.45
    // against 0.40 deg over the last 100 trials)
    let (a, b) = w(400..500);
    assert!(
        b < 1.25 * a,
        "before the shift: {a:.2} deg handing back, {b:.2} keeping"
    );
    // once the corrections are in use (10 trials after the shift), the
    // map that keeps learning the whole change drags the sum along; the
    // one left with only the rest does not (measured 1.03 against 1.52
    // deg up to trial 550, 0.50 against 0.67 over the next 100; seeds 1-10
    // of `reaching` with the other lifelong options: ballistic RMSE 6.1
    // against 12.2 px at 550)
    for r in [510..550, 550..650] {
        let (a, b) = w(r.clone());
        assert!(
            b < 0.85 * a,
            "trials {r:?}: {a:.2} deg handing back, {b:.2} keeping"
        );
    }
}

/// The paper's protocol up to 25 trials after the 6 cm marker shift (no
/// recalibrations), realistic default world, seed 1, a missed ballistic
/// motion sampled (`adapt.ballistic_sample_px = 10`) or not.
fn shifted(sampled: bool) -> ReachingRecords {
    let mut s = ReachingSettings::paper();
    s.trials = 525;
    s.recalibrations.clear();
    s.ballistic_stages = vec![500, 525];
    s.closed_loop_stages.clear();
    s.capture_trials.clear();
    s.setup.agent.adapt.ballistic_sample_px = sampled.then_some(10.0);
    records(&s)
}

#[test]
fn sampling_missed_ballistic_motions_relearns_the_shift_faster_and_costs_nothing_before() {
    let (off, on) = (shifted(false), shifted(true));
    let rmse = |r: &ReachingRecords, stage: u64| {
        r.probe(stage, false).and_then(|p| p.rmse()).expect("probe")
    };
    // before the shift the extra samples (the young maps' misses) leave
    // the ballistic error where it was: measured 3.8 px against 4.5 (seeds
    // 1-10: 3.22 against 3.23 on average)
    let (a, b) = (rmse(&off, 500), rmse(&on, 500));
    assert!(b < 1.25 * a, "RMSE at 500: off {a:.1} px, on {b:.1} px");
    // 25 trials after it, the trials' misses have taught the forward map
    // twice as often where it is wrong: measured 10.3 px against 33.7 (all
    // of seeds 1-10 lower, 10-33 px against 26-64)
    let (a, b) = (rmse(&off, 525), rmse(&on, 525));
    assert!(b < 0.6 * a, "RMSE at 525: off {a:.1} px, on {b:.1} px");
    // and the detour costs no reach
    let rate = |r: &ReachingRecords| r.success_rate_from(25).expect("trials");
    assert!(
        rate(&on) >= rate(&off) - 0.01,
        "success {} against {}",
        rate(&on),
        rate(&off)
    );
}
