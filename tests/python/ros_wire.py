"""The ROS 2 wire format, spoken with Eclipse Cyclone DDS's Python binding: what an rclpy script on
rmw_cyclonedds_cpp puts on the wire, without a ROS installation.

Types: each ROS message is a final IdlStruct whose DDS type name is the one rosidl generates
(`pkg::msg::dds_::Name_`), with its fields in `.msg` order. `ROS_TYPE` on each class is the ROS name
(`pkg/msg/Name`), for pairing with rosbags. ROS names map to DDS topics as rmw does: topic `/a/b` is
`rt/a/b`; service `/a/b` is `rq/a/bRequest` + `rr/a/bReply`.

Services follow rmw_cyclonedds: a request and its reply carry a 16-byte header first (the client's 8-byte
GUID, then a 64-bit sequence number, both in the stream's byte order), then the `.srv` half's fields. The
server echoes the request's header in its reply; the client matches the reply by those 16 bytes.

Every writer and reader uses XCDR1 (plain CDR): rmw_cyclonedds allows only that, and RustDDS reads only
that. Every process that opens DDS must run inside tests/netns-run (loopback only).
"""
import dataclasses
import os
import socket
import struct
import time
from dataclasses import dataclass, field

import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as t
from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter, Publisher
from cyclonedds.sub import DataReader, Subscriber
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# Used to wait for discovery after a match: matching is asymmetric (a writer may see the reader before the
# reader sees the writer, and a volatile sample written in between is dropped by the reader).
SETTLE_S = 0.3


def _new(factory=list):
    return field(default_factory=factory)


# ---------------------------------------------------------------- builtin_interfaces, std_msgs


@dataclass
@annotate.final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    ROS_TYPE = "builtin_interfaces/msg/Time"
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
@annotate.final
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    ROS_TYPE = "builtin_interfaces/msg/Duration"
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
@annotate.final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    ROS_TYPE = "std_msgs/msg/Header"
    stamp: Time = _new(Time)
    frame_id: str = ""


@dataclass
@annotate.final
class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    ROS_TYPE = "std_msgs/msg/ColorRGBA"
    r: t.float32 = 0.0
    g: t.float32 = 0.0
    b: t.float32 = 0.0
    a: t.float32 = 0.0


# ---------------------------------------------------------------- geometry_msgs


@dataclass
@annotate.final
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    ROS_TYPE = "geometry_msgs/msg/Point"
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
@annotate.final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    ROS_TYPE = "geometry_msgs/msg/Vector3"
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
@annotate.final
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    ROS_TYPE = "geometry_msgs/msg/Quaternion"
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0  # the .msg's default


@dataclass
@annotate.final
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    ROS_TYPE = "geometry_msgs/msg/Pose"
    position: Point = _new(Point)
    orientation: Quaternion = _new(Quaternion)


@dataclass
@annotate.final
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    ROS_TYPE = "geometry_msgs/msg/Transform"
    translation: Vector3 = _new(Vector3)
    rotation: Quaternion = _new(Quaternion)


@dataclass
@annotate.final
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    """`header.frame_id` is the parent frame, `child_frame_id` the child; `transform` maps child-frame
    coordinates into the parent frame."""
    ROS_TYPE = "geometry_msgs/msg/TransformStamped"
    header: Header = _new(Header)
    child_frame_id: str = ""
    transform: Transform = _new(Transform)


# ---------------------------------------------------------------- sensor_msgs


@dataclass
@annotate.final
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    ROS_TYPE = "sensor_msgs/msg/JointState"
    header: Header = _new(Header)
    name: t.sequence[str] = _new()
    position: t.sequence[t.float64] = _new()
    velocity: t.sequence[t.float64] = _new()
    effort: t.sequence[t.float64] = _new()


@dataclass
@annotate.final
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    ROS_TYPE = "sensor_msgs/msg/CompressedImage"
    header: Header = _new(Header)
    format: str = ""
    data: t.sequence[t.uint8] = _new()


@dataclass
@annotate.final
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    ROS_TYPE = "sensor_msgs/msg/PointField"
    INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)
    name: str = ""
    offset: t.uint32 = 0
    datatype: t.uint8 = 0
    count: t.uint32 = 0


@dataclass
@annotate.final
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    ROS_TYPE = "sensor_msgs/msg/PointCloud2"
    header: Header = _new(Header)
    height: t.uint32 = 0
    width: t.uint32 = 0
    fields: t.sequence[PointField] = _new()
    is_bigendian: bool = False
    point_step: t.uint32 = 0
    row_step: t.uint32 = 0
    # sequence<octet>, as rosidl declares it (a `bytes` annotation would put the same bytes on the wire in
    # XCDR1 but declare another type to XTypes peers). The binding serialises it with one
    # `struct.pack_into(f"{n}B", ..., *data)`, so any sized iterable of ints 0..255 works and all cost about
    # the same, ~40 ns a byte (0.2 s for a 640x480 cloud of 16-byte points): pass `bytes` (cheapest to make,
    # e.g. ndarray.tobytes()); bytearray, memoryview and array('B') are no faster, a list of ints is as
    # fast but costs a copy to build. A numpy array is refused (the binding tests `if data:`).
    # Deserialising yields a list of ints.
    data: t.sequence[t.uint8] = _new()
    is_dense: bool = False


# ---------------------------------------------------------------- visualization_msgs (Jazzy layout)


@dataclass
@annotate.final
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    ROS_TYPE = "visualization_msgs/msg/UVCoordinate"
    u: t.float32 = 0.0
    v: t.float32 = 0.0


@dataclass
@annotate.final
class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    ROS_TYPE = "visualization_msgs/msg/MeshFile"
    filename: str = ""
    data: t.sequence[t.uint8] = _new()


@dataclass
@annotate.final
class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    ROS_TYPE = "visualization_msgs/msg/Marker"
    ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS = range(9)
    TEXT_VIEW_FACING, MESH_RESOURCE, TRIANGLE_LIST, ARROW_STRIP = range(9, 13)
    ADD, MODIFY, DELETE, DELETEALL = 0, 0, 2, 3
    header: Header = _new(Header)
    ns: str = ""
    id: t.int32 = 0
    type: t.int32 = 0
    action: t.int32 = 0
    pose: Pose = _new(Pose)
    scale: Vector3 = _new(Vector3)
    color: ColorRGBA = _new(ColorRGBA)
    lifetime: Duration = _new(Duration)
    frame_locked: bool = False
    points: t.sequence[Point] = _new()
    colors: t.sequence[ColorRGBA] = _new()
    texture_resource: str = ""
    texture: CompressedImage = _new(CompressedImage)
    uv_coordinates: t.sequence[UVCoordinate] = _new()
    text: str = ""
    mesh_resource: str = ""
    mesh_file: MeshFile = _new(MeshFile)
    mesh_use_embedded_materials: bool = False


@dataclass
@annotate.final
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    ROS_TYPE = "visualization_msgs/msg/MarkerArray"
    markers: t.sequence[Marker] = _new()


# ---------------------------------------------------------------- tf2_msgs


@dataclass
@annotate.final
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    """What /tf (volatile) and /tf_static (transient local, keep last 1) carry."""
    ROS_TYPE = "tf2_msgs/msg/TFMessage"
    transforms: t.sequence[TransformStamped] = _new()


# ---------------------------------------------------------------- diagnostic_msgs


@dataclass
@annotate.final
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    ROS_TYPE = "diagnostic_msgs/msg/KeyValue"
    key: str = ""
    value: str = ""


@dataclass
@annotate.final
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    ROS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
    OK, WARN, ERROR, STALE = 0, 1, 2, 3
    level: t.byte = 0  # `byte` in the .msg: IDL octet
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: t.sequence[KeyValue] = _new()


@dataclass
@annotate.final
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    ROS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
    header: Header = _new(Header)
    status: t.sequence[DiagnosticStatus] = _new()


# ---------------------------------------------------------------- odt_msgs (msg/msg/*.msg)


@dataclass
@annotate.final
class CylinderDistance(IdlStruct, typename="odt_msgs::msg::dds_::CylinderDistance_"):
    ROS_TYPE = "odt_msgs/msg/CylinderDistance"
    OK, OUT_OF_RANGE, NO_POSE, NO_MAP = 0, 1, 2, 3
    cylinder: str = ""
    link: str = ""
    status: t.uint8 = 0
    distance: t.float64 = 0.0
    in_collision: bool = False
    cylinder_point: Point = _new(Point)
    obstacle_point: Point = _new(Point)
    voxel_center: Point = _new(Point)
    voxel_size: t.float64 = 0.0


@dataclass
@annotate.final
class DistanceArray(IdlStruct, typename="odt_msgs::msg::dds_::DistanceArray_"):
    ROS_TYPE = "odt_msgs/msg/DistanceArray"
    header: Header = _new(Header)
    cylinders: t.sequence[CylinderDistance] = _new()
    min_distance: t.float64 = 0.0
    closest_cylinder: str = ""
    max_distance: t.float64 = 0.0
    voxels_in_region: t.uint32 = 0
    map_revision: t.uint64 = 0
    latency: t.float64 = 0.0


@dataclass
@annotate.final
class PairDistance(IdlStruct, typename="odt_msgs::msg::dds_::PairDistance_"):
    ROS_TYPE = "odt_msgs/msg/PairDistance"
    ROBOT, SELF = 0, 1
    OK, OUT_OF_RANGE, NO_POSE = 0, 1, 2
    cylinder: str = ""
    other: str = ""
    kind: t.uint8 = 0
    status: t.uint8 = 0
    distance: t.float64 = 0.0
    in_collision: bool = False
    cylinder_point: Point = _new(Point)
    other_point: Point = _new(Point)


@dataclass
@annotate.final
class PairDistanceArray(IdlStruct, typename="odt_msgs::msg::dds_::PairDistanceArray_"):
    ROS_TYPE = "odt_msgs/msg/PairDistanceArray"
    header: Header = _new(Header)
    robots: t.sequence[str] = _new()
    joint_state_stamps: t.sequence[Time] = _new()
    pairs: t.sequence[PairDistance] = _new()
    max_distance: t.float64 = 0.0


@dataclass
@annotate.final
class SafetyState(IdlStruct, typename="odt_msgs::msg::dds_::SafetyState_"):
    ROS_TYPE = "odt_msgs/msg/SafetyState"
    OK, WARNING, PROTECTIVE_STOP, UNKNOWN = 0, 1, 2, 3
    header: Header = _new(Header)
    state: t.uint8 = 0
    cylinder: str = ""
    obstacle: str = ""
    distance: t.float64 = 0.0
    threshold: t.float64 = 0.0
    joint_state_age: t.float64 = 0.0
    map_age: t.float64 = 0.0
    reasons: t.sequence[str] = _new()


# ---------------------------------------------------------------- what every ROS 2 node publishes


@dataclass
@annotate.final
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    ROS_TYPE = "rcl_interfaces/msg/Log"
    DEBUG, INFO, WARN, ERROR, FATAL = 10, 20, 30, 40, 50
    stamp: Time = _new(Time)
    level: t.uint8 = 0
    name: str = ""
    msg: str = ""
    file: str = ""
    function: str = ""
    line: t.uint32 = 0


@dataclass
@annotate.final
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    ROS_TYPE = "rmw_dds_common/msg/Gid"
    data: t.array[t.uint8, 16] = field(default_factory=lambda: bytes(16))


@dataclass
@annotate.final
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    ROS_TYPE = "rmw_dds_common/msg/NodeEntitiesInfo"
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: t.sequence[Gid] = _new()
    writer_gid_seq: t.sequence[Gid] = _new()


@dataclass
@annotate.final
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    """What `ros2 node list` reads from topic `ros_discovery_info` (Jazzy: 16-byte gids)."""
    ROS_TYPE = "rmw_dds_common/msg/ParticipantEntitiesInfo"
    gid: Gid = _new(Gid)
    node_entities_info_seq: t.sequence[NodeEntitiesInfo] = _new()


# ---------------------------------------------------------------- parameters (rcl_interfaces)


@dataclass
@annotate.final
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    ROS_TYPE = "rcl_interfaces/msg/ParameterValue"
    type: t.uint8 = 0
    bool_value: bool = False
    integer_value: t.int64 = 0
    double_value: t.float64 = 0.0
    string_value: str = ""
    byte_array_value: t.sequence[t.byte] = _new()
    bool_array_value: t.sequence[bool] = _new()
    integer_array_value: t.sequence[t.int64] = _new()
    double_array_value: t.sequence[t.float64] = _new()
    string_array_value: t.sequence[str] = _new()


@dataclass
@annotate.final
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    ROS_TYPE = "rcl_interfaces/msg/Parameter"
    name: str = ""
    value: ParameterValue = _new(ParameterValue)


@dataclass
@annotate.final
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    ROS_TYPE = "rcl_interfaces/msg/FloatingPointRange"
    from_value: t.float64 = 0.0
    to_value: t.float64 = 0.0
    step: t.float64 = 0.0


@dataclass
@annotate.final
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    ROS_TYPE = "rcl_interfaces/msg/IntegerRange"
    from_value: t.int64 = 0
    to_value: t.int64 = 0
    step: t.uint64 = 0


@dataclass
@annotate.final
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    ROS_TYPE = "rcl_interfaces/msg/ParameterDescriptor"
    name: str = ""
    type: t.uint8 = 0
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: t.sequence[FloatingPointRange, 1] = _new()
    integer_range: t.sequence[IntegerRange, 1] = _new()


@dataclass
@annotate.final
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    ROS_TYPE = "rcl_interfaces/msg/SetParametersResult"
    successful: bool = False
    reason: str = ""


@dataclass
@annotate.final
class ParameterEvent(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    ROS_TYPE = "rcl_interfaces/msg/ParameterEvent"
    stamp: Time = _new(Time)
    node: str = ""
    new_parameters: t.sequence[Parameter] = _new()
    changed_parameters: t.sequence[Parameter] = _new()
    deleted_parameters: t.sequence[Parameter] = _new()


# ---------------------------------------------------------------- services (rmw_cyclonedds encoding)


@dataclass
@annotate.final
class RequestHeader(IdlStruct, typename="rmw_cyclonedds::request_header"):
    """rmw_cyclonedds's `cdds_request_header_t { uint64_t guid; int64_t seq; }`, written ahead of the
    request or reply fields (the name is ours: rmw_cyclonedds declares no IDL type for it)."""
    client_guid: t.array[t.uint8, 8] = field(default_factory=lambda: bytes(8))
    sequence_number: t.int64 = 0

    def wire(self):
        """The 16 bytes on the wire (little endian, as every writer here writes native x86 order)."""
        return bytes(self.client_guid) + struct.pack("<q", self.sequence_number)


@dataclass
@annotate.final
class SaveMap_Request(IdlStruct, typename="odt_msgs::srv::dds_::SaveMap_Request_"):
    ROS_TYPE = "odt_msgs/srv/SaveMap_Request"
    request_header: RequestHeader = _new(RequestHeader)
    path: str = ""


@dataclass
@annotate.final
class SaveMap_Response(IdlStruct, typename="odt_msgs::srv::dds_::SaveMap_Response_"):
    ROS_TYPE = "odt_msgs/srv/SaveMap_Response"
    request_header: RequestHeader = _new(RequestHeader)
    success: bool = False
    message: str = ""


@dataclass
@annotate.final
class Empty_Request(IdlStruct, typename="std_srvs::srv::dds_::Empty_Request_"):
    ROS_TYPE = "std_srvs/srv/Empty_Request"
    request_header: RequestHeader = _new(RequestHeader)
    structure_needs_at_least_one_member: t.uint8 = 0  # rosidl's member for a field-less message


@dataclass
@annotate.final
class Empty_Response(IdlStruct, typename="std_srvs::srv::dds_::Empty_Response_"):
    ROS_TYPE = "std_srvs/srv/Empty_Response"
    request_header: RequestHeader = _new(RequestHeader)
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
@annotate.final
class ListParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Request_"):
    ROS_TYPE = "rcl_interfaces/srv/ListParameters_Request"
    request_header: RequestHeader = _new(RequestHeader)
    prefixes: t.sequence[str] = _new()
    depth: t.uint64 = 0


@dataclass
@annotate.final
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    ROS_TYPE = "rcl_interfaces/msg/ListParametersResult"
    names: t.sequence[str] = _new()
    prefixes: t.sequence[str] = _new()


@dataclass
@annotate.final
class ListParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Response_"):
    ROS_TYPE = "rcl_interfaces/srv/ListParameters_Response"
    request_header: RequestHeader = _new(RequestHeader)
    result: ListParametersResult = _new(ListParametersResult)


MESSAGE_TYPES = [
    Time, Duration, Header, ColorRGBA, Point, Vector3, Quaternion, Pose, Transform, TransformStamped,
    JointState, CompressedImage, PointField, PointCloud2, TFMessage, UVCoordinate, MeshFile, Marker,
    MarkerArray, KeyValue, DiagnosticStatus, DiagnosticArray, CylinderDistance, DistanceArray, PairDistance,
    PairDistanceArray, SafetyState,
    Log, Gid, NodeEntitiesInfo, ParticipantEntitiesInfo, ParameterValue, Parameter, FloatingPointRange, IntegerRange,
    ParameterDescriptor, SetParametersResult, ParameterEvent, ListParametersResult,
]
SERVICE_TYPES = {  # ROS service type -> (request, response)
    "odt_msgs/srv/SaveMap": (SaveMap_Request, SaveMap_Response),
    "std_srvs/srv/Empty": (Empty_Request, Empty_Response),
}
SERVICE_HALVES = [half for pair in SERVICE_TYPES.values() for half in pair]


def payload_fields(service_half):
    """The names of a request or response type's own fields (those after the rmw header)."""
    return [f.name for f in dataclasses.fields(service_half)][1:]


# ---------------------------------------------------------------- names


def topic_name(ros_name):
    """ROS topic `/a/b` (or `a/b`) -> DDS topic `rt/a/b`."""
    return "rt/" + ros_name.lstrip("/")


def service_topics(ros_service):
    """ROS service `/a/b` -> (`rq/a/bRequest`, `rr/a/bReply`)."""
    base = ros_service.lstrip("/")
    return f"rq/{base}Request", f"rr/{base}Reply"


# ---------------------------------------------------------------- entities


def qos(reliable=True, depth=10, transient_local=False):
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)) if reliable
        else Policy.Reliability.BestEffort,
        Policy.History.KeepLast(depth),
        Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile,
        # XCDR1 only: what rmw_cyclonedds allows and all RustDDS reads. Explicit, so that a writer never
        # falls back to the binding's per-type default (XCDR2 for some types) and readers offer nothing else.
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def require_loopback_only():
    """Refuses to open DDS outside a network namespace whose only interface is loopback (tests/netns-run):
    DDS discovery would otherwise multicast on every interface of the machine."""
    names = sorted(name for _index, name in socket.if_nameindex())
    if names != ["lo"]:
        raise RuntimeError(f"network interfaces {names}: run DDS tests inside tests/netns-run (loopback only)")


class Dds:
    """One DomainParticipant with a publisher and a subscriber, and its topics by name."""

    def __init__(self, domain_id=0):
        require_loopback_only()
        self.participant = DomainParticipant(domain_id)
        self.publisher = Publisher(self.participant)
        self.subscriber = Subscriber(self.participant)
        self._topics = {}

    def topic(self, name, data_type):
        key = (name, data_type)
        if key not in self._topics:
            self._topics[key] = Topic(self.participant, name, data_type)
        return self._topics[key]


def writer(dds, topic, data_type, reliable=True, depth=10, transient_local=False):
    """A DataWriter on DDS topic `topic` (already `rt/...`)."""
    return DataWriter(dds.publisher, dds.topic(topic, data_type), qos(reliable, depth, transient_local))


def reader(dds, topic, data_type, reliable=True, depth=100, transient_local=False, listener=None):
    """A DataReader on DDS topic `topic` (already `rt/...`); `listener` (a cyclonedds Listener) is called
    as samples arrive."""
    return DataReader(dds.subscriber, dds.topic(topic, data_type), qos(reliable, depth, transient_local),
                      listener=listener)


def matched_count(entity):
    if isinstance(entity, DataWriter):
        return entity.get_publication_matched_status().current_count
    return entity.get_subscription_matched_status().current_count


def wait_matched(entity, timeout=10.0, count=1, settle=SETTLE_S):
    """Waits until a writer (reader) matches at least `count` remote readers (writers), then `settle` s for
    the other side to match too. Raises TimeoutError when `timeout` s pass first."""
    deadline = time.monotonic() + timeout
    while matched_count(entity) < count:
        if time.monotonic() > deadline:
            kind = "writer" if isinstance(entity, DataWriter) else "reader"
            raise TimeoutError(f"{kind} on {entity.topic.name}: no match within {timeout} s")
        time.sleep(0.02)
    time.sleep(settle)


def take_until(rd, predicate, timeout=10.0):
    """Takes samples from `rd` until `predicate(samples)` (all valid samples taken so far, in order) is
    true; returns those samples. Raises TimeoutError (with what came) when `timeout` s pass first."""
    deadline = time.monotonic() + timeout
    condition = ReadCondition(rd, SampleState.Any | ViewState.Any | InstanceState.Any)
    waitset = WaitSet(rd.participant)
    waitset.attach(condition)
    got = []
    try:
        while True:
            got.extend(s for s in rd.take(N=256) if not isinstance(s, InvalidSample))
            if predicate(got):
                return got
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{rd.topic.name}: predicate not met within {timeout} s; got {len(got)} "
                                   f"samples: {got[-3:]!r}")
            waitset.wait(duration(seconds=min(left, 0.2)))
    finally:
        waitset.detach(condition)


class ServiceClient:
    """A ROS service client as rmw_cyclonedds builds one: a request writer on `rq/<service>Request` and a
    reply reader on `rr/<service>Reply` (reliable, keep last 10, volatile: rmw's services QoS)."""

    def __init__(self, dds, service_name, req_type, resp_type):
        self.service_name = service_name
        self.req_type, self.resp_type = req_type, resp_type
        rq, rr = service_topics(service_name)
        self.request_writer = writer(dds, rq, req_type, reliable=True, depth=10)
        self.reply_reader = reader(dds, rr, resp_type, reliable=True, depth=100)
        self.client_guid = os.urandom(8)
        self._next_sequence = 1
        self._matched = False
        self.fields = payload_fields(req_type)

    def wait_for_service(self, timeout=10.0):
        deadline = time.monotonic() + timeout
        wait_matched(self.request_writer, timeout, settle=0)
        wait_matched(self.reply_reader, max(deadline - time.monotonic(), 0.0))
        self._matched = True

    def call(self, *args, timeout=10.0, **kwargs):
        """Sends a request made of `args` (in field order) and `kwargs`, returns the reply whose header
        equals the request's. Replies to other clients or to earlier calls are dropped."""
        if len(args) > len(self.fields):
            raise TypeError(f"{self.req_type.__name__} has {len(self.fields)} fields, got {len(args)}")
        deadline = time.monotonic() + timeout
        if not self._matched:
            self.wait_for_service(timeout)
        values = dict(zip(self.fields, args))
        values.update(kwargs)
        header = RequestHeader(client_guid=self.client_guid, sequence_number=self._next_sequence)
        self._next_sequence += 1
        self.request_writer.write(self.req_type(request_header=header, **values))
        want = header.wire()

        def mine(samples):
            return any(s.request_header.wire() == want for s in samples)

        got = take_until(self.reply_reader, mine, max(deadline - time.monotonic(), 0.0))
        return next(s for s in got if s.request_header.wire() == want)
