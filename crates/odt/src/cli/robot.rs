//! `odt robot`: poses from joint values, cylinders derived from a URDF.

use std::io::Write as _;
use std::path::Path;

use anyhow::Result;
use nalgebra::Isometry3;
use serde_json::{json, Value};

use crate::config::Config;
use crate::robot::{derive_description, RobotError, UrdfRobot};

use super::args::parse_joints;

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

/// `odt robot pairs`: every pair of the robots' cylinders, of one robot (SELF) or of two
/// (ROBOT), counted or why not.
pub fn pairs(config: &Config, as_json: bool) -> Result<()> {
    let robot = config.robots.model()?;
    let pairs = robot.pairings(&config.pairs.rules(&config.robots)?)?;
    let cylinders = robot.cylinders();
    let mut out = std::io::stdout().lock();
    if as_json {
        let list: Vec<Value> = pairs
            .iter()
            .map(|p| {
                let (a, b) = (&cylinders[p.cylinders.0], &cylinders[p.cylinders.1]);
                json!({
                    "cylinders": [a.name, b.name],
                    "links": [a.link, b.link],
                    "kind": p.kind.name(),
                    "counted": p.excluded.is_none(),
                    "why": p.excluded.as_ref().map(|e| e.describe()).unwrap_or_default(),
                })
            })
            .collect();
        writeln!(out, "{}", serde_json::to_string_pretty(&list)?)?;
        return Ok(());
    }
    let counted = pairs.iter().filter(|p| p.excluded.is_none()).count();
    writeln!(
        out,
        "{} pairs of {} cylinders, {counted} counted{}",
        pairs.len(),
        cylinders.len(),
        if config.pairs.enabled {
            ""
        } else {
            " (pairs.self is false: no SELF pair computed)"
        }
    )?;
    for p in &pairs {
        let (a, b) = (&cylinders[p.cylinders.0], &cylinders[p.cylinders.1]);
        let why = p
            .excluded
            .as_ref()
            .map_or("counted".to_string(), |e| e.describe());
        writeln!(
            out,
            "{:<20} {:<20} {:<6} {why}",
            a.name,
            b.name,
            p.kind.name()
        )?;
    }
    Ok(())
}

/// `odt robot poses`: every link's and cylinder's pose for one set of joint values.
pub fn poses(config: &Config, joints: &str, as_json: bool) -> Result<()> {
    let robot = config.robots.model()?;
    let mut out = std::io::stdout().lock();
    let positions = super::joint_positions(&robot, &parse_joints(joints)?)?;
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
        "cylinder", "link", "radius", "half_h", "center x y z (m)"
    )?;
    for (cylinder, pose) in robot.cylinders().iter().zip(&placement.world_from_cylinder) {
        let center = match pose {
            Some(p) => {
                let t = p.translation.vector;
                format!("{:>9.4} {:>9.4} {:>9.4}", t.x, t.y, t.z)
            }
            None => "no pose".to_string(),
        };
        writeln!(
            out,
            "{:<20} {:<20} {:>8.4} {:>8.4}  {:>30}",
            cylinder.name, cylinder.link, cylinder.radius, cylinder.half_height, center
        )?;
    }
    Ok(())
}

/// Derives cylinders from the URDF; a description in the configuration is not read.
pub fn cylinders(config: &Config, out: &Path) -> Result<()> {
    let robot = match config.robots.robots.as_slice() {
        [one] => &one.robot,
        _ => anyhow::bail!(
            "robots.names lists {} robots: derive each one's cylinders with a params file (or \
            flags) of that robot alone",
            config.robots.robots.len()
        ),
    };
    let urdf = UrdfRobot::read(robot.urdf.as_ref().ok_or(RobotError::NoUrdf)?)?;
    let description = derive_description(&urdf, &robot.packages, robot.mesh_padding)?;
    description.write(out)?;
    eprintln!(
        "odt: wrote {} cylinders of '{}' to {}",
        description.cylinders.len(),
        urdf.name,
        out.display()
    );
    Ok(())
}
