"""The node's parameters as ROS 2 tools see them, asked the way `ros2 param` asks: rclpy's
AsyncParameterClient on rmw_fastrtps_cpp against the node's default request/reply mapping, and
/parameter_events. The reference is the params file itself, read by PyYAML: every parameter it sets is
listed, with the value and the type the file gave it; the --ros-args override wins, as in rcl."""
import math

import pytest
import yaml
from rcl_interfaces.msg import ParameterEvent, ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

import ros_wire as w
from node_harness import SHIPPED_PARAMS, TIMEOUT, OdtNode
from rclpy_harness import Ros

OVERRIDE = ("map.resolution", 0.1)  # --ros-args -p, over the file's 0.05


def flattened(tree, prefix=""):
    """A params file's nested keys as ROS 2 dotted names."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flattened(value, name + "."))
        else:
            out[name] = value
    return out


def file_parameters():
    """The parameters the shipped file gives every node (`/**`), and the override."""
    tree = yaml.safe_load(SHIPPED_PARAMS.read_text())
    expected = flattened(tree["/**"]["ros__parameters"])
    expected[OVERRIDE[0]] = OVERRIDE[1]
    return expected


def type_of(value):
    """The ROS 2 parameter type of a YAML value (an empty list fits any array type: None)."""
    if isinstance(value, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(value, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    if value == []:
        return None
    element = type_of(value[0])
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) and any(
            isinstance(v, float) for v in value):
        element = ParameterType.PARAMETER_DOUBLE
    return {ParameterType.PARAMETER_BOOL: ParameterType.PARAMETER_BOOL_ARRAY,
            ParameterType.PARAMETER_INTEGER: ParameterType.PARAMETER_INTEGER_ARRAY,
            ParameterType.PARAMETER_DOUBLE: ParameterType.PARAMETER_DOUBLE_ARRAY,
            ParameterType.PARAMETER_STRING: ParameterType.PARAMETER_STRING_ARRAY}[element]


@pytest.fixture(scope="module")
def ros(odt_bin, tmp_path_factory):
    """The node with the shipped params file and its default service mapping, and an rclpy node with a
    parameter client for it; a transient-local /parameter_events subscription made before the node starts
    keeps what the nodes declared."""
    ros = Ros("parameter_probe")
    events = ros.collect(ParameterEvent, "/parameter_events", QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    node = OdtNode(odt_bin, tmp_path_factory.mktemp("parameters") / "odt.log",
                   ros_args=["-p", f"{OVERRIDE[0]}:={OVERRIDE[1]}"], service_mapping=None)
    ros.processes.append(node)
    client = AsyncParameterClient(ros.node, "/odt")
    try:
        assert client.wait_for_services(timeout_sec=TIMEOUT), f"no parameter services:\n{node.output()}"
        yield ros, client, events, node
    finally:
        assert node.stop() == 0, node.output()
        ros.close()


def result(ros, future):
    ros.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    assert future.done(), "no answer"
    return future.result()


def listed(ros, client):
    return list(result(ros, client.list_parameters()).result.names)


def test_every_parameter_of_the_file_is_listed_with_its_value_and_type(ros):
    ros, client, _, node = ros
    expected = file_parameters()
    names = listed(ros, client)
    # The shipped file sets every parameter there is (templates filled in for its list entries).
    assert sorted(names) == sorted(expected), node.output()
    values = result(ros, client.get_parameters(names)).values
    types = result(ros, client.get_parameter_types(names)).types
    for name, value, ros_type in zip(names, values, types):
        want = expected[name]
        assert value.type == ros_type, name
        if type_of(want) is not None:
            assert value.type == type_of(want), (name, want, value)
        else:
            assert value.type in (ParameterType.PARAMETER_DOUBLE_ARRAY, ParameterType.PARAMETER_STRING_ARRAY), name
        got = parameter_value_to_python(value)
        got = list(got) if isinstance(got, (list, tuple)) or hasattr(got, "tolist") else got
        assert got == want, (name, got, want)


def test_descriptors_are_read_only_with_description_and_range(ros):
    ros, client, _, _ = ros
    names = listed(ros, client)
    descriptors = result(ros, client.describe_parameters(names)).descriptors
    types = result(ros, client.get_parameter_types(names)).types
    for name, d, ros_type in zip(names, descriptors, types):
        assert d.name == name
        assert d.read_only, name
        assert d.type == ros_type, name
        assert d.description.strip(), name
    by_name = dict(zip(names, descriptors))
    # Probabilities of a hit: [0.5, 1) in OctoMap's model; the range carries the closed bound and the
    # constraints the open one.
    hit = by_name["map.prob_hit"]
    assert [(r.from_value, r.to_value) for r in hit.floating_point_range] == [(0.5, 1.0)]
    assert "[0.5, 1)" in hit.additional_constraints
    threads = by_name["clouds.threads"]
    assert threads.integer_range[0].from_value == 1 and not threads.floating_point_range
    assert "Unit: m." in by_name["map.resolution"].description
    assert "fastrtps" in by_name["node.service_mapping"].additional_constraints
    unknown = result(ros, client.describe_parameters(["no.such.parameter"])).descriptors
    assert [(d.name, d.type) for d in unknown] == [("no.such.parameter", ParameterType.PARAMETER_NOT_SET)]
    assert result(ros, client.get_parameters(["no.such.parameter"])).values[0].type == 0


def test_listing_by_prefix_and_depth_as_ros2_param_list(ros):
    ros, client, _, _ = ros
    everything = listed(ros, client)
    top = result(ros, client.list_parameters(depth=1)).result
    assert sorted(top.names) == sorted(n for n in everything if "." not in n)
    under_map = result(ros, client.list_parameters(prefixes=["map"], depth=1)).result
    assert sorted(under_map.names) == sorted(n for n in everything if n.startswith("map.") and n.count(".") == 1)
    assert list(under_map.prefixes) == ["map"]
    cad = result(ros, client.list_parameters(prefixes=["map.cad"])).result
    assert sorted(cad.names) == sorted(n for n in everything if n.startswith("map.cad."))
    assert "map.cad.cell" in cad.prefixes


def test_every_set_is_refused_with_its_reason_and_changes_nothing(ros):
    ros, client, _, _ = ros
    wanted = [Parameter("map.resolution", value=0.2), Parameter("world_frame", value="elsewhere"),
              Parameter("no.such.parameter", value=1)]
    results = result(ros, client.set_parameters(wanted)).results
    assert [r.successful for r in results] == [False, False, False]
    assert "read-only" in results[0].reason and "read-only" in results[1].reason
    assert "not a parameter" in results[2].reason
    atomic = result(ros, client.set_parameters_atomically(wanted[:2])).result
    assert not atomic.successful and "read-only" in atomic.reason
    values = result(ros, client.get_parameters(["map.resolution", "world_frame"])).values
    assert [parameter_value_to_python(v) for v in values] == [OVERRIDE[1], "world"]


def test_parameter_events_declare_them_at_start_up(ros):
    ros, client, events, _ = ros
    names = listed(ros, client)

    def declarations():
        return [e for e in events if e.node == "/odt"]

    ros.poll(declarations, TIMEOUT)
    assert len(declarations()) == 1, "no (or more than one) declaration on /parameter_events"
    event = declarations()[0]
    assert not event.changed_parameters and not event.deleted_parameters
    assert [p.name for p in event.new_parameters] == names
    values = result(ros, client.get_parameters(names)).values
    for p, v in zip(event.new_parameters, values):
        a, b = parameter_value_to_python(p.value), parameter_value_to_python(v)
        a = list(a) if hasattr(a, "__len__") and not isinstance(a, str) else a
        b = list(b) if hasattr(b, "__len__") and not isinstance(b, str) else b
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), p.name


def test_cyclone_mapping_serves_the_same_list(odt_bin, tmp_path):
    """With `node.service_mapping: cyclonedds` the services answer in rmw_cyclonedds's request/reply
    format (asked through Cyclone DDS's Python API, as rclpy on rmw_cyclonedds_cpp would)."""
    node = OdtNode(odt_bin, tmp_path / "odt.log")
    try:
        dds = w.Dds()
        client = w.ServiceClient(dds, "/odt/list_parameters", w.ListParameters_Request, w.ListParameters_Response)
        reply = client.call(["safety"], 0, timeout=TIMEOUT)
        expected = [n for n in file_parameters() if n.startswith("safety.")]
        assert sorted(reply.result.names) == sorted(expected), node.output()
    finally:
        assert node.stop() == 0, node.output()
