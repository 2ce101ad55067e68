//! `autoreach robot ...`: inspect a body description (`check`) and look at
//! what the simulated robot sees (`render`).

use anyhow::{Context, Result};
use autoreach_robot::ground_truth::{ReachOptions, Reacher};
use autoreach_robot::{BodyDescription, SimHumanoid, JAMES_TOML};
use clap::{Args, Subcommand};
use nalgebra::Vector3;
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

/// Prints the report of `autoreach_robot::check` as text or JSON; fails
/// (a non-zero exit) when the body cannot run the task.
fn check(path: Option<&Path>, json: bool) -> Result<()> {
    let body = load(path)?;
    let report = autoreach_robot::check::check(&body);
    if json {
        emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
    } else {
        emit(&report.to_string())?;
    }
    Ok(report.verdict()?)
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
