//! ODT's one configuration: the ROS 2 parameters file of the node, shared by every subcommand,
//! validated once into typed values. `config/params.yaml` documents every parameter.

mod params;

use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

pub use params::{resolve_path, ParamOrigin, ParamReader, ParamValue, Parameters};

use crate::distance::{DistanceQuery, Method};
use crate::map::{
    Aabb, CadMode, CadModel, CloudFilter, MapConfig, OccupancyModel, OccupancyParams,
};
use crate::robot::{PackageMap, RobotConfig, RobotModel};
use crate::tracking::{CloudIntegrator, CloudPolicy, Now, Tracker, TrackerError};

/// The node's name, and the section of the params file that configures ODT.
pub const NODE_NAME: &str = "odt";

/// Every parameter ODT knows, with the section it belongs to.
pub const KNOWN_PARAMETERS: &[&str] = &[
    "robot.urdf",
    "robot.description",
    "robot.packages",
    "robot.mesh_padding",
    "world_frame",
    "world_from_root.translation",
    "world_from_root.rotation_rpy",
    "map.resolution",
    "map.prob_hit",
    "map.prob_miss",
    "map.clamping_min",
    "map.clamping_max",
    "map.occupancy_threshold",
    "map.static_cad",
    "map.file",
    "map.cad.models",
    "map.self_filter_padding",
    "distance.max_distance",
    "distance.method",
    "node.service_mapping",
    "node.joint_state_timeout",
    "node.marker_rate",
    "clouds.topics",
    "clouds.reliable",
    "clouds.max_range",
    "clouds.crop_box",
    "clouds.downsample",
    "clouds.tf_tolerance",
    "clouds.wait",
    "clouds.max_points",
    "clouds.max_stamp_offset",
    "clouds.occupied_voxels_rate",
    "clouds.threads",
    "safety.warning_distance",
    "safety.stop_distance",
    "safety.cylinders.names",
];

/// The parameters of each cylinder NAME listed in `safety.cylinders.names`, as
/// `safety.cylinders.NAME.<suffix>`.
pub const CYLINDER_SAFETY_PARAMETERS: &[&str] = &["warning_distance", "stop_distance"];

/// The parameters of each CAD model NAME listed in `map.cad.models`, as `map.cad.NAME.<suffix>`.
pub const CAD_MODEL_PARAMETERS: &[&str] = &[
    "file",
    "translation",
    "rotation_rpy",
    "scale",
    "mode",
    "sample_points",
    "sample_density",
    "seed",
    "fill",
];

/// A configuration that cannot be used; names the file or the parameter.
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("parameter '{name}' ({origin}): {message}")]
    Type {
        name: String,
        origin: ParamOrigin,
        message: String,
    },
    #[error("parameter '{name}' ({origin}): {message}")]
    Value {
        name: String,
        origin: ParamOrigin,
        message: String,
    },
    #[error("unknown parameter '{name}' ({origin}){}", suggestion.as_ref().map(|s| format!("; did you mean '{s}'?")).unwrap_or_default())]
    Unknown {
        name: String,
        origin: ParamOrigin,
        suggestion: Option<String>,
    },
    #[error("'{assignment}': {message}")]
    Assignment { assignment: String, message: String },
}

/// Everything ODT is configured with.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub robot: RobotConfig,
    pub map: MapConfig,
    pub distance: DistanceQuery,
    pub node: NodeConfig,
    pub clouds: CloudConfig,
    pub safety: SafetyConfig,
}

/// The separation distances a verified motion must keep (ISO/TS 15066 speed and separation
/// monitoring): a distance at or below a threshold violates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// m; at or below: a warning.
    pub warning: f64,
    /// m, at most `warning`; at or below: a protective stop.
    pub stop: f64,
}

/// Which threshold a distance is at or below.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Warning,
    Stop,
}

impl Level {
    /// Every level, the milder first.
    pub const ALL: [Level; 2] = [Level::Warning, Level::Stop];

    pub fn name(self) -> &'static str {
        match self {
            Level::Warning => "warning",
            Level::Stop => "stop",
        }
    }
}

impl Thresholds {
    /// The threshold of `level`, m.
    pub fn distance(&self, level: Level) -> f64 {
        match level {
            Level::Warning => self.warning,
            Level::Stop => self.stop,
        }
    }

    /// A distance at or below the threshold of `level` violates it.
    pub fn violates(&self, level: Level, distance: f64) -> bool {
        distance <= self.distance(level)
    }

    /// The most severe level `distance` violates, if any.
    pub fn violated(&self, distance: f64) -> Option<Level> {
        Level::ALL
            .into_iter()
            .rev()
            .find(|&level| self.violates(level, distance))
    }
}

/// The thresholds of every cylinder: one pair for all, and the cylinders that have their own.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyConfig {
    pub default: Thresholds,
    /// By cylinder name, in the order of `safety.cylinders.names`.
    pub cylinders: Vec<(String, Thresholds)>,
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
                    name: "safety.cylinders.names".into(),
                    origin: ParamOrigin::CommandLine,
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
    pub const NAMES: [&'static str; 2] = ["fastrtps", "cyclonedds"];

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
    pub service_mapping: RequestReplyMapping,
    /// No joint state for longer than this is a WARN on /diagnostics, s.
    pub joint_state_timeout: f64,
    /// `distance_markers` are published at most this often, Hz; 0: never.
    pub marker_rate: f64,
}

impl Config {
    /// The tracker of this configuration: its robot and its map loaded now (with the map's
    /// loading warnings).
    pub fn tracker(&self, now: Now) -> Result<(Tracker, Vec<String>), TrackerError> {
        Tracker::load(&self.robot, &self.map, self.distance, now)
    }

    /// How this configuration puts depth clouds into the map of `robot` (loaded from it).
    pub fn cloud_integrator(&self, robot: RobotModel) -> CloudIntegrator {
        CloudIntegrator {
            policy: self.clouds.policy.clone(),
            world_frame: self.robot.world_frame.clone(),
            robot,
            self_filter_padding: self.map.self_filter_padding,
        }
    }

    /// Validates a parameter set: types, ranges, and that no parameter is unknown.
    pub fn from_parameters(parameters: Parameters) -> Result<Self, ConfigError> {
        let mut p = parameters.reader();
        let urdf = p.path("robot.urdf")?;
        let description = p.path("robot.description")?;
        let mut packages = PackageMap::default();
        let (entries, origin) = p.strings("robot.packages")?;
        for entry in entries {
            let origin = origin.clone().unwrap_or(ParamOrigin::CommandLine);
            let (name, dir) =
                PackageMap::parse_entry(&entry).map_err(|message| ConfigError::Value {
                    name: "robot.packages".into(),
                    origin: origin.clone(),
                    message,
                })?;
            packages.insert(name, resolve_path(&dir.to_string_lossy(), &origin));
        }
        let mesh_padding = p.double_at_least("robot.mesh_padding", 0.0, 0.0)?;
        let world_frame = p.non_empty_string("world_frame", "world")?;
        let world_from_root = pose(&mut p, "world_from_root")?;
        let map = map_config(&mut p)?;
        let distance = distance_query(&mut p)?;
        let node = node_config(&mut p)?;
        let clouds = cloud_config(&mut p)?;
        let safety = safety_config(&mut p, distance.margin)?;
        let mut known: Vec<String> = KNOWN_PARAMETERS.iter().map(|s| s.to_string()).collect();
        for model in &map.cad_models {
            for suffix in CAD_MODEL_PARAMETERS {
                known.push(format!("map.cad.{}.{suffix}", model.name));
            }
        }
        for (name, _) in &safety.cylinders {
            for suffix in CYLINDER_SAFETY_PARAMETERS {
                known.push(format!("safety.cylinders.{name}.{suffix}"));
            }
        }
        let known: Vec<&str> = known.iter().map(String::as_str).collect();
        p.finish(&known)?;
        Ok(Self {
            robot: RobotConfig {
                urdf,
                description,
                packages,
                mesh_padding,
                world_frame,
                world_from_root,
            },
            map,
            distance,
            node,
            clouds,
            safety,
        })
    }
}

/// `PREFIX.warning_distance` and `PREFIX.stop_distance`: 0 <= stop <= warning <= the margin (a
/// distance beyond the margin is not computed, so a threshold there could not be checked).
fn thresholds(
    p: &mut ParamReader,
    prefix: &str,
    default: Thresholds,
    max_distance: f64,
) -> Result<Thresholds, ConfigError> {
    let warning_name = format!("{prefix}.warning_distance");
    let stop_name = format!("{prefix}.stop_distance");
    let warning_origin = p.origin(&warning_name);
    let stop_origin = p.origin(&stop_name);
    let warning = p.double_at_least(&warning_name, default.warning, 0.0)?;
    let stop = p.double_at_least(&stop_name, default.stop, 0.0)?;
    if warning > max_distance {
        return Err(ConfigError::Value {
            name: warning_name,
            origin: warning_origin,
            message: format!(
                "{warning} m is beyond distance.max_distance ({max_distance} m): distances \
                 beyond the margin are not computed, so the threshold could not be checked"
            ),
        });
    }
    if stop > warning {
        return Err(ConfigError::Value {
            name: stop_name,
            origin: stop_origin,
            message: format!("{stop} m is above {warning_name} ({warning} m)"),
        });
    }
    Ok(Thresholds { warning, stop })
}

fn safety_config(p: &mut ParamReader, max_distance: f64) -> Result<SafetyConfig, ConfigError> {
    let none = Thresholds {
        warning: 0.0,
        stop: 0.0,
    };
    let default = thresholds(p, "safety", none, max_distance)?;
    let (names, _) = p.strings("safety.cylinders.names")?;
    let mut cylinders = Vec::with_capacity(names.len());
    for name in names {
        let own = thresholds(
            p,
            &format!("safety.cylinders.{name}"),
            default,
            max_distance,
        )?;
        cylinders.push((name, own));
    }
    Ok(SafetyConfig { default, cylinders })
}

fn cloud_config(p: &mut ParamReader) -> Result<CloudConfig, ConfigError> {
    let (topics, _) = p.strings("clouds.topics")?;
    let max_range = p.double("clouds.max_range", -1.0)?;
    let crop = p.optional_doubles("clouds.crop_box", 6)?.map(|v| Aabb {
        min: Point3::new(v[0], v[1], v[2]),
        max: Point3::new(v[3], v[4], v[5]),
    });
    if let Some(crop) = crop.filter(|c| (0..3).any(|a| c.min[a] > c.max[a])) {
        return Err(ConfigError::Value {
            name: "clouds.crop_box".into(),
            origin: ParamOrigin::CommandLine,
            message: format!(
                "min {:?} is above max {:?} on some axis",
                crop.min.coords.as_slice(),
                crop.max.coords.as_slice()
            ),
        });
    }
    Ok(CloudConfig {
        topics,
        reliable: p.boolean("clouds.reliable", false)?,
        policy: CloudPolicy {
            max_range: (max_range >= 0.0).then_some(max_range),
            filter: CloudFilter {
                crop,
                leaf: p.double_at_least("clouds.downsample", 0.0, 0.0)?,
            },
            tf_tolerance: p.double_at_least("clouds.tf_tolerance", 0.05, 0.0)?,
            wait: p.double_at_least("clouds.wait", 0.2, 0.0)?,
            max_points: p.integer_at_least("clouds.max_points", 5_000_000, 1)? as u64,
            max_stamp_offset: p.double_between(
                "clouds.max_stamp_offset",
                10.0,
                0.0,
                f64::INFINITY,
            )?,
        },
        occupied_voxels_rate: p.double_at_least("clouds.occupied_voxels_rate", 1.0, 0.0)?,
        threads: p.integer_at_least("clouds.threads", 1, 1)? as usize,
    })
}

fn node_config(p: &mut ParamReader) -> Result<NodeConfig, ConfigError> {
    let mapping = p.choice(
        "node.service_mapping",
        RequestReplyMapping::NAMES[0],
        &RequestReplyMapping::NAMES,
    )?;
    Ok(NodeConfig {
        service_mapping: RequestReplyMapping::from_name(&mapping)
            .unwrap_or(RequestReplyMapping::FastRtps),
        joint_state_timeout: p.double_between(
            "node.joint_state_timeout",
            0.5,
            0.0,
            f64::INFINITY,
        )?,
        marker_rate: p.double_at_least("node.marker_rate", 10.0, 0.0)?,
    })
}

fn distance_query(p: &mut ParamReader) -> Result<DistanceQuery, ConfigError> {
    let max_distance = p.double_at_least("distance.max_distance", 0.5, 0.0)?;
    let names = [Method::Search.name(), Method::BoundingBox.name()];
    let method = p.choice("distance.method", Method::Search.name(), &names)?;
    Ok(DistanceQuery {
        margin: max_distance,
        method: Method::from_name(&method).unwrap_or_default(),
    })
}

/// A pose given as `PREFIX.translation` (m) and `PREFIX.rotation_rpy` (rad).
fn pose(p: &mut ParamReader, prefix: &str) -> Result<Isometry3<f64>, ConfigError> {
    let t = p.doubles(&format!("{prefix}.translation"), &[0.0; 3], 3)?;
    let rpy = p.doubles(&format!("{prefix}.rotation_rpy"), &[0.0; 3], 3)?;
    Ok(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])),
    ))
}

fn map_config(p: &mut ParamReader) -> Result<MapConfig, ConfigError> {
    let defaults = OccupancyParams::default();
    let resolution = p.double_between("map.resolution", 0.05, 0.0, f64::INFINITY)?;
    let occupancy = OccupancyParams {
        prob_hit: p.double_between("map.prob_hit", defaults.prob_hit, 0.0, 1.0)?,
        prob_miss: p.double_between("map.prob_miss", defaults.prob_miss, 0.0, 1.0)?,
        clamping_min: p.double_between("map.clamping_min", defaults.clamping_min, 0.0, 1.0)?,
        clamping_max: p.double_between("map.clamping_max", defaults.clamping_max, 0.0, 1.0)?,
        occupancy_threshold: p.double_between(
            "map.occupancy_threshold",
            defaults.occupancy_threshold,
            0.0,
            1.0,
        )?,
    };
    OccupancyModel::new(occupancy).map_err(|e| ConfigError::Value {
        name: "map".into(),
        origin: ParamOrigin::CommandLine,
        message: e.to_string(),
    })?;
    let static_cad = p.boolean("map.static_cad", true)?;
    let self_filter_padding = p.double_at_least("map.self_filter_padding", 0.05, 0.0)?;
    let file = p.path("map.file")?;
    let (names, names_origin) = p.strings("map.cad.models")?;
    let mut cad_models = Vec::new();
    for name in names {
        let key = |suffix: &str| format!("map.cad.{name}.{suffix}");
        let value_error = |suffix: &str, message: String| ConfigError::Value {
            name: key(suffix),
            origin: names_origin.clone().unwrap_or(ParamOrigin::CommandLine),
            message,
        };
        let file = p.path(&key("file"))?.ok_or_else(|| {
            value_error(
                "file",
                format!("CAD model '{name}' (listed in map.cad.models) needs a mesh file"),
            )
        })?;
        let world_from_model = pose(p, &format!("map.cad.{name}"))?;
        let scale = p.doubles(&key("scale"), &[1.0; 3], 3)?;
        if scale.contains(&0.0) {
            return Err(value_error(
                "scale",
                format!("scale must not be zero, got {scale:?}"),
            ));
        }
        let mode = p.string(&key("mode"), "voxelize")?;
        let points = p.integer_at_least(&key("sample_points"), 0, 0)?;
        let density = p.double_at_least(&key("sample_density"), 0.0, 0.0)?;
        let seed = p.integer_at_least(&key("seed"), 0, 0)? as u64;
        let fill = p.boolean(&key("fill"), false)?;
        let mode =
            match mode.as_str() {
                "voxelize" => CadMode::Voxelize,
                "sample" => match (points > 0, density > 0.0) {
                    (true, false) => CadMode::SampleCount {
                        points: points as u64,
                        seed,
                    },
                    (false, true) => CadMode::SampleDensity {
                        per_square_metre: density,
                        seed,
                    },
                    _ => return Err(value_error(
                        "mode",
                        "mode 'sample' needs exactly one of sample_points (approximate total) or \
                         sample_density (points per m²) above zero"
                            .into(),
                    )),
                },
                other => {
                    return Err(value_error(
                        "mode",
                        format!("unknown mode '{other}': 'voxelize' (default) or 'sample'"),
                    ))
                }
            };
        cad_models.push(CadModel {
            name: name.clone(),
            file,
            world_from_model,
            scale: Vector3::new(scale[0], scale[1], scale[2]),
            mode,
            fill,
        });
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
