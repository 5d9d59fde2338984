//! The command line's subcommands: files and flags wired to the same core the node drives.
//! `main.rs` only parses and dispatches to them.

pub mod args;
pub mod demo;
pub mod distance;
pub mod map;
pub mod node;
pub mod replay;
pub mod robot;

use crate::robot::{JointPositions, RobotModel};
use anyhow::{Context, Result};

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
