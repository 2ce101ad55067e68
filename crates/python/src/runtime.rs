//! `autoreach.run`: the Rust lifelong loop (paper section 5.4) driving a
//! body written in Python, into the same `trials.csv` / `summary.json` as
//! `autoreach run`, with progress, checkpoints and a clean stop on Ctrl-C;
//! the ballistic and closed-loop probes (Figs. 5 and 7) on request; and
//! `autoreach.segment`, the attention system's colour segmentation, for
//! bodies that render images.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use autoreach_behavior::{Agent, AgentConfig};
use autoreach_learn::LearnerKind;
use autoreach_robot::vision::{RgbImage, Segmenter};
use autoreach_robot::Body;
use autoreach_runtime::checkpoint::{write_atomic, Checkpointer};
use autoreach_runtime::lifelong::{RunCheckpoint, RunError, RunProgress, RunSettings, Targets};
use autoreach_runtime::probes::{self, ballistic_errors, median, rms};
use autoreach_runtime::session::{self, Ending};
use autoreach_runtime::RunConfig;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Vector3;
use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::{Deserialize, Serialize};

use crate::body::PyBody;

pyo3::create_exception!(
    _autoreach,
    RunFailed,
    PyRuntimeError,
    "A run that could not go on: no target found, a stuck trial, a checkpoint or a file that could not be written or read."
);

/// The probe results file in the run folder.
const PROBES_JSON: &str = "probes.json";

/// What a Python run keeps in its checkpoint (`RunProgress::meta`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Meta {
    /// Written by `autoreach.run`.
    python: bool,
    checkpoint_every: u64,
    probes_at: Vec<u64>,
    closed_loop_probe: bool,
}

/// One ballistic probe (Fig. 5) in `probes.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct BallisticRecord {
    /// Trials done when it was taken.
    trial: u64,
    /// Error of each probe configuration (px), None when out of sight.
    errors_px: Vec<Option<f64>>,
    /// Ground-truth reachability of each probe point.
    reachable: Vec<bool>,
    /// RMS over the errors seen (px).
    rmse_px: Option<f64>,
}

/// The closed-loop test (Fig. 7) in `probes.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ClosedLoopRecord {
    trial: u64,
    movements: usize,
    reached: usize,
    median_straightness: Option<f64>,
    straightness: Vec<f64>,
}

/// `probes.json`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Probes {
    ballistic: Vec<BallisticRecord>,
    closed_loop: Option<ClosedLoopRecord>,
}

fn value_error(what: &str, e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{what}: {e}"))
}

/// An error and its causes, one line.
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        let t = c.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        src = c.source();
    }
    s
}

fn run_failed(e: &RunError) -> PyErr {
    RunFailed::new_err(chain(e))
}

fn read_probes(dir: &Path, upto: u64) -> Probes {
    let mut p: Probes = std::fs::read_to_string(dir.join(PROBES_JSON))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    // a resumed run takes again the probes after its checkpoint
    p.ballistic.retain(|b| b.trial <= upto);
    p.closed_loop = None;
    p
}

fn write_probes(dir: &Path, p: &Probes) -> PyResult<()> {
    let text = serde_json::to_string_pretty(p).map_err(|e| RunFailed::new_err(e.to_string()))?;
    write_atomic(&dir.join(PROBES_JSON), (text + "\n").as_bytes())
        .map_err(|e| RunFailed::new_err(chain(&e)))
}

/// The probe head configurations of a body with `ballistic_probes()`.
fn probe_set(body: &PyBody<'_>) -> PyResult<Vec<Vector3<f64>>> {
    let list: Vec<Bound<'_, PyAny>> = body
        .object()
        .call_method0("ballistic_probes")?
        .extract()
        .map_err(|_| {
            PyTypeError::new_err("body.ballistic_probes() must return a list of q_head")
        })?;
    list.iter()
        .enumerate()
        .map(|(i, q)| {
            let v: Vec<f64> = q.extract().map_err(|_| {
                PyTypeError::new_err(format!("body.ballistic_probes()[{i}] must be 3 numbers"))
            })?;
            match v.as_slice() {
                [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok(Vector3::new(*a, *b, *c)),
                _ => Err(PyValueError::new_err(format!(
                    "body.ballistic_probes()[{i}] must be 3 finite numbers (rad), got {v:?}"
                ))),
            }
        })
        .collect()
}

/// How a run reports its progress.
enum Progress<'py> {
    Bar(ProgressBar),
    Callback(Bound<'py, PyAny>),
}

/// Run the lifelong reaching behaviour on `body` (docs/python.md).
///
/// Fresh runs take `trials` (default 300), `seed` (default 1), `config`
/// (a TOML file: the agent's tables and a `[[perturbations]]` schedule),
/// `learner` ("rfwr", "lwpr" or "issgpr") and `targets` ("reaching" or
/// "reachable_space"). `resume=True` continues the run checkpointed in
/// `out` and takes all of those from the checkpoint.
#[pyfunction]
#[pyo3(signature = (
    body, trials=None, *, seed=None, out=PathBuf::from("run-out"), config=None, learner=None,
    targets=None, checkpoint_every=None, resume=false, progress=None, probes_at=None,
    closed_loop_probe=None
))]
#[allow(clippy::too_many_arguments)] // Python keyword arguments
pub fn run<'py>(
    py: Python<'py>,
    body: Bound<'py, PyAny>,
    trials: Option<u64>,
    seed: Option<u64>,
    out: PathBuf,
    config: Option<PathBuf>,
    learner: Option<String>,
    targets: Option<String>,
    checkpoint_every: Option<u64>,
    resume: bool,
    progress: Option<Bound<'py, PyAny>>,
    probes_at: Option<Vec<u64>>,
    closed_loop_probe: Option<bool>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut pb = PyBody::new(body)?;
    let (mut agent, mut state, meta) = if resume {
        let given = [
            ("trials", trials.is_some()),
            ("seed", seed.is_some()),
            ("config", config.is_some()),
            ("learner", learner.is_some()),
            ("targets", targets.is_some()),
            ("probes_at", probes_at.is_some()),
            ("closed_loop_probe", closed_loop_probe.is_some()),
        ];
        if let Some((name, _)) = given.iter().find(|(_, g)| *g) {
            return Err(PyValueError::new_err(format!(
                "resume=True continues the run checkpointed in {} with its own settings: do not pass {name}",
                out.display()
            )));
        }
        let ckpt = Checkpointer::in_dir(&out, 0);
        let c = RunCheckpoint::load(&ckpt).map_err(|e| RunFailed::new_err(chain(&e)))?;
        let mut meta: Meta = serde_json::from_str(&c.progress.meta).map_err(|_| {
            PyValueError::new_err(format!(
                "checkpoint {} was not written by autoreach.run",
                ckpt.path().display()
            ))
        })?;
        let (agent, p) = c.restore(&mut pb).map_err(|e| run_failed(&e))?;
        if let Some(n) = checkpoint_every {
            meta.checkpoint_every = n;
        }
        (agent, p, meta)
    } else {
        let seed = seed.unwrap_or(1);
        let (mut cfg, perturbations) = match &config {
            None => (AgentConfig::default(), Vec::new()),
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| value_error(&format!("reading config {}", path.display()), e))?;
                let c = RunConfig::from_toml(&text).map_err(|e| {
                    value_error(&format!("invalid config {}", path.display()), chain(&e))
                })?;
                let s = c.schedule(seed);
                (c.agent, s)
            }
        };
        if let Some(l) = &learner {
            let k: LearnerKind = l.parse().map_err(|e: String| PyValueError::new_err(e))?;
            cfg = cfg.with_learner(k);
        }
        let targets = match targets.as_deref().unwrap_or("reaching") {
            "reaching" => Targets::Reaching,
            "reachable_space" => Targets::ReachableSpace,
            t => {
                return Err(PyValueError::new_err(format!(
                    "targets must be \"reaching\" or \"reachable_space\", got \"{t}\""
                )))
            }
        };
        let trials = trials.unwrap_or(300);
        if trials == 0 {
            return Err(PyValueError::new_err("trials must be at least 1, got 0"));
        }
        let agent = Agent::new(cfg, &pb.info(), seed)
            .map_err(|e| value_error("building the agent", chain(&e)))?;
        let settings = RunSettings {
            trials,
            seed,
            targets,
            perturbations,
            ..RunSettings::default()
        };
        let meta = Meta {
            python: true,
            checkpoint_every: checkpoint_every.unwrap_or(0),
            probes_at: probes_at.unwrap_or_default(),
            closed_loop_probe: closed_loop_probe.unwrap_or(false),
        };
        (agent, RunProgress::streaming(settings, pb.time()), meta)
    };
    if !pb.is_world() && !state.settings.perturbations.is_empty() {
        return Err(PyValueError::new_err(
            "a perturbation schedule needs a body with the simulator-only methods (docs/python.md)",
        ));
    }
    let wants_probes = !meta.probes_at.is_empty();
    if (wants_probes || meta.closed_loop_probe) && !pb.is_world() {
        return Err(PyValueError::new_err(
            "probes_at and closed_loop_probe need a body with the simulator-only methods (docs/python.md)",
        ));
    }
    let probe_points = if wants_probes {
        if !pb.has("ballistic_probes") {
            return Err(PyValueError::new_err(
                "probes_at needs a body with ballistic_probes() (docs/python.md)",
            ));
        }
        probe_set(&pb)?
    } else {
        Vec::new()
    };
    if meta.closed_loop_probe && !pb.has("prepare_closed_loop_probe") {
        return Err(PyValueError::new_err(
            "closed_loop_probe needs a body with prepare_closed_loop_probe() (docs/python.md)",
        ));
    }
    state.meta = serde_json::to_string(&meta).map_err(|e| RunFailed::new_err(e.to_string()))?;
    std::fs::create_dir_all(&out)
        .map_err(|e| value_error(&format!("creating {}", out.display()), e))?;
    let mut records = if resume {
        read_probes(&out, state.trials_done())
    } else {
        Probes::default()
    };
    let total = state.settings.trials;
    let reporter = match &progress {
        Some(p) if p.is_callable() => Progress::Callback(p.clone()),
        Some(p) if !p.is_truthy()? => Progress::Bar(ProgressBar::hidden()),
        _ => {
            let bar = ProgressBar::new(total);
            bar.set_position(state.trials_done());
            if let Ok(style) = ProgressStyle::with_template(
                "{bar:40} {pos}/{len} trials {msg} [{elapsed_precise}]",
            ) {
                bar.set_style(style);
            }
            Progress::Bar(bar)
        }
    };
    let stop = AtomicBool::new(false);
    let mut callback_error: Option<PyErr> = None;
    let mut probe_error: Option<PyErr> = None;
    let ending = session::run_in_dir(
        &mut pb,
        &mut agent,
        &mut state,
        &out,
        resume,
        meta.checkpoint_every,
        Some(&stop),
        |_, totals, body, agent| {
            let done = totals.trials();
            match &reporter {
                Progress::Bar(b) => {
                    b.set_message(format!("success {:.3}", totals.success_rate()));
                    b.set_position(done);
                }
                Progress::Callback(f) => {
                    let r = PyDict::new(py);
                    let sent = r
                        .set_item("trials_done", done)
                        .and_then(|_| r.set_item("trials", total))
                        .and_then(|_| r.set_item("success_rate", totals.success_rate()))
                        .and_then(|_| f.call1((r,)).map(|_| ()));
                    match sent {
                        // Ctrl-C in the callback: the clean stop
                        Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => {
                            stop.store(true, Ordering::Relaxed)
                        }
                        Err(e) => {
                            callback_error.get_or_insert(e);
                            stop.store(true, Ordering::Relaxed);
                        }
                        Ok(()) => {}
                    }
                }
            }
            if meta.probes_at.contains(&done) {
                if let Some(w) = body.world() {
                    let q_c = body.sense().q_arm;
                    let errors_px = ballistic_errors(w, agent, &probe_points, &q_c);
                    records.ballistic.push(BallisticRecord {
                        trial: done,
                        rmse_px: rms(&errors_px.iter().flatten().copied().collect::<Vec<_>>()),
                        reachable: probe_points.iter().map(|q| w.reachable(q)).collect(),
                        errors_px,
                    });
                    if let Err(e) = write_probes(&out, &records) {
                        probe_error.get_or_insert(e);
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            }
            if body.interrupted() {
                stop.store(true, Ordering::Relaxed);
            }
        },
    );
    if let Progress::Bar(b) = &reporter {
        b.finish();
    }
    let ending = match ending {
        Err(RunError::Body { .. }) => {
            return Err(pb
                .take_error()
                .unwrap_or_else(|| RunFailed::new_err("the body failed")))
        }
        Err(e) => return Err(run_failed(&e)),
        Ok(e) => e,
    };
    if let Some(e) = callback_error.or(probe_error) {
        return Err(e);
    }
    let summary = match ending {
        Ending::Stopped { trials } => {
            return Err(PyKeyboardInterrupt::new_err(format!(
                "stopped after {trials} of {total} trials, checkpoint written: continue with autoreach.run(body, out={:?}, resume=True)",
                out.display().to_string()
            )))
        }
        Ending::Finished(s) => s,
    };
    if meta.closed_loop_probe {
        let ready = pb
            .object()
            .call_method0("prepare_closed_loop_probe")?
            .is_truthy()?;
        let movements = if ready {
            let mut a = agent.clone();
            probes::closed_loop_probe(&mut pb, &mut a, false).unwrap_or_default()
        } else {
            Vec::new()
        };
        if let Some(e) = pb.take_error() {
            return Err(e);
        }
        let straightness: Vec<f64> = movements.iter().map(|m| m.straightness).collect();
        records.closed_loop = Some(ClosedLoopRecord {
            trial: summary.trials,
            movements: movements.len(),
            reached: movements.iter().filter(|m| m.reached).count(),
            median_straightness: median(straightness.clone()),
            straightness,
        });
    }
    if wants_probes || meta.closed_loop_probe {
        write_probes(&out, &records)?;
    }
    let json = py.import("json")?;
    let result = json.call_method1(
        "loads",
        (serde_json::to_string(&summary).map_err(|e| RunFailed::new_err(e.to_string()))?,),
    )?;
    if wants_probes || meta.closed_loop_probe {
        let p = serde_json::to_string(&records).map_err(|e| RunFailed::new_err(e.to_string()))?;
        result.set_item("probes", json.call_method1("loads", (p,))?)?;
    }
    Ok(result)
}

/// The attention system's colour segmentation (docs/design.md, Cameras and
/// vision) on one RGB or RGBA image (`uint8`, shape (height, width, 3 or
/// 4)): where the green hand ball and the red target are, in pixels from
/// `principal_point` (default: the image centre), u right, v down; None
/// where not found.
#[pyfunction]
#[pyo3(signature = (image, principal_point=None))]
pub fn segment<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
    principal_point: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let shape = image.shape();
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    if !(c == 3 || c == 4) || w == 0 || h == 0 {
        return Err(PyValueError::new_err(format!(
            "image must have shape (height, width, 3 or 4), got {shape:?}"
        )));
    }
    let (cu, cv) = principal_point.unwrap_or((w as f64 / 2.0, h as f64 / 2.0));
    if !(cu.is_finite() && cv.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "principal_point must be finite, got ({cu}, {cv})"
        )));
    }
    let view = image.as_array();
    let mut data = Vec::with_capacity(w * h * 3);
    for row in view.outer_iter() {
        for px in row.outer_iter() {
            data.extend_from_slice(&[px[0], px[1], px[2]]);
        }
    }
    let img = RgbImage {
        width: w as u32,
        height: h as u32,
        data,
    };
    let found = py.detach(|| Segmenter::new().detect(&img));
    let d = PyDict::new(py);
    for (key, det) in ["hand", "target"].into_iter().zip(found) {
        d.set_item(key, det.map(|b| (b.centre.x - cu, b.centre.y - cv)))?;
    }
    Ok(d)
}

/// Registers the runtime's functions and exceptions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(segment, m)?)?;
    m.add("RunFailed", m.py().get_type::<RunFailed>())?;
    m.add(
        "BodyProtocolError",
        m.py().get_type::<crate::body::BodyProtocolError>(),
    )?;
    Ok(())
}
