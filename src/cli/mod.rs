//! Subcommands of the `odt` binary that have grown beyond a function in `main.rs`.

pub mod distance;
pub mod map;

use anyhow::{Context, Result};
use odt::robot::{JointPositions, RobotModel};

/// The robot's joint positions with the given values set (all or nothing), warnings printed.
pub fn joint_positions(robot: &RobotModel, joints: &[(String, f64)]) -> Result<JointPositions> {
    let mut positions = robot.unknown_positions();
    let warnings = robot
        .set_positions(&mut positions, joints.iter().map(|(n, v)| (n.as_str(), *v)))
        .context("--joints")?;
    for warning in &warnings {
        eprintln!("odt: warning: {warning}");
    }
    Ok(positions)
}
