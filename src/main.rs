//! The `odt` command line: wires files and parameters to the core.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use std::io::Write as _;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use nalgebra::Isometry3;
use serde_json::{json, Value};

use odt::config::{Config, ParamValue, Parameters, NODE_NAME};
use odt::robot::{derive_description, PackageMap, RobotModel, UrdfRobot};

/// ODT, the online distance tracker.
#[derive(Parser)]
#[command(name = "odt", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The robot model: poses from joint values, cylinders derived from a URDF.
    #[command(subcommand)]
    Robot(RobotCommand),
}

#[derive(Subcommand)]
enum RobotCommand {
    /// Every link's and cylinder's pose in the world frame for one set of joint values.
    Poses {
        #[command(flatten)]
        config: ConfigArgs,
        /// Joint values, `NAME=VALUE,...` in rad or m; joints not given stay unknown.
        #[arg(long, value_name = "J=V,...", allow_hyphen_values = true)]
        joints: String,
        /// Print JSON (`{"links": {...}, "cylinders": [...]}`) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Derive one conservative cylinder per URDF collision element and write them as a robot
    /// description (XML).
    Cylinders {
        #[command(flatten)]
        config: ConfigArgs,
        /// Where to write the description.
        #[arg(long, value_name = "robot.xml")]
        out: PathBuf,
    },
}

/// The configuration: the params file, and flags that override it.
#[derive(Args)]
struct ConfigArgs {
    /// The ROS 2 parameters file (`odt: ros__parameters: ...`).
    #[arg(long, value_name = "FILE")]
    params_file: Option<PathBuf>,
    /// The URDF (overrides robot.urdf).
    #[arg(long, value_name = "URDF")]
    urdf: Option<PathBuf>,
    /// The XML robot description (overrides robot.description).
    #[arg(long, value_name = "robot.xml")]
    description: Option<PathBuf>,
    /// A package for `package://` URIs, `NAME=DIR`; repeatable, added to robot.packages.
    #[arg(long = "package", value_name = "NAME=DIR")]
    packages: Vec<String>,
    /// Padding added around cylinders derived from meshes, m (overrides robot.mesh_padding).
    #[arg(long, value_name = "M")]
    mesh_padding: Option<f64>,
    /// A parameter override, `NAME:=VALUE` as with `--ros-args -p`; repeatable.
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    params: Vec<String>,
}

impl ConfigArgs {
    fn load(&self) -> Result<Config> {
        let mut parameters = Parameters::default();
        if let Some(file) = &self.params_file {
            parameters.read_file(file, NODE_NAME)?;
        }
        for assignment in &self.params {
            parameters.set_from_assignment(assignment)?;
        }
        let path_value = |p: &Path| ParamValue::String(p.to_string_lossy().into_owned());
        if let Some(urdf) = &self.urdf {
            parameters.set("robot.urdf", path_value(urdf));
        }
        if let Some(description) = &self.description {
            parameters.set("robot.description", path_value(description));
        }
        if let Some(padding) = self.mesh_padding {
            parameters.set("robot.mesh_padding", ParamValue::Double(padding));
        }
        let mut config = Config::from_parameters(parameters)?;
        for entry in &self.packages {
            let (name, dir) =
                PackageMap::parse_entry(entry).map_err(|e| anyhow::anyhow!("--package {e}"))?;
            config.robot.packages.insert(name, dir);
        }
        Ok(config)
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that stopped early (`odt ... | head`) is not an error of ours.
        Err(error)
            if error
                .downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("odt: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Robot(RobotCommand::Poses {
            config,
            joints,
            json,
        }) => robot_poses(&config.load()?, &joints, json),
        Command::Robot(RobotCommand::Cylinders { config, out }) => {
            robot_cylinders(&config.load()?, &out)
        }
    }
}

/// Parses `NAME=VALUE,...`.
fn parse_joints(text: &str) -> Result<Vec<(String, f64)>> {
    text.split(',')
        .map(str::trim)
        .filter(|entry| !entry.is_empty())
        .map(|entry| {
            let (name, value) = entry
                .split_once('=')
                .with_context(|| format!("--joints: '{entry}' is not NAME=VALUE"))?;
            let value = value
                .trim()
                .parse::<f64>()
                .with_context(|| format!("--joints: joint '{name}': '{value}' is not a number"))?;
            Ok((name.trim().to_string(), value))
        })
        .collect()
}

fn pose_json(pose: &Option<Isometry3<f64>>) -> (Value, Value) {
    match pose {
        Some(pose) => {
            let t = pose.translation.vector;
            let q = pose.rotation.quaternion();
            (json!([t.x, t.y, t.z]), json!([q.i, q.j, q.k, q.w]))
        }
        None => (Value::Null, Value::Null),
    }
}

fn robot_poses(config: &Config, joints: &str, as_json: bool) -> Result<()> {
    let robot = RobotModel::load(&config.robot)?;
    let mut out = std::io::stdout().lock();
    let joints = parse_joints(joints)?;
    let mut positions = robot.unknown_positions();
    let warnings = robot
        .set_positions(&mut positions, joints.iter().map(|(n, v)| (n.as_str(), *v)))
        .context("--joints")?;
    for warning in &warnings {
        eprintln!("odt: warning: {warning}");
    }
    let placement = robot.place(&positions);
    for (i, (cylinder, pose)) in robot
        .cylinders()
        .iter()
        .zip(&placement.world_from_cylinder)
        .enumerate()
    {
        if pose.is_none() {
            let missing: Vec<&str> = robot
                .joints_moving_cylinder(i)
                .filter(|j| positions.get(robot.tree(), j).is_none())
                .collect();
            eprintln!(
                "odt: warning: cylinder '{}' has no pose: joints never given: {}",
                cylinder.name,
                missing.join(", ")
            );
        }
    }

    if as_json {
        let links: serde_json::Map<String, Value> = robot
            .tree()
            .links()
            .iter()
            .zip(&placement.world_from_link)
            .map(|(name, pose)| {
                let value = match pose_json(pose) {
                    (Value::Null, _) => Value::Null,
                    (t, q) => json!({"translation": t, "rotation_xyzw": q}),
                };
                (name.clone(), value)
            })
            .collect();
        let cylinders: Vec<Value> = robot
            .cylinders()
            .iter()
            .zip(&placement.world_from_cylinder)
            .map(|(c, pose)| {
                let (t, q) = pose_json(pose);
                json!({"name": c.name, "link": c.link, "radius": c.radius,
                       "half_height": c.half_height, "translation": t, "rotation_xyzw": q})
            })
            .collect();
        let document =
            json!({"world_frame": robot.world_frame, "links": links, "cylinders": cylinders});
        writeln!(out, "{}", serde_json::to_string_pretty(&document)?)?;
        return Ok(());
    }

    writeln!(
        out,
        "{} {} in frame '{}': {} cylinders",
        robot.brand,
        robot.model,
        robot.world_frame,
        robot.cylinders().len()
    )?;
    writeln!(
        out,
        "{:<20} {:<20} {:>8} {:>8}  {:>30}",
        "cylinder", "link", "radius", "half_h", "centre x y z (m)"
    )?;
    for (cylinder, pose) in robot.cylinders().iter().zip(&placement.world_from_cylinder) {
        let centre = match pose {
            Some(p) => {
                let t = p.translation.vector;
                format!("{:>9.4} {:>9.4} {:>9.4}", t.x, t.y, t.z)
            }
            None => "no pose".to_string(),
        };
        writeln!(
            out,
            "{:<20} {:<20} {:>8.4} {:>8.4}  {:>30}",
            cylinder.name, cylinder.link, cylinder.radius, cylinder.half_height, centre
        )?;
    }
    Ok(())
}

/// Derives cylinders from the URDF; a description in the configuration is not read.
fn robot_cylinders(config: &Config, out: &Path) -> Result<()> {
    let urdf = UrdfRobot::read(&config.robot.urdf)?;
    let description = derive_description(&urdf, &config.robot.packages, config.robot.mesh_padding)?;
    description.write(out)?;
    eprintln!(
        "odt: wrote {} cylinders of '{}' to {}",
        description.cylinders.len(),
        urdf.name,
        out.display()
    );
    Ok(())
}
