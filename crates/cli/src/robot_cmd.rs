//! `autoreach robot ...`: inspect a body description (`check`) and look at
//! what the simulated robot sees (`render`).

use anyhow::{Context, Result};
use autoreach_robot::ground_truth::{self, ReachOptions, Reacher};
use autoreach_robot::{BodyDescription, SimHumanoid, JAMES_TOML};
use clap::{Args, Subcommand};
use nalgebra::Vector3;
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `autoreach robot`.
#[derive(Debug, Args)]
pub struct RobotArgs {
    #[command(subcommand)]
    command: RobotCommand,
}

#[derive(Debug, Subcommand)]
enum RobotCommand {
    /// Validate a body file and print its summary and ground-truth numbers.
    Check {
        /// Body file (TOML); default: the embedded `james` body.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the stereo pair the robot sees (left.png, right.png) to a folder.
    Render {
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Body file (TOML); default: the embedded `james` body.
        #[arg(long)]
        robot: Option<PathBuf>,
    },
}

/// Run `autoreach robot ...`.
pub fn run(args: RobotArgs) -> Result<()> {
    match args.command {
        RobotCommand::Check { robot, json } => check(robot.as_deref(), json),
        RobotCommand::Render { out, robot } => render(&out, robot.as_deref()),
    }
}

fn load(path: Option<&Path>) -> Result<BodyDescription> {
    let text = match path {
        None => JAMES_TOML.to_string(),
        Some(p) => crate::files::read_text(p, "body file")?,
    };
    let name = path.map_or_else(|| "embedded james".to_string(), |p| p.display().to_string());
    BodyDescription::from_toml(&text).with_context(|| format!("invalid body file {name}"))
}

#[derive(Serialize)]
struct JointJson {
    name: String,
    min_deg: f64,
    max_deg: f64,
    max_velocity_deg_s: f64,
}

#[derive(Serialize)]
struct CheckJson {
    name: String,
    arm_joints: Vec<JointJson>,
    head_joints: Vec<JointJson>,
    reaching_box_reachable_fraction: f64,
    reachable_space_box_reachable_fraction: f64,
    ballistic_probes_reachable: Vec<bool>,
    ballistic_probes_residual_m: Vec<f64>,
    task: TaskJson,
    fixation_roundtrip_max_error: f64,
    camera_triangulation_max_error_m: f64,
    reach_tolerance_m: f64,
    grid_reaching_box: [usize; 3],
    grid_reachable_space_box: [usize; 3],
}

/// The body's task geometry in encoder degrees.
#[derive(Serialize)]
struct TaskJson {
    reaching_box_min_deg: [f64; 3],
    reaching_box_max_deg: [f64; 3],
    reachable_space_box_min_deg: [f64; 3],
    reachable_space_box_max_deg: [f64; 3],
    ballistic_probes_deg: Vec<[f64; 3]>,
    synergies: Vec<SynergyJson>,
    search_points_deg: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct SynergyJson {
    head_deg: [f64; 3],
    arm_deg: [f64; 4],
}

fn deg<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| round9(v[i].to_degrees()))
}

fn task_json(t: &autoreach_robot::TaskGeometry) -> TaskJson {
    TaskJson {
        reaching_box_min_deg: deg(t.reaching_box.min.as_slice()),
        reaching_box_max_deg: deg(t.reaching_box.max.as_slice()),
        reachable_space_box_min_deg: deg(t.reachable_space_box.min.as_slice()),
        reachable_space_box_max_deg: deg(t.reachable_space_box.max.as_slice()),
        ballistic_probes_deg: t
            .ballistic_probes
            .iter()
            .map(|q| deg(q.as_slice()))
            .collect(),
        synergies: t
            .synergies
            .iter()
            .map(|s| SynergyJson {
                head_deg: deg(s.q_head.as_slice()),
                arm_deg: deg(s.q_arm.as_slice()),
            })
            .collect(),
        search_points_deg: t.search_points.iter().map(|p| deg(p.as_slice())).collect(),
    }
}

/// `robot check` fails when less than this fraction of the reaching box is
/// reachable: then most reaching targets are unreachable, the run's target
/// draw mostly rejects them and a reach experiment measures the task
/// geometry, not the learning (james: 0.997).
pub const MIN_REACHING_FRACTION: f64 = 0.5;

/// `robot check` fails when the fixation round trip (head angles -> point
/// -> head angles) is off by more than this (rad): the gaze would then
/// report a different configuration than the one it fixates (james: about
/// 1e-15).
pub const MAX_ROUNDTRIP_ERROR_RAD: f64 = 1e-6;

/// Grids (vergence, yaw, pitch points): 0.5 / 1 deg in vergence (its span is
/// small), 2 deg in yaw and pitch.
const REACHING_GRID: [usize; 3] = [9, 21, 21];
const SPACE_GRID: [usize; 3] = [11, 41, 31];

/// Degrees rounded to 1e-9 so 60 prints as 60, not 59.99999999999999.
fn round9(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

fn joints(limits: &[autoreach_robot::body_file::JointLimits]) -> Vec<JointJson> {
    limits
        .iter()
        .map(|l| JointJson {
            name: l.name.clone(),
            min_deg: round9(l.range.min().to_degrees()),
            max_deg: round9(l.range.max().to_degrees()),
            max_velocity_deg_s: round9(l.max_velocity.to_degrees()),
        })
        .collect()
}

fn check(path: Option<&Path>, json: bool) -> Result<()> {
    let body = load(path)?;
    let opts = ReachOptions::default();
    let reacher = Reacher::new(&body, opts);
    let t = &body.task;
    let (rmin, rmax) = (t.reaching_box.min, t.reaching_box.max);
    let (smin, smax) = (t.reachable_space_box.min, t.reachable_space_box.max);
    let table: Vec<_> = t
        .ballistic_probes
        .iter()
        .map(|q| reacher.reach_head(q))
        .collect();
    let out = CheckJson {
        name: body.name.clone(),
        arm_joints: joints(&body.arm_limits),
        head_joints: joints(&body.head_limits),
        reaching_box_reachable_fraction: reacher.box_fraction(&rmin, &rmax, REACHING_GRID),
        reachable_space_box_reachable_fraction: reacher.box_fraction(&smin, &smax, SPACE_GRID),
        ballistic_probes_reachable: table.iter().map(|r| r.reachable).collect(),
        ballistic_probes_residual_m: table.iter().map(|r| r.residual).collect(),
        task: task_json(t),
        fixation_roundtrip_max_error: ground_truth::fixation_roundtrip_max_error(&body, 15),
        camera_triangulation_max_error_m: ground_truth::camera_triangulation_max_error(&body, 15),
        reach_tolerance_m: opts.tolerance,
        grid_reaching_box: REACHING_GRID,
        grid_reachable_space_box: SPACE_GRID,
    };
    if json {
        emit(&(serde_json::to_string_pretty(&out)? + "\n"))?;
        return verdict(&out);
    }
    let mut text = String::new();
    let _ = writeln!(text, "body {}", out.name);
    let c = &body.cameras;
    let _ = writeln!(
        text,
        "  control {:.0} Hz, vision {:.1} Hz {:?}, pixel noise {} px",
        1.0 / body.control_dt,
        body.vision_rate_hz,
        body.vision_mode,
        body.pixel_noise
    );
    for (eye, c) in ["left", "right"].iter().zip(c.iter()) {
        let _ = writeln!(
            text,
            "  camera {eye}: {}x{} fx {} fy {} cx {} cy {} k1 {} k2 {}",
            c.width, c.height, c.fx, c.fy, c.cx, c.cy, c.k1, c.k2
        );
    }
    let _ = writeln!(text, "  joints (encoder frame, deg):");
    for j in out.arm_joints.iter().chain(out.head_joints.iter()) {
        let _ = writeln!(
            text,
            "    {:16} [{:8.2}, {:8.2}]  max {:6.1} deg/s",
            j.name, j.min_deg, j.max_deg, j.max_velocity_deg_s
        );
    }
    let _ = writeln!(
        text,
        "  marker offset {:?} m, radius {} m",
        body.marker_offset.as_slice(),
        body.marker_radius
    );
    let _ = writeln!(
        text,
        "  elasticity: {}",
        body.elasticity
            .map_or("none (rigid arm)".to_string(), |a| format!(
                "up to {:.2} deg",
                a.to_degrees()
            ))
    );
    let _ = writeln!(
        text,
        "reaching box reachable fraction:        {:.4}",
        out.reaching_box_reachable_fraction
    );
    let _ = writeln!(
        text,
        "reachable-space box reachable fraction: {:.4}",
        out.reachable_space_box_reachable_fraction
    );
    let tj = &out.task;
    let _ = writeln!(
        text,
        "task (encoder deg): reaching box {:?}..{:?}, reachable-space box {:?}..{:?}",
        tj.reaching_box_min_deg,
        tj.reaching_box_max_deg,
        tj.reachable_space_box_min_deg,
        tj.reachable_space_box_max_deg
    );
    let _ = writeln!(text, "  ballistic probes {:?}", tj.ballistic_probes_deg);
    for s in &tj.synergies {
        let _ = writeln!(
            text,
            "  synergy head {:?} -> arm {:?}",
            s.head_deg, s.arm_deg
        );
    }
    let _ = writeln!(text, "  search points {:?}", tj.search_points_deg);
    let _ = writeln!(
        text,
        "ballistic probes reachable: {:?}",
        out.ballistic_probes_reachable
    );
    let _ = writeln!(
        text,
        "fixation round-trip max error: {:.3e} rad",
        out.fixation_roundtrip_max_error
    );
    let _ = writeln!(
        text,
        "camera triangulation max error: {:.3e} m",
        out.camera_triangulation_max_error_m
    );
    emit(&text)?;
    verdict(&out)
}

/// The body cannot run the task: exit non-zero with the reason.
fn verdict(out: &CheckJson) -> Result<()> {
    let f = out.reaching_box_reachable_fraction;
    if f < MIN_REACHING_FRACTION {
        anyhow::bail!(
            "body {}: only {f:.3} of the reaching box is reachable (needs >= {MIN_REACHING_FRACTION}); \
             move the box ([task] reaching_box_min_deg/max_deg) to where the arm reaches, or leave [task] out to derive it",
            out.name
        );
    }
    let e = out.fixation_roundtrip_max_error;
    if e.is_nan() || e > MAX_ROUNDTRIP_ERROR_RAD {
        anyhow::bail!(
            "body {}: the fixation round trip is off by {e:.3e} rad (must be <= {MAX_ROUNDTRIP_ERROR_RAD}); \
             check the head geometry and the head ranges",
            out.name
        );
    }
    Ok(())
}

fn render(out: &Path, path: Option<&Path>) -> Result<()> {
    let body = load(path)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // Scene: the arm reaching the point of Table 1 configuration 3, the head
    // fixating it, the target 8 deg of yaw further to the robot's right.
    let probes = &body.task.ballistic_probes;
    let q_head = probes[2.min(probes.len() - 1)];
    let (q_arm, target) = {
        let reacher = Reacher::new(&body, ReachOptions::default());
        let r = reacher.reach_head(&q_head);
        let t = body
            .head
            .fixation_point(
                &body.decode_head(&(q_head + Vector3::new(0.0, 8f64.to_radians(), 0.0))),
            )
            .ok();
        (r.q_arm, t)
    };
    let mut sim = SimHumanoid::new(body, 0);
    sim.set_arm(&q_arm);
    sim.set_head(&q_head);
    sim.set_target(target);
    let images = sim
        .render_images()
        .context("the head configuration fixates no point")?;
    for (img, name) in images.iter().zip(["left.png", "right.png"]) {
        let file = out.join(name);
        img.write_png(&file)?;
        println!("wrote {}", file.display());
    }
    if let Some(x) = sim.hand_visual_state() {
        println!(
            "hand visual state x = [{:.2}, {:.2}, {:.2}] px",
            x[0], x[1], x[2]
        );
    }
    Ok(())
}

/// Write to stdout; a closed pipe (`| head`) is not an error.
fn emit(text: &str) -> Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_writes_a_png_pair_that_shows_both_balls() {
        let dir =
            std::env::temp_dir().join(format!("autoreach-robot-render-{}", std::process::id()));
        render(&dir, None).expect("render the default body");
        for name in ["left.png", "right.png"] {
            let file = std::fs::File::open(dir.join(name)).expect("written");
            let mut reader = png::Decoder::new(std::io::BufReader::new(file))
                .read_info()
                .expect("a PNG");
            let mut buf = vec![0; reader.output_buffer_size()];
            let info = reader.next_frame(&mut buf).expect("one frame");
            assert_eq!((info.width, info.height), (320, 240));
            // the scene puts the green hand and the red target in view
            let px = buf.chunks_exact(3);
            let green = px.clone().filter(|p| p[1] > 150 && p[0] < 80).count();
            let red = px.filter(|p| p[0] > 150 && p[1] < 80).count();
            assert!(
                green > 100 && red > 100,
                "{name}: {green} green, {red} red pixels"
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
