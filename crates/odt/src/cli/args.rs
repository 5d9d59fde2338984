//! The flags every subcommand shares: the params file and `-p` overrides, the robot's files, and
//! the parsers of joint values and points.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use crate::config::{schema, Config, ParamOrigin, ParamValue, Parameters, NODE_NAME};
use crate::robot::PackageMap;

/// The params file and `-p` overrides.
#[derive(Args)]
pub struct ParamsArgs {
    /// The ROS 2 parameters file (`/**: ros__parameters: ...`; sections are matched against the
    /// node /odt as rcl matches them).
    #[arg(long, value_name = "FILE")]
    pub params_file: Option<PathBuf>,
    /// A parameter override, `NAME:=VALUE` as with `--ros-args -p`; repeatable.
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    pub params: Vec<String>,
}

impl ParamsArgs {
    /// The parameters for the node `odt` in the root namespace.
    pub fn parameters(&self) -> Result<Parameters> {
        self.parameters_of(NODE_NAME)
    }

    /// The parameters for a node called `node_name` (the sections of the file that apply to it).
    pub fn parameters_of(&self, node_name: &str) -> Result<Parameters> {
        let mut parameters = Parameters::default();
        if let Some(file) = &self.params_file {
            parameters.read_file(file, node_name)?;
        }
        for assignment in &self.params {
            parameters.set_from_assignment(assignment, ParamOrigin::Assignment)?;
        }
        Ok(parameters)
    }

    /// The configuration these parameters give, validated.
    pub fn load(&self) -> Result<Config> {
        Ok(Config::from_parameters(self.parameters()?)?)
    }
}

/// The configuration: the params file, and flags that override it.
#[derive(Args)]
pub struct ConfigArgs {
    /// The params file and `-p` overrides the flags below override in turn.
    #[command(flatten)]
    pub params: ParamsArgs,
    /// The URDF (overrides robot.urdf).
    #[arg(long, value_name = "URDF")]
    urdf: Option<PathBuf>,
    /// The XML robot description (overrides robot.description).
    #[arg(long, value_name = "robot.xml")]
    description: Option<PathBuf>,
    /// A package for `package://` URIs, `NAME=DIR`; repeatable, added to robot.packages.
    #[arg(long = "package", value_name = "NAME=DIR")]
    packages: Vec<String>,
    /// Padding added around cylinders derived from meshes, m (overrides robot.mesh_padding).
    #[arg(long, value_name = "M")]
    mesh_padding: Option<f64>,
}

impl ConfigArgs {
    /// The configuration: the parameters with the flags' values set over them, validated;
    /// `--package` entries added after.
    pub fn load(&self) -> Result<Config> {
        let mut parameters = self.params.parameters()?;
        let path_value = |p: &Path| ParamValue::String(p.to_string_lossy().into_owned());
        if let Some(urdf) = &self.urdf {
            parameters.set(
                schema::ROBOT_URDF.name,
                path_value(urdf),
                ParamOrigin::Flag("--urdf"),
            );
        }
        if let Some(description) = &self.description {
            parameters.set(
                schema::ROBOT_DESCRIPTION.name,
                path_value(description),
                ParamOrigin::Flag("--description"),
            );
        }
        if let Some(padding) = self.mesh_padding {
            parameters.set(
                schema::ROBOT_MESH_PADDING.name,
                ParamValue::Double(padding),
                ParamOrigin::Flag("--mesh-padding"),
            );
        }
        let mut config = Config::from_parameters(parameters)?;
        for entry in &self.packages {
            let (name, dir) =
                PackageMap::parse_entry(entry).map_err(|e| anyhow::anyhow!("--package {e}"))?;
            config.robots.add_package(name, dir);
        }
        Ok(config)
    }
}

/// Parses `X,Y,Z` (m) into the float32 point OctoMap would store.
pub fn parse_point(text: &str) -> Result<nalgebra::Point3<f32>> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("'{v}' is not a number"))
        })
        .collect::<Result<_>>()?;
    match values[..] {
        [x, y, z] if values.iter().all(|v| v.is_finite()) => {
            Ok(nalgebra::Point3::new(x as f32, y as f32, z as f32))
        }
        _ => anyhow::bail!("expected three finite numbers X,Y,Z, got '{text}'"),
    }
}

/// Parses `NAME=VALUE,...`.
pub fn parse_joints(text: &str) -> Result<Vec<(String, f64)>> {
    text.split(',')
        .map(str::trim)
        .filter(|entry| !entry.is_empty())
        .map(|entry| {
            let (name, value) = entry
                .split_once('=')
                .with_context(|| format!("--joints: '{entry}' is not NAME=VALUE"))?;
            let value = value
                .trim()
                .parse::<f64>()
                .with_context(|| format!("--joints: joint '{name}': '{value}' is not a number"))?;
            Ok((name.trim().to_string(), value))
        })
        .collect()
}
