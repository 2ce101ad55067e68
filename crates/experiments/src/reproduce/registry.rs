//! The registry: each experiment declares, once, its command-line name,
//! its help text, whether `reproduce` runs it, its work units, how its job
//! for one seed is built and run, and what its records add to the
//! outputs, metrics and report. [`ExperimentName::experiment`] is the one
//! place that maps a name to its declaration.

use std::collections::BTreeMap;
use std::path::Path;

use autoreach_learn::LearnerKind;
use autoreach_runtime::checkpoint::Checkpointer;

use super::other_out::{
    babbling_outputs, comparison_outputs, reachable_outputs, ComparisonSpec, ANALYTIC_COMPARISON,
    ISSGPR_COMPARISON, LEARNER_COMPARISON,
};
use super::probes_out::{init_map_outputs, rotation_outputs, rotation_sweep_outputs};
use super::reaching_out::reaching_outputs;
use super::{ExperimentError, ExperimentName, JobCheckpoints, Records};
use crate::babbling::{babbling, BabblingSettings};
use crate::job::{self, Job};
use crate::probes_init_map::{run_init_map, InitMapSettings};
use crate::probes_rotation::{rotation_units, RotationJob, RotationSettings};
use crate::reachable_space::{ReachableSpaceJob, ReachableSpaceSettings};
use crate::reaching::{ReachingJob, ReachingRecords, ReachingSettings};
use crate::report::Section;
use crate::rotation_sweep::{RotationSweepJob, RotationSweepSettings};
use crate::setup::Setup;

/// One experiment of the registry.
pub(super) trait Experiment: Sync {
    /// The command-line name.
    fn name(&self) -> &'static str;
    /// One line for `experiment --help`: what it reproduces.
    fn help(&self) -> &'static str;
    /// Whether `reproduce` runs it.
    fn reproduced(&self) -> bool {
        true
    }
    /// Work units of one seed's job (for progress bars).
    fn units(&self, quick: bool) -> u64;
    /// The learner its checkpoints' labels name; `None`: the setup's.
    fn learner(&self) -> Option<&'static str> {
        None
    }
    /// Runs (or continues) its job for one seed.
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError>;
    /// Writes its data and figures from the records of every seed, adds its
    /// metrics, and returns its report sections.
    fn outputs(
        &self,
        out: &Outputs<'_>,
        metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError>;
}

/// What one (experiment, seed) job runs with.
pub(super) struct JobRun<'a> {
    /// The shrunken protocols.
    pub quick: bool,
    /// Body, agent and schedule.
    pub setup: &'a Setup,
    /// The seed.
    pub seed: u64,
    /// The job's checkpoint settings and its state file, when checkpointing.
    pub state: Option<(&'a JobCheckpoints, Checkpointer)>,
    /// `report(done, total)` after each unit.
    pub report: &'a dyn Fn(u64, u64),
}

impl JobRun<'_> {
    /// Steps a job (loaded from its checkpoint when resuming and one
    /// exists, else `fresh()`) to the end.
    fn drive<J: Job>(self, fresh: impl FnOnce() -> Result<J, J::Error>) -> Result<J, J::Error> {
        match self.state {
            Some((c, state)) => {
                let job = if c.resume && state.path().exists() {
                    job::load(&state)?
                } else {
                    fresh()?
                };
                job::drive(job, Some(&state), self.report)
            }
            None => job::drive(fresh()?, None, self.report),
        }
    }
}

/// Where the outputs go and the records of every finished job.
pub(super) struct Outputs<'a> {
    /// The output folder.
    pub out: &'a Path,
    /// `out/data`.
    pub data: &'a Path,
    /// `out/figures`.
    pub figs: &'a Path,
    /// Every job's records, in job order, with the experiment it ran.
    pub results: &'a [(ExperimentName, Records)],
}

impl Outputs<'_> {
    /// The records of experiment `e`, in job order.
    fn of<'r, T: ?Sized>(
        &'r self,
        e: ExperimentName,
        f: impl Fn(&'r Records) -> Option<&'r T>,
    ) -> Vec<&'r T> {
        self.results
            .iter()
            .filter(|(n, _)| *n == e)
            .filter_map(|(_, r)| f(r))
            .collect()
    }
}

impl ExperimentName {
    /// The experiment's declaration.
    pub(super) fn experiment(self) -> &'static dyn Experiment {
        match self {
            ExperimentName::InitMap => &InitMap,
            ExperimentName::Reaching => &REACHING,
            ExperimentName::Rotation => &Rotation,
            ExperimentName::RotationSweep => &RotationSweep,
            ExperimentName::ReachableSpace => &ReachableSpace,
            ExperimentName::Babbling => &Babbling,
            ExperimentName::ReachingLwpr => &REACHING_LWPR,
            ExperimentName::ReachingIssgpr => &REACHING_ISSGPR,
            ExperimentName::Analytic => &ANALYTIC,
        }
    }
}

pub(super) fn reaching_settings(quick: bool) -> ReachingSettings {
    if quick {
        ReachingSettings::quick()
    } else {
        ReachingSettings::paper()
    }
}

fn rotation_settings(quick: bool) -> RotationSettings {
    if quick {
        RotationSettings::quick()
    } else {
        RotationSettings::paper()
    }
}

fn reachable_settings(quick: bool) -> ReachableSpaceSettings {
    if quick {
        ReachableSpaceSettings::quick()
    } else {
        ReachableSpaceSettings::default()
    }
}

/// `init-map` (Fig. 3): a single unit of a few seconds, checkpointed only
/// once done.
struct InitMap;

impl Experiment for InitMap {
    fn name(&self) -> &'static str {
        "init-map"
    }
    fn help(&self) -> &'static str {
        "the initialization map (Fig. 3)"
    }
    fn units(&self, _quick: bool) -> u64 {
        1
    }
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError> {
        let s = InitMapSettings {
            setup: job.setup.clone(),
            ..InitMapSettings::default()
        };
        let r = run_init_map(&s, job.seed)?;
        (job.report)(1, 1);
        Ok(Records::InitMap(r))
    }
    fn outputs(
        &self,
        out: &Outputs<'_>,
        _metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError> {
        let recs = out.of(ExperimentName::InitMap, |r| match r {
            Records::InitMap(r) => Some(r),
            _ => None,
        });
        init_map_outputs(&recs, out.data, out.figs)
    }
}

/// The reaching protocol with a choice of maps: `reaching` itself and its
/// variants for the comparisons the paper lacked, each reported beside it.
struct Reaching {
    name: &'static str,
    help: &'static str,
    id: ExperimentName,
    reproduced: bool,
    /// Every map's learner (`None`: the setup's).
    learner: Option<LearnerKind>,
    /// The nominal model instead of learned maps.
    analytic: bool,
    /// Its records as a [`Records`] and back.
    wrap: fn(ReachingRecords) -> Records,
    unwrap: fn(&Records) -> Option<&ReachingRecords>,
    /// The comparison with `reaching` it is reported as (`None`: it is
    /// `reaching`).
    comparison: Option<&'static ComparisonSpec>,
}

static REACHING: Reaching = Reaching {
    name: "reaching",
    help: "lifelong reaching with the marker shift and recalibrations (Figs. 4-7, Table 1)",
    id: ExperimentName::Reaching,
    reproduced: true,
    learner: None,
    analytic: false,
    wrap: Records::Reaching,
    unwrap: |r| match r {
        Records::Reaching(r) => Some(r),
        _ => None,
    },
    comparison: None,
};

static REACHING_LWPR: Reaching = Reaching {
    name: "reaching-lwpr",
    help: "reaching with LWPR for every map (learner comparison)",
    id: ExperimentName::ReachingLwpr,
    reproduced: true,
    learner: Some(LearnerKind::Lwpr),
    analytic: false,
    wrap: Records::ReachingLwpr,
    unwrap: |r| match r {
        Records::ReachingLwpr(r) => Some(r),
        _ => None,
    },
    comparison: Some(&LEARNER_COMPARISON),
};

// not in `reproduce`: its maps cost some 5 times RFWR's CPU
static REACHING_ISSGPR: Reaching = Reaching {
    name: "reaching-issgpr",
    help: "reaching with ISSGPR for every map (learner comparison; reproduce leaves it out, the slowest)",
    id: ExperimentName::ReachingIssgpr,
    reproduced: false,
    learner: Some(LearnerKind::Issgpr),
    analytic: false,
    wrap: Records::ReachingIssgpr,
    unwrap: |r| match r {
        Records::ReachingIssgpr(r) => Some(r),
        _ => None,
    },
    comparison: Some(&ISSGPR_COMPARISON),
};

static ANALYTIC: Reaching = Reaching {
    name: "analytic",
    help: "reaching with the nominal model and no learning (analytic baseline)",
    id: ExperimentName::Analytic,
    reproduced: true,
    learner: None,
    analytic: true,
    wrap: Records::Analytic,
    unwrap: |r| match r {
        Records::Analytic(r) => Some(r),
        _ => None,
    },
    comparison: Some(&ANALYTIC_COMPARISON),
};

impl Experiment for Reaching {
    fn name(&self) -> &'static str {
        self.name
    }
    fn help(&self) -> &'static str {
        self.help
    }
    fn reproduced(&self) -> bool {
        self.reproduced
    }
    fn units(&self, quick: bool) -> u64 {
        reaching_settings(quick).trials
    }
    fn learner(&self) -> Option<&'static str> {
        if self.analytic {
            Some("none (nominal model)")
        } else {
            self.learner.map(LearnerKind::name)
        }
    }
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError> {
        let mut s = reaching_settings(job.quick);
        s.setup = job.setup.clone();
        s.learner = self.learner;
        s.analytic = self.analytic;
        let seed = job.seed;
        let r = job.drive(|| ReachingJob::new(&s, seed))?.records();
        Ok((self.wrap)(r))
    }
    fn outputs(
        &self,
        out: &Outputs<'_>,
        metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError> {
        let recs = out.of(self.id, self.unwrap);
        match self.comparison {
            None => reaching_outputs(&recs, out.data, out.figs, metrics),
            Some(spec) => {
                let baseline = out.of(REACHING.id, REACHING.unwrap);
                comparison_outputs(&baseline, &recs, spec, out.data, out.figs, metrics)
            }
        }
    }
}

/// `rotation` (Fig. 8).
struct Rotation;

impl Experiment for Rotation {
    fn name(&self) -> &'static str {
        "rotation"
    }
    fn help(&self) -> &'static str {
        "the 45 deg visual rotation (Fig. 8)"
    }
    fn units(&self, quick: bool) -> u64 {
        rotation_units(&rotation_settings(quick))
    }
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError> {
        let s = RotationSettings {
            setup: job.setup.clone(),
            ..rotation_settings(job.quick)
        };
        let seed = job.seed;
        let r = job.drive(|| RotationJob::new(&s, seed))?.records();
        Ok(Records::Rotation(r))
    }
    fn outputs(
        &self,
        out: &Outputs<'_>,
        metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError> {
        let recs = out.of(ExperimentName::Rotation, |r| match r {
            Records::Rotation(r) => Some(r),
            _ => None,
        });
        rotation_outputs(&recs, out.data, out.figs, metrics)
    }
}

fn rotation_sweep_settings(quick: bool) -> RotationSweepSettings {
    if quick {
        RotationSweepSettings::quick()
    } else {
        RotationSweepSettings::default()
    }
}

/// `rotation-sweep`: rotations from -90 to 90 deg, eq. 1 against the
/// learned gaze law.
struct RotationSweep;

impl Experiment for RotationSweep {
    fn name(&self) -> &'static str {
        "rotation-sweep"
    }
    fn help(&self) -> &'static str {
        "visual rotations from -90 to 90 deg, eq. 1's gaze against the learned one"
    }
    fn units(&self, quick: bool) -> u64 {
        rotation_sweep_settings(quick).units()
    }
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError> {
        let s = RotationSweepSettings {
            setup: job.setup.clone(),
            ..rotation_sweep_settings(job.quick)
        };
        let seed = job.seed;
        let r = job.drive(|| RotationSweepJob::new(&s, seed))?.records();
        Ok(Records::RotationSweep(Box::new(r)))
    }
    fn outputs(
        &self,
        out: &Outputs<'_>,
        metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError> {
        let recs = out.of(ExperimentName::RotationSweep, |r| match r {
            Records::RotationSweep(r) => Some(r.as_ref()),
            _ => None,
        });
        rotation_sweep_outputs(&recs, out.data, out.figs, metrics)
    }
}

/// `reachable-space` (Figs. 9-10).
struct ReachableSpace;

impl Experiment for ReachableSpace {
    fn name(&self) -> &'static str {
        "reachable-space"
    }
    fn help(&self) -> &'static str {
        "the reachable-space map (Figs. 9-10)"
    }
    fn units(&self, quick: bool) -> u64 {
        reachable_settings(quick).trials
    }
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError> {
        let s = ReachableSpaceSettings {
            setup: job.setup.clone(),
            ..reachable_settings(job.quick)
        };
        let seed = job.seed;
        let done = job.drive(|| ReachableSpaceJob::new(&s, seed))?;
        Ok(Records::ReachableSpace(Box::new(done.evaluate()?)))
    }
    fn outputs(
        &self,
        out: &Outputs<'_>,
        metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError> {
        let recs = out.of(ExperimentName::ReachableSpace, |r| match r {
            Records::ReachableSpace(r) => Some(r.as_ref()),
            _ => None,
        });
        reachable_outputs(&recs, out.out, metrics)
    }
}

/// `babbling`: a single unit, checkpointed only once done.
struct Babbling;

impl Experiment for Babbling {
    fn name(&self) -> &'static str {
        "babbling"
    }
    fn help(&self) -> &'static str {
        "motor babbling against goal-directed learning"
    }
    fn units(&self, _quick: bool) -> u64 {
        1
    }
    fn run(&self, job: JobRun<'_>) -> Result<Records, ExperimentError> {
        let s = BabblingSettings {
            setup: job.setup.clone(),
            ..if job.quick {
                BabblingSettings::quick()
            } else {
                BabblingSettings::default()
            }
        };
        let r = babbling(&s, job.seed)?;
        (job.report)(1, 1);
        Ok(Records::Babbling(Box::new(r)))
    }
    fn outputs(
        &self,
        out: &Outputs<'_>,
        metrics: &mut BTreeMap<String, f64>,
    ) -> Result<Vec<Section>, ExperimentError> {
        let recs = out.of(ExperimentName::Babbling, |r| match r {
            Records::Babbling(r) => Some(r.as_ref()),
            _ => None,
        });
        babbling_outputs(&recs, out.out, metrics)
    }
}
