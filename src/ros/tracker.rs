//! The node's logic without DDS: joint states in (checked, merged), distances and markers out,
//! the map held as an immutable snapshot, counters for /diagnostics.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;
use std::time::Instant;

use crate::config::Config;
use crate::distance::{DistanceQuery, DistanceReport, PlacedCylinder, Status};
use crate::map::{MapConfig, MapError, OccupancyMap};
use crate::robot::{JointPositions, JointValueError, Placement, RobotModel};

use super::msg::{
    self, ColorRGBA, DistanceArray, Header, JointState, Marker, MarkerArray, Point, Vector3,
};
use super::timed::{Missing, TimedSamples};

/// A map the distances are computed on; replaced as a whole, never changed in place.
#[derive(Clone, Debug)]
pub struct MapSnapshot {
    pub map: Arc<OccupancyMap>,
    /// 1 for the first map, +1 for every change.
    pub revision: u64,
    /// The map holds at least one known cell: a map of nothing known is no map (NO_MAP).
    pub known: bool,
    pub updated: Instant,
}

impl MapSnapshot {
    fn new(map: Arc<OccupancyMap>, revision: u64) -> Self {
        Self {
            known: map.has_known_cells(),
            map,
            revision,
            updated: Instant::now(),
        }
    }
}

/// Why a joint state was not used at all.
#[derive(Debug, PartialEq)]
pub enum Rejection {
    Lengths(String),
    /// A value the robot model refuses (NaN or infinite).
    Joint(JointValueError),
    Duplicate(String),
    NoKnownJoint(Vec<String>),
}

/// Joint states naming more joints than this are dropped: checking them must stay cheap.
const MAX_JOINT_NAMES: usize = 10_000;
/// Names listed in a log line at most.
const NAMES_TOLD: usize = 10;

/// The first few names, and how many more: a log line stays short whatever a message holds.
pub fn name_list(names: &[String]) -> String {
    let mut text = names
        .iter()
        .take(NAMES_TOLD)
        .map(String::as_str)
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > NAMES_TOLD {
        text.push_str(&format!(" and {} more", names.len() - NAMES_TOLD));
    }
    text
}

impl Rejection {
    /// The kind of problem, for throttling each kind on its own.
    pub fn kind(&self) -> &'static str {
        match self {
            Rejection::Lengths(_) => "joint_states_lengths",
            Rejection::Joint(_) => "joint_states_bad_value",
            Rejection::Duplicate(_) => "joint_states_duplicate",
            Rejection::NoKnownJoint(_) => "joint_states_no_known_joint",
        }
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::Lengths(what) => write!(f, "{what}"),
            Rejection::Joint(e) => write!(f, "{e}"),
            Rejection::Duplicate(joint) => write!(f, "joint '{joint}' is given twice"),
            Rejection::NoKnownJoint(names) => write!(
                f,
                "none of its joints is a joint of the robot: {}",
                name_list(names)
            ),
        }
    }
}

/// What a joint state that was used still had wrong.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Accepted {
    /// Names that are not movable joints of the robot (other robots' joints, fixed joints).
    pub ignored: Vec<String>,
    /// Values taken with a remark (outside limits, a mimic joint's value not used).
    pub warnings: Vec<String>,
}

/// Counts for /diagnostics since start-up.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    pub joint_states_received: u64,
    /// Not used at all: bad arrays, NaN, no joint of the robot, undecodable.
    pub joint_states_dropped: u64,
    /// Used, but superseded by a newer one before their distances were computed.
    pub joint_states_skipped: u64,
    /// Used with names that are not joints of the robot ignored.
    pub joint_states_with_unknown_names: u64,
    /// Never received: gaps in a publisher's sequence numbers (lost on the way, or overwritten
    /// in the subscription's queue before they were read).
    pub joint_states_lost: u64,
    pub distances_published: u64,
    /// Computed but not sent: the publisher refused (a reliable subscriber's window was full).
    pub distances_not_sent: u64,
}

/// The robot, its last known joint positions, the map, and the query.
pub struct Tracker {
    robot: RobotModel,
    query: DistanceQuery,
    map_config: MapConfig,
    positions: JointPositions,
    placement: Placement,
    map: Option<MapSnapshot>,
    pub counters: Counters,
    /// When the last joint state was used.
    pub last_joint_state: Option<Instant>,
    /// From the arrival of the last integrated cloud to the distances on the map that holds it, s.
    pub last_cloud_to_distance: Option<f64>,
    /// The last sequence number seen from each publisher of joint states.
    sequences: HashMap<Vec<u8>, i64>,
}

/// Publishers whose sequence numbers are followed; more (publishers that came and went) restart
/// the count rather than grow without bound.
const MAX_PUBLISHERS: usize = 1024;

impl Tracker {
    /// The robot and the map of the configuration, both loaded now: a bad file stops start-up.
    pub fn load(config: &Config) -> Result<(Self, Vec<String>), TrackerError> {
        let robot = RobotModel::load(&config.robot)?;
        let (map, reports) = OccupancyMap::from_config(&config.map, &mut |_, _, _| {})?;
        let warnings = reports
            .iter()
            .flat_map(|r| r.warnings.iter().map(|w| w.to_string()))
            .collect();
        let positions = robot.unknown_positions();
        let mut tracker = Self {
            robot,
            query: config.distance,
            map_config: config.map.clone(),
            positions,
            placement: Placement::default(),
            map: None,
            counters: Counters::default(),
            last_joint_state: None,
            last_cloud_to_distance: None,
            sequences: HashMap::new(),
        };
        tracker.replace_map(Arc::new(map));
        Ok((tracker, warnings))
    }

    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// The last known joint positions.
    pub fn positions(&self) -> &JointPositions {
        &self.positions
    }

    pub fn map(&self) -> Option<&MapSnapshot> {
        self.map.as_ref()
    }

    /// A map of one's own to change (clouds go into it), starting as the current one.
    pub fn map_to_build_on(&self) -> Result<OccupancyMap, MapError> {
        match &self.map {
            Some(snapshot) => Ok((*snapshot.map).clone()),
            None => OccupancyMap::new(self.map_config.resolution, self.map_config.occupancy),
        }
    }

    /// Makes `map` the current one, a new revision; returns the one it replaces.
    pub fn replace_map(&mut self, map: Arc<OccupancyMap>) -> Option<Arc<OccupancyMap>> {
        let revision = self.map.as_ref().map_or(1, |m| m.revision + 1);
        self.map
            .replace(MapSnapshot::new(map, revision))
            .map(|old| old.map)
    }

    /// Forgets every cell (static ones too): NO_MAP until the map gets data again.
    pub fn clear_map(&mut self) -> Result<(), MapError> {
        let mut map = OccupancyMap::new(self.map_config.resolution, self.map_config.occupancy)?;
        map.set_protect_static(self.map_config.static_cad);
        self.replace_map(Arc::new(map));
        Ok(())
    }

    /// Takes the positions of a joint state, all or nothing, into the last known positions.
    pub fn apply(&mut self, state: &JointState) -> Result<Accepted, Rejection> {
        self.counters.joint_states_received += 1;
        let result = self.check_and_set(state);
        match &result {
            Ok(accepted) => {
                self.last_joint_state = Some(Instant::now());
                if !accepted.ignored.is_empty() {
                    self.counters.joint_states_with_unknown_names += 1;
                }
            }
            Err(_) => self.counters.joint_states_dropped += 1,
        }
        result
    }

    /// Counts the messages of `publisher` that never arrived before this one, `sequence`.
    pub fn note_sequence(&mut self, publisher: &[u8], sequence: i64) {
        match self.sequences.get_mut(publisher) {
            Some(last) => {
                // The numbers come from the remote writer: no arithmetic on them may overflow.
                let gap = i128::from(sequence) - i128::from(*last) - 1;
                if gap > 0 {
                    let gap = u64::try_from(gap).unwrap_or(u64::MAX);
                    self.counters.joint_states_lost =
                        self.counters.joint_states_lost.saturating_add(gap);
                }
                *last = (*last).max(sequence);
            }
            None => {
                if self.sequences.len() >= MAX_PUBLISHERS {
                    self.sequences.clear();
                }
                self.sequences.insert(publisher.to_vec(), sequence);
            }
        }
    }

    /// A message that could not even be decoded.
    pub fn count_undecodable(&mut self) {
        self.counters.joint_states_received += 1;
        self.counters.joint_states_dropped += 1;
    }

    fn check_and_set(&mut self, state: &JointState) -> Result<Accepted, Rejection> {
        let names = state.name.len();
        if names > MAX_JOINT_NAMES {
            return Err(Rejection::Lengths(format!(
                "{names} names, more than the {MAX_JOINT_NAMES} a joint state may carry"
            )));
        }
        let length_error = |field: &str, n: usize| {
            Rejection::Lengths(format!("{n} {field} values for {names} names"))
        };
        if state.position.len() != names {
            return Err(length_error("position", state.position.len()));
        }
        for (field, values) in [("velocity", &state.velocity), ("effort", &state.effort)] {
            if !values.is_empty() && values.len() != names {
                return Err(length_error(field, values.len()));
            }
        }
        let mut accepted = Accepted::default();
        let mut known = Vec::with_capacity(names);
        let mut seen = HashSet::with_capacity(names);
        for (name, &value) in state.name.iter().zip(&state.position) {
            if !seen.insert(name.as_str()) {
                return Err(Rejection::Duplicate(name.clone()));
            }
            let movable = self.robot.tree().joint_index(name).is_some_and(|j| {
                self.robot.tree().joints()[j].kind != crate::robot::JointKind::Fixed
            });
            if movable {
                known.push((name.as_str(), value));
            } else {
                accepted.ignored.push(name.clone());
            }
        }
        if known.is_empty() {
            return Err(Rejection::NoKnownJoint(accepted.ignored));
        }
        match self.robot.set_positions(&mut self.positions, known) {
            Ok(warnings) => {
                accepted.warnings = warnings.iter().map(|w| w.to_string()).collect();
                Ok(accepted)
            }
            Err(e) => Err(Rejection::Joint(e)),
        }
    }

    /// The distances of every cylinder at the last known positions, on the current map.
    pub fn distances(
        &mut self,
        header: Header,
    ) -> (DistanceArray, Vec<Option<PlacedCylinder>>, DistanceReport) {
        self.robot.place_into(&self.positions, &mut self.placement);
        let cylinders = PlacedCylinder::place_all(self.robot.cylinders(), &self.placement);
        let (report, revision) = match &self.map {
            Some(snapshot) if snapshot.known => {
                (self.query.run(&snapshot.map, &cylinders), snapshot.revision)
            }
            map => (
                DistanceReport::no_map(&cylinders),
                map.as_ref().map_or(0, |m| m.revision),
            ),
        };
        let message = self.distance_array(header, &report, revision);
        (message, cylinders, report)
    }

    fn distance_array(
        &self,
        header: Header,
        report: &DistanceReport,
        revision: u64,
    ) -> DistanceArray {
        let closest = report.closest();
        let cylinders = self
            .robot
            .cylinders()
            .iter()
            .zip(&report.cylinders)
            .map(|(cylinder, result)| {
                let pair = result.closest;
                msg::CylinderDistance {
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
            })
            .collect();
        DistanceArray {
            header,
            cylinders,
            min_distance: closest.map_or(f64::INFINITY, |(_, d)| d),
            closest_cylinder: closest.map_or(String::new(), |(i, _)| {
                self.robot.cylinders()[i].name.clone()
            }),
            max_distance: self.query.max_distance,
            voxels_in_region: u32::try_from(report.voxels_in_region).unwrap_or(u32::MAX),
            map_revision: revision,
            latency: 0.0,
        }
    }

    /// RViz markers: each placed cylinder coloured from red (touching) to green (at the margin
    /// or beyond), grey without a distance; a line between the closest points.
    pub fn markers(
        &self,
        header: &Header,
        cylinders: &[Option<PlacedCylinder>],
        report: &DistanceReport,
    ) -> MarkerArray {
        let mut markers = Vec::with_capacity(2 * cylinders.len());
        for (i, (placed, result)) in cylinders.iter().zip(&report.cylinders).enumerate() {
            let id = i32::try_from(i).unwrap_or(i32::MAX);
            let base = |ns: &str, kind: i32| Marker {
                header: header.clone(),
                ns: ns.into(),
                id,
                kind,
                ..Marker::default()
            };
            markers.push(match placed {
                Some(c) => Marker {
                    action: Marker::ADD,
                    pose: (&c.world_from_cylinder).into(),
                    scale: Vector3 {
                        x: 2.0 * c.radius,
                        y: 2.0 * c.radius,
                        z: 2.0 * c.half_height,
                    },
                    color: self.color(result),
                    ..base("cylinders", Marker::CYLINDER)
                },
                None => Marker {
                    action: Marker::DELETE,
                    ..base("cylinders", Marker::CYLINDER)
                },
            });
            markers.push(match result.closest {
                Some(pair) => Marker {
                    action: Marker::ADD,
                    scale: Vector3 {
                        x: 0.01,
                        ..Vector3::default()
                    },
                    color: ColorRGBA {
                        r: 1.0,
                        g: 1.0,
                        b: 1.0,
                        a: 1.0,
                    },
                    points: vec![pair.cylinder_point.into(), pair.obstacle_point.into()],
                    ..base("closest_points", Marker::LINE_LIST)
                },
                None => Marker {
                    action: Marker::DELETE,
                    ..base("closest_points", Marker::LINE_LIST)
                },
            });
        }
        MarkerArray { markers }
    }

    fn color(&self, result: &crate::distance::CylinderDistance) -> ColorRGBA {
        let fraction = match result.status {
            Status::Ok if self.query.max_distance > 0.0 => {
                (result.distance / self.query.max_distance).clamp(0.0, 1.0) as f32
            }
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

    /// How many cylinders have no pose at the last known positions (joints never received).
    pub fn cylinders_without_pose(&self) -> usize {
        self.placement
            .world_from_cylinder
            .iter()
            .filter(|p| p.is_none())
            .count()
    }
}

/// Start-up failures of the tracker: the robot or the map could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    #[error(transparent)]
    Map(#[from] MapError),
}

/// Joint positions by the stamps of the joint states that gave them, for placing the robot at a
/// cloud's stamp (the self filter). Bounded: the last 10 s, at most 10,000 entries.
#[derive(Debug)]
pub struct JointHistory(TimedSamples<JointPositions>);

impl Default for JointHistory {
    fn default() -> Self {
        Self(TimedSamples::new(10_000_000_000, 10_000))
    }
}

impl JointHistory {
    /// Adds the positions in force from `stamp_ns` on.
    pub fn push(&mut self, stamp_ns: i64, positions: JointPositions) {
        self.0.push(stamp_ns, positions);
    }

    /// The positions at `time_ns`: interpolated between the joint states around it, or the
    /// nearest one within `tolerance_ns`.
    pub fn at(&self, time_ns: i64, tolerance_ns: i64) -> Result<JointPositions, Missing> {
        self.0
            .at(time_ns, tolerance_ns, |a, b, f| a.interpolate(b, f))
    }
}
