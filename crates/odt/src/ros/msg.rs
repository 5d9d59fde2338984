//! The ROS 2 messages ODT sends and receives, as serde structs whose fields follow the `.msg` files
//! in order (CDR has no field names: the order is the format). The standard types follow ROS 2
//! Jazzy; ODT's own follow `msg/` in this repository. The wire tests decode what these structs
//! encode with `rosbags` and those `.msg` files, so the two cannot drift apart.

use serde::{Deserialize, Serialize};
use serde_bytes::ByteBuf;

/// A message type with its ROS 2 name, `package/msg/Name`.
pub trait RosMessage: ros2_client::Message {
    /// The package that defines it, e.g. `std_msgs`.
    const PACKAGE: &'static str;
    /// The type's name in the package, e.g. `Header`.
    const NAME: &'static str;
}

/// One half of a service (request or response): no topic of its own, the service names it.
macro_rules! service_half {
    ($type:ty) => {
        impl ros2_client::Message for $type {}
    };
}

macro_rules! ros_message {
    ($type:ty, $package:literal, $name:literal) => {
        impl ros2_client::Message for $type {}
        impl RosMessage for $type {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds since the epoch (or since the clock's start), s.
    pub sec: i32,
    /// Nanoseconds past `sec`, below 1e9.
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces", "Time");

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    /// Whole seconds, s; negative for a negative duration.
    pub sec: i32,
    /// Nanoseconds added to `sec`, below 1e9.
    pub nanosec: u32,
}
ros_message!(Duration, "builtin_interfaces", "Duration");

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken (or the message made).
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}
ros_message!(Header, "std_msgs", "Header");

/// `geometry_msgs/msg/Point`, m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}
ros_message!(Point, "geometry_msgs", "Point");

impl Point {
    /// Every coordinate NaN: no point (a distance without a closest pair).
    pub const NAN: Point = Point {
        x: f64::NAN,
        y: f64::NAN,
        z: f64::NAN,
    };
}

impl From<nalgebra::Point3<f64>> for Point {
    fn from(p: nalgebra::Point3<f64>) -> Self {
        Point {
            x: p.x,
            y: p.y,
            z: p.z,
        }
    }
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x (m in a translation).
    pub x: f64,
    /// y (m in a translation).
    pub y: f64,
    /// z (m in a translation).
    pub z: f64,
}
ros_message!(Vector3, "geometry_msgs", "Vector3");

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// The i component.
    pub x: f64,
    /// The j component.
    pub y: f64,
    /// The k component.
    pub z: f64,
    /// The real component; 1 with the others 0 is no rotation (the default).
    pub w: f64,
}
ros_message!(Quaternion, "geometry_msgs", "Quaternion");

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// The position, m.
    pub position: Point,
    /// The orientation, a unit quaternion.
    pub orientation: Quaternion,
}
ros_message!(Pose, "geometry_msgs", "Pose");

impl From<&nalgebra::Isometry3<f64>> for Pose {
    fn from(pose: &nalgebra::Isometry3<f64>) -> Self {
        let t = pose.translation.vector;
        let q = pose.rotation.quaternion();
        Pose {
            position: Point {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red, 0 to 1.
    pub r: f32,
    /// Green, 0 to 1.
    pub g: f32,
    /// Blue, 0 to 1.
    pub b: f32,
    /// Opacity, 0 (transparent) to 1 (opaque).
    pub a: f32,
}
ros_message!(ColorRGBA, "std_msgs", "ColorRGBA");

/// `sensor_msgs/msg/JointState`: positions in rad or m, by name.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// When the positions held; the frame is unused.
    pub header: Header,
    /// The joints' names; the arrays below follow this order.
    pub name: Vec<String>,
    /// Positions, rad (revolute) or m (prismatic); may be empty.
    pub position: Vec<f64>,
    /// Velocities, rad/s or m/s; may be empty.
    pub velocity: Vec<f64>,
    /// Efforts, N m or N; may be empty.
    pub effort: Vec<f64>,
}
ros_message!(JointState, "sensor_msgs", "JointState");

/// `sensor_msgs/msg/CompressedImage` (inside `Marker`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// When the image was taken, and the camera's frame.
    pub header: Header,
    /// The encoding, e.g. `jpeg` or `png`.
    pub format: String,
    /// The compressed image.
    pub data: ByteBuf,
}
ros_message!(CompressedImage, "sensor_msgs", "CompressedImage");

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// Across the texture's width, 0 to 1.
    pub u: f32,
    /// Across the texture's height, 0 to 1.
    pub v: f32,
}
ros_message!(UVCoordinate, "visualization_msgs", "UVCoordinate");

/// `visualization_msgs/msg/MeshFile`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// The mesh file's name; its extension tells the format.
    pub filename: String,
    /// The mesh file's contents.
    pub data: ByteBuf,
}
ros_message!(MeshFile, "visualization_msgs", "MeshFile");

/// `visualization_msgs/msg/Marker` (Jazzy).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// The stamp, and the frame of `pose` and `points`.
    pub header: Header,
    /// The namespace; with `id` it names the marker.
    pub ns: String,
    /// The marker's number in `ns`: an ADD with the same `ns` and `id` replaces it.
    pub id: i32,
    /// The shape (`type` on the wire): [`Marker::CYLINDER`], [`Marker::LINE_LIST`], ...
    #[serde(rename = "type")]
    pub kind: i32,
    /// [`Marker::ADD`] or [`Marker::DELETE`].
    pub action: i32,
    /// Where the shape is, in `header.frame_id`, m.
    pub pose: Pose,
    /// The size, m: for a cylinder the diameters along x and y and the height along z; for lines
    /// the width in x.
    pub scale: Vector3,
    /// The colour of the whole marker (unless `colors`).
    pub color: ColorRGBA,
    /// How long it is shown; 0: until deleted or replaced.
    pub lifetime: Duration,
    /// Moves with its frame, rather than staying where the frame was when it arrived.
    pub frame_locked: bool,
    /// The points of a list shape (a line list: the ends of each segment), m.
    pub points: Vec<Point>,
    /// One colour per point; empty: `color` for all.
    pub colors: Vec<ColorRGBA>,
    /// The texture, by resource URI, or `embedded://...` for `texture`; empty: none.
    pub texture_resource: String,
    /// The texture sent in the message, for an `embedded://` `texture_resource`.
    pub texture: CompressedImage,
    /// Where each vertex is on the texture.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// The text of a text marker.
    pub text: String,
    /// The mesh of a mesh marker, by resource URI, or `embedded://...` for `mesh_file`.
    pub mesh_resource: String,
    /// The mesh sent in the message, for an `embedded://` `mesh_resource`.
    pub mesh_file: MeshFile,
    /// Colour a mesh with its own materials rather than `color`.
    pub mesh_use_embedded_materials: bool,
}
ros_message!(Marker, "visualization_msgs", "Marker");

impl Marker {
    /// `kind`: a cylinder along z, sized by `scale`.
    pub const CYLINDER: i32 = 3;
    /// `kind`: a segment between each pair of `points`.
    pub const LINE_LIST: i32 = 5;
    /// `action`: show the marker, replacing any of the same `ns` and `id`.
    pub const ADD: i32 = 0;
    /// `action`: remove the marker of this `ns` and `id`.
    pub const DELETE: i32 = 2;
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers, each taken as if sent alone.
    pub markers: Vec<Marker>,
}
ros_message!(MarkerArray, "visualization_msgs", "MarkerArray");

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// What the value is.
    pub key: String,
    /// The value, as text.
    pub value: String,
}
ros_message!(KeyValue, "diagnostic_msgs", "KeyValue");

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// How it is going: [`DiagnosticStatus::OK`], [`DiagnosticStatus::WARN`] or
    /// [`DiagnosticStatus::ERROR`].
    pub level: u8,
    /// What the status is about.
    pub name: String,
    /// The state in a few words.
    pub message: String,
    /// The hardware it is about, if any.
    pub hardware_id: String,
    /// The figures behind it, by name.
    pub values: Vec<KeyValue>,
}
ros_message!(DiagnosticStatus, "diagnostic_msgs", "DiagnosticStatus");

impl DiagnosticStatus {
    /// `level`: all is well.
    pub const OK: u8 = 0;
    /// `level`: working, but something is off.
    pub const WARN: u8 = 1;
    /// `level`: something does not work.
    pub const ERROR: u8 = 2;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// When the statuses were made; the frame is unused.
    pub header: Header,
    /// One status per thing reported on.
    pub status: Vec<DiagnosticStatus>,
}
ros_message!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

/// `odt_msgs/msg/CylinderDistance`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CylinderDistance {
    /// The cylinder's name, from the robot description.
    pub cylinder: String,
    /// The link the cylinder is fixed to.
    pub link: String,
    /// OK (0), OUT_OF_RANGE (1: no occupied voxel within the margin), NO_POSE (2: a joint it
    /// depends on never received) or NO_MAP (3).
    pub status: u8,
    /// To the nearest occupied voxel, m; +inf when OUT_OF_RANGE, NaN when NO_POSE or NO_MAP, 0 in
    /// collision.
    pub distance: f64,
    /// The cylinder overlaps an occupied voxel.
    pub in_collision: bool,
    /// The cylinder's point closest to the voxel, in the array's `header.frame_id`, m; NaN
    /// unless OK.
    pub cylinder_point: Point,
    /// The voxel's point closest to the cylinder, in the same frame, m; NaN unless OK.
    pub obstacle_point: Point,
    /// The nearest voxel's centre, in the same frame, m; NaN unless OK.
    pub voxel_center: Point,
    /// The nearest voxel's edge, m; NaN unless OK.
    pub voxel_size: f64,
}
ros_message!(CylinderDistance, "odt_msgs", "CylinderDistance");

/// `odt_msgs/msg/DistanceArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DistanceArray {
    /// The stamp of the joint state answered, and the frame of every point (the world frame).
    pub header: Header,
    /// Every cylinder, in the robot description's order.
    pub cylinders: Vec<CylinderDistance>,
    /// The smallest distance of the cylinders whose status is OK, m; +inf if none.
    pub min_distance: f64,
    /// The name of that cylinder; empty if none.
    pub closest_cylinder: String,
    /// The margin in force: occupied voxels farther away are out of range, m.
    pub max_distance: f64,
    /// The occupied voxels the distance query considered (saturated).
    pub voxels_in_region: u32,
    /// The revision of the map the distances were computed on; 0: none.
    pub map_revision: u64,
    /// From the joint state's arrival at the node to this publication, s.
    pub latency: f64,
}
ros_message!(DistanceArray, "odt_msgs", "DistanceArray");

/// `odt_msgs/msg/PairDistance`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairDistance {
    /// The cylinder's name.
    pub cylinder: String,
    /// The nearest cylinder of this kind; empty unless OK.
    pub other: String,
    /// ROBOT (0: another robot's) or SELF (1: the same robot's).
    pub kind: u8,
    /// OK (0), OUT_OF_RANGE (1: none within the margin) or NO_POSE (2: the cylinder or one of its
    /// partners of this kind has no pose).
    pub status: u8,
    /// To the nearest cylinder of this kind, m; +inf when OUT_OF_RANGE, NaN when NO_POSE, 0 in
    /// collision.
    pub distance: f64,
    /// The two cylinders overlap.
    pub in_collision: bool,
    /// The cylinder's point closest to the other, in the array's `header.frame_id`, m; NaN
    /// unless OK.
    pub cylinder_point: Point,
    /// The other's point closest to the cylinder, in the same frame, m; NaN unless OK.
    pub other_point: Point,
}
ros_message!(PairDistance, "odt_msgs", "PairDistance");

/// `odt_msgs/msg/PairDistanceArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairDistanceArray {
    /// The stamp of the joint state it answers, and the frame of every point (the world frame).
    pub header: Header,
    /// The robots whose joint states were combined (`""` for the one robot of `robot.*`).
    pub robots: Vec<String>,
    /// Per robot, in the order of `robots`, the stamp of the joint state its pose is from (the
    /// oldest, where several topics give its joints); zero before any.
    pub joint_state_stamps: Vec<Time>,
    /// Per cylinder with partners, its nearest partner of each kind: in cylinder order, ROBOT
    /// before SELF.
    pub pairs: Vec<PairDistance>,
    /// The margin in force: cylinders farther away are out of range, m.
    pub max_distance: f64,
}
ros_message!(PairDistanceArray, "odt_msgs", "PairDistanceArray");

/// `odt_msgs/msg/SafetyState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetyState {
    /// The joint state's stamp (a timer's message: the node's clock); the world frame.
    pub header: Header,
    /// OK (0), WARNING (1), PROTECTIVE_STOP (2) or UNKNOWN (3).
    pub state: u8,
    /// The cylinder that decided it; empty if none did.
    pub cylinder: String,
    /// The class of the obstacle that decided it: `static`, `sensed`, `any`
    /// or `robot` (another robot's cylinder); empty if none.
    pub obstacle: String,
    /// That cylinder's distance to it, m; NaN if none, +inf out of range.
    pub distance: f64,
    /// The threshold in force that decided it, m; NaN if none.
    pub threshold: f64,
    /// The age of the last joint state at publication, s; NaN before any.
    pub joint_state_age: f64,
    /// The map's age at publication (since it last changed), s.
    pub map_age: f64,
    /// Every cause of a state other than OK.
    pub reasons: Vec<String>,
}
ros_message!(SafetyState, "odt_msgs", "SafetyState");

/// `odt_msgs/srv/SaveMap` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SaveMapRequest {
    /// The file to write: OctoMap binary (`.bt`) or full (`.ot`), by its extension.
    pub path: String,
}
service_half!(SaveMapRequest);

/// `odt_msgs/srv/SaveMap` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SaveMapResponse {
    /// The map was written.
    pub success: bool,
    /// Where it was written, or why not.
    pub message: String,
}
service_half!(SaveMapResponse);

/// `std_srvs/srv/Empty` request and response: rosidl gives an empty structure one byte.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Empty {
    /// Carries nothing (0 when sent).
    pub structure_needs_at_least_one_member: u8,
}
service_half!(Empty);

/// `rcl_interfaces/msg/ParameterValue`: the value of the type `type` is the one that counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterValue {
    /// `rcl_interfaces/msg/ParameterType`: 0 not set, 1 bool, 2 integer, 3 double, 4 string,
    /// 5 byte array, 6 bool array, 7 integer array, 8 double array, 9 string array.
    pub r#type: u8,
    /// For type 1.
    pub bool_value: bool,
    /// For type 2.
    pub integer_value: i64,
    /// For type 3.
    pub double_value: f64,
    /// For type 4.
    pub string_value: String,
    /// For type 5.
    pub byte_array_value: Vec<u8>,
    /// For type 6.
    pub bool_array_value: Vec<bool>,
    /// For type 7.
    pub integer_array_value: Vec<i64>,
    /// For type 8.
    pub double_array_value: Vec<f64>,
    /// For type 9.
    pub string_array_value: Vec<String>,
}
ros_message!(ParameterValue, "rcl_interfaces", "ParameterValue");

/// `rcl_interfaces/msg/Parameter`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// The dotted name.
    pub name: String,
    /// Its value.
    pub value: ParameterValue,
}
ros_message!(Parameter, "rcl_interfaces", "Parameter");

/// `rcl_interfaces/msg/FloatingPointRange`: `from_value` to `to_value`, both included.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FloatingPointRange {
    /// The lowest valid value.
    pub from_value: f64,
    /// The highest valid value.
    pub to_value: f64,
    /// 0: any value in between.
    pub step: f64,
}
ros_message!(FloatingPointRange, "rcl_interfaces", "FloatingPointRange");

/// `rcl_interfaces/msg/IntegerRange`: `from_value` to `to_value`, both included.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegerRange {
    /// The lowest valid value.
    pub from_value: i64,
    /// The highest valid value.
    pub to_value: i64,
    /// 0: any value in between.
    pub step: u64,
}
ros_message!(IntegerRange, "rcl_interfaces", "IntegerRange");

/// `rcl_interfaces/msg/ParameterDescriptor`: what `ros2 param describe` shows.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterDescriptor {
    /// The dotted name.
    pub name: String,
    /// As [`ParameterValue::type`].
    pub r#type: u8,
    /// What it does, with its unit.
    pub description: String,
    /// The valid values in words, where the ranges cannot say it.
    pub additional_constraints: String,
    /// Cannot be set while the node runs.
    pub read_only: bool,
    /// May change type when set.
    pub dynamic_typing: bool,
    /// At most one: the range of a double.
    pub floating_point_range: Vec<FloatingPointRange>,
    /// At most one: the range of an integer.
    pub integer_range: Vec<IntegerRange>,
}
ros_message!(ParameterDescriptor, "rcl_interfaces", "ParameterDescriptor");

/// `rcl_interfaces/msg/SetParametersResult`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResult {
    /// The parameter was set.
    pub successful: bool,
    /// Why not.
    pub reason: String,
}
ros_message!(SetParametersResult, "rcl_interfaces", "SetParametersResult");

/// `rcl_interfaces/msg/ParameterEvent`: parameters of a node declared, changed or deleted.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterEvent {
    /// When.
    pub stamp: Time,
    /// The node's fully qualified name.
    pub node: String,
    /// Declared.
    pub new_parameters: Vec<Parameter>,
    /// Changed.
    pub changed_parameters: Vec<Parameter>,
    /// Deleted.
    pub deleted_parameters: Vec<Parameter>,
}
ros_message!(ParameterEvent, "rcl_interfaces", "ParameterEvent");

/// `rcl_interfaces/srv/ListParameters` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersRequest {
    /// Only parameters under these dotted prefixes; none: all.
    pub prefixes: Vec<String>,
    /// Dots below a prefix a name may have, plus one; 0: any (`DEPTH_RECURSIVE`).
    pub depth: u64,
}
service_half!(ListParametersRequest);

/// `rcl_interfaces/srv/ListParameters` response (its `rcl_interfaces/msg/ListParametersResult`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersResponse {
    /// The names.
    pub names: Vec<String>,
    /// The distinct prefixes of the names (each name without its last dotted part).
    pub prefixes: Vec<String>,
}
service_half!(ListParametersResponse);

/// The request of `rcl_interfaces/srv/GetParameters`, `GetParameterTypes` and
/// `DescribeParameters`: parameter names.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterNames {
    /// The names asked for.
    pub names: Vec<String>,
}
service_half!(ParameterNames);

/// `rcl_interfaces/srv/GetParameters` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParametersResponse {
    /// One per name asked for, in order; type 0 for a name that is not a parameter.
    pub values: Vec<ParameterValue>,
}
service_half!(GetParametersResponse);

/// `rcl_interfaces/srv/GetParameterTypes` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParameterTypesResponse {
    /// One per name asked for, in order; 0 for a name that is not a parameter.
    pub types: Vec<u8>,
}
service_half!(GetParameterTypesResponse);

/// `rcl_interfaces/srv/DescribeParameters` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DescribeParametersResponse {
    /// One per name asked for, in order; type 0 for a name that is not a parameter.
    pub descriptors: Vec<ParameterDescriptor>,
}
service_half!(DescribeParametersResponse);

/// The request of `rcl_interfaces/srv/SetParameters` and `SetParametersAtomically`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersRequest {
    /// The parameters to set.
    pub parameters: Vec<Parameter>,
}
service_half!(SetParametersRequest);

/// `rcl_interfaces/srv/SetParameters` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResponse {
    /// One per parameter, in order.
    pub results: Vec<SetParametersResult>,
}
service_half!(SetParametersResponse);

/// `rcl_interfaces/srv/SetParametersAtomically` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersAtomicallyResponse {
    /// For all of them at once.
    pub result: SetParametersResult,
}
service_half!(SetParametersAtomicallyResponse);

/// `sensor_msgs/msg/PointField`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointField {
    /// The field's name, e.g. `x`.
    pub name: String,
    /// Where it starts in a point, bytes.
    pub offset: u32,
    /// The type of its elements, e.g. [`PointField::FLOAT32`].
    pub datatype: u8,
    /// How many elements it has.
    pub count: u32,
}
ros_message!(PointField, "sensor_msgs", "PointField");

impl PointField {
    /// `datatype`: a 32-bit float.
    pub const FLOAT32: u8 = 7;
    /// `datatype`: a 64-bit float.
    pub const FLOAT64: u8 = 8;
}

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2 {
    /// When the cloud was taken, and the sensor's frame its points are in.
    pub header: Header,
    /// Rows; 1 for an unordered cloud.
    pub height: u32,
    /// Points per row (all the points of an unordered cloud).
    pub width: u32,
    /// The layout of one point.
    pub fields: Vec<PointField>,
    /// The fields are big-endian.
    pub is_bigendian: bool,
    /// The length of one point, bytes.
    pub point_step: u32,
    /// The length of one row, bytes.
    pub row_step: u32,
    /// The points, `row_step * height` bytes.
    pub data: ByteBuf,
    /// No point is invalid (NaN).
    pub is_dense: bool,
}
ros_message!(PointCloud2, "sensor_msgs", "PointCloud2");

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// The child frame's origin in the parent frame, m.
    pub translation: Vector3,
    /// The child frame's orientation in the parent frame.
    pub rotation: Quaternion,
}
ros_message!(Transform, "geometry_msgs", "Transform");

/// `geometry_msgs/msg/TransformStamped`: `child_frame_id` in `header.frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// When the transform holds, and the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Parent from child: the child frame placed in the parent.
    pub transform: Transform,
}
ros_message!(TransformStamped, "geometry_msgs", "TransformStamped");

/// `tf2_msgs/msg/TFMessage`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms, each with its own stamp and frames.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TFMessage, "tf2_msgs", "TFMessage");

impl Time {
    /// Nanoseconds since the epoch (or since the clock's start).
    pub fn nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The wall clock now.
    pub fn now() -> Self {
        Self::from_nanos(wall_nanos())
    }

    /// The time `nanos` ns after the epoch; seconds out of `i32`'s range (either way) become
    /// `i32::MAX`.
    pub fn from_nanos(nanos: i64) -> Self {
        Time {
            sec: i32::try_from(nanos.div_euclid(1_000_000_000)).unwrap_or(i32::MAX),
            nanosec: nanos.rem_euclid(1_000_000_000) as u32,
        }
    }
}

pub use crate::tracking::wall_nanos;
