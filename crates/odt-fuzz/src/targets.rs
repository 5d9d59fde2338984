//! One function per decoder of outside data, each taking the fuzzer's bytes. Each runs the
//! decoder as ODT's own code runs it, then what ODT does next with a decoded value (the node's
//! handler, the map's insertion, the robot's placement), so that a value the decoder lets through
//! meets the code that trusts it. Errors are the expected outcome of most inputs and are dropped;
//! what counts is that nothing panics, hangs or allocates without bound.
//!
//! The structure-aware targets (`*_header`, `*_fields`, `ray_walk`) draw a valid header or a
//! message's fields from the bytes ([`arbitrary::Unstructured`]), with hostile counts, sizes and
//! offsets, so that the fuzzer spends its time past the syntax.

use std::path::Path;

use arbitrary::{Arbitrary, Unstructured};
use nalgebra::{Isometry3, Point3};
use odt::config::{schema, Config, ParamOrigin, Parameters, NODE_NAME};
use odt::map::{MapFormat, OccupancyMap};
use odt::mesh::{parse_mesh, TriangleMesh};
use odt::replay::{BagReader, BagTopics};
use odt::robot::{
    enclosing_points, JointTrajectory, PackageMap, RobotConfig, RobotDescription, RobotModel,
};
use odt::ros::msg::{
    DiagnosticArray, DistanceArray, Empty, Header, JointState, ListParametersRequest, MarkerArray,
    PairDistanceArray, ParameterNames, PointCloud2, PointField, SafetyState, SaveMapRequest,
    SetParametersRequest, TFMessage, Time,
};
use odt::ros::names::{LogLevel, NodeNames, RosArgs};
use odt::ros::{cdr, cloud, save, JointSample, Logger, Node, Outputs};
use odt::tracking::{JointInput, SystemClock, Tracker, TransformBuffer};
use serde::de::DeserializeOwned;

use crate::fixtures::{self, Fixtures};
use crate::limits;

/// A structure drawn from the front of `data`, and the bytes left. It is printed when
/// `ODT_FUZZ_SHOW` is set: what a crash file means
/// (`cargo run -p odt-fuzz --example run_one -- TARGET FILE`).
fn draw<'a, T: Arbitrary<'a> + std::fmt::Debug>(data: &'a [u8]) -> Option<(T, Unstructured<'a>)> {
    let mut u = Unstructured::new(data);
    let drawn = T::arbitrary(&mut u).ok()?;
    if std::env::var_os("ODT_FUZZ_SHOW").is_some() {
        eprintln!("{drawn:#?}");
    }
    Some((drawn, u))
}

/// A text header of `lines` with one left out (`change` below 0x80) or given twice (from 0x80),
/// then `data`.
fn file_with_header(mut lines: Vec<String>, change: Option<u8>, data: &[u8]) -> Vec<u8> {
    if let Some(change) = change {
        let index = usize::from(change) % lines.len();
        if change & 0x80 != 0 {
            let copy = lines[index].clone();
            lines.insert(index, copy);
        } else {
            lines.remove(index);
        }
    }
    let mut bytes = lines.join("\n").into_bytes();
    bytes.push(b'\n');
    bytes.extend_from_slice(data);
    bytes
}

/// Where the node's messages would go: nowhere.
struct Discard;

impl Outputs for Discard {
    fn distances(&mut self, _: DistanceArray) -> Result<(), String> {
        Ok(())
    }
    fn pair_distances(&mut self, _: PairDistanceArray) -> Result<(), String> {
        Ok(())
    }
    fn markers(&mut self, _: MarkerArray) -> Result<(), String> {
        Ok(())
    }
    fn diagnostics(&mut self, _: DiagnosticArray) -> Result<(), String> {
        Ok(())
    }
    fn safety(&mut self, _: SafetyState) -> Result<(), String> {
        Ok(())
    }
}

/// A tracker of `robot` on a copy of the small map with the fixtures' safety policy (speed and
/// separation monitoring), as the node's start-up makes one.
fn tracker(f: &Fixtures, robot: RobotModel) -> Tracker {
    let policy = f.config.safety_policy(&robot);
    // The shipped self pairs' rules (no SRDF: nothing to read).
    let pairs = f
        .config
        .pairs
        .counted(&f.config.robots, &robot)
        .unwrap_or_default();
    let mut tracker = Tracker::new(
        robot,
        f.map.clone(),
        &f.config.map,
        f.config.distance,
        f.config.node.joint_state_timeout,
        SystemClock::default().now(),
    );
    tracker.set_safety(policy);
    tracker.set_pairs(pairs);
    tracker
}

/// The shipped node on the small map, logging nowhere.
fn node(f: &Fixtures) -> Node<Discard> {
    let log = Logger::new(Box::new(|_, _| {}), LogLevel::Debug);
    Node::new(
        tracker(f, f.robot.clone()),
        &f.config,
        SystemClock::default(),
        Discard,
        log,
        NODE_NAME.into(),
    )
}

/// Distances for `robot` at the given joint positions (all its joints at 0 when none are
/// given), on the small map: the placement and the search the tracker runs on a joint state.
fn distances_of(f: &Fixtures, robot: RobotModel, named: &[(String, f64)]) {
    let names: Vec<String> = if named.is_empty() {
        robot
            .tree()
            .independent_joints()
            .map(|j| j.name.clone())
            .collect()
    } else {
        named.iter().map(|(n, _)| n.clone()).collect()
    };
    let positions: Vec<f64> = if named.is_empty() {
        vec![0.0; names.len()]
    } else {
        named.iter().map(|&(_, p)| p).collect()
    };
    let mut tracker = tracker(f, robot);
    let input = JointInput {
        names: &names,
        positions: &positions,
        velocities: &[],
        efforts: &[],
        stamp_ns: 0,
    };
    if tracker
        .joint_state(&input, SystemClock::default().now())
        .is_ok()
    {
        let mut distances = tracker.answer(1, 0);
        tracker.judge(&mut distances, SystemClock::default().now());
    }
}

/// A `sensor_msgs/JointState` sample as DDS hands it over, into the node's handler.
pub fn joint_state(data: &[u8]) {
    let f = fixtures::get();
    let state = cdr::decode::<JointState>(data, "sensor_msgs/msg/JointState");
    let mut node = node(f);
    node.on_joint_states(vec![JointSample {
        topic: 0,
        state: state.map_err(|e| e.to_string()),
        publisher: Some((vec![1; 16], 1)),
        received_ns: None,
    }]);
}

/// The max range clouds are inserted with, m. The shipped one is unlimited (OctoMap's default):
/// then a ray's walk is as long as its point is far, up to the map's extent, and an input of
/// far points is legitimately slow (each point costs up to 65,536 steps and as many free cells),
/// not a finding. The walk's own extremes are [`ray_walk`]'s.
const MAX_RANGE: f64 = 20.0;

/// Inserts `points` (in the world frame) into a copy of the small map from a sensor at the
/// world's origin (as `odt map insert` does by default), at most [`MAX_RANGE`] far.
fn insert(f: &Fixtures, points: &[Point3<f64>]) {
    let mut map = f.map.clone();
    let points: Vec<Point3<f32>> = points.iter().map(|p| p.cast::<f32>()).collect();
    let _ = map.insert_point_cloud(&points, Point3::origin(), Some(MAX_RANGE));
}

/// A `sensor_msgs/PointCloud2` sample: decoded, its points read as the sensing thread reads
/// them (at most `clouds.max_points`), and inserted.
pub fn point_cloud(data: &[u8]) {
    let f = fixtures::get();
    if let Ok(cloud) = cdr::decode::<PointCloud2>(data, "sensor_msgs/msg/PointCloud2") {
        cloud_points(f, &cloud);
    }
}

fn cloud_points(f: &Fixtures, cloud: &PointCloud2) {
    if let Ok(points) = cloud::points(cloud, f.config.clouds.policy.max_points) {
        insert(f, &points);
    }
}

/// A field of a drawn cloud: mostly x, y, z and the usual others, in any type, at any offset.
#[derive(Arbitrary, Debug)]
struct DrawnField {
    name: u8,
    offset: u32,
    datatype: u8,
    count: u32,
}

/// A cloud's layout as a camera driver might get it wrong.
#[derive(Arbitrary, Debug)]
struct DrawnCloud {
    fields: Vec<DrawnField>,
    height: u16,
    width: u16,
    /// Large counts too: multiplied by the stride they must not overflow.
    huge_width: Option<u32>,
    is_bigendian: bool,
    point_step: u8,
    row_step: Option<u32>,
}

/// A `PointCloud2` whose header and fields are drawn (valid field names, hostile offsets,
/// types, counts, strides and sizes), its data the rest of the input.
pub fn point_cloud_fields(data: &[u8]) {
    let f = fixtures::get();
    let Some((drawn, u)) = draw::<DrawnCloud>(data) else {
        return;
    };
    const NAMES: [&str; 7] = ["x", "y", "z", "rgb", "intensity", "X", ""];
    let fields = drawn
        .fields
        .iter()
        .take(16)
        .map(|d| PointField {
            name: NAMES[usize::from(d.name) % NAMES.len()].into(),
            // Mostly small offsets and counts, where a real layout's are.
            offset: if d.offset & 0x8000_0000 != 0 {
                d.offset
            } else {
                d.offset % 64
            },
            datatype: d.datatype % 12,
            count: if d.count & 0x8000_0000 != 0 {
                d.count
            } else {
                d.count % 4
            },
        })
        .collect();
    let width = drawn.huge_width.unwrap_or(u32::from(drawn.width));
    let point_step = u32::from(drawn.point_step);
    let cloud = PointCloud2 {
        header: Header {
            stamp: Time::default(),
            frame_id: "camera".into(),
        },
        height: u32::from(drawn.height),
        width,
        fields,
        is_bigendian: drawn.is_bigendian,
        point_step,
        row_step: drawn
            .row_step
            .unwrap_or_else(|| width.wrapping_mul(point_step)),
        data: u.take_rest().to_vec().into(),
        is_dense: false,
    };
    cloud_points(f, &cloud);
}

/// A `tf2_msgs/TFMessage` sample after a selector byte: every transform into a buffer (static,
/// as from `/tf_static`, when the selector is odd), then looked up between its frames.
pub fn tf_message(data: &[u8]) {
    let Some((&selector, sample)) = data.split_first() else {
        return;
    };
    let Ok(message) = cdr::decode::<TFMessage>(sample, "tf2_msgs/msg/TFMessage") else {
        return;
    };
    let is_static = selector & 1 == 1;
    let mut buffer = TransformBuffer::default();
    for transform in &message.transforms {
        let _ = buffer.insert(&transform.stamped(), is_static);
    }
    for transform in message.transforms.iter().take(8) {
        let stamp = transform.header.stamp.nanos();
        for other in message.transforms.iter().take(8) {
            let _ = buffer.lookup(
                &transform.header.frame_id,
                &other.child_frame_id,
                stamp,
                1_000_000,
            );
        }
    }
}

/// The node's own service requests: `~/save_map` (`odt_msgs/srv/SaveMap`, its path checked as
/// the node checks it, nothing written) when the first byte is even, `~/clear_map`
/// (`std_srvs/srv/Empty`) when odd.
pub fn service_requests(data: &[u8]) {
    let Some((&selector, sample)) = data.split_first() else {
        return;
    };
    if selector & 1 == 0 {
        if let Ok(request) = cdr::decode::<SaveMapRequest>(sample, "odt_msgs/srv/SaveMap_Request") {
            let _ = save::map_file(&request.path);
        }
    } else {
        let _ = cdr::decode::<Empty>(sample, "std_srvs/srv/Empty_Request");
    }
}

/// The parameter services' requests (`rcl_interfaces/srv/*`), the service chosen by the first
/// byte, answered from the shipped node's table.
pub fn parameter_requests(data: &[u8]) {
    let f = fixtures::get();
    let table = &f.parameter_table;
    let Some((&selector, sample)) = data.split_first() else {
        return;
    };
    match selector % 6 {
        0 => {
            answer::<ListParametersRequest, _>(sample, "ListParameters_Request", |r| table.list(r))
        }
        1 => answer::<ParameterNames, _>(sample, "GetParameters_Request", |r| table.get(r)),
        2 => answer::<ParameterNames, _>(sample, "GetParameterTypes_Request", |r| table.types(r)),
        3 => {
            answer::<ParameterNames, _>(sample, "DescribeParameters_Request", |r| table.describe(r))
        }
        4 => answer::<SetParametersRequest, _>(sample, "SetParameters_Request", |r| table.set(r)),
        _ => answer::<SetParametersRequest, _>(sample, "SetParametersAtomically_Request", |r| {
            table.set_atomically(r)
        }),
    }
}

/// A service's request decoded from `sample`, and answered.
fn answer<R: DeserializeOwned, A>(sample: &[u8], type_name: &str, respond: impl FnOnce(&R) -> A) {
    if let Ok(request) = cdr::decode::<R>(sample, type_name) {
        respond(&request);
    }
}

/// Validates a parameter set as start-up does: the configuration, and the declarations the
/// parameter services answer with.
fn configure(parameters: Parameters) {
    let _ = schema::declared(&parameters);
    let _ = Config::from_parameters(parameters);
}

/// The arguments after `--ros-args` (NUL-separated): parsed, the node's names made from them
/// and some names resolved, the `-p` assignments applied to the shipped parameters. Params files
/// named are not read (they would be any file of this machine).
pub fn ros_args(data: &[u8]) {
    let f = fixtures::get();
    let args: Vec<String> = data
        .split(|&b| b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let Ok(ros) = RosArgs::parse(&args) else {
        return;
    };
    let Ok(names) = NodeNames::new(NODE_NAME, &ros) else {
        return;
    };
    for name in ["joint_states", "~/save_map", "/tf", "distances"] {
        let _ = names.resolve(name);
    }
    let mut parameters = f.parameters.clone();
    for (_, assignment) in &ros.params {
        if parameters
            .set_from_assignment(assignment, ParamOrigin::RosArgs)
            .is_err()
        {
            return;
        }
    }
    configure(parameters);
}

/// A params file's text, read for the node `odt` and validated.
pub fn params_yaml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut parameters = Parameters::default();
    if parameters
        .read_str(text, Path::new("fuzz.yaml"), NODE_NAME)
        .is_ok()
    {
        configure(parameters);
    }
}

/// The paper's XML robot description, bound to the shipped robot's URDF and placed.
pub fn robot_description(data: &[u8]) {
    let f = fixtures::get();
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(description) = RobotDescription::parse(text, Path::new("fuzz.xml")) else {
        return;
    };
    if let Ok(robot) = RobotModel::new(
        f.urdf.clone(),
        description,
        Some(Path::new("fuzz.xml")),
        "world".into(),
        Isometry3::identity(),
    ) {
        distances_of(f, robot, &[]);
    }
}

/// A URDF as `robot.urdf` is loaded (its cylinders derived from its collision geometry; a mesh
/// it names resolves beside it, where only a small box is), placed with every joint at 0.
pub fn urdf(data: &[u8]) {
    let f = fixtures::get();
    let Some(path) = f.file("urdf", "robot.urdf", data) else {
        return;
    };
    if let Some(box_mesh) = f.file("urdf", "box.stl", BOX_STL.as_bytes()) {
        debug_assert!(box_mesh.exists());
    }
    let config = RobotConfig {
        urdf: Some(path),
        description: None,
        packages: PackageMap::default(),
        mesh_padding: 0.01,
        world_frame: "world".into(),
        world_from_root: Isometry3::identity(),
    };
    if let Ok(robot) = RobotModel::load(&config) {
        distances_of(f, robot, &[]);
    }
}

/// A unit cube, for the meshes a fuzzed URDF names.
const BOX_STL: &str = "solid box
facet normal 0 0 -1 outer loop vertex 0 0 0 vertex 1 1 0 vertex 1 0 0 endloop endfacet
facet normal 0 0 -1 outer loop vertex 0 0 0 vertex 0 1 0 vertex 1 1 0 endloop endfacet
facet normal 0 0 1 outer loop vertex 0 0 1 vertex 1 0 1 vertex 1 1 1 endloop endfacet
facet normal 0 0 1 outer loop vertex 0 0 1 vertex 1 1 1 vertex 0 1 1 endloop endfacet
endsolid box
";

/// A PCD file's bytes, parsed as `odt map insert` reads them, and its points inserted.
pub fn pcd(data: &[u8]) {
    let f = fixtures::get();
    if let Ok(cloud) = odt::pcd::parse_pcd(data, Path::new("fuzz.pcd")) {
        let points: Vec<Point3<f64>> = cloud.points.iter().map(|p| p.cast::<f64>()).collect();
        insert(f, &points);
    }
}

/// A PCD header as a writer might get it wrong: valid keywords, hostile values.
#[derive(Arbitrary, Debug)]
struct DrawnPcdHeader {
    version: u8,
    fields: Vec<(u8, u8, u8, u16)>,
    width: u32,
    height: u32,
    points: Option<u32>,
    viewpoint: bool,
    encoding: u8,
    /// A line left out or given twice.
    change_line: Option<u8>,
}

/// A PCD file whose header is drawn (valid keywords and field names; hostile sizes, types,
/// counts, widths, heights and point counts), its data the rest of the input.
pub fn pcd_header(data: &[u8]) {
    let Some((drawn, u)) = draw::<DrawnPcdHeader>(data) else {
        return;
    };
    const NAMES: [&str; 6] = ["x", "y", "z", "rgb", "normal_x", "_"];
    const SIZES: [u32; 6] = [4, 8, 1, 2, 0, 16];
    const TYPES: [&str; 4] = ["F", "U", "I", "X"];
    const ENCODINGS: [&str; 4] = ["ascii", "binary", "binary_compressed", "binary_scaled"];
    let fields: Vec<_> = drawn.fields.iter().take(12).collect();
    let pick = |table_len: usize, b: u8| usize::from(b) % table_len;
    let mut lines = vec![
        "# .PCD v0.7 - Point Cloud Data file format".to_string(),
        format!(
            "VERSION {}",
            ["0.7", ".7", "0.6", "0.5"][pick(4, drawn.version)]
        ),
        format!(
            "FIELDS {}",
            fields
                .iter()
                .map(|f| NAMES[pick(6, f.0)])
                .collect::<Vec<_>>()
                .join(" ")
        ),
        format!(
            "SIZE {}",
            fields
                .iter()
                .map(|f| SIZES[pick(6, f.1)].to_string())
                .collect::<Vec<_>>()
                .join(" ")
        ),
        format!(
            "TYPE {}",
            fields
                .iter()
                .map(|f| TYPES[pick(4, f.2)])
                .collect::<Vec<_>>()
                .join(" ")
        ),
        format!(
            "COUNT {}",
            fields
                .iter()
                .map(|f| (f.3 % 5).to_string())
                .collect::<Vec<_>>()
                .join(" ")
        ),
        format!("WIDTH {}", drawn.width),
        format!("HEIGHT {}", drawn.height),
    ];
    if drawn.viewpoint {
        lines.push("VIEWPOINT 0 0 0 1 0 0 0".into());
    }
    let points = drawn
        .points
        .unwrap_or_else(|| drawn.width.wrapping_mul(drawn.height));
    lines.push(format!("POINTS {points}"));
    lines.push(format!("DATA {}", ENCODINGS[pick(4, drawn.encoding)]));
    pcd(&file_with_header(lines, drawn.change_line, u.take_rest()));
}

/// A mesh's bytes, parsed by extension as the robot's and the map's loader parse them; a
/// mesh of a few metres is also voxelized (a larger one is legitimate work, not a finding) and
/// enclosed in a cylinder, as a robot link's mesh is.
fn mesh(data: &[u8], extension: &str) {
    let f = fixtures::get();
    let name = format!("fuzz.{extension}");
    let Ok(mesh) = parse_mesh(data, Path::new(&name)) else {
        return;
    };
    let _ = enclosing_points(&mesh.vertices, 0.01);
    voxelize(f, &mesh);
}

/// Voxelizes `mesh` at 0.05 m into an empty map when it spans at most 4 m.
fn voxelize(f: &Fixtures, mesh: &TriangleMesh) {
    let Some(first) = mesh.vertices.first() else {
        return;
    };
    let (mut lo, mut hi) = (*first, *first);
    for v in &mesh.vertices {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    if (hi - lo).iter().any(|&extent| extent > 4.0) || mesh.triangles.is_empty() {
        return;
    }
    let Ok(mut map) = OccupancyMap::new(0.05, f.config.map.occupancy) else {
        return;
    };
    let model = odt::map::CadModel {
        name: "fuzz".into(),
        file: "fuzz".into(),
        world_from_model: Isometry3::identity(),
        scale: nalgebra::Vector3::new(1.0, 1.0, 1.0),
        mode: odt::map::CadMode::Voxelize,
        fill: true,
    };
    let _ = map.insert_cad_model(&model, mesh, true, &mut |_, _| {});
}

/// A PLY mesh (ascii and binary).
pub fn ply(data: &[u8]) {
    mesh(data, "ply");
}

/// An STL mesh (ascii and binary).
pub fn stl(data: &[u8]) {
    mesh(data, "stl");
}

/// A Wavefront OBJ mesh.
pub fn obj(data: &[u8]) {
    mesh(data, "obj");
}

/// A COLLADA mesh.
pub fn collada(data: &[u8]) {
    mesh(data, "dae");
}

/// An OctoMap file's bytes, `.bt` when the first byte is even, `.ot` when odd, read at the
/// shipped map parameters; a map read is written and read back.
pub fn octomap(data: &[u8]) {
    let Some((&selector, bytes)) = data.split_first() else {
        return;
    };
    octomap_bytes(selector, bytes);
}

fn octomap_bytes(selector: u8, bytes: &[u8]) {
    let f = fixtures::get();
    let format = if selector & 1 == 0 {
        MapFormat::Binary
    } else {
        MapFormat::Full
    };
    let Ok(map) = OccupancyMap::from_bytes(bytes, format, f.config.map.occupancy) else {
        return;
    };
    let _ = map.stats();
    let written = map.to_bytes(format);
    if let Err(e) = OccupancyMap::from_bytes(&written, format, f.config.map.occupancy) {
        panic!("a map read from a file cannot be read back after writing it: {e}");
    }
}

/// An OctoMap header as another tool might write it wrongly: valid keywords, hostile values.
#[derive(Arbitrary, Debug)]
struct DrawnOctomapHeader {
    full: bool,
    id: u8,
    size: Option<u64>,
    resolution: u8,
    raw_resolution: f64,
    /// A line left out or given twice.
    change_line: Option<u8>,
}

/// An OctoMap file whose header is drawn (valid keywords; hostile ids, sizes and resolutions),
/// its tree data the rest of the input.
pub fn octomap_header(data: &[u8]) {
    let Some((drawn, u)) = draw::<DrawnOctomapHeader>(data) else {
        return;
    };
    let first = if drawn.full {
        "# Octomap OcTree file"
    } else {
        "# Octomap OcTree binary file"
    };
    let id = ["OcTree", "ColorOcTree", "OcTreeStamped", ""][usize::from(drawn.id) % 4];
    let resolution = match drawn.resolution % 4 {
        0 => "0.05".to_string(),
        1 => "0.1".to_string(),
        2 => "0.02".to_string(),
        _ => drawn.raw_resolution.to_string(),
    };
    let mut lines = vec![first.to_string(), format!("id {id}")];
    if let Some(size) = drawn.size {
        lines.push(format!("size {size}"));
    }
    lines.push(format!("res {resolution}"));
    lines.push("data".into());
    let bytes = file_with_header(lines, drawn.change_line, u.take_rest());
    octomap_bytes(u8::from(drawn.full), &bytes);
}

/// A rosbag2 recording in MCAP storage, as `odt replay` reads one: every event of the joint
/// states, a cloud topic and the transforms.
pub fn mcap_bag(data: &[u8]) {
    let f = fixtures::get();
    let Some(path) = f.file("mcap_bag", "recording.mcap", data) else {
        return;
    };
    let topics = BagTopics {
        joint_states: vec!["/joint_states".into()],
        clouds: vec!["/camera/depth/points".into()],
    };
    let Ok(reader) = BagReader::open(&path, &topics, Box::new(|file| Box::new(file))) else {
        return;
    };
    // mcap reads a record's strings and byte fields with binrw, which reserves the length a
    // field claims (a u32, up to 4 GiB) before it finds the record too short: a reservation the
    // pages of which are never touched (resident memory stays bounded by -rss_limit_mb), but an
    // allocation beyond the bound. An upstream defect, found by this target (FUZZING.md).
    limits::raised(u32::MAX as usize, || {
        for event in reader {
            if event.is_err() {
                break;
            }
        }
    });
}

/// A CSV joint trajectory for the shipped robot, each sample placed.
pub fn trajectory_csv(data: &[u8]) {
    let f = fixtures::get();
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(trajectory) = JointTrajectory::parse(text, Path::new("fuzz.csv"), &f.robot) else {
        return;
    };
    for (_, values) in trajectory.samples.iter().take(4) {
        let named: Vec<(String, f64)> = trajectory
            .joints
            .iter()
            .cloned()
            .zip(values.iter().copied())
            .collect();
        distances_of(f, f.robot.clone(), &named);
    }
}

/// A coordinate for a ray's end: any float, or one where the walk is delicate (on a cell's
/// border give or take a rounding, a hair from the origin, far away).
#[derive(Arbitrary, Debug)]
enum DrawnCoordinate {
    Any(f32),
    Border { cells: i16, ulps: i8 },
    NearOrigin { exponent: i8, negative: bool },
    Far(i32),
}

impl DrawnCoordinate {
    fn value(&self, origin: f32, resolution: f64) -> f32 {
        match *self {
            DrawnCoordinate::Any(v) => v,
            DrawnCoordinate::Border { cells, ulps } => {
                let border = (f64::from(cells) * resolution) as f32;
                f32::from_bits(border.to_bits().wrapping_add_signed(i32::from(ulps)))
            }
            DrawnCoordinate::NearOrigin { exponent, negative } => {
                let offset = 10f32.powi(i32::from(exponent.clamp(-45, 2)));
                origin + if negative { -offset } else { offset }
            }
            DrawnCoordinate::Far(cells) => (f64::from(cells) * resolution) as f32,
        }
    }
}

/// A cloud for the ray walk.
#[derive(Arbitrary, Debug)]
struct DrawnRays {
    resolution: u8,
    origin: [DrawnCoordinate; 3],
    ends: Vec<[DrawnCoordinate; 3]>,
    max_range: Option<f64>,
}

/// The map's insertion of arbitrary float points from an arbitrary origin, at resolutions from
/// 1 mm to 1 m: OctoMap's ray walk, with the points drawn where the walk is delicate.
pub fn ray_walk(data: &[u8]) {
    let f = fixtures::get();
    let Some((drawn, _)) = draw::<DrawnRays>(data) else {
        return;
    };
    let resolution = [0.001, 0.01, 0.02, 0.05, 0.1, 0.25, 1.0][usize::from(drawn.resolution) % 7];
    let Ok(mut map) = OccupancyMap::new(resolution, f.config.map.occupancy) else {
        return;
    };
    let o = &drawn.origin;
    let origin = Point3::new(
        o[0].value(0.0, resolution),
        o[1].value(0.0, resolution),
        o[2].value(0.0, resolution),
    );
    let ends: Vec<Point3<f32>> = drawn
        .ends
        .iter()
        .take(256)
        .map(|e| {
            Point3::new(
                e[0].value(origin.x, resolution),
                e[1].value(origin.y, resolution),
                e[2].value(origin.z, resolution),
            )
        })
        .collect();
    let _ = map.insert_point_cloud(&ends, origin, drawn.max_range);
}
