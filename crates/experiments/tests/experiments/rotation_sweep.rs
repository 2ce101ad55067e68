//! The rotation sweep: eq. 1's gaze fails under a 90 deg rotation of the
//! visual space, the learned gaze law does not, and the job resumes from a
//! checkpoint to the same records.

use autoreach_behavior::config::GazeLaw;
use autoreach_experiments::job;
use autoreach_experiments::rotation_sweep::{RotationSweepJob, RotationSweepSettings};
use autoreach_runtime::checkpoint::Checkpointer;

fn small() -> RotationSweepSettings {
    RotationSweepSettings {
        train_trials: 80,
        angles_deg: vec![0.0, 90.0],
        trials_per_angle: 30,
        ..RotationSweepSettings::quick()
    }
}

#[test]
fn the_learned_gaze_law_survives_a_90_degree_rotation_and_eq1_does_not() {
    let s = small();
    let r = job::drive(RotationSweepJob::new(&s, 1).expect("job"), None, &|_, _| {})
        .expect("runs")
        .records();
    assert_eq!(r.points.len(), 4);
    let at = |law, angle: f64| {
        r.points
            .iter()
            .find(|p| p.law == law && p.angle_deg == angle)
            .expect("point")
    };
    // 80 trials train both laws' maps past their growth: without a
    // rotation both reach (>= 0.8: the maps are young, a few reaches still
    // time out)
    for law in [GazeLaw::Diagonal, GazeLaw::Learned] {
        assert!(
            at(law, 0.0).success_rate() >= 0.8,
            "{law:?}: {:?}",
            at(law, 0.0)
        );
    }
    // at 90 deg eq. 1's gain is at right angles to the error: its loop
    // circles and loses the target, so hardly a trial fixates
    let d = at(GazeLaw::Diagonal, 90.0);
    assert!(d.not_fixated >= 25 && d.success_rate() <= 0.1, "{d:?}");
    // the learned law relearns its image Jacobian within the first
    // fixations: it fixates every target and reaches most (the inverse
    // map adapts to the rotated image at the same time)
    let l = at(GazeLaw::Learned, 90.0);
    assert!(l.not_fixated <= 1 && l.success_rate() >= 0.8, "{l:?}");
}

#[test]
fn a_resumed_sweep_gives_the_same_records() {
    let s = RotationSweepSettings {
        train_trials: 20,
        angles_deg: vec![-45.0, 90.0],
        trials_per_angle: 6,
        ..RotationSweepSettings::quick()
    };
    let whole = job::drive(RotationSweepJob::new(&s, 2).expect("job"), None, &|_, _| {})
        .expect("runs")
        .records();
    let dir = std::env::temp_dir().join(format!("autoreach-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // checkpoint every 7 trials, stop after 30 (inside the first law's
    // last angle, a trained copy held), load the one at 28, finish
    let ckpt = Checkpointer::new(dir.join("state.bin"), 7);
    let mut j = RotationSweepJob::new(&s, 2).expect("job");
    use autoreach_experiments::job::Job;
    while j.done() < 30 {
        j.step().expect("step");
        if ckpt.due(j.done()) {
            ckpt.save(RotationSweepJob::KIND, &j).expect("save");
        }
    }
    let resumed: RotationSweepJob = job::load(&ckpt).expect("load");
    assert_eq!(resumed.done(), 28);
    let resumed = job::drive(resumed, None, &|_, _| {})
        .expect("runs")
        .records();
    assert_eq!(resumed, whole);
    let _ = std::fs::remove_dir_all(&dir);
}
