//! ODT's one configuration: the ROS 2 parameters file of the node, shared by every subcommand,
//! validated once into typed values. `config/params.yaml` documents every parameter.

mod params;

use std::path::PathBuf;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};
use thiserror::Error;

pub use params::{resolve_path, ParamOrigin, ParamReader, ParamValue, Parameters};

use crate::robot::{PackageMap, RobotConfig};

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
    #[error(
        "parameter 'robot.urdf' is not set: give a URDF (--urdf or robot.urdf in the params file)"
    )]
    NoUrdf,
}

/// Everything ODT is configured with.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub robot: RobotConfig,
}

impl Config {
    /// Validates a parameter set: types, ranges, and that no parameter is unknown.
    pub fn from_parameters(parameters: Parameters) -> Result<Self, ConfigError> {
        let mut p = parameters.reader();
        let urdf = p.path("robot.urdf")?.ok_or(ConfigError::NoUrdf)?;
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
        let t = p.doubles("world_from_root.translation", &[0.0; 3], 3)?;
        let rpy = p.doubles("world_from_root.rotation_rpy", &[0.0; 3], 3)?;
        let world_from_root = Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(
                rpy[0], rpy[1], rpy[2],
            )),
        );
        p.finish(KNOWN_PARAMETERS)?;
        Ok(Self {
            robot: RobotConfig {
                urdf,
                description,
                packages,
                mesh_padding,
                world_frame,
                world_from_root,
            },
        })
    }
}
