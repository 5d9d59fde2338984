//! `cargo run -p odt-fuzz --example seed -- OUT [TEST_DATA]`: the starting inputs of every fuzz
//! target, under `OUT/TARGET/`, from real files (the shipped configuration, robots, scene and trajectories; with TEST_DATA, the PCL
//! scans, example-robot-data's URDFs and hpp-environments' meshes the tests fetch) and from real
//! messages encoded as a publisher encodes them. Large files are cut to their first 64 KiB: a
//! cut file still starts with a real header. `crates/odt-fuzz/run` merges them into the corpus.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use odt::map::{MapFormat, OccupancyMap, OccupancyParams};
use odt::ros::cdr;
use odt::ros::msg::{
    Empty, Header, JointState, ListParametersRequest, Parameter, ParameterNames, ParameterValue,
    PointCloud2, PointField, Quaternion, SaveMapRequest, SetParametersRequest, TFMessage, Time,
    Transform, TransformStamped, Vector3,
};

/// Seeds larger than this are cut: the fuzzer mutates small inputs faster.
const MAX_SEED: usize = 64 << 10;

struct Seeds {
    out: PathBuf,
    count: usize,
}

impl Seeds {
    fn put(&mut self, target: &str, name: &str, data: &[u8]) -> Result<()> {
        let dir = self.out.join(target);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let data = &data[..data.len().min(MAX_SEED)];
        let path = dir.join(name);
        std::fs::write(&path, data).with_context(|| format!("writing {}", path.display()))?;
        self.count += 1;
        Ok(())
    }

    fn file(&mut self, target: &str, path: &Path) -> Result<()> {
        let data = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.put(target, &name, &data)
    }

    /// Every file under `dir` whose name ends in `suffix`, at most `limit` of them (smallest
    /// first, so that most are whole).
    fn files(&mut self, target: &str, dir: &Path, suffix: &str, limit: usize) -> Result<()> {
        let mut found = Vec::new();
        walk(dir, &mut |p| {
            if p.to_string_lossy().to_ascii_lowercase().ends_with(suffix) {
                if let Ok(m) = p.metadata() {
                    found.push((m.len(), p.to_path_buf()));
                }
            }
        });
        found.sort();
        for (_, path) in found.into_iter().take(limit) {
            self.file(target, &path)?;
        }
        Ok(())
    }
}

fn walk(dir: &Path, visit: &mut dyn FnMut(&Path)) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            walk(&path, visit);
        } else {
            visit(&path);
        }
    }
}

/// A target's input that starts with a selector byte.
fn with_selector(selector: u8, body: Vec<u8>) -> Vec<u8> {
    let mut bytes = vec![selector];
    bytes.extend(body);
    bytes
}

fn stamp() -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000,
            nanosec: 250_000_000,
        },
        frame_id: "camera".into(),
    }
}

/// The cloud of `points` (x, y, z float32, then an rgb float32), unorganized.
fn cloud(points: &[[f32; 3]]) -> PointCloud2 {
    let field = |name: &str, offset| PointField {
        name: name.into(),
        offset,
        datatype: PointField::FLOAT32,
        count: 1,
    };
    let mut data = Vec::new();
    for p in points {
        for c in p {
            data.extend_from_slice(&c.to_le_bytes());
        }
        data.extend_from_slice(&0x00ff_8000u32.to_le_bytes());
    }
    PointCloud2 {
        header: stamp(),
        height: 1,
        width: points.len() as u32,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("rgb", 12),
        ],
        is_bigendian: false,
        point_step: 16,
        row_step: 16 * points.len() as u32,
        data: data.into(),
        is_dense: false,
    }
}

fn transform(parent: &str, child: &str, x: f64) -> TransformStamped {
    TransformStamped {
        header: Header {
            frame_id: parent.into(),
            ..stamp()
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 { x, y: 0.5, z: 1.2 },
            rotation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.382_683_432_365_089_8,
                w: 0.923_879_532_511_286_7,
            },
        },
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.first().context("usage: seed OUT [TEST_DATA]")?);
    let test_data = args.get(1).map(PathBuf::from);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let config = repo.join("config");
    let mut seeds = Seeds { out, count: 0 };

    // Joint states of the shipped robot (and of others: unknown names are ignored).
    let kr210: Vec<String> = (1..=6).map(|i| format!("joint_{i}")).collect();
    let states = [
        (kr210.clone(), vec![0.0; 6], vec![]),
        (
            kr210.clone(),
            vec![0.1, -1.2, 1.5, 0.3, -0.4, 2.0],
            vec![0.5; 6],
        ),
        (
            kr210.clone(),
            vec![f64::NAN, 0.0, 0.0, 0.0, 0.0, 1e300],
            vec![],
        ),
        (vec!["other_joint".into()], vec![0.2], vec![]),
    ];
    for (i, (name, position, velocity)) in states.into_iter().enumerate() {
        let state = JointState {
            header: stamp(),
            name,
            position,
            velocity,
            effort: vec![],
        };
        seeds.put("joint_state", &format!("state-{i}"), &cdr::encode(&state)?)?;
    }

    // Clouds: a small real scan's points when the test data is there, else a plane.
    let mut points: Vec<[f32; 3]> = (0..400)
        .map(|i| [1.0 + (i % 20) as f32 * 0.05, (i / 20) as f32 * 0.05, 0.5])
        .collect();
    if let Some(data) = &test_data {
        let scan = data.join("pcl/lamppost.pcd");
        if let Ok(file) = odt::pcd::read_pcd(&scan) {
            points = file
                .points
                .iter()
                .take(600)
                .map(|p| [p.x, p.y, p.z])
                .collect();
        }
    }
    seeds.put(
        "point_cloud",
        "plane-or-scan",
        &cdr::encode(&cloud(&points))?,
    )?;
    seeds.put("point_cloud", "empty", &cdr::encode(&cloud(&[]))?)?;
    let mut organized = cloud(&points[..points.len() / 20 * 20]);
    organized.height = 20;
    organized.width /= 20;
    organized.row_step = organized.width * organized.point_step;
    seeds.put("point_cloud", "organized", &cdr::encode(&organized)?)?;

    // Transforms, dynamic and static.
    let tf = TFMessage {
        transforms: vec![
            transform("world", "base", 0.0),
            transform("base", "camera", 0.3),
            transform("/world", "tool", -1.0),
        ],
    };
    // The selector byte first (odd: static).
    seeds.put("tf_message", "three", &with_selector(0, cdr::encode(&tf)?))?;
    seeds.put(
        "tf_message",
        "three-static",
        &with_selector(1, cdr::encode(&tf)?),
    )?;

    for (i, path) in ["/tmp/map.bt", "relative/map.OT", "no_extension", ""]
        .iter()
        .enumerate()
    {
        let request = SaveMapRequest {
            path: (*path).into(),
        };
        seeds.put(
            "service_requests",
            &format!("save-{i}"),
            &with_selector(0, cdr::encode(&request)?),
        )?;
    }
    seeds.put(
        "service_requests",
        "clear",
        &with_selector(1, cdr::encode(&Empty::default())?),
    )?;
    let names = ParameterNames {
        names: vec!["map.resolution".into(), "robot.urdf".into(), "nope".into()],
    };
    let list = ListParametersRequest {
        prefixes: vec!["map".into(), "map.cad".into()],
        depth: 2,
    };
    let set = SetParametersRequest {
        parameters: vec![Parameter {
            name: "map.resolution".into(),
            value: ParameterValue {
                r#type: 3,
                double_value: 0.1,
                ..Default::default()
            },
        }],
    };
    // The selector byte of each of the six services, its request after it.
    let requests = [
        ("list", cdr::encode(&list)?),
        ("get", cdr::encode(&names)?),
        ("types", cdr::encode(&names)?),
        ("describe", cdr::encode(&names)?),
        ("set", cdr::encode(&set)?),
        ("set-atomically", cdr::encode(&set)?),
    ];
    for (selector, (name, body)) in (0u8..).zip(requests) {
        seeds.put("parameter_requests", name, &with_selector(selector, body))?;
    }

    // Command lines, NUL-separated.
    let command_lines: [&[&str]; 4] = [
        &[
            "--ros-args",
            "-r",
            "__node:=odt2",
            "-r",
            "__ns:=/cell",
            "-p",
            "map.resolution:=0.1",
        ],
        &[
            "--ros-args",
            "--log-level",
            "debug",
            "-r",
            "joint_states:=/arm/joint_states",
        ],
        &[
            "--ros-args",
            "-p",
            "odt:distance.max_distance:=1.5",
            "--",
            "--ros-args",
            "-e",
            "/x",
        ],
        &[
            "-p",
            "clouds.topics:=[/a, /b]",
            "-r",
            "rostopic://tf:=/tf2",
            "--disable-rosout-logs",
        ],
    ];
    for (i, line) in command_lines.iter().enumerate() {
        seeds.put("ros_args", &format!("line-{i}"), line.join("\0").as_bytes())?;
    }

    // The shipped files.
    seeds.file("params_yaml", &config.join("params.yaml"))?;
    seeds.files("robot_description", &config.join("robots"), ".xml", 8)?;
    seeds.files("urdf", &config.join("robots"), ".urdf", 8)?;
    seeds.file("obj", &config.join("scenes/cell.obj"))?;
    seeds.files("trajectory_csv", &config.join("trajectories"), ".csv", 8)?;

    // Meshes, clouds and robots of the test data.
    if let Some(data) = &test_data {
        seeds.files("urdf", data, ".urdf", 12)?;
        seeds.files("stl", data, ".stl", 12)?;
        seeds.files("collada", data, ".dae", 8)?;
        seeds.files("pcd", &data.join("pcl"), ".pcd", 3)?;
    }
    seeds.put("stl", "box-ascii.stl", BOX_STL.as_bytes())?;
    seeds.put("ply", "box-ascii.ply", BOX_PLY.as_bytes())?;
    seeds.put("ply", "triangle-binary.ply", &binary_ply())?;
    seeds.put("pcd", "ascii.pcd", PCD_ASCII.as_bytes())?;

    // OctoMap files: the fixture's kind of map, in both formats, after the selector byte.
    let mut map = OccupancyMap::new(0.1, OccupancyParams::default())?;
    map.insert_point_cloud(
        &[nalgebra::Point3::new(1.0, 0.3, 0.2)],
        nalgebra::Point3::origin(),
        None,
    )?;
    seeds.put(
        "octomap",
        "map.bt",
        &with_selector(0, map.to_bytes(MapFormat::Binary)),
    )?;
    seeds.put(
        "octomap",
        "map.ot",
        &with_selector(1, map.to_bytes(MapFormat::Full)),
    )?;

    // A recording of joint states, a cloud and a transform.
    seeds.put("mcap_bag", "recording.mcap", &recording(&points, &tf)?)?;

    // The structure-aware targets start from any bytes.
    for target in [
        "point_cloud_fields",
        "pcd_header",
        "octomap_header",
        "ray_walk",
    ] {
        for (i, len) in [16usize, 64, 256].iter().enumerate() {
            let bytes: Vec<u8> = (0..*len).map(|j| (j * 37 + i * 11) as u8).collect();
            seeds.put(target, &format!("bytes-{i}"), &bytes)?;
        }
    }
    eprintln!("seed: {} inputs under {}", seeds.count, seeds.out.display());
    Ok(())
}

fn recording(points: &[[f32; 3]], tf: &TFMessage) -> Result<Vec<u8>> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    {
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .create(&mut bytes)?;
        let metadata = BTreeMap::new();
        let mut channel = |topic: &str, type_name: &str| -> Result<u16> {
            let schema = writer.add_schema(type_name, "ros2msg", b"")?;
            Ok(writer.add_channel(schema, topic, "cdr", &metadata)?)
        };
        let joints = channel("/joint_states", "sensor_msgs/msg/JointState")?;
        let clouds = channel("/camera/depth/points", "sensor_msgs/msg/PointCloud2")?;
        let transforms = channel("/tf_static", "tf2_msgs/msg/TFMessage")?;
        let mut write = |channel_id, sequence, time: u64, data: &[u8]| {
            writer.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time: time,
                    publish_time: time,
                },
                data,
            )
        };
        write(transforms, 0, 1_000_000_000, &cdr::encode(tf)?)?;
        for i in 0..5u32 {
            let state = JointState {
                header: stamp(),
                name: (1..=6).map(|j| format!("joint_{j}")).collect(),
                position: vec![0.1 * f64::from(i); 6],
                velocity: vec![],
                effort: vec![],
            };
            write(
                joints,
                i,
                1_000_000_000 + u64::from(i) * 10_000_000,
                &cdr::encode(&state)?,
            )?;
        }
        write(
            clouds,
            0,
            1_020_000_000,
            &cdr::encode(&cloud(&points[..points.len().min(50)]))?,
        )?;
        writer.finish()?;
    }
    Ok(bytes.into_inner())
}

const BOX_STL: &str = "solid box
facet normal 0 0 -1 outer loop vertex 0 0 0 vertex 1 1 0 vertex 1 0 0 endloop endfacet
facet normal 0 0 1 outer loop vertex 0 0 1 vertex 1 0 1 vertex 1 1 1 endloop endfacet
endsolid box
";

const BOX_PLY: &str = "ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
element face 2
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
1 1 0
0 1 0
3 0 1 2
4 0 1 2 3
";

fn binary_ply() -> Vec<u8> {
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    for v in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    bytes.push(3);
    for i in 0u32..3 {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    bytes
}

const PCD_ASCII: &str = "# .PCD v0.7 - Point Cloud Data file format
VERSION 0.7
FIELDS x y z rgb
SIZE 4 4 4 4
TYPE F F F U
COUNT 1 1 1 1
WIDTH 3
HEIGHT 1
VIEWPOINT 0 0 0 1 0 0 0
POINTS 3
DATA ascii
1.0 0.5 0.2 4278190080
nan nan nan 0
-0.3 2.0 1.1 255
";
