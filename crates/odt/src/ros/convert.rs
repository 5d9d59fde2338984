//! Messages to core types on the way in, core results to messages on the way out: nothing else.

use crate::distance::{CylinderDistance, PairKind, Status};
use crate::robot::{Cylinder, RobotModel};
use crate::tracking::{Distances, JointInput, StampedTransform, Verdict};

use super::msg::{
    self, ColorRGBA, DistanceArray, Header, JointState, Marker, MarkerArray, PairDistanceArray,
    Point, SafetyState, TransformStamped, Vector3,
};

impl JointState {
    /// The joint state as the tracking takes it.
    pub fn input(&self) -> JointInput<'_> {
        JointInput {
            names: &self.name,
            positions: &self.position,
            velocities: &self.velocity,
            efforts: &self.effort,
            stamp_ns: self.header.stamp.nanos(),
        }
    }
}

impl TransformStamped {
    /// The transform as the tracking takes it.
    pub fn stamped(&self) -> StampedTransform<'_> {
        let (v, q) = (self.transform.translation, self.transform.rotation);
        StampedTransform {
            parent: &self.header.frame_id,
            child: &self.child_frame_id,
            stamp_ns: self.header.stamp.nanos(),
            translation: [v.x, v.y, v.z],
            rotation: [q.x, q.y, q.z, q.w],
        }
    }
}

impl msg::CylinderDistance {
    /// One cylinder's result as `odt_msgs/CylinderDistance`: points NaN without a closest pair.
    pub fn new(cylinder: &Cylinder, result: &CylinderDistance) -> Self {
        let pair = result.closest;
        Self {
            cylinder: cylinder.name.clone(),
            link: cylinder.link.clone(),
            status: result.status as u8,
            distance: result.distance,
            in_collision: result.in_collision,
            cylinder_point: pair.map_or(Point::NAN, |p| p.cylinder_point.into()),
            obstacle_point: pair.map_or(Point::NAN, |p| p.obstacle_point.into()),
            voxel_center: pair.map_or(Point::NAN, |p| p.voxel_center.into()),
            voxel_size: pair.map_or(f64::NAN, |p| p.voxel_size),
        }
    }
}

impl DistanceArray {
    /// The distances of `cylinders` (the robot's, in order) as `odt_msgs/DistanceArray` in
    /// `frame_id`, stamped with the joint state they answer; `latency` is the node's to fill.
    pub fn new(distances: &Distances, cylinders: &[Cylinder], frame_id: &str) -> Self {
        let report = &distances.report;
        let closest = report.closest();
        Self {
            header: Header {
                stamp: msg::Time::from_nanos(distances.stamp_ns),
                frame_id: frame_id.into(),
            },
            cylinders: cylinders
                .iter()
                .zip(&report.cylinders)
                .map(|(cylinder, result)| msg::CylinderDistance::new(cylinder, result))
                .collect(),
            min_distance: closest.map_or(f64::INFINITY, |(_, d)| d),
            closest_cylinder: closest.map_or(String::new(), |(i, _)| cylinders[i].name.clone()),
            max_distance: distances.margin,
            voxels_in_region: u32::try_from(report.voxels_in_region).unwrap_or(u32::MAX),
            map_revision: distances.map_revision,
            latency: 0.0,
        }
    }
}

impl PairDistanceArray {
    /// The pair distances of `distances` (between the cylinders of `robot`, in order) as
    /// `odt_msgs/PairDistanceArray` in `frame_id`, stamped with the joint state they answer.
    pub fn new(distances: &Distances, robot: &RobotModel, frame_id: &str) -> Self {
        let cylinders = robot.cylinders();
        let name = |i: usize| cylinders.get(i).map_or(String::new(), |c| c.name.clone());
        Self {
            header: Header {
                stamp: msg::Time::from_nanos(distances.stamp_ns),
                frame_id: frame_id.into(),
            },
            robots: robot.parts().iter().map(|p| p.name.clone()).collect(),
            // A robot with no joint state yet: zero, as an unset stamp is.
            joint_state_stamps: distances
                .robot_stamps
                .iter()
                .map(|s| s.map_or(msg::Time::default(), msg::Time::from_nanos))
                .collect(),
            pairs: distances
                .pairs
                .iter()
                .map(|pair| msg::PairDistance {
                    cylinder: name(pair.cylinder),
                    other: pair.other.map_or(String::new(), name),
                    kind: pair.kind as u8,
                    status: pair.status as u8,
                    distance: pair.distance,
                    in_collision: pair.in_collision,
                    cylinder_point: pair.points.map_or(Point::NAN, |(p, _)| p.into()),
                    other_point: pair.points.map_or(Point::NAN, |(_, q)| q.into()),
                })
                .collect(),
            max_distance: distances.margin,
        }
    }
}

impl SafetyState {
    /// A verdict on `cylinders` (the robot's, in order) as `odt_msgs/SafetyState` in
    /// `frame_id`.
    pub fn new(verdict: &Verdict, cylinders: &[Cylinder], frame_id: &str) -> Self {
        Self {
            header: Header {
                stamp: msg::Time::from_nanos(verdict.stamp_ns),
                frame_id: frame_id.into(),
            },
            state: verdict.state as u8,
            cylinder: verdict
                .cylinder
                .and_then(|c| cylinders.get(c))
                .map_or(String::new(), |c| c.name.clone()),
            obstacle: verdict
                .obstacle
                .map_or(String::new(), |o| o.name().to_string()),
            distance: verdict.distance,
            threshold: verdict.threshold,
            joint_state_age: verdict.joint_state_age,
            map_age: verdict.map_age,
            reasons: verdict.reasons.clone(),
        }
    }
}

impl MarkerArray {
    /// RViz markers: each placed cylinder coloured from red (touching) to green (at the margin
    /// or beyond), grey without a distance; a line between the closest points; for each pair
    /// entry a line between the cylinder's and its nearest partner's closest points (orange to
    /// another robot, violet to its own).
    pub fn new(distances: &Distances, header: &Header) -> Self {
        let mut markers = Vec::with_capacity(2 * distances.cylinders.len() + distances.pairs.len());
        let base = |ns: &str, index: usize, kind: i32| Marker {
            header: header.clone(),
            ns: ns.into(),
            id: i32::try_from(index).unwrap_or(i32::MAX),
            kind,
            ..Marker::default()
        };
        let results = distances.cylinders.iter().zip(&distances.report.cylinders);
        for (i, (placed, result)) in results.enumerate() {
            markers.push(match placed {
                Some(c) => Marker {
                    action: Marker::ADD,
                    pose: (&c.world_from_cylinder).into(),
                    scale: Vector3 {
                        x: 2.0 * c.radius,
                        y: 2.0 * c.radius,
                        z: 2.0 * c.half_height,
                    },
                    color: color(result, distances.margin),
                    ..base("cylinders", i, Marker::CYLINDER)
                },
                None => Marker {
                    action: Marker::DELETE,
                    ..base("cylinders", i, Marker::CYLINDER)
                },
            });
            let points = result
                .closest
                .map(|pair| (pair.cylinder_point, pair.obstacle_point));
            markers.push(line(
                base("closest_points", i, Marker::LINE_LIST),
                points,
                (1.0, 1.0, 1.0),
            ));
        }
        for pair in &distances.pairs {
            let (ns, rgb) = match pair.kind {
                PairKind::Robot => ("robot_pairs", (1.0, 0.5, 0.0)),
                PairKind::Own => ("self_pairs", (0.6, 0.2, 1.0)),
            };
            markers.push(line(
                base(ns, pair.cylinder, Marker::LINE_LIST),
                pair.points,
                rgb,
            ));
        }
        MarkerArray { markers }
    }
}

/// `base` as a line of colour `rgb` between two points, or deleted without them.
fn line(
    base: Marker,
    points: Option<(nalgebra::Point3<f64>, nalgebra::Point3<f64>)>,
    (r, g, b): (f32, f32, f32),
) -> Marker {
    match points {
        Some((p, q)) => Marker {
            action: Marker::ADD,
            scale: Vector3 {
                x: 0.01,
                ..Vector3::default()
            },
            color: ColorRGBA { r, g, b, a: 1.0 },
            points: vec![p.into(), q.into()],
            ..base
        },
        None => Marker {
            action: Marker::DELETE,
            ..base
        },
    }
}

/// Red at contact to green at the margin; grey without a distance.
fn color(result: &CylinderDistance, margin: f64) -> ColorRGBA {
    let fraction = match result.status {
        Status::Ok if margin > 0.0 => (result.distance / margin).clamp(0.0, 1.0) as f32,
        Status::Ok => 0.0,
        Status::OutOfRange => 1.0,
        Status::NoPose | Status::NoMap => {
            return ColorRGBA {
                r: 0.5,
                g: 0.5,
                b: 0.5,
                a: 0.6,
            }
        }
    };
    ColorRGBA {
        r: 1.0 - fraction,
        g: fraction,
        b: 0.0,
        a: 0.6,
    }
}
