//! `odt query`: the distances of every cylinder for one set of joint values.

use std::io::Write as _;
use std::time::Instant;

use anyhow::Result;
use nalgebra::Point3;
use serde_json::{json, Value};

use crate::config::Config;
use crate::ros::msg::{DistanceArray, PairDistanceArray};
use crate::tracking::{JointInput, Now};

/// A number as JSON; +inf and NaN (which JSON lacks) as `null`.
pub fn number(value: f64) -> Value {
    if value.is_finite() {
        json!(value)
    } else {
        Value::Null
    }
}

/// A point as JSON `[x, y, z]`; `null` for none.
pub fn point(p: Option<Point3<f64>>) -> Value {
    match p {
        Some(p) => json!([number(p.x), number(p.y), number(p.z)]),
        None => json!([Value::Null, Value::Null, Value::Null]),
    }
}

/// `odt query`: the distances of every cylinder for one set of joint values, through the tracking
/// the node drives, printed as the node's `odt_msgs/DistanceArray` (`--json`: its fields, points as
/// `[x, y, z]`, +inf and NaN as `null`) or as a table.
pub fn query(config: &Config, joints: &[(String, f64)], as_json: bool, pairs: bool) -> Result<()> {
    let now = Now::at(0);
    let (mut tracker, warnings) = config.tracker(now)?;
    for warning in &warnings {
        eprintln!("odt: warning: {warning}");
    }
    // Unknown names are an error here (a typo on the command line), not ignored as on the node.
    super::joint_positions(tracker.robot(), joints)?;
    let (names, positions): (Vec<String>, Vec<f64>) = joints.iter().cloned().unzip();
    let input = JointInput {
        names: &names,
        positions: &positions,
        velocities: &[],
        efforts: &[],
        stamp_ns: 0,
    };
    tracker
        .joint_state(&input, now)
        .map_err(|e| anyhow::anyhow!("--joints: {e}"))?;
    let started = Instant::now();
    let distances = tracker.answer(1, 0);
    let latency = started.elapsed().as_secs_f64();
    let robot = tracker.robot();
    let mut out = std::io::stdout().lock();
    if pairs {
        if as_json {
            let message = PairDistanceArray::new(&distances, robot, &robot.world_frame);
            let document = points_as_arrays(serde_json::to_value(&message)?);
            writeln!(out, "{}", serde_json::to_string_pretty(&document)?)?;
            return Ok(());
        }
        writeln!(
            out,
            "{} {}: pairs within {} m, frame '{}'",
            robot.brand, robot.model, config.distance.margin, robot.world_frame
        )?;
        writeln!(
            out,
            "{:<20} {:<6} {:<13} {:>10}  nearest",
            "cylinder", "kind", "status", "distance"
        )?;
        let name = |i: usize| robot.cylinders()[i].name.as_str();
        for pair in &distances.pairs {
            writeln!(
                out,
                "{:<20} {:<6} {:<13} {:>10.6}  {}{}",
                name(pair.cylinder),
                pair.kind.name(),
                pair.status.name(),
                pair.distance,
                pair.other.map_or("", name),
                if pair.in_collision {
                    " IN COLLISION"
                } else {
                    ""
                }
            )?;
        }
        return Ok(());
    }
    if as_json {
        let mut message = DistanceArray::new(&distances, robot.cylinders(), &robot.world_frame);
        message.latency = latency;
        let document = points_as_arrays(serde_json::to_value(&message)?);
        writeln!(out, "{}", serde_json::to_string_pretty(&document)?)?;
        return Ok(());
    }
    let report = &distances.report;
    let closest = report.closest();
    writeln!(
        out,
        "{} {}: distances within {} m ({}), frame '{}', {:.3} ms",
        robot.brand,
        robot.model,
        config.distance.margin,
        config.distance.method.name(),
        robot.world_frame,
        latency * 1e3
    )?;
    writeln!(
        out,
        "{:<20} {:<13} {:>10}  {:>30}",
        "cylinder", "status", "distance", "nearest voxel center (m)"
    )?;
    for (i, (cylinder, result)) in robot.cylinders().iter().zip(&report.cylinders).enumerate() {
        let marker = if closest.is_some_and(|(c, _)| c == i) {
            " <- closest"
        } else {
            ""
        };
        let voxel = match result.closest {
            Some(c) => format!(
                "{:>9.4} {:>9.4} {:>9.4}",
                c.voxel_center.x, c.voxel_center.y, c.voxel_center.z
            ),
            None => String::new(),
        };
        writeln!(
            out,
            "{:<20} {:<13} {:>10.6}  {:>30}{}{marker}",
            cylinder.name,
            result.status.name(),
            result.distance,
            voxel,
            if result.in_collision {
                " IN COLLISION"
            } else {
                ""
            }
        )?;
    }
    Ok(())
}

/// A message's JSON with its `geometry_msgs/Point`s (`{"x", "y", "z"}`) as `[x, y, z]`.
fn points_as_arrays(value: Value) -> Value {
    match value {
        Value::Object(map)
            if map.len() == 3 && ["x", "y", "z"].iter().all(|k| map.contains_key(*k)) =>
        {
            json!([map["x"], map["y"], map["z"]])
        }
        Value::Object(map) => Value::Object(
            map.into_iter()
                .map(|(k, v)| (k, points_as_arrays(v)))
                .collect(),
        ),
        Value::Array(items) => Value::Array(items.into_iter().map(points_as_arrays).collect()),
        other => other,
    }
}
