//! `odt query`: the distances of every cylinder for one set of joint values.

use std::io::Write as _;
use std::time::Instant;

use anyhow::Result;
use nalgebra::Point3;
use serde_json::{json, Value};

use crate::config::Config;
use crate::distance::PlacedCylinder;
use crate::map::OccupancyMap;
use crate::robot::RobotModel;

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

/// `odt query`: the distances of every cylinder for one set of joint values, printed as the
/// fields of `odt_msgs/DistanceArray` (`--json`) or as a table.
pub fn query(config: &Config, joints: &[(String, f64)], as_json: bool) -> Result<()> {
    let robot = RobotModel::load(&config.robot)?;
    let positions = super::joint_positions(&robot, joints)?;
    let (map, reports) = OccupancyMap::from_config(&config.map, &mut |_, _, _| {})?;
    for warning in reports.iter().flat_map(|r| &r.warnings) {
        eprintln!("odt: warning: {warning}");
    }
    let placement = robot.place(&positions);
    let cylinders = PlacedCylinder::place_all(robot.cylinders(), &placement);
    let started = Instant::now();
    let report = config.distance.run(&map, &cylinders);
    let latency = started.elapsed().as_secs_f64();
    let closest = report.closest();
    let mut out = std::io::stdout().lock();
    if as_json {
        let entries: Vec<Value> = robot
            .cylinders()
            .iter()
            .zip(&report.cylinders)
            .map(|(cylinder, result)| {
                let closest = result.closest;
                json!({
                    "cylinder": cylinder.name,
                    "link": cylinder.link,
                    "status": result.status as u8,
                    "distance": number(result.distance),
                    "in_collision": result.in_collision,
                    "cylinder_point": point(closest.map(|c| c.cylinder_point)),
                    "obstacle_point": point(closest.map(|c| c.obstacle_point)),
                    "voxel_center": point(closest.map(|c| c.voxel_center)),
                    "voxel_size": number(closest.map_or(f64::NAN, |c| c.voxel_size)),
                })
            })
            .collect();
        let document = json!({
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": robot.world_frame},
            "cylinders": entries,
            "min_distance": number(closest.map_or(f64::INFINITY, |(_, d)| d)),
            "closest_cylinder": closest.map_or(String::new(), |(i, _)| robot.cylinders()[i].name.clone()),
            "max_distance": config.distance.margin,
            "voxels_in_region": report.voxels_in_region,
            "map_revision": 1,
            "latency": latency,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&document)?)?;
        return Ok(());
    }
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
