//! Subcommands of the `odt` binary that have grown beyond a function in `main.rs`.

pub mod demo;
pub mod distance;
pub mod map;
pub mod node;
pub mod replay;

use anyhow::{Context, Result};
use odt::robot::{JointPositions, RobotModel};

/// The median of benchmark timings (the mean of the middle two for an even count); NaN for none.
pub fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[n / 2],
        n => (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0,
    }
}

/// The `p` quantile (nearest rank) of benchmark timings; NaN for none.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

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
