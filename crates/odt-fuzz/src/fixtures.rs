//! What the targets decode against, made once per process: the shipped configuration and robot,
//! a small map beside the robot, and a scratch directory for the decoders that read files.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use nalgebra::Point3;
use odt::config::{schema, Config, ParamOrigin, Parameters, NODE_NAME};
use odt::map::OccupancyMap;
use odt::robot::{RobotModel, UrdfRobot};
use odt::ros::parameters::ParameterTable;

/// The fixtures, all made at once.
pub struct Fixtures {
    /// The shipped parameters file, read.
    pub parameters: Parameters,
    /// The shipped configuration.
    pub config: Config,
    /// The shipped robot (the paper's KR 210 description on its URDF).
    pub robot: RobotModel,
    /// The shipped robot's URDF, for descriptions to bind to.
    pub urdf: UrdfRobot,
    /// A map at the shipped resolution with a wall of occupied cells 1.5 m in front of the robot
    /// and the free cells the rays to it cleared: small, so that every input gets a copy.
    pub map: OccupancyMap,
    /// The parameter services' table of the shipped configuration.
    pub parameter_table: ParameterTable,
    /// A directory of this process's (on a memory file system where there is one), removed at
    /// exit; each target writes under a directory of its own there.
    scratch: tempfile::TempDir,
}

static FIXTURES: OnceLock<Fixtures> = OnceLock::new();

/// Makes the fixtures if they are not made yet. A fixture that cannot be made is a broken
/// checkout, not a finding: the process stops with the reason.
pub fn prepare() {
    get();
}

/// The fixtures.
pub fn get() -> &'static Fixtures {
    FIXTURES.get_or_init(|| match make() {
        Ok(fixtures) => fixtures,
        Err(reason) => {
            eprintln!("odt-fuzz: cannot make the fixtures: {reason}");
            std::process::exit(2);
        }
    })
}

/// The repository's shipped parameters file.
fn shipped_params() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/params.yaml")
}

fn make() -> Result<Fixtures, String> {
    let path = shipped_params();
    let mut parameters = Parameters::default();
    parameters
        .read_file(&path, NODE_NAME)
        .map_err(|e| e.to_string())?;
    // Speed and separation monitoring on: the verdict's every path runs on each joint state.
    parameters
        .set_from_assignment("safety.ssm.enabled:=true", ParamOrigin::Assignment)
        .map_err(|e| e.to_string())?;
    let declared = schema::declared(&parameters);
    let config = Config::from_parameters(parameters.clone()).map_err(|e| e.to_string())?;
    let robot = config.robots.model().map_err(|e| e.to_string())?;
    let urdf_path = config.robots.robots[0]
        .robot
        .urdf
        .clone()
        .ok_or("the shipped robot has no URDF")?;
    let urdf = UrdfRobot::read(&urdf_path).map_err(|e| e.to_string())?;
    let mut map = OccupancyMap::new(config.map.resolution, config.map.occupancy)
        .map_err(|e| e.to_string())?;
    let wall: Vec<Point3<f32>> = (0..40)
        .flat_map(|i| {
            (0..40).map(move |j| Point3::new(1.5, -1.0 + 0.05 * i as f32, 0.05 * j as f32))
        })
        .collect();
    map.insert_point_cloud(&wall, Point3::new(0.0, 0.0, 1.0), Some(4.0))
        .map_err(|e| e.to_string())?;
    let parameter_table = ParameterTable::new(format!("/{NODE_NAME}"), &declared);
    let base = ["/dev/shm", "/tmp"]
        .iter()
        .map(Path::new)
        .find(|p| p.is_dir())
        .map_or_else(std::env::temp_dir, Path::to_path_buf);
    let scratch = tempfile::Builder::new()
        .prefix("odt-fuzz-")
        .tempdir_in(base)
        .map_err(|e| format!("cannot make a scratch directory: {e}"))?;
    Ok(Fixtures {
        parameters,
        config,
        robot,
        urdf,
        map,
        parameter_table,
        scratch,
    })
}

impl Fixtures {
    /// A file `name` of the target's own directory under the scratch directory, holding `data`;
    /// `None` if it cannot be written (the disk is full: not a finding of the decoder's).
    pub fn file(&self, target: &str, name: &str, data: &[u8]) -> Option<PathBuf> {
        let dir = self.scratch.path().join(target);
        std::fs::create_dir_all(&dir).ok()?;
        let path = dir.join(name);
        std::fs::write(&path, data).ok()?;
        Some(path)
    }
}
