"""ODT as an rclpy user meets it: the real `odt run` with its default service mapping, and the test as a user's rclpy
script writes it (rclpy.init, a node, publishers, subscriptions, service clients, an executor), on ROS 2's default
middleware rmw_fastrtps_cpp. Every number is checked against an independent reference: distances against the
certified reference (distance_reference, cylinder poses by yourdfpy), maps against the real OctoMap library
(octomap-python). One rclpy context and one shipped node serve the module. Runs inside tests/netns-run."""
import math
import pathlib
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
import octomap
import pytest
import yourdfpy
from rclpy.node import NodeNameNonExistentError
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from odt_msgs.msg import CylinderDistance, PairDistance, PairDistanceArray, SafetyState
from odt_msgs.srv import SaveMap
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import Log
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from distance_checks import SHIPPED_MARGIN, WORLD_FRAME, DistanceCheck, check_distances, point
from cylinder_reference import Solid, check_nearest
from distance_reference import cylinder_world_poses, occupied_voxels_from_bt, occupied_voxels_from_tree
from geometry import read_description
from node_harness import (REPO, SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_PARAMS, SHIPPED_URDF, TIMEOUT,
                          LoggedProcess, OdtNode, shipped_thresholds)
from octomap_reference import read_scan
from rclpy_harness import (AGAIN_AFTER, TF_STATIC_QOS, Arm, Ros, depth_cloud, joined,
                           static_transform)

# The README's configuration (the flange near the cell's structure), and one a little off it whose closest
# cylinder is within 0.2 m of the cell without touching it (per the reference).
README_POSE = dict(zip(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]))
NEAR_POSE = dict(zip(SHIPPED_JOINTS, [0.1, 0.0, 0.5, 0.2, 0.8, 0.0]))
HOME = dict.fromkeys(SHIPPED_JOINTS, 0.0)
PUBLISHER_QOS = {"default_qos_depth_10": 10, "qos_profile_sensor_data": qos_profile_sensor_data}
CYLINDERS = [c["name"] for c in read_description(SHIPPED_DESCRIPTION)[1]]
# The map the file-started nodes start from: a block of cells below the forearm at HOME, within the margin of it.
START_BOX = ((0.9, -0.1, 1.2), (1.1, 0.1, 1.4))


class Tracker:
    """A running node, where its names are, and the arms that drive it: their joint states are what its
    diagnostics count."""

    def __init__(self, ros, process, namespace="/", name="odt"):
        self.ros, self.process, self.namespace, self.name = ros, process, namespace, name
        self.arms = {}
        self.start_map = None  # the OctoMap file it starts from, if any
        # Made at once, so that the node discovers them while it starts.
        self.arm()
        ros.client(SaveMap, self.service("save_map"))
        ros.client(Empty, self.service("clear_map"))

    def arm(self, qos_name="default_qos_depth_10"):
        if qos_name not in self.arms:
            self.arms[qos_name] = Arm(self.ros, self.namespace, PUBLISHER_QOS[qos_name])
        return self.arms[qos_name]

    def service(self, name):
        return joined(joined(self.namespace, self.name), name)

    def sent(self):
        """(at least, at most) the joint states the node has received or counted as lost."""
        return (sum(a.sent - a.maybe_unseen for a in self.arms.values()),
                sum(a.sent for a in self.arms.values()))


class Nodes:
    """Starts `odt run` processes whose output every failure shows; each still running at the end must exit 0 on
    SIGTERM."""

    def __init__(self, ros, odt_bin, directory):
        self.ros, self.odt_bin, self.directory = ros, odt_bin, directory
        self.started = []

    def start(self, log_name, namespace="/", name="odt", params_file=SHIPPED_PARAMS):
        """`odt run`, placed in `namespace` and named `name` by remapping, as a user places a node."""
        ros_args = (["-r", f"__ns:={namespace}"] if namespace != "/" else []) + \
            (["-r", f"__node:={name}"] if name != "odt" else [])
        process = OdtNode(self.odt_bin, self.directory / f"{log_name}.log", params_file, ros_args,
                          service_mapping=None)
        self.ros.processes.append(process)
        self.started.append(process)
        return Tracker(self.ros, process, namespace, name)

    def stop_all(self):
        for process in self.started:
            self.ros.processes.remove(process)
            if process.running():
                assert process.stop() == 0, process.output()


@pytest.fixture(scope="module")
def ros():
    ros = Ros()
    yield ros
    ros.close()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("rclpy")


@pytest.fixture(scope="module")
def module_nodes(ros, odt_bin, workdir):
    nodes = Nodes(ros, odt_bin, workdir)
    yield nodes
    nodes.stop_all()


@pytest.fixture
def nodes(ros, odt_bin, tmp_path):
    """Nodes for one test only."""
    nodes = Nodes(ros, odt_bin, tmp_path)
    yield nodes
    nodes.stop_all()


@pytest.fixture(scope="module")
def odt(module_nodes):
    """The shipped configuration (the arm in its CAD cell), started as the README starts it."""
    return module_nodes.start("odt")


@pytest.fixture(scope="module")
def shipped_voxels(ros, odt, workdir):
    """The shipped node's map, saved through ~/save_map by an rclpy client and read by octomap-python."""
    reply = ros.call(SaveMap, "/odt/save_map", SaveMap.Request(path=str(workdir / "shipped.bt")))
    assert reply.success, reply.message
    voxels = occupied_voxels_from_bt(workdir / "shipped.bt")
    assert len(voxels[0]) > 1000
    return voxels


def robot_params(path, extra=""):
    """A params file with the shipped arm and no map source (`extra`: more of the `/**` section)."""
    path.write_text(f"/**:\n  ros__parameters:\n    robot:\n      urdf: {SHIPPED_URDF}\n"
                    f"      description: {SHIPPED_DESCRIPTION}\n{extra}")
    return path


def box_map(path, lower, upper, resolution=0.05):
    """An OctoMap .bt written by octomap-python: every cell whose center lies in the box [lower, upper] occupied
    by one hit (box corners on multiples of 2 cells give pruned leaves)."""
    tree = octomap.OcTree(resolution)
    axes = [np.arange(lo + resolution / 2, hi, resolution) for lo, hi in zip(lower, upper)]
    for center in np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3):
        tree.updateNode(center, True)
    assert tree.writeBinary(str(path).encode())
    return path


def seeded_poses(n, seed):
    """`n` configurations within the URDF's joint limits (read by yourdfpy)."""
    urdf = yourdfpy.URDF.load(str(SHIPPED_URDF), build_scene_graph=False, load_meshes=False)
    rng = np.random.default_rng(seed)
    limits = [(urdf.joint_map[j].limit.lower, urdf.joint_map[j].limit.upper) for j in SHIPPED_JOINTS]
    return [dict(zip(SHIPPED_JOINTS, (rng.uniform(lo, hi) for lo, hi in limits))) for _ in range(n)]


# ---------------------------------------------------------------- 1. joint states in, distances out


@pytest.mark.parametrize("qos_name", list(PUBLISHER_QOS))
def test_joint_states_from_rclpy_are_answered_with_the_reference_distances(ros, odt, shipped_voxels, qos_name):
    """The node's best-effort joint_states reader takes rclpy's default (reliable) publisher and a sensor-data
    (best-effort) one alike; every field of every answer is the certified reference's."""
    arm = odt.arm(qos_name)
    checked = DistanceCheck()
    for positions in [README_POSE, HOME, NEAR_POSE, *seeded_poses(5, seed=7)]:
        message = arm.ask(positions)
        assert message.map_revision == 1
        assert message.voxels_in_region > 0 or all(c.status != CylinderDistance.OK for c in message.cylinders)
        checked += check_distances(message, positions, shipped_voxels, SHIPPED_MARGIN)
    assert checked.ok >= 5 and checked.ambiguous == 0, checked


# ---------------------------------------------------------------- 2. services


def start_mapper(nodes, directory):
    """A node in /scratch named mapper, started from START_BOX (an OctoMap file written by octomap-python)."""
    start_map = box_map(directory / "start.bt", *START_BOX)
    params = robot_params(directory / "p.yaml", f"    map:\n      file: {start_map}\n")
    mapper = nodes.start("mapper", namespace="/scratch", name="mapper", params_file=params)
    mapper.start_map = start_map
    return mapper


def test_save_map_from_an_rclpy_client_writes_octomaps_file_or_says_why_not(ros, nodes, tmp_path):
    """~/save_map writes, in both formats, what OctoMap writes for the map the node started from (an OctoMap
    file); unwritable paths get success false and a message that says why, logged on /rosout too."""
    mapper = start_mapper(nodes, tmp_path)
    save = mapper.service("save_map")
    assert save == "/scratch/mapper/save_map"
    # OctoMap's reading of the start file, written by OctoMap: the reference for both formats.
    reference = octomap.OcTree(str(mapper.start_map).encode())
    reference.writeBinary(str(tmp_path / "reference.bt").encode())
    reference.write(str(tmp_path / "reference.ot").encode())
    for ext in ("bt", "ot"):
        path = tmp_path / f"saved.{ext}"
        reply = ros.call(SaveMap, save, SaveMap.Request(path=str(path)))
        assert reply.success and str(path) in reply.message, reply.message
        assert path.read_bytes() == (tmp_path / f"reference.{ext}").read_bytes(), ext

    a_file = tmp_path / "a_file"
    a_file.write_text("")
    for path, names in [(tmp_path / "missing" / "map.bt", "missing"), (a_file / "map.bt", "a_file"),
                        (tmp_path / "map.png", ".bt"), ("", "path")]:
        reply = ros.call(SaveMap, save, SaveMap.Request(path=str(path)))
        assert not reply.success and names in reply.message, (path, reply.message)
    assert not (tmp_path / "missing").exists() and not (tmp_path / "map.png").exists()
    # Logged on /rosout by the node, at WARN, under its name (rcl's "scratch.mapper" or its fully qualified name).
    ros.spin_until(lambda: [m for m in ros.rosout if m.level == Log.WARN and str(a_file) in m.msg
                            and m.name in ("scratch.mapper", "/scratch/mapper")], "the refusal on /rosout")


def test_clear_map_from_an_rclpy_client_leaves_no_map(ros, nodes, tmp_path):
    """~/clear_map empties the map: a map change (map_revision + 1, published again at the last joint state, as
    every map change is), every cylinder NO_MAP, and the saved map has no cell."""
    mapper = start_mapper(nodes, tmp_path)
    arm = mapper.arm()
    before = arm.ask(HOME)
    check_distances(before, HOME, occupied_voxels_from_bt(mapper.start_map), SHIPPED_MARGIN)
    assert any(c.status == CylinderDistance.OK for c in before.cylinders)
    clear = mapper.service("clear_map")
    assert isinstance(ros.call(Empty, clear, Empty.Request()), Empty.Response)
    # One map change per request (were one sent again). The robot stands still: the new map's distances come
    # without a new joint state, at the last one's stamp.
    revision = before.map_revision + ros.requests_sent[clear]
    again = arm.answer(lambda m: m.map_revision == revision, f"distances published again at revision {revision}",
                       timeout=10.0)
    assert again.header.stamp == before.header.stamp
    after = arm.ask(HOME)
    assert after.map_revision == revision
    for message in (again, after):
        assert all(c.status == CylinderDistance.NO_MAP and math.isnan(c.distance) for c in message.cylinders)
        assert message.min_distance == math.inf and message.closest_cylinder == ""
        assert message.voxels_in_region == 0
    reply = ros.call(SaveMap, mapper.service("save_map"), SaveMap.Request(path=str(tmp_path / "cleared.bt")))
    assert reply.success, reply.message
    assert octomap.OcTree(str(tmp_path / "cleared.bt").encode()).getNumLeafNodes() == 0


# ---------------------------------------------------------------- 3. the node's other outputs


# The values docs/node.md lists for a node without cloud topics.
DOCUMENTED_VALUES = {
    "joint_state_age_s", "map_age_s", "map_revision", "joint_states_received", "joint_states_dropped",
    "joint_states_skipped", "joint_states_lost", "joint_states_with_unknown_names", "distances_published",
    "distances_not_sent", "distances_in_last_period", "max_latency_in_last_period_s", "cylinders_without_pose",
    "last_cloud_to_distance_s"}


def test_diagnostics_decode_in_rclpy_and_count_every_joint_state(ros, odt):
    """One status named after the node, for the robot of the description, whose counters have seen every joint
    state this module published to the node."""
    reports = ros.collect(DiagnosticArray, "/diagnostics", 10)
    arm = odt.arm()
    arm.ask(README_POSE)
    brand_model = " ".join(ET.parse(SHIPPED_DESCRIPTION).getroot().get(k) for k in ("brand", "model"))

    def mine():
        return [s for r in reports for s in r.status if s.name == "odt: distance tracker"]

    # Every joint state the node can have seen, each answered one and those after it, is counted: received, or
    # lost (a gap in the publisher's sequence numbers); none is counted that was not sent.
    at_least, at_most = odt.sent()

    def counted_all():
        values = [{kv.key: kv.value for kv in s.values} for s in mine()]
        return [v for v in values
                if at_least <= int(v["joint_states_received"]) + int(v["joint_states_lost"]) <= at_most]

    values = ros.spin_until(counted_all, f"a report that counts {at_least} to {at_most} joint states")[-1]
    status = mine()[-1]
    assert status.hardware_id == brand_model
    # Map and poses are there and nothing was dropped: a warning can only be that joint states stopped.
    assert status.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN), status
    if status.level == DiagnosticStatus.WARN:
        assert "no joint state" in status.message, status
    assert DOCUMENTED_VALUES <= set(values), DOCUMENTED_VALUES - set(values)
    assert values["map_revision"] == "1" and values["cylinders_without_pose"] == "0"
    assert int(values["distances_published"]) >= 1 and values["joint_states_dropped"] == "0"
    assert all(len(r.status) == 1 for r in reports if r.status[0].name == status.name)


def ask_with(ros, arm, positions, arrays, header_of, what):
    """The answer to `positions` and the message of `arrays` (collected by `ros`) stamped as it (`header_of`: a
    message's header, or None), asked again until one comes: the other topic's writer may match its reader after
    the first answer was published."""
    for _ in range(10):
        message = arm.ask(positions)
        array = ros.poll(lambda: next((a for a in arrays if (h := header_of(a)) is not None
                                       and h.stamp == message.header.stamp), None), AGAIN_AFTER)
        if array is not None:
            return message, array
    ros.fail(f"no {what} for any of 10 answered joint states")


def test_markers_decode_in_rclpy_one_body_and_one_line_per_cylinder(ros, odt):
    """For an answered joint state: per cylinder a body in the world frame at the reference pose and size, a line
    between the answer's closest points, and one to its nearest self partner."""
    arrays = ros.collect(MarkerArray, "/distance_markers", 10)
    arm = odt.arm()

    # The node publishes markers at most node.marker_rate.
    message, array = ask_with(ros, arm, README_POSE, arrays, lambda a: a.markers[0].header if a.markers else None,
                              "markers")
    reference = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, README_POSE)
    assert len([m for m in array.markers if m.ns in ("cylinders", "closest_points")]) == 2 * len(reference)
    # Per cylinder with self partners (every one of the shipped arm), a line to its nearest: added where one is
    # within the margin, with two points.
    pairs = [m for m in array.markers if m.ns == "self_pairs"]
    assert sorted(m.id for m in pairs) == list(range(len(reference)))
    assert all(m.type == Marker.LINE_LIST and len(m.points) == (2 if m.action == Marker.ADD else 0) for m in pairs)
    assert any(m.action == Marker.ADD for m in pairs)
    assert len(array.markers) == 3 * len(reference)
    greens = []
    for i, (ref, distance) in enumerate(zip(reference, message.cylinders)):
        body = next(m for m in array.markers if m.ns == "cylinders" and m.id == i)
        line = next(m for m in array.markers if m.ns == "closest_points" and m.id == i)
        assert body.header.frame_id == WORLD_FRAME and line.header.frame_id == WORLD_FRAME
        assert body.type == Marker.CYLINDER and body.action == Marker.ADD
        position = body.pose.position
        assert np.allclose([position.x, position.y, position.z], ref["world_from_cylinder"][:3, 3], atol=1e-9)
        assert np.allclose([body.scale.x, body.scale.y, body.scale.z],
                           [2 * ref["radius"], 2 * ref["radius"], 2 * ref["half_height"]], atol=1e-12)
        # Red at contact to green at the margin (and beyond it).
        color = body.color
        assert color.b == 0.0 and 0.0 < color.a <= 1.0
        if distance.in_collision:
            assert (color.r, color.g) == (1.0, 0.0), color
        if distance.status == CylinderDistance.OUT_OF_RANGE:
            assert (color.r, color.g) == (0.0, 1.0), color
        greens.append((distance.distance, color.g))
        if distance.status == CylinderDistance.OK:
            assert line.type == Marker.LINE_LIST and line.action == Marker.ADD
            assert [point(p).tolist() for p in line.points] == [point(distance.cylinder_point).tolist(),
                                                                point(distance.obstacle_point).tolist()]
        else:
            assert line.action == Marker.DELETE
    # Greener the farther: the pose has a cylinder in contact, some near and some out of range.
    assert [g for _d, g in sorted(greens)] == sorted(g for _d, g in greens)
    assert any(d == 0.0 for d, _g in greens) and any(0.0 < d < math.inf for d, _g in greens)


def test_self_pairs_in_rclpy_are_the_certified_distances_between_the_arms_own_cylinders(ros, odt):
    """For an answered joint state, on pair_distances: per cylinder its nearest cylinder of the arm that may
    collide with it (not of an adjacent link: no SRDF in the shipped cell), at the reference poses (yourdfpy) and
    the certified reference's distance."""
    arrays = ros.collect(PairDistanceArray, "/pair_distances", 10)
    arm = odt.arm()

    for positions in [README_POSE, HOME, *seeded_poses(3, seed=12)]:
        message, array = ask_with(ros, arm, positions, arrays, lambda a: a.header, "pair distances")
        assert array.header.frame_id == WORLD_FRAME and array.max_distance == SHIPPED_MARGIN
        assert list(array.robots) == [""] and list(array.joint_state_stamps) == [message.header.stamp]
        reference = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions)
        solids = {c["name"]: Solid(c["world_from_cylinder"][:3, 3], c["world_from_cylinder"][:3, 2], c["radius"],
                                   c["half_height"]) for c in reference}
        # The shipped arm is a chain of one link per cylinder: a cylinder's partners are all but its neighbours.
        names = [c["name"] for c in reference]
        partners = {n: [o for j, o in enumerate(names) if abs(i - j) > 1] for i, n in enumerate(names)}
        assert [p.cylinder for p in array.pairs] == names
        outcomes = []
        for pair in array.pairs:
            assert pair.kind == PairDistance.SELF
            entry = {"cylinder": pair.cylinder, "other": pair.other, "status": pair.status,
                     "distance": pair.distance, "in_collision": pair.in_collision,
                     "cylinder_point": point(pair.cylinder_point), "other_point": point(pair.other_point)}
            outcomes.append(check_nearest(entry, solids, partners[pair.cylinder], SHIPPED_MARGIN))
        assert "ambiguous" not in outcomes and "ok" in outcomes, outcomes


CELL_NAMESPACE = "/cell3"
# The right arm faces the left one 2.6 m along x: at the README pose the left arm's forearm meets the right one's
# flange.
RIGHT_FROM_WORLD = (2.6, 0.0, math.pi)


def cell_params(path):
    """Two shipped arms, left at the origin and right facing it, no map source; a long joint state timeout and
    skew, so that only the stamps this test chooses make a robot stale."""
    x, y, yaw = RIGHT_FROM_WORLD
    arm = f"        urdf: {SHIPPED_URDF}\n        description: {SHIPPED_DESCRIPTION}\n"
    path.write_text("/**:\n  ros__parameters:\n    robots:\n      names: [left, right]\n      max_stamp_skew: 2.0\n"
                    f"      left:\n{arm}      right:\n{arm}        world_from_root:\n"
                    f"          translation: [{x}, {y}, 0.0]\n          rotation_rpy: [0.0, 0.0, {yaw}]\n"
                    "    node:\n      joint_state_timeout: 30.0\n")
    return path


def cell_solids(left, right):
    """The reference's solids of both arms at `left` and `right` (joint values), by the cell's names."""
    x, y, yaw = RIGHT_FROM_WORLD
    mount = np.eye(4)
    mount[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    mount[:3, 3] = [x, y, 0.0]
    solids = {}
    for robot, positions, world_from_root in [("left", left, None), ("right", right, mount)]:
        for c in cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions, world_from_root):
            pose = c["world_from_cylinder"]
            solids[f"{robot}/{c['name']}"] = Solid(pose[:3, 3], pose[:3, 2], c["radius"], c["half_height"])
    return solids


def test_two_arms_on_their_own_topics_give_robot_and_self_pairs_and_a_stale_arm_no_pose(ros, nodes):
    """Two shipped arms facing each other, each on its own joint-state topic: pair_distances combines the newest
    of each (its stamps say which), every cylinder's nearest of the other arm (ROBOT) and of its own (SELF) is the
    certified reference's; an arm whose joint states fall behind the other's by more than robots.max_stamp_skew
    has no pose, on both topics' outputs, until it catches up."""
    nodes.start("cell3", namespace=CELL_NAMESPACE, params_file=cell_params(nodes.directory / "cell3.yaml"))
    left = Arm(ros, CELL_NAMESPACE, topic="left/joint_states")
    right = Arm(ros, CELL_NAMESPACE, topic="right/joint_states")
    arrays = ros.collect(PairDistanceArray, joined(CELL_NAMESPACE, "pair_distances"), 10)
    left.ask(HOME)
    right.ask(HOME)
    names = [f"{robot}/{c}" for robot in ("left", "right") for c in CYLINDERS]
    # Partners: every cylinder of the other arm; of its own, all but its neighbours (a chain, no SRDF).
    partners = {n: {PairDistance.ROBOT: [o for o in names if o.split("/")[0] != n.split("/")[0]],
                    PairDistance.SELF: [f"{n.split('/')[0]}/{o}" for j, o in enumerate(CYLINDERS)
                                        if abs(CYLINDERS.index(n.split("/")[1]) - j) > 1]} for n in names}
    outcomes = []
    rng = np.random.default_rng(33)
    for left_pose, right_pose in [(README_POSE, HOME), *zip(seeded_poses(1, seed=31), seeded_poses(1, seed=32))]:
        asked = left.ask(left_pose)
        message, array = ask_with(ros, right, right_pose, arrays, lambda a: a.header, "pair distances")
        assert list(array.robots) == ["left", "right"]
        assert list(array.joint_state_stamps) == [asked.header.stamp, message.header.stamp]
        assert [(p.cylinder, p.kind) for p in array.pairs] == [(n, k) for n in names for k in (0, 1)]
        solids = cell_solids(left_pose, right_pose)
        # The nearest robot pairs (the ones that decide), and a few more at random: the reference is slow.
        nearest = sorted((p for p in array.pairs if p.kind == PairDistance.ROBOT), key=lambda p: p.distance)[:3]
        for pair in nearest + [array.pairs[i] for i in rng.choice(len(array.pairs), size=5, replace=False)]:
            entry = {"cylinder": pair.cylinder, "other": pair.other, "status": pair.status,
                     "distance": pair.distance, "in_collision": pair.in_collision,
                     "cylinder_point": point(pair.cylinder_point), "other_point": point(pair.other_point)}
            outcomes.append((pair.kind, check_nearest(entry, solids, partners[pair.cylinder][pair.kind],
                                                      SHIPPED_MARGIN)))
    assert (PairDistance.ROBOT, "ok") in outcomes and (PairDistance.SELF, "ok") in outcomes, outcomes
    assert all(o != "ambiguous" for _k, o in outcomes), outcomes
    # The left arm's joint states run 3 s ahead of the right one's: the right arm has no pose, and no pair of
    # the two is known; the left arm's own pairs still are.
    ahead = Time(sec=message.header.stamp.sec + 3, nanosec=message.header.stamp.nanosec)
    stamp = left.send(README_POSE, stamp=ahead)
    distances = left.answer(lambda m: m.header.stamp == stamp, "the left arm ahead")
    status = {d.cylinder: d.status for d in distances.cylinders}
    assert all((status[n] == CylinderDistance.NO_POSE) == n.startswith("right/") for n in names), status
    array = ros.spin_until(lambda: next((a for a in arrays if a.header.stamp == stamp), None), "pairs ahead")
    assert list(array.joint_state_stamps) == [stamp, message.header.stamp]
    for pair in array.pairs:
        known = pair.kind == PairDistance.SELF and pair.cylinder.startswith("left/")
        assert (pair.status != PairDistance.NO_POSE) == known, pair
    # The right arm catches up (a stamp of its own, 1 ns later, tells its answer from the left arm's): known again.
    later = ahead.sec * 10**9 + ahead.nanosec + 1
    stamp = right.send(right_pose, stamp=Time(sec=later // 10**9, nanosec=later % 10**9))
    distances = right.answer(lambda m: m.header.stamp == stamp, "the right arm caught up")
    assert all(d.status != CylinderDistance.NO_POSE for d in distances.cylinders), distances


def test_rosout_carries_the_nodes_start_up_line(ros, odt):
    """The node's first line, heard by a /rosout reader that existed before the node: its robot, frame and map,
    at INFO, under the node's name."""
    brand_model = " ".join(ET.parse(SHIPPED_DESCRIPTION).getroot().get(k) for k in ("brand", "model"))
    opening = f"tracking {len(CYLINDERS)} cylinders of {brand_model} in frame '{WORLD_FRAME}'"
    # rcl names a node's logger "odt" (a namespace dotted in front); ODT writes its fully qualified name.
    names = ("odt", "/odt")
    lines = ros.spin_until(lambda: [m for m in ros.rosout if m.name in names and m.msg.startswith(opening)],
                           "the start-up line")
    line = lines[0]
    assert line.level == Log.INFO and line.msg.endswith("map revision 1"), line
    assert line.stamp.sec > 0


# ---------------------------------------------------------------- 4. a live depth cloud

CLOUD_NAMESPACE, CLOUD_NODE = "/cell2", "cloud_odt"
# The camera above the arm looking down (a half turn about x): binary fractions and a rotation of zeros and ones,
# so the camera-to-world transform of every float32 point is exact and ODT and OctoMap get the same points.
CAMERA_AT = (1.75, 0.25, 3.0)
LOOKING_DOWN = (1.0, 0.0, 0.0, 0.0)  # x, y, z, w


@pytest.fixture(scope="module")
def cloud_odt(module_nodes, workdir):
    """A node in /cell2 that starts from START_BOX (an OctoMap file) and integrates camera/points, reliable."""
    start_map = box_map(workdir / "cell2_start.bt", *START_BOX)
    params = robot_params(workdir / "cell2.yaml", f"    map:\n      file: {start_map}\n"
                          "    clouds:\n      topics: [camera/points]\n      reliable: true\n      wait: 5.0\n")
    tracker = module_nodes.start("cell2", namespace=CLOUD_NAMESPACE, name=CLOUD_NODE, params_file=params)
    tracker.start_map = start_map
    return tracker


def distance_to_cylinder(points, cylinder):
    """Euclidean distance of each point to a solid cylinder of the reference (0 inside)."""
    pose = cylinder["world_from_cylinder"]
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    radial = np.maximum(np.hypot(local[:, 0], local[:, 1]) - cylinder["radius"], 0.0)
    axial = np.maximum(np.abs(local[:, 2]) - cylinder["half_height"], 0.0)
    return np.hypot(radial, axial)


def test_a_depth_cloud_and_tf_static_from_rclpy_bring_an_obstacle_into_the_distances(ros, cloud_odt, pcl_scan,
                                                                                     tmp_path):
    """The PCL stereo scan (640x480, NaN holes, about 5 MB) published as a camera driver publishes it, with the
    camera's pose latched on /tf_static as tf2 does: the node's map becomes OctoMap's insertion of it into the
    start map, byte for byte, and the distances, published again at the last joint state, drop to the reference's
    over that map."""
    points = read_scan(pcl_scan)
    assert points.shape == (480 * 640, 3)
    finite = points[np.isfinite(points).all(axis=1)]
    world = (finite * [1.0, -1.0, -1.0] + CAMERA_AT).astype(np.float32).astype(np.float64)
    # No point is on the robot (0.08 m clear of every cylinder at HOME, more than the self filter's 0.05 m), so
    # OctoMap's insertion of every point is the reference.
    cylinders = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, HOME)
    assert min(distance_to_cylinder(world, c).min() for c in cylinders) > 0.08
    start = octomap.OcTree(str(cloud_odt.start_map).encode())
    reference = octomap.OcTree(str(cloud_odt.start_map).encode())
    reference.insertPointCloud(world, np.array(CAMERA_AT), maxrange=-1.0, lazy_eval=False, discretize=False)

    tf_static = ros.node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
    clouds = ros.node.create_publisher(PointCloud2, joined(CLOUD_NAMESPACE, "camera/points"),
                                       QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE))
    arm = cloud_odt.arm()
    before = arm.ask(HOME)
    assert before.map_revision == 1
    check_distances(before, HOME, occupied_voxels_from_tree(start), SHIPPED_MARGIN)
    # The cloud carries the stamp of the joint state answered: the robot's pose at the cloud's stamp is known.
    tf_static.publish(static_transform("world", "camera", before.header.stamp, CAMERA_AT, LOOKING_DOWN))
    ros.spin_until(lambda: clouds.get_subscription_count() > 0, "the node's cloud subscription")
    clouds.publish(depth_cloud(points, before.header.stamp, "camera", 480, 640))

    after = arm.answer(lambda m: m.map_revision > before.map_revision, "on the map with the cloud")
    assert after.map_revision == 2 and after.header.stamp == before.header.stamp
    check_distances(after, HOME, occupied_voxels_from_tree(reference), SHIPPED_MARGIN)
    assert after.min_distance < before.min_distance
    closest = next(c for c in after.cylinders if c.cylinder == after.closest_cylinder)
    lower, upper = (np.array(v) for v in START_BOX)
    assert not np.all((lower <= point(closest.voxel_center)) & (point(closest.voxel_center) <= upper)), \
        "the closest voxel is the scan's, not the start map's"
    saved = tmp_path / "with_cloud.ot"
    reply = ros.call(SaveMap, cloud_odt.service("save_map"), SaveMap.Request(path=str(saved)))
    assert reply.success, reply.message
    reference.write(str(tmp_path / "reference.ot").encode())
    assert saved.read_bytes() == (tmp_path / "reference.ot").read_bytes()


# ---------------------------------------------------------------- 5. the graph


def test_the_graph_as_ros2_tools_see_it(ros, odt, cloud_odt):
    """Node, topics with their types and QoS, and services as `ros2 node/topic/service list` and `ros2 topic info
    --verbose` read them; names resolved in the nodes' namespaces."""
    node = ros.node
    outputs = {"/distances": "odt_msgs/msg/DistanceArray", "/pair_distances": "odt_msgs/msg/PairDistanceArray",
               "/distance_markers": "visualization_msgs/msg/MarkerArray",
               "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray", "/rosout": "rcl_interfaces/msg/Log"}
    cloud_inputs = {"/cell2/joint_states": "sensor_msgs/msg/JointState",
                    "/cell2/camera/points": "sensor_msgs/msg/PointCloud2",
                    "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage"}
    services = {"save_map": "odt_msgs/srv/SaveMap", "clear_map": "std_srvs/srv/Empty",
                # What `ros2 param` calls (test_rclpy_parameters.py asks them).
                **{name: f"rcl_interfaces/srv/{kind}" for name, kind in [
                    ("list_parameters", "ListParameters"), ("get_parameters", "GetParameters"),
                    ("get_parameter_types", "GetParameterTypes"), ("describe_parameters", "DescribeParameters"),
                    ("set_parameters", "SetParameters"), ("set_parameters_atomically", "SetParametersAtomically")]}}
    RELIABLE, BEST_EFFORT = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    VOLATILE, TRANSIENT_LOCAL = DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL
    qos_wanted = [  # (topic, publisher?, node, namespace, reliability, durability), as docs/node.md lists them
        ("/distances", True, "odt", "/", RELIABLE, VOLATILE),
        ("/pair_distances", True, "odt", "/", RELIABLE, VOLATILE),
        ("/distance_markers", True, "odt", "/", RELIABLE, VOLATILE),
        ("/diagnostics", True, "odt", "/", RELIABLE, VOLATILE),
        ("/rosout", True, "odt", "/", RELIABLE, TRANSIENT_LOCAL),
        ("/joint_states", False, "odt", "/", BEST_EFFORT, VOLATILE),
        ("/cell2/camera/points", False, CLOUD_NODE, CLOUD_NAMESPACE, RELIABLE, VOLATILE),
        ("/tf", False, CLOUD_NODE, CLOUD_NAMESPACE, BEST_EFFORT, VOLATILE),
        ("/tf_static", False, CLOUD_NODE, CLOUD_NAMESPACE, RELIABLE, TRANSIENT_LOCAL),
    ]

    def by_node(query, name, namespace):
        try:
            return {topic: types for topic, types in query(name, namespace)}
        except NodeNameNonExistentError:
            return {}

    def problems():
        found = []
        nodes = node.get_node_names_and_namespaces()
        found += [f"node {n}" for n in [("odt", "/"), (CLOUD_NODE, CLOUD_NAMESPACE)] if n not in nodes]
        topics = dict(node.get_topic_names_and_types())
        found += [f"topic {t}: {topics.get(t)}" for t, ty in {**outputs, **cloud_inputs}.items()
                  if topics.get(t) != [ty]]
        published = by_node(node.get_publisher_names_and_types_by_node, "odt", "/")
        found += [f"odt publishes {t}" for t, ty in outputs.items() if published.get(t) != [ty]]
        subscribed = by_node(node.get_subscriber_names_and_types_by_node, "odt", "/")
        if subscribed.get("/joint_states") != ["sensor_msgs/msg/JointState"]:
            found.append(f"odt subscribes /joint_states: {subscribed.get('/joint_states')}")
        subscribed = by_node(node.get_subscriber_names_and_types_by_node, CLOUD_NODE, CLOUD_NAMESPACE)
        found += [f"{CLOUD_NODE} subscribes {t}" for t, ty in cloud_inputs.items() if subscribed.get(t) != [ty]]
        all_services = dict(node.get_service_names_and_types())
        for name, namespace in [("odt", "/"), (CLOUD_NODE, CLOUD_NAMESPACE)]:
            served = by_node(node.get_service_names_and_types_by_node, name, namespace)
            for service, ty in services.items():
                full = joined(joined(namespace, name), service)
                if served.get(full) != [ty] or all_services.get(full) != [ty]:
                    found.append(f"service {full}: {served.get(full)}, {all_services.get(full)}")
        for topic, publisher, name, namespace, reliability, durability in qos_wanted:
            infos = (node.get_publishers_info_by_topic if publisher else node.get_subscriptions_info_by_topic)(topic)
            mine = [(i.qos_profile.reliability, i.qos_profile.durability) for i in infos
                    if (i.node_name, i.node_namespace) == (name, namespace)]
            if mine != [(reliability, durability)]:
                found.append(f"{topic} QoS of {name}: {mine}")
        return found

    last = []

    def settled():
        last[:] = problems()
        return not last

    if ros.poll(settled, TIMEOUT) is None:
        ros.fail(f"the graph still lacks: {last}")


# ---------------------------------------------------------------- 6. the README's example


def documented_script(page, heading):
    """The first python block under `heading` in `page` (of the repository), as a user copies it."""
    section = (REPO / page).read_text().split(heading, 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


class UserScript(LoggedProcess):
    """A Python script started as a user starts one beside the node: the test's interpreter, with nothing in its
    environment but the import path (where odt_msgs is, as a workspace's setup script gives it) and a home for
    rcl's log files."""

    def __init__(self, script, args, log_path, home):
        import odt_msgs
        self.args = [sys.executable, str(script), *args]
        self.log_path = pathlib.Path(log_path)
        self._log = open(self.log_path, "w")
        env = {"PYTHONPATH": str(pathlib.Path(odt_msgs.__file__).parents[1]), "HOME": str(home)}
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT, env=env)


def guards_beside(script, ros, nodes, tmp_path):
    """A node without a map in /blind, and `script` run twice: beside the shipped node, and in /blind."""
    blind = nodes.start("blind", namespace="/blind", name="blind_odt", params_file=robot_params(tmp_path / "p.yaml"))
    guards = [UserScript(script, args, tmp_path / f"guard{i}.log", tmp_path)
              for i, args in enumerate([[], ["--ros-args", "-r", "__ns:=/blind"]])]
    ros.processes.extend(guards)
    return blind, guards


def shipped_state(message):
    """The verdict the shipped constant thresholds give `message`'s distances (no hysteresis: a state entered)."""
    default, own = shipped_thresholds()
    states = []
    for c in message.cylinders:
        if c.status in (CylinderDistance.NO_POSE, CylinderDistance.NO_MAP):
            states.append(SafetyState.UNKNOWN)
            continue
        warning, stop = own.get(c.cylinder, default)
        states.append(SafetyState.PROTECTIVE_STOP if c.distance <= stop else
                      SafetyState.WARNING if c.distance <= warning else SafetyState.OK)
    order = [SafetyState.OK, SafetyState.WARNING, SafetyState.UNKNOWN, SafetyState.PROTECTIVE_STOP]
    return max(states, key=order.index)


def test_the_readme_safety_guard_logs_each_verdict_and_the_silence(ros, odt, shipped_voxels, nodes, tmp_path):
    """The README's SafetyGuard, run as written: beside the shipped node it logs the verdict of HOME and, at
    NEAR_POSE, WARNING with the node's reasons (the states the shipped thresholds give the reference-checked
    distances); beside a node without a map it logs UNKNOWN, and once that node is stopped, the silence (its
    requested deadline missed)."""
    script = tmp_path / "safety_guard.py"
    script.write_text(documented_script("README.md", "## Using ODT from rclpy"))
    blind, guards = guards_beside(script, ros, nodes, tmp_path)
    near, blind_guard = guards
    verdicts = ros.collect(SafetyState, "/safety", 100)
    names = {SafetyState.OK: "OK", SafetyState.WARNING: "WARNING", SafetyState.PROTECTIVE_STOP: "PROTECTIVE_STOP",
             SafetyState.UNKNOWN: "UNKNOWN"}

    def verdict_of(message):
        return ros.spin_until(lambda: next((v for v in verdicts if v.header.stamp == message.header.stamp), None),
                              "the verdict of an answered joint state")

    try:
        arm = odt.arm()
        home = arm.ask(HOME)
        check_distances(home, HOME, shipped_voxels, SHIPPED_MARGIN)
        assert shipped_state(home) not in (SafetyState.WARNING, SafetyState.UNKNOWN)
        # A state an earlier test left may be held (safety.hold_time 0.5 s, saying so); then it is left.
        until = time.monotonic() + TIMEOUT
        while (verdict := verdict_of(home)).state != shipped_state(home):
            assert any("held" in r for r in verdict.reasons), verdict.reasons
            assert time.monotonic() < until, "the held state was never left"
            time.sleep(0.1)
            home = arm.ask(HOME)
        # Asked again until the guard has logged HOME's state: its reader may match the node's writer late.
        for _ in range(10):
            if ros.poll(lambda: f"[safety_guard]: {names[shipped_state(home)]}:" in near.output(), AGAIN_AFTER):
                break
            arm.ask(HOME)
        else:
            ros.fail("the guard never logged the verdict at HOME")
        message = arm.ask(NEAR_POSE)
        check_distances(message, NEAR_POSE, shipped_voxels, SHIPPED_MARGIN)
        verdict = verdict_of(message)
        assert verdict.state == shipped_state(message) == SafetyState.WARNING, verdict.reasons
        line = f"[safety_guard]: WARNING: {'; '.join(verdict.reasons)}"
        ros.spin_until(lambda: line in near.output(), f"the guard's line {line!r}")
        assert any(entry.startswith("[WARN]") and line in entry for entry in near.output().splitlines())

        # Beside the node without a map, before any joint state: UNKNOWN; then the node stops: the silence.
        ros.spin_until(lambda: "[blind.safety_guard]: UNKNOWN: no joint state received yet" in blind_guard.output(),
                       "the guard beside the node without a map logging UNKNOWN")
        assert blind.process.stop() == 0, blind.process.output()
        ros.spin_until(lambda: "[blind.safety_guard]: no verdict from ODT within 0.1 s" in blind_guard.output(),
                       "the guard telling that the verdicts stopped")
        assert all(guard.running() for guard in guards), "the example must keep running"
    finally:
        for guard in guards:
            ros.processes.remove(guard)
            guard.stop(signal.SIGINT)


def test_the_documented_distance_guard_warns_when_close_and_errors_without_a_map(ros, odt, shipped_voxels, nodes,
                                                                                 tmp_path):
    """The DistanceGuard of docs/integrations.md, run as written: it warns with the closest cylinder and min_distance when the arm
    comes within 0.2 m of the cell (the reference agreeing), and beside a node without a map (its namespace given
    on the command line, as docs/integrations.md says) it names every cylinder that has no distance."""
    script = tmp_path / "distance_guard.py"
    script.write_text(documented_script("docs/integrations.md", "### The distances from rclpy"))
    blind, guards = guards_beside(script, ros, nodes, tmp_path)
    near, blind_guard = guards
    try:
        # Asked again until the guard has heard an answer: its reader may match the node's writer late.
        arm = odt.arm()
        for _ in range(10):
            message = arm.ask(NEAR_POSE)
            warning = f"[distance_guard]: {message.closest_cylinder} at {message.min_distance:.4f} m"
            if ros.poll(lambda: warning in near.output(), AGAIN_AFTER):
                break
        else:
            ros.fail(f"the guard never warned {warning!r}")
        check_distances(message, NEAR_POSE, shipped_voxels, SHIPPED_MARGIN)
        assert 0.0 < message.min_distance < 0.2
        assert any(line.startswith("[WARN]") and warning in line for line in near.output().splitlines())

        # Beside the node without a map: joint_1 only places the base and the turret (NO_MAP), the rest has no
        # pose (NO_POSE); the guard names them all, in the message's order.
        blind_arm = blind.arm()
        partial = {"joint_1": 0.3}
        error = f"[blind.distance_guard]: no distance for {CYLINDERS}"
        for _ in range(10):
            message = blind_arm.ask(partial)
            if ros.poll(lambda: error in blind_guard.output(), AGAIN_AFTER):
                break
        else:
            ros.fail(f"the guard beside the node without a map never said {error!r}")
        placed = [c["world_from_cylinder"] is not None
                  for c in cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, partial)]
        assert [c.status for c in message.cylinders] == [CylinderDistance.NO_MAP if p else CylinderDistance.NO_POSE
                                                         for p in placed]
        assert placed[:2] == [True, True] and not any(placed[2:])
        assert any(line.startswith("[ERROR]") and error in line for line in blind_guard.output().splitlines())
        assert all(guard.running() for guard in guards), "the example must keep running"
    finally:
        for guard in guards:
            ros.processes.remove(guard)
            guard.stop(signal.SIGINT)
