//! ODT's one configuration: the ROS 2 parameters file of the node, shared by every subcommand,
//! validated once into typed values against one [`schema`] of every parameter.

pub mod docs;
mod params;
pub mod schema;

use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

pub use params::{resolve_path, ParamOrigin, ParamReader, ParamValue, Parameters};

use schema::Param;

use crate::distance::{CylinderPairs, DistanceQuery, Method};
use crate::map::{
    Aabb, CadMode, CadModel, CloudFilter, MapConfig, OccupancyModel, OccupancyParams,
};
use crate::robot::{PackageMap, PairKind, PairRules, RobotConfig, RobotError, RobotModel, Srdf};
use crate::tracking::{
    CloudIntegrator, CloudPolicy, Now, SafetyPolicy, Ssm, Tracker, TrackerError,
};
pub use crate::tracking::{Level, Thresholds};

/// The node's name, and the section of the params file that configures ODT.
pub const NODE_NAME: &str = "odt";

/// A configuration that cannot be used; names the file or the parameter.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The params file cannot be read, is not YAML, or is not laid out as a ROS 2 params file
    /// (no section for the node, a key that is not a string, ...).
    #[error("{path}: {message}")]
    File {
        /// The params file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A parameter's value has the wrong type, or is no ROS 2 parameter value at all (null, a
    /// mapping, an array of mixed types).
    #[error("parameter '{name}' ({origin}): {message}")]
    Type {
        /// The parameter's dotted name.
        name: String,
        /// Where it was set.
        origin: ParamOrigin,
        /// The type expected and the value got, or why it is no parameter value.
        message: String,
    },
    /// A parameter's value has the right type but is out of its range, or does not fit the other
    /// parameters (a threshold beyond the margin, clamps out of order, a CAD model with no file).
    #[error("parameter '{name}' ({origin}): {message}")]
    Value {
        /// The parameter's dotted name.
        name: String,
        /// Where it was set.
        origin: ParamOrigin,
        /// Why the value is refused.
        message: String,
    },
    /// A parameter is set that ODT does not have (a typo, most likely), or an entry of a list
    /// that the list does not name.
    #[error("unknown parameter '{name}' ({origin}){}", suggestion.as_ref().map(|s| format!("; did you mean '{s}'?")).unwrap_or_default())]
    Unknown {
        /// The parameter's dotted name.
        name: String,
        /// Where it was set.
        origin: ParamOrigin,
        /// The nearest known name, if one is close.
        suggestion: Option<String>,
    },
    /// A `NAME:=VALUE` of the command line has no `:=`, or a value that is no parameter value.
    #[error("'{assignment}': {message}")]
    Assignment {
        /// The assignment as given.
        assignment: String,
        /// What is wrong with it.
        message: String,
    },
}

/// Everything ODT is configured with.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The robots: each one's URDF, cylinders, packages and pose in the world frame.
    pub robots: RobotsConfig,
    /// The map: its resolution and occupancy model, the initial map file and the CAD models.
    pub map: MapConfig,
    /// The distance query: the margin and the method.
    pub distance: DistanceQuery,
    /// What the ROS 2 node does beyond the distances.
    pub node: NodeConfig,
    /// Live depth clouds into the node's map.
    pub clouds: CloudConfig,
    /// The separation thresholds a verified motion must keep.
    pub safety: SafetyConfig,
    /// Which of the robot's own cylinder pairs count.
    pub pairs: PairsConfig,
}

/// The robots of the cell: the one of `robot.*`, or those of `robots.names`.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotsConfig {
    /// The name of the fixed frame of the cell, the frame of every output.
    pub world_frame: String,
    /// Each robot, in the order of `robots.names` (one, named `""`, for `robot.*`).
    pub robots: Vec<RobotEntry>,
    /// With several robots, a robot's joint states this far behind the newest robot's leave it
    /// without a pose, s.
    pub max_stamp_skew: f64,
}

/// One robot of the cell.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotEntry {
    /// Its name, the prefix of its names in the cell (`""` for the one robot of `robot.*`).
    pub name: String,
    /// Its URDF, cylinders, packages and pose.
    pub robot: RobotConfig,
    /// Its MoveIt SRDF, whose disabled pairs are no self pairs.
    pub srdf: Option<PathBuf>,
    /// Its joint-states topic (relative names resolve against the node's namespace).
    pub joint_states: String,
}

impl RobotsConfig {
    /// The robots as one model, loaded now: the one robot as it is, several combined, each
    /// one's names prefixed with its own ([`RobotModel::combine`]).
    pub fn model(&self) -> Result<RobotModel, RobotError> {
        match self.robots.as_slice() {
            [one] if one.name.is_empty() => RobotModel::load(&one.robot),
            robots => RobotModel::combine(
                &self.world_frame,
                robots
                    .iter()
                    .map(|r| Ok((r.name.clone(), RobotModel::load(&r.robot)?)))
                    .collect::<Result<_, RobotError>>()?,
            ),
        }
    }

    /// Every joint-states topic, with the robots (by index) that listen to it.
    pub fn joint_state_topics(&self) -> Vec<(String, Vec<usize>)> {
        let mut topics: Vec<(String, Vec<usize>)> = Vec::new();
        for (index, robot) in self.robots.iter().enumerate() {
            match topics.iter_mut().find(|(t, _)| *t == robot.joint_states) {
                Some((_, robots)) => robots.push(index),
                None => topics.push((robot.joint_states.clone(), vec![index])),
            }
        }
        topics
    }

    /// Adds a package map entry to every robot (the command line's `--package`).
    pub fn add_package(&mut self, name: String, dir: PathBuf) {
        for robot in &mut self.robots {
            robot.robot.packages.insert(name.clone(), dir.clone());
        }
    }
}

/// Which pairs of cylinders are computed, and which count.
#[derive(Clone, Debug, PartialEq)]
pub struct PairsConfig {
    /// Self distances are computed (`pairs.self`).
    pub enabled: bool,
    /// Pairs of adjacent bodies count (`pairs.adjacent`).
    pub adjacent: bool,
    /// Link pairs that do not count (`pairs.disabled`), by the model's link names.
    pub disabled: Vec<(String, String)>,
}

impl PairsConfig {
    /// The rules these give for `robots`, their SRDFs read now.
    pub fn rules(&self, robots: &RobotsConfig) -> Result<PairRules, RobotError> {
        Ok(PairRules {
            adjacent: self.adjacent,
            srdfs: robots
                .robots
                .iter()
                .map(|r| r.srdf.as_deref().map(Srdf::read).transpose())
                .collect::<Result<_, _>>()?,
            disabled: self.disabled.clone(),
        })
    }

    /// The counted pairs of `model` (loaded from `robots`): every robot pair, and the self
    /// pairs unless self distances are off.
    pub fn counted(
        &self,
        robots: &RobotsConfig,
        model: &RobotModel,
    ) -> Result<CylinderPairs, RobotError> {
        let pairs = model.pairings(&self.rules(robots)?)?;
        Ok(CylinderPairs::new(
            model.cylinders().len(),
            pairs
                .into_iter()
                .filter(|p| p.excluded.is_none() && (self.enabled || p.kind == PairKind::Robot))
                .map(|p| (p.cylinders.0, p.cylinders.1, p.kind)),
        ))
    }
}

/// How the safety verdict is reached: the constant thresholds of every cylinder (one pair for
/// all, and the cylinders that have their own) or speed and separation monitoring, the
/// hysteresis, and what makes it UNKNOWN.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyConfig {
    /// The timer's rate of the verdict, Hz.
    pub rate: f64,
    /// With clouds: a map older than this makes the verdict UNKNOWN, s.
    pub max_map_age: f64,
    /// A distance computation longer than this makes the verdict UNKNOWN, s.
    pub watchdog: f64,
    /// Leaving a state needs the distance above its threshold plus this, m.
    pub hysteresis: f64,
    /// ... for this long, s.
    pub hold_time: f64,
    /// Speed and separation monitoring instead of the constant thresholds.
    pub ssm: Option<Ssm>,
    /// The thresholds of every cylinder without its own (`safety.warning_distance`,
    /// `safety.stop_distance`).
    pub default: Thresholds,
    /// By cylinder name, in the order of `safety.cylinders.names`.
    pub cylinders: Vec<(String, Thresholds)>,
    /// Where `safety.cylinders.names` was set.
    pub names_origin: ParamOrigin,
}

impl SafetyConfig {
    /// Every cylinder with thresholds of its own is one of `cylinders` (a typo would leave the
    /// cylinder at the default thresholds unnoticed).
    pub fn check_cylinders<'a>(
        &self,
        cylinders: impl Iterator<Item = &'a str> + Clone,
    ) -> Result<(), ConfigError> {
        for (name, _) in &self.cylinders {
            if !cylinders.clone().any(|c| c == name) {
                return Err(ConfigError::Value {
                    name: schema::SAFETY_CYLINDERS.name.into(),
                    origin: self.names_origin.clone(),
                    message: format!(
                        "'{name}' is not a cylinder of the robot (its cylinders: {})",
                        cylinders.clone().collect::<Vec<_>>().join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    /// The thresholds of the cylinder called `name`.
    pub fn thresholds(&self, name: &str) -> Thresholds {
        self.cylinders
            .iter()
            .find(|(n, _)| n == name)
            .map_or(self.default, |(_, t)| *t)
    }
}

/// Live depth clouds into the node's map.
#[derive(Clone, Debug, PartialEq)]
pub struct CloudConfig {
    /// `sensor_msgs/PointCloud2` topics; none: the map changes only through the services.
    pub topics: Vec<String>,
    /// Reliable subscriptions (matched by reliable publishers only) instead of best effort.
    pub reliable: bool,
    /// How the clouds are taken into the map.
    pub policy: CloudPolicy,
    /// `occupied_voxels` at most this often, Hz; 0: never.
    pub occupied_voxels_rate: f64,
    /// Threads that integrate a cloud (the others stay with the distances).
    pub threads: usize,
    /// A map older than this is a warning, s.
    pub max_map_age: f64,
}

/// How ROS 2 services are carried over DDS: each ROS middleware (rmw) does it its own way, and a
/// client only reaches a server that does it the same way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestReplyMapping {
    /// rmw_fastrtps_cpp, the default rmw of ROS 2.
    FastRtps,
    /// rmw_cyclonedds_cpp.
    CycloneDds,
}

impl RequestReplyMapping {
    /// The values of `node.service_mapping`, in the order of the variants.
    pub const NAMES: [&'static str; 2] = ["fastrtps", "cyclonedds"];

    /// The mapping called `name` (one of [`Self::NAMES`]); `None` for any other name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "fastrtps" => Some(Self::FastRtps),
            "cyclonedds" => Some(Self::CycloneDds),
            _ => None,
        }
    }
}

/// What the ROS 2 node (`odt run`) does beyond the distances.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeConfig {
    /// How the node's services are carried over DDS: the way of the rmw its clients use.
    pub service_mapping: RequestReplyMapping,
    /// No joint state for longer than this is a WARN on /diagnostics, s.
    pub joint_state_timeout: f64,
    /// `distance_markers` are published at most this often, Hz; 0: never.
    pub marker_rate: f64,
}

impl Config {
    /// The tracker of this configuration: its robot and its map loaded now (with the map's
    /// loading warnings).
    /// Its verdicts follow the safety policy of the configuration.
    pub fn tracker(&self, now: Now) -> Result<(Tracker, Vec<String>), TrackerError> {
        let timeout = self.node.joint_state_timeout;
        let robot = self.robots.model()?;
        let pairs = self.pairs.counted(&self.robots, &robot)?;
        let (mut tracker, warnings) = Tracker::load(robot, &self.map, self.distance, timeout, now)?;
        let policy = self.safety_policy(tracker.robot());
        tracker.set_safety(policy);
        tracker.set_pairs(pairs);
        tracker.set_max_stamp_skew(self.robots.max_stamp_skew);
        Ok((tracker, warnings))
    }

    /// The safety policy for the cylinders of `robot`.
    pub fn safety_policy(&self, robot: &RobotModel) -> SafetyPolicy {
        let safety = &self.safety;
        SafetyPolicy {
            thresholds: robot
                .cylinders()
                .iter()
                .map(|c| safety.thresholds(&c.name))
                .collect(),
            ssm: safety.ssm.clone(),
            hysteresis: safety.hysteresis,
            hold_time: safety.hold_time,
            joint_state_timeout: self.node.joint_state_timeout,
            max_map_age: (!self.clouds.topics.is_empty()).then_some(safety.max_map_age),
            watchdog: safety.watchdog,
            margin: self.distance.margin,
        }
    }

    /// How this configuration puts depth clouds into the map of `robot` (loaded from it).
    pub fn cloud_integrator(&self, robot: RobotModel) -> CloudIntegrator {
        CloudIntegrator {
            policy: self.clouds.policy.clone(),
            world_frame: self.robots.world_frame.clone(),
            robot,
            self_filter_padding: self.map.self_filter_padding,
        }
    }

    /// Validates a parameter set against the schema: types, ranges, and that no parameter is
    /// unknown.
    pub fn from_parameters(parameters: Parameters) -> Result<Self, ConfigError> {
        let mut p = parameters.reader();
        let robots = robots_config(&mut p)?;
        let map = map_config(&mut p)?;
        let distance = distance_query(&mut p)?;
        let mut disabled = Vec::new();
        for entry in p.read(&schema::PAIRS_DISABLED)? {
            match entry.split_whitespace().collect::<Vec<_>>()[..] {
                [a, b] => disabled.push((a.to_string(), b.to_string())),
                _ => {
                    return Err(p.refuse(
                        schema::PAIRS_DISABLED.name,
                        format!("entry '{entry}' is not two link names, \"LINK_A LINK_B\""),
                    ))
                }
            }
        }
        let pairs = PairsConfig {
            enabled: p.read(&schema::PAIRS_SELF)?,
            adjacent: p.read(&schema::PAIRS_ADJACENT)?,
            disabled,
        };
        let node = node_config(&mut p)?;
        let clouds = cloud_config(&mut p)?;
        let safety = safety_config(&mut p, distance.margin)?;
        p.finish()?;
        Ok(Self {
            robots,
            map,
            distance,
            node,
            clouds,
            safety,
            pairs,
        })
    }
}

/// A distance threshold's value, checked against the margin (a distance beyond it is not
/// computed, so a threshold there could not be checked) and against the threshold it must not
/// exceed (`ceiling`: its name and value).
fn threshold(
    p: &mut ParamReader,
    param: &Param<schema::Double>,
    entry: Option<(&str, f64)>,
    (margin, hysteresis): (f64, f64),
    ceiling: Option<(&str, f64)>,
) -> Result<(String, f64), ConfigError> {
    let name = entry.map_or(param.name.to_string(), |(e, _)| param.name_for(e));
    let value = match entry {
        None => p.read(param)?,
        Some((e, default)) => p.read_entry_or(param, e, default)?,
    };
    if value + hysteresis > margin {
        return Err(p.refuse(
            &name,
            format!(
                "{value} m plus safety.hysteresis ({hysteresis} m) is beyond distance.max_distance \
                ({margin} m): distances beyond the margin are not computed, so the threshold, or \
                leaving it, could not be checked"
            ),
        ));
    }
    if let Some((ceiling, limit)) = ceiling.filter(|(_, limit)| value > *limit) {
        return Err(p.refuse(&name, format!("{value} m is above {ceiling} ({limit} m)")));
    }
    Ok((name, value))
}

/// The warning and stop distances of one cylinder (`entry`, inheriting `default`) or of all.
fn thresholds(
    p: &mut ParamReader,
    entry: Option<(&str, Thresholds)>,
    margin: (f64, f64),
) -> Result<Thresholds, ConfigError> {
    let (warning_param, stop_param) = match entry {
        None => (
            &schema::SAFETY_WARNING_DISTANCE,
            &schema::SAFETY_STOP_DISTANCE,
        ),
        Some(_) => (
            &schema::CYLINDER_WARNING_DISTANCE,
            &schema::CYLINDER_STOP_DISTANCE,
        ),
    };
    let inherited = |level| entry.map(|(name, t): (&str, Thresholds)| (name, t.distance(level)));
    let (warning_name, warning) =
        threshold(p, warning_param, inherited(Level::Warning), margin, None)?;
    let (_, stop) = threshold(
        p,
        stop_param,
        inherited(Level::Stop),
        margin,
        Some((&warning_name, warning)),
    )?;
    Ok(Thresholds { warning, stop })
}

fn safety_config(p: &mut ParamReader, margin: f64) -> Result<SafetyConfig, ConfigError> {
    let hysteresis = p.read(&schema::SAFETY_HYSTERESIS)?;
    let rate = p.read(&schema::SAFETY_RATE)?;
    let max_map_age = p.read(&schema::SAFETY_MAX_MAP_AGE)?;
    let watchdog = p.read(&schema::SAFETY_WATCHDOG)?;
    let hold_time = p.read(&schema::SAFETY_HOLD_TIME)?;
    let ssm = ssm_config(p)?;
    // With SSM the constant thresholds are not in force: the margin does not bound them.
    let bound = if ssm.is_some() {
        (f64::INFINITY, 0.0)
    } else {
        (margin, hysteresis)
    };
    let default = thresholds(p, None, bound)?;
    let names = p.read(&schema::SAFETY_CYLINDERS)?;
    let names_origin = p.origin(schema::SAFETY_CYLINDERS.name);
    let mut cylinders = Vec::with_capacity(names.len());
    for name in names {
        let own = thresholds(p, Some((&name, default)), bound)?;
        cylinders.push((name, own));
    }
    Ok(SafetyConfig {
        rate,
        max_map_age,
        watchdog,
        hysteresis,
        hold_time,
        ssm,
        default,
        cylinders,
        names_origin,
    })
}

/// Speed and separation monitoring's parameters, if it is enabled (read either way: a typo in
/// them is caught whether or not it is on).
fn ssm_config(p: &mut ParamReader) -> Result<Option<Ssm>, ConfigError> {
    let enabled = p.read(&schema::SSM_ENABLED)?;
    let speeds = p.read(&schema::SSM_STOPPING_SPEEDS)?;
    let distances = p.read(&schema::SSM_STOPPING_DISTANCES)?;
    if speeds.len() != distances.len() {
        return Err(p.refuse(
            schema::SSM_STOPPING_DISTANCES.name,
            format!(
                "{} distances for {} speeds in safety.ssm.stopping_speeds: one per speed",
                distances.len(),
                speeds.len()
            ),
        ));
    }
    if speeds.len() == 1 {
        return Err(p.refuse(
            schema::SSM_STOPPING_SPEEDS.name,
            "a stopping table needs at least two rows (or none)".into(),
        ));
    }
    if speeds.first().is_some_and(|&v| v != 0.0) || speeds.windows(2).any(|w| w[1] <= w[0]) {
        return Err(p.refuse(
            schema::SSM_STOPPING_SPEEDS.name,
            format!("{speeds:?}: the speeds must increase strictly from 0"),
        ));
    }
    if distances.windows(2).any(|w| w[1] < w[0]) {
        return Err(p.refuse(
            schema::SSM_STOPPING_DISTANCES.name,
            format!("{distances:?}: a stopping distance may not decrease with speed"),
        ));
    }
    let ssm = Ssm {
        reaction_time: p.read(&schema::SSM_REACTION_TIME)?,
        stopping_time: p.read(&schema::SSM_STOPPING_TIME)?,
        stopping_distances: speeds.into_iter().zip(distances).collect(),
        human_speed: p.read(&schema::SSM_HUMAN_SPEED)?,
        iso13855_speed: p.read(&schema::SSM_ISO13855_SPEED)?,
        intrusion_distance: p.read(&schema::SSM_INTRUSION_DISTANCE)?,
        sensor_uncertainty: p.read(&schema::SSM_SENSOR_UNCERTAINTY)?,
        robot_uncertainty: p.read(&schema::SSM_ROBOT_UNCERTAINTY)?,
        warning_margin: p.read(&schema::SSM_WARNING_MARGIN)?,
    };
    Ok(enabled.then_some(ssm))
}

fn cloud_config(p: &mut ParamReader) -> Result<CloudConfig, ConfigError> {
    let topics = p.read(&schema::CLOUDS_TOPICS)?;
    let max_range = p.read(&schema::CLOUDS_MAX_RANGE)?;
    let crop = p
        .read(&schema::CLOUDS_CROP_BOX)?
        .map(|[x0, y0, z0, x1, y1, z1]| Aabb {
            min: Point3::new(x0, y0, z0),
            max: Point3::new(x1, y1, z1),
        });
    if let Some(crop) = crop.filter(|c| (0..3).any(|a| c.min[a] > c.max[a])) {
        return Err(p.refuse(
            schema::CLOUDS_CROP_BOX.name,
            format!(
                "min {:?} is above max {:?} on some axis",
                crop.min.coords.as_slice(),
                crop.max.coords.as_slice()
            ),
        ));
    }
    Ok(CloudConfig {
        topics,
        reliable: p.read(&schema::CLOUDS_RELIABLE)?,
        policy: CloudPolicy {
            max_range: (max_range >= 0.0).then_some(max_range),
            filter: CloudFilter {
                crop,
                leaf: p.read(&schema::CLOUDS_DOWNSAMPLE)?,
            },
            tf_tolerance: p.read(&schema::CLOUDS_TF_TOLERANCE)?,
            wait: p.read(&schema::CLOUDS_WAIT)?,
            max_points: p.read(&schema::CLOUDS_MAX_POINTS)? as u64,
            max_stamp_offset: p.read(&schema::CLOUDS_MAX_STAMP_OFFSET)?,
            max_transform_jump: p.read(&schema::CLOUDS_MAX_TRANSFORM_JUMP)?,
        },
        occupied_voxels_rate: p.read(&schema::CLOUDS_OCCUPIED_VOXELS_RATE)?,
        threads: p.read(&schema::CLOUDS_THREADS)? as usize,
        max_map_age: p.read(&schema::CLOUDS_MAX_MAP_AGE)?,
    })
}

fn node_config(p: &mut ParamReader) -> Result<NodeConfig, ConfigError> {
    let mapping = p.read(&schema::NODE_SERVICE_MAPPING)?;
    Ok(NodeConfig {
        service_mapping: RequestReplyMapping::from_name(&mapping)
            .unwrap_or(RequestReplyMapping::FastRtps),
        joint_state_timeout: p.read(&schema::NODE_JOINT_STATE_TIMEOUT)?,
        marker_rate: p.read(&schema::NODE_MARKER_RATE)?,
    })
}

fn distance_query(p: &mut ParamReader) -> Result<DistanceQuery, ConfigError> {
    let margin = p.read(&schema::DISTANCE_MAX_DISTANCE)?;
    let method = p.read(&schema::DISTANCE_METHOD)?;
    Ok(DistanceQuery {
        margin,
        method: Method::from_name(&method).unwrap_or_default(),
    })
}

/// The robots: the one of `robot.*` and `world_from_root.*`, or each of `robots.names` by its
/// `robots.NAME.*` (then no `robot.*` may be set: it would be ignored).
fn robots_config(p: &mut ParamReader) -> Result<RobotsConfig, ConfigError> {
    let world_frame = p.read(&schema::WORLD_FRAME)?;
    let names = p.read(&schema::ROBOTS_NAMES)?;
    let max_stamp_skew = p.read(&schema::ROBOTS_MAX_STAMP_SKEW)?;
    let single = [
        schema::ROBOT_URDF.name,
        schema::ROBOT_DESCRIPTION.name,
        schema::ROBOT_PACKAGES.name,
        schema::ROBOT_MESH_PADDING.name,
        schema::ROBOT_SRDF.name,
        schema::WORLD_FROM_ROOT_TRANSLATION.name,
        schema::WORLD_FROM_ROOT_ROTATION.name,
    ];
    if names.is_empty() {
        let listed = p.read(&schema::ROBOT_PACKAGES)?;
        let packages = packages(p, schema::ROBOT_PACKAGES.name, listed)?;
        let robot = RobotConfig {
            urdf: p.read(&schema::ROBOT_URDF)?,
            description: p.read(&schema::ROBOT_DESCRIPTION)?,
            packages,
            mesh_padding: p.read(&schema::ROBOT_MESH_PADDING)?,
            world_frame: world_frame.clone(),
            world_from_root: pose(
                p.read(&schema::WORLD_FROM_ROOT_TRANSLATION)?,
                p.read(&schema::WORLD_FROM_ROOT_ROTATION)?,
            ),
        };
        let srdf = p.read(&schema::ROBOT_SRDF)?;
        return Ok(RobotsConfig {
            world_frame,
            robots: vec![RobotEntry {
                name: String::new(),
                robot,
                srdf,
                joint_states: "joint_states".into(),
            }],
            max_stamp_skew,
        });
    }
    if let Some(set) = single
        .iter()
        .find(|name| p.origin(name) != ParamOrigin::Default)
    {
        return Err(p.refuse(
            set,
            format!(
                "robots.names lists the robots of the cell ({}): each is configured by \
                robots.NAME.*, and {set} would be ignored",
                names.join(", ")
            ),
        ));
    }
    let mut robots: Vec<RobotEntry> = Vec::with_capacity(names.len());
    for name in names {
        let valid = name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid || robots.iter().any(|r| r.name == name) {
            return Err(p.refuse(
                schema::ROBOTS_NAMES.name,
                format!(
                    "'{name}' {}",
                    if valid {
                        "is listed twice"
                    } else {
                        "is no robot name: letters, digits and _, not starting with a digit"
                    }
                ),
            ));
        }
        let urdf = p.read_entry(&schema::ROBOTS_URDF, &name)?;
        if urdf.is_none() {
            return Err(ConfigError::Value {
                name: schema::ROBOTS_URDF.name_for(&name),
                origin: p.origin(schema::ROBOTS_NAMES.name),
                message: format!("robot '{name}' (listed in robots.names) needs a URDF"),
            });
        }
        let listed = p.read_entry(&schema::ROBOTS_PACKAGES, &name)?;
        let packages = packages(p, &schema::ROBOTS_PACKAGES.name_for(&name), listed)?;
        let joint_states = match p.read_entry(&schema::ROBOTS_JOINT_STATES, &name)? {
            topic if topic.is_empty() => format!("{name}/joint_states"),
            topic => topic,
        };
        robots.push(RobotEntry {
            robot: RobotConfig {
                urdf,
                description: p.read_entry(&schema::ROBOTS_DESCRIPTION, &name)?,
                packages,
                mesh_padding: p.read_entry(&schema::ROBOTS_MESH_PADDING, &name)?,
                world_frame: world_frame.clone(),
                world_from_root: pose(
                    p.read_entry(&schema::ROBOTS_TRANSLATION, &name)?,
                    p.read_entry(&schema::ROBOTS_ROTATION, &name)?,
                ),
            },
            srdf: p.read_entry(&schema::ROBOTS_SRDF, &name)?,
            joint_states,
            name,
        });
    }
    Ok(RobotsConfig {
        world_frame,
        robots,
        max_stamp_skew,
    })
}

/// The package map of the entries `"NAME=DIR"` of the parameter `param`, relative directories
/// against where it was set.
fn packages(p: &ParamReader, param: &str, entries: Vec<String>) -> Result<PackageMap, ConfigError> {
    let mut packages = PackageMap::default();
    for entry in entries {
        let (name, dir) =
            PackageMap::parse_entry(&entry).map_err(|message| p.refuse(param, message))?;
        let origin = p.origin(param);
        packages.insert(name, resolve_path(&dir.to_string_lossy(), &origin));
    }
    Ok(packages)
}

/// A pose from a translation (m) and roll, pitch, yaw (rad).
fn pose([x, y, z]: [f64; 3], [roll, pitch, yaw]: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(roll, pitch, yaw)),
    )
}

fn map_config(p: &mut ParamReader) -> Result<MapConfig, ConfigError> {
    let resolution = p.read(&schema::MAP_RESOLUTION)?;
    let occupancy = OccupancyParams {
        prob_hit: p.read(&schema::MAP_PROB_HIT)?,
        prob_miss: p.read(&schema::MAP_PROB_MISS)?,
        clamping_min: p.read(&schema::MAP_CLAMPING_MIN)?,
        clamping_max: p.read(&schema::MAP_CLAMPING_MAX)?,
        occupancy_threshold: p.read(&schema::MAP_OCCUPANCY_THRESHOLD)?,
    };
    // The schema checks each probability; what is left is how they relate (the clamps' order).
    OccupancyModel::new(occupancy).map_err(|e| {
        let name = match p.origin(schema::MAP_CLAMPING_MIN.name) {
            ParamOrigin::Default => schema::MAP_CLAMPING_MAX.name,
            _ => schema::MAP_CLAMPING_MIN.name,
        };
        p.refuse(name, e.to_string())
    })?;
    let static_cad = p.read(&schema::MAP_STATIC_CAD)?;
    let self_filter_padding = p.read(&schema::MAP_SELF_FILTER_PADDING)?;
    let file = p.read(&schema::MAP_FILE)?;
    let names = p.read(&schema::CAD_MODELS)?;
    let mut cad_models = Vec::new();
    for name in names {
        cad_models.push(cad_model(p, name)?);
    }
    Ok(MapConfig {
        resolution,
        occupancy,
        static_cad,
        file,
        cad_models,
        self_filter_padding,
    })
}

/// The CAD model `name`, listed in `map.cad.models`.
fn cad_model(p: &mut ParamReader, name: String) -> Result<CadModel, ConfigError> {
    let file = p
        .read_entry(&schema::CAD_FILE, &name)?
        .ok_or_else(|| ConfigError::Value {
            name: schema::CAD_FILE.name_for(&name),
            // Not set: the error is where the model was listed.
            origin: p.origin(schema::CAD_MODELS.name),
            message: format!("CAD model '{name}' (listed in map.cad.models) needs a mesh file"),
        })?;
    let world_from_model = pose(
        p.read_entry(&schema::CAD_TRANSLATION, &name)?,
        p.read_entry(&schema::CAD_ROTATION, &name)?,
    );
    let scale = p.read_entry(&schema::CAD_SCALE, &name)?;
    if scale.contains(&0.0) {
        return Err(p.refuse(
            &schema::CAD_SCALE.name_for(&name),
            format!("scale must not be zero, got {scale:?}"),
        ));
    }
    let mode = p.read_entry(&schema::CAD_MODE, &name)?;
    let points = p.read_entry(&schema::CAD_SAMPLE_POINTS, &name)?;
    let density = p.read_entry(&schema::CAD_SAMPLE_DENSITY, &name)?;
    let seed = p.read_entry(&schema::CAD_SEED, &name)? as u64;
    let fill = p.read_entry(&schema::CAD_FILL, &name)?;
    let mode = match (mode.as_str(), points > 0, density > 0.0) {
        ("sample", true, false) => CadMode::SampleCount {
            points: points as u64,
            seed,
        },
        ("sample", false, true) => CadMode::SampleDensity {
            per_square_metre: density,
            seed,
        },
        ("sample", _, _) => {
            return Err(p.refuse(
                &schema::CAD_MODE.name_for(&name),
                "mode 'sample' needs exactly one of sample_points (approximate total) or \
                 sample_density (points per m²) above zero"
                    .into(),
            ))
        }
        // The schema allows only the two modes.
        _ => CadMode::Voxelize,
    };
    Ok(CadModel {
        name,
        file,
        world_from_model,
        scale: Vector3::new(scale[0], scale[1], scale[2]),
        mode,
        fill,
    })
}
