"""The ROS 2 node at the wire level, as an rclpy test script would check it: the real `odt run` binary, a
Cyclone DDS client (the DDS of rmw_cyclonedds_cpp), every published distance and witness point checked
against the tests' own certified reference (distance_reference) over the occupied voxels of the map the
node saved through ~/save_map, read by octomap-python; cylinder poses by yourdfpy. Runs inside
tests/netns-run (loopback only)."""
import math
import pathlib
import random
from dataclasses import dataclass, field
import signal
import subprocess
import sys
import threading
import time

import cyclonedds.idl.annotations as annotate
import numpy as np
import pytest

import ros_wire as w
from distance_checks import SHIPPED_MARGIN, WORLD_FRAME, DistanceCheck, check_distances, point
from distance_reference import cylinder_world_poses, occupied_voxels_from_bt, read_octree
from node_harness import (REPO, SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_PARAMS, SHIPPED_URDF, Client,
                          LoggedProcess, OdtNode, diagnostics_values, save_map, wait_until)


@pytest.fixture
def nodes(odt_bin, tmp_path):
    """Starts nodes (`nodes(ros_args=..., env=...)`); each still running at the end must exit cleanly on
    SIGTERM."""
    started = []

    def start(**kwargs):
        node = OdtNode(odt_bin, tmp_path / f"node{len(started)}.log", **kwargs)
        started.append(node)
        return node

    yield start
    for node in started:
        if node.running():
            rc = node.stop()
            assert rc == 0, node.output()


@pytest.fixture
def dds():
    return w.Dds()


def kr210_limits():
    import yourdfpy
    urdf = yourdfpy.URDF.load(str(SHIPPED_URDF), build_scene_graph=False, load_meshes=False)
    return {name: (urdf.joint_map[name].limit.lower, urdf.joint_map[name].limit.upper) for name in SHIPPED_JOINTS}


def random_configurations(n, seed):
    rng = random.Random(seed)
    limits = kr210_limits()
    # The README's configuration (the flange near the cell's structure) and the home pose, then random ones.
    configs = [dict(zip(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0])), dict.fromkeys(SHIPPED_JOINTS, 0.0)]
    configs += [{j: rng.uniform(*limits[j]) for j in SHIPPED_JOINTS} for _ in range(n)]
    return configs


@pytest.mark.parametrize("margin", [SHIPPED_MARGIN, 1.5])
def test_every_published_distance_equals_the_reference(nodes, dds, tmp_path, margin):
    extra = [] if margin == SHIPPED_MARGIN else ["-p", f"distance.max_distance:={margin}"]
    node = nodes(ros_args=extra)
    client = Client(dds)
    client.wait_for_node()
    reply = save_map(dds, "/odt/save_map", tmp_path / "map.bt")
    assert reply.success, reply.message
    voxels = occupied_voxels_from_bt(tmp_path / "map.bt")
    assert len(voxels[0]) > 1000
    checked = DistanceCheck()
    for positions in random_configurations(14, seed=f"node-{margin}"):
        message = client.ask(SHIPPED_JOINTS, [positions[j] for j in SHIPPED_JOINTS])
        assert message.map_revision == 1
        checked += check_distances(message, positions, voxels, margin)
    # The configurations reach the structure: most cylinders near it are checked, none left open.
    assert checked.ok >= 5 and checked.ambiguous == 0, checked
    assert "tracking 7 cylinders" in node.output()


def test_names_namespace_remapping_rosout_and_graph(nodes, dds, tmp_path):
    node = nodes(ros_args=["-r", "__ns:=/robot1", "-r", "__node:=tracker",
                           "-r", "joint_states:=/arm/joint_states", "-r", "distances:=/safety/distances",
                           "-p", "node.marker_rate:=1000.0"])
    client = Client(dds, joint_states="/arm/joint_states", distances="/safety/distances")
    markers = w.reader(dds, w.topic_name("/robot1/distance_markers"), w.MarkerArray)
    rosout = w.reader(dds, w.topic_name("/rosout"), w.Log, depth=1000)
    # rmw's graph topic is a plain DDS topic, without the rt/ of ROS topics.
    graph = w.reader(dds, "ros_discovery_info", w.ParticipantEntitiesInfo, transient_local=True)
    client.wait_for_node()
    w.wait_matched(markers)
    positions = dict(zip(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]))
    # Relative names resolve against the namespace: the markers of an answered message come there.
    message, array = client.ask_with(markers, lambda m: m.markers[0].header.stamp, SHIPPED_JOINTS,
                                     list(positions.values()))
    assert array.markers[0].header.stamp == message.header.stamp
    assert message.header.frame_id == WORLD_FRAME
    # The private services live under the node's new name and namespace.
    reply = save_map(dds, "/robot1/tracker/save_map", tmp_path / "map.bt")
    assert reply.success, reply.message
    check_distances(message, positions, occupied_voxels_from_bt(tmp_path / "map.bt"), SHIPPED_MARGIN)
    # /rosout carries the node's log lines, under its fully qualified name.
    w.wait_matched(rosout)
    bad = save_map(dds, "/robot1/tracker/save_map", tmp_path / "map.png")
    assert not bad.success
    logs = w.take_until(rosout, lambda s: any("save_map" in m.msg and m.level == w.Log.WARN for m in s))
    assert any(m.name == "/robot1/tracker" for m in logs if "save_map" in m.msg)
    # The ROS graph (what `ros2 node list` reads) knows the node by its new name.
    # (Updates come as the node creates its entities: wait for one with its readers and writers.)
    def complete(entries):
        return [n for i in entries for n in i.node_entities_info_seq
                if n.node_name == "tracker" and n.reader_gid_seq and len(n.writer_gid_seq) >= 3]

    entry = complete(w.take_until(graph, complete))[0]
    assert entry.node_namespace == "/robot1"
    assert "/robot1/tracker" in node.output()


def test_markers_show_each_cylinder_and_the_closest_points(nodes, dds):
    nodes(ros_args=["-p", "node.marker_rate:=1000.0"])
    client = Client(dds)
    markers = w.reader(dds, w.topic_name("/distance_markers"), w.MarkerArray)
    client.wait_for_node()
    w.wait_matched(markers)
    # Joints 4-6 missing: the wrist's cylinders have no pose, their markers are deleted.
    positions = dict(zip(SHIPPED_JOINTS[:3], [0.1, 0.05, 0.6]))
    message, array = client.ask_with(markers, lambda m: m.markers[0].header.stamp, list(positions),
                                     list(positions.values()))
    reference = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions)
    assert len([m for m in array.markers if m.ns in ("cylinders", "closest_points")]) == 2 * len(reference)
    # A line to each cylinder's nearest self partner; with the wrist unknown none of the nearest is known (a
    # partner of each has no pose): every one deleted.
    pairs = [m for m in array.markers if m.ns == "self_pairs"]
    assert sorted(m.id for m in pairs) == list(range(len(reference))) and len(array.markers) == 3 * len(reference)
    assert all(m.action == 2 for m in pairs)
    for i, (ref, distance) in enumerate(zip(reference, message.cylinders)):
        body = next(m for m in array.markers if m.ns == "cylinders" and m.id == i)
        line = next(m for m in array.markers if m.ns == "closest_points" and m.id == i)
        assert body.header.frame_id == WORLD_FRAME and body.type == 3  # CYLINDER, along its local z
        if ref["world_from_cylinder"] is None:
            assert body.action == 2 and line.action == 2  # DELETE
            continue
        pose = ref["world_from_cylinder"]
        assert body.action == 0
        assert np.allclose([body.pose.position.x, body.pose.position.y, body.pose.position.z], pose[:3, 3],
                           atol=1e-9)
        q = body.pose.orientation
        x, y, z, qw = q.x, q.y, q.z, q.w
        rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw)],
                             [2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw)],
                             [2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(rotation, pose[:3, :3], atol=1e-9)
        assert np.allclose([body.scale.x, body.scale.y, body.scale.z],
                           [2 * ref["radius"], 2 * ref["radius"], 2 * ref["half_height"]], atol=1e-12)
        assert all(0.0 <= c <= 1.0 for c in (body.color.r, body.color.g, body.color.b, body.color.a))
        if distance.status == w.CylinderDistance.OK:
            assert line.type == 5 and line.action == 0 and len(line.points) == 2
            assert np.allclose(point(line.points[0]), point(distance.cylinder_point), atol=0)
            assert np.allclose(point(line.points[1]), point(distance.obstacle_point), atol=0)
        else:
            assert line.action == 2


def test_domain_id_and_localhost_only(nodes, dds):
    nodes(env={"ROS_DOMAIN_ID": "7", "ROS_LOCALHOST_ONLY": "1"})
    other = Client(w.Dds(domain_id=7))
    other.wait_for_node()
    message = other.ask(SHIPPED_JOINTS, [0.0] * 6)
    assert len(message.cylinders) == 7
    # Domain 0 does not see a node on domain 7: this client's writer finds no reader while the one on
    # domain 7 is answered.
    default = Client(dds)
    for _ in range(20):
        assert other.ask(SHIPPED_JOINTS, [0.0] * 6)
        time.sleep(0.1)
    assert w.matched_count(default.joint_writer) == 0 and w.matched_count(default.distance_reader) == 0


def test_automatic_discovery_range_localhost(nodes, dds):
    nodes(env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    client = Client(dds)
    client.wait_for_node()
    assert len(client.ask(SHIPPED_JOINTS, [0.0] * 6).cylinders) == 7


@pytest.mark.parametrize("reliable", [True, False], ids=["reliable", "best_effort"])
def test_reliable_and_best_effort_publishers_are_answered(nodes, dds, reliable):
    nodes()
    client = Client(dds, reliable=reliable)
    client.wait_for_node()
    for k in range(5):
        message = client.ask(SHIPPED_JOINTS, [0.1 * k] * 6)
        assert len(message.cylinders) == 7


def test_bad_joint_states_are_dropped_and_counted_and_the_node_goes_on(nodes, dds, tmp_path):
    node = nodes()
    client = Client(dds)
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
    client.wait_for_node()
    w.wait_matched(diagnostics)
    reply = save_map(dds, "/odt/save_map", tmp_path / "map.bt")
    voxels = occupied_voxels_from_bt(tmp_path / "map.bt")
    positions = dict(zip(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]))
    check_distances(client.ask(SHIPPED_JOINTS, list(positions.values())), positions, voxels, SHIPPED_MARGIN)
    assert reply.success
    bad = [
        dict(names=SHIPPED_JOINTS, positions=[0.0] * 5),                     # lengths differ
        dict(names=SHIPPED_JOINTS, positions=[0.0] * 6, velocity=[0.0] * 2),  # velocity lengths differ
        dict(names=SHIPPED_JOINTS, positions=[0.3, 0.3, math.nan, 0.3, 0.3, 0.3]),
        dict(names=SHIPPED_JOINTS, positions=[0.3, math.inf, 0.3, 0.3, 0.3, 0.3]),
        dict(names=["gripper_left", "gripper_right"], positions=[0.01, 0.01]),  # no joint of this robot
        dict(names=["joint_1", "joint_1"], positions=[0.3, 0.4]),            # given twice
    ]
    bad_stamps = [client.send(**b) for b in bad]
    # A good message after them: it is answered, computed from the last good values (the bad ones changed
    # nothing), and nothing was published for the bad ones.
    positions["joint_1"] = -0.4
    last = client.ask(["joint_1"], [-0.4])
    check_distances(last, positions, voxels, SHIPPED_MARGIN)
    # Names of other robots beside the arm's own are ignored (whatever their values), the message used.
    positions["joint_2"] = -0.3
    mixed = client.ask(["gripper_left", "joint_2"], [math.nan, -0.3])
    check_distances(mixed, positions, voxels, SHIPPED_MARGIN)
    client.drain()
    answered = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in client.taken}
    assert not {(b.sec, b.nanosec) for b in bad_stamps} & answered
    # /diagnostics counts them (one report per second; wait for the one that has seen them all).
    def seen_all(status):
        values = diagnostics_values(status)
        return values.get("joint_states_received") == str(client.sent) \
            and values.get("joint_states_dropped") == str(len(bad))

    reports = w.take_until(diagnostics, lambda s: any(seen_all(d.status[0]) for d in s))
    status = next(d.status[0] for d in reports if seen_all(d.status[0]))
    values = diagnostics_values(status)
    # Published: one for each good message (the first, asked again if the node's writer had not yet
    # matched, the last and the mixed one); nothing for the bad ones.
    assert values["distances_published"] == str(client.sent - len(bad))
    assert values["joint_states_with_unknown_names"] == "1"
    assert status.level >= w.DiagnosticStatus.WARN and "dropped" in status.message
    text = node.output()
    # Each kind of problem is told (repeats of a kind within a few seconds are throttled to one line: the
    # velocity lengths come right after the position lengths).
    for reason in ["5 position values for 6 names", "not a finite number",
                   "none of its joints is a joint of the robot", "given twice",
                   "not movable joints of the robot ignored: gripper_left"]:
        assert reason in text, reason
    assert node.running()


@dataclass
@annotate.final
class TruncatedJointState(w.IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """Bytes that claim to be a JointState but end after the header: what a broken or mismatched publisher
    sends."""
    header: w.Header = field(default_factory=w.Header)


def test_an_undecodable_joint_state_is_dropped_and_counted(nodes, dds):
    node = nodes()
    client = Client(dds)
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
    client.wait_for_node()
    # A second participant: one participant holds one type per topic name.
    broken = w.writer(w.Dds(), w.topic_name("/joint_states"), TruncatedJointState)
    w.wait_matched(broken)
    broken.write(TruncatedJointState(header=w.Header(stamp=w.Time(sec=7, nanosec=7), frame_id="x")))
    message = client.ask(SHIPPED_JOINTS, [0.0] * 6)
    assert len(message.cylinders) == 7 and node.running()
    # Counted: received, the broken one and every good one the client sent; dropped, the broken one.
    def seen_all(status):
        values = diagnostics_values(status)
        return values["joint_states_received"] == str(client.sent + 1) \
            and values["joint_states_dropped"] == "1"

    assert w.take_until(diagnostics, lambda s: any(seen_all(d.status[0]) for d in s))
    assert "could not be read" in node.output()


def test_cylinders_without_joints_have_no_pose_never_a_guess(nodes, dds, tmp_path):
    nodes()
    client = Client(dds)
    client.wait_for_node()
    assert save_map(dds, "/odt/save_map", tmp_path / "map.bt").success
    voxels = occupied_voxels_from_bt(tmp_path / "map.bt")
    positions = dict(zip(SHIPPED_JOINTS[:2], [0.2, -0.1]))
    message = client.ask(list(positions), list(positions.values()))
    statuses = [c.status for c in message.cylinders]
    unplaced = [r for r in cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions)
                if r["world_from_cylinder"] is None]
    # The elbow onwards need joint_3 at least.
    assert len(unplaced) == 4 and statuses.count(w.CylinderDistance.NO_POSE) == len(unplaced)
    check_distances(message, positions, voxels, SHIPPED_MARGIN)
    positions.update(dict(zip(SHIPPED_JOINTS[2:], [0.6, 0.2, 0.8, 0.0])))
    message = client.ask(SHIPPED_JOINTS[2:], [positions[j] for j in SHIPPED_JOINTS[2:]])
    assert w.CylinderDistance.NO_POSE not in [c.status for c in message.cylinders]
    check_distances(message, positions, voxels, SHIPPED_MARGIN)


def test_no_map_until_the_map_has_data_and_clear_map(nodes, dds, tmp_path):
    nodes()
    client = Client(dds)
    client.wait_for_node()
    before = client.ask(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0])
    assert before.map_revision == 1
    assert any(c.status == w.CylinderDistance.OK for c in before.cylinders)
    clear = w.ServiceClient(dds, "/odt/clear_map", w.Empty_Request, w.Empty_Response)
    clear.call()
    after = client.ask(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0])
    assert after.map_revision == 2
    assert all(c.status == w.CylinderDistance.NO_MAP and math.isnan(c.distance) for c in after.cylinders)
    assert after.min_distance == math.inf and after.closest_cylinder == "" and after.voxels_in_region == 0
    # The cleared map saves as an empty tree.
    assert save_map(dds, "/odt/save_map", tmp_path / "empty.bt").success
    assert len(occupied_voxels_from_bt(tmp_path / "empty.bt")[0]) == 0


def test_a_node_without_map_sources_reports_no_map_and_an_error(nodes, dds, tmp_path):
    params = tmp_path / "robot_only.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    robot:\n      urdf: {SHIPPED_URDF}\n"
                      f"      description: {SHIPPED_DESCRIPTION}\n")
    nodes(params_file=params)
    client = Client(dds)
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray)
    client.wait_for_node()
    message = client.ask(SHIPPED_JOINTS[:1], [0.0])
    assert [c.status for c in message.cylinders][:2] == [w.CylinderDistance.NO_MAP] * 2
    assert all(c.status == w.CylinderDistance.NO_POSE for c in message.cylinders[2:])
    reports = w.take_until(diagnostics, lambda s: any(d.status[0].level == w.DiagnosticStatus.ERROR for d in s))
    assert any("no map" in d.status[0].message for d in reports)


def test_save_map_writes_bt_and_ot_that_octomap_reads_and_refuses_bad_paths(nodes, dds, tmp_path):
    nodes()
    client = w.ServiceClient(dds, "/odt/save_map", w.SaveMap_Request, w.SaveMap_Response)
    binary = client.call(str(tmp_path / "map.bt"))
    full = client.call(str(tmp_path / "map.ot"))
    assert binary.success and full.success and str(tmp_path / "map.ot") in full.message
    centers_bt, edges_bt = occupied_voxels_from_bt(tmp_path / "map.bt")
    centers_ot, edges_ot = occupied_voxels_from_bt(tmp_path / "map.ot")
    order_bt, order_ot = np.lexsort(centers_bt.T), np.lexsort(centers_ot.T)
    assert np.array_equal(centers_bt[order_bt], centers_ot[order_ot])
    assert np.array_equal(edges_bt[order_bt], edges_ot[order_ot])
    assert read_octree(tmp_path / "map.ot").getResolution() == pytest.approx(0.05)
    for path, words in [(tmp_path / "map.png", ".bt"), (tmp_path / "missing" / "map.bt", "missing"),
                        ("", "path")]:
        reply = client.call(str(path))
        assert not reply.success and words in reply.message, reply.message


def test_newest_joint_state_wins_when_they_come_faster_than_processed(nodes, dds):
    # The paper's method with a wide margin takes milliseconds per joint state: a burst outruns it.
    nodes(ros_args=["-p", "distance.method:=bounding_box", "-p", "distance.max_distance:=3.0"])
    client = Client(dds)
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
    client.wait_for_node()
    w.wait_matched(diagnostics)
    # One question answered first: then the node's writer has matched this client's reader and no
    # answer to the burst can be lost to discovery.
    client.ask(SHIPPED_JOINTS, [0.0] * 6)
    warm_up = client.sent

    def counters(predicate):
        reports = w.take_until(diagnostics, lambda s: any(predicate(diagnostics_values(d.status[0])) for d in s))
        return next(v for v in map(lambda d: diagnostics_values(d.status[0]), reports) if predicate(v))

    before = counters(lambda v: int(v["joint_states_received"]) == warm_up
                      and int(v["distances_published"]) + int(v["joint_states_skipped"]) == warm_up)
    sent = [client.send(SHIPPED_JOINTS, [0.001 * k] * 6) for k in range(60)]
    client.answer(sent[-1])
    client.drain()
    keys = [(s.sec, s.nanosec) for s in sent]
    # (Stamps only grow: what is older than the burst answers the question before it.)
    got = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in client.taken
           if (m.header.stamp.sec, m.header.stamp.nanosec) >= keys[0]]
    # Answers are for sent messages, in the order sent, the last among them; not one per message.
    assert set(got) <= set(keys) and got == sorted(got) and len(set(got)) == len(got)
    assert got[-1] == keys[-1] and len(got) < len(sent)

    after = counters(lambda v: int(v["joint_states_received"]) + int(v["joint_states_lost"]) == client.sent)
    delta = {key: int(after[key]) - int(before[key])
             for key in ["joint_states_received", "distances_published", "joint_states_skipped"]}
    # Every message of the burst is answered, or counted: skipped (superseded by a newer one before its
    # turn) or lost (a gap in the publisher's sequence numbers).
    assert delta["distances_published"] == len(got)
    assert delta["distances_published"] + delta["joint_states_skipped"] == delta["joint_states_received"]
    assert after["joint_states_dropped"] == "0"


def rustdds_threads(pid):
    """The threads of process `pid` that RustDDS named (its discovery and event loop, per participant)."""
    names = []
    for comm in pathlib.Path(f"/proc/{pid}/task").glob("*/comm"):
        try:
            names.append(comm.read_text().strip())
        except OSError:  # the thread ended meanwhile
            pass
    return [n for n in names if n.startswith("RustDDS")]


def test_a_node_whose_dds_threads_end_rebuilds_them_and_answers_again(nodes, dds, tmp_path):
    """RustDDS's threads end when their wait is interrupted, as after SIGSTOP and SIGCONT (a debugger, a frozen
    container): the node then rebuilds its participant and endpoints in-process and answers again, with the
    map, the joint history and the counters kept; /diagnostics and the log say so and count it."""
    node = nodes()
    client = Client(dds)
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
    client.wait_for_node()
    first = client.ask(SHIPPED_JOINTS, [0.0] * 6)
    assert len(rustdds_threads(node.proc.pid)) == 2
    rebuilt = "DDS: participant and endpoints rebuilt"
    stops = 0
    while rebuilt not in node.output():
        # A stop interrupts the threads' wait only when it finds them waiting: stop again until one does.
        assert stops < 60, node.output()
        stops += 1
        node.proc.send_signal(signal.SIGSTOP)
        time.sleep(0.05)
        node.proc.send_signal(signal.SIGCONT)
        try:
            wait_until(lambda: rebuilt in node.output(), timeout=1.0)
        except TimeoutError:
            pass
    resumed = time.monotonic()
    assert node.running(), node.output()
    assert "RustDDS's threads have ended" in node.output()
    # RustDDS's own account of it reaches the node's log (through the `log` backend), prefixed with its module.
    assert any(line.startswith("[ERROR] [/odt]: rustdds::") and "Interrupted" in line
               for line in node.output().splitlines()), node.output()
    # A new participant: a client's writer and reader match it anew, as they would a restarted node.
    again = Client(dds)
    again.wait_for_node()
    # Not yet seen positions: the answer is computed after the rebuild, on the kept map.
    answer = again.ask(SHIPPED_JOINTS, [0.3] * 6)
    print(f"answered {time.monotonic() - resumed:.3f} s after the rebuild was logged ({stops} stops)")
    assert answer.map_revision == first.map_revision
    assert all(c.status != w.CylinderDistance.NO_POSE for c in answer.cylinders)
    # The participant's threads were replaced, not added to.
    assert len(rustdds_threads(node.proc.pid)) == 2
    w.wait_matched(diagnostics)
    reports = w.take_until(diagnostics, lambda s: any(int(diagnostics_values(d.status[0])["dds_rebuilds"]) >= 1
                                                      for d in s))
    status = next(d.status[0] for d in reports if int(diagnostics_values(d.status[0])["dds_rebuilds"]) >= 1)
    values = diagnostics_values(status)
    # The counters go on from before the rebuild: the first question (and perhaps its repeats) and this one.
    assert int(values["joint_states_received"]) >= 2
    assert int(values["distances_published"]) >= 2
    # The first report after a rebuild warns of it.
    warned = [d.status[0] for d in reports if "DDS rebuilt" in d.status[0].message]
    assert warned and warned[0].level == w.DiagnosticStatus.WARN, [d.status[0].message for d in reports]
    # The map is still the node's: saved through the rebuilt ~/save_map, as it was loaded.
    reply = save_map(dds, "/odt/save_map", tmp_path / "after.bt")
    assert reply.success, reply.message
    assert len(occupied_voxels_from_bt(tmp_path / "after.bt")[0]) > 1000


VANISHING_PEER = """
import os, sys, time
sys.path.insert(0, sys.argv[1])
import ros_wire as w
from node_harness import Client
dds = w.Dds()
client = Client(dds)  # a reliable reader of the distances, matched, that will never acknowledge again
client.wait_for_node()
client.ask({joints!r}, [0.1] * 6)
save = w.ServiceClient(dds, "/odt/save_map", w.SaveMap_Request, w.SaveMap_Response)
try:
    save.call(sys.argv[2], timeout=0.001)  # the request goes out; the peer is gone before the reply
except TimeoutError:
    pass
os._exit(0)  # no goodbye: its endpoints vanish as a killed process's do
"""


def test_a_peer_that_vanishes_mid_call_leaves_the_node_answering(nodes, dds, tmp_path):
    node = nodes()
    script = VANISHING_PEER.format(joints=list(SHIPPED_JOINTS))
    peer = subprocess.run([sys.executable, "-c", script, str(pathlib.Path(__file__).parent), str(tmp_path / "gone.bt")],
                          capture_output=True, text=True, timeout=60)
    assert peer.returncode == 0, peer.stderr
    # The node finished the save of the vanished caller (its file whole) and goes on answering others.
    wait_until(lambda: "~/save_map: map written" in node.output())
    assert len(occupied_voxels_from_bt(tmp_path / "gone.bt")[0]) > 1000
    client = Client(dds)
    client.wait_for_node()
    for k in range(20):
        client.ask(SHIPPED_JOINTS, [0.01 * k] * 6)
    reply = save_map(dds, "/odt/save_map", tmp_path / "after.bt")
    assert reply.success, reply.message
    assert node.running() and "could not publish" not in node.output(), node.output()


def test_joint_states_stamped_back_are_dropped_until_their_clock_is_accepted(nodes, dds):
    """A restarted publisher or a replayed clock: joint states older than the newest are dropped and counted;
    after node.joint_state_timeout of nothing but older ones the node accepts their clock and says so."""
    node = nodes(ros_args=["-p", "node.joint_state_timeout:=1.0"])
    client = Client(dds)
    client.wait_for_node()
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
    newest = client.ask(SHIPPED_JOINTS, [0.0] * 6)
    older = []
    # A clock 500 s behind, ticking forward: dropped at first, then taken.
    for k in range(60):
        older.append(client.send(SHIPPED_JOINTS, [0.01] * 6,
                                 stamp=w.Time(sec=newest.header.stamp.sec - 500, nanosec=k * 1_000)))
        time.sleep(0.05)
    client.answer(older[-1])
    client.drain()
    answered = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in client.taken}
    keys = [(s.sec, s.nanosec) for s in older]
    taken = [key in answered for key in keys]
    # Dropped, then (once only older ones came for the timeout) every one answered: one switch, never back.
    first = taken.index(True)
    assert first > 0 and all(taken[first:]), taken
    assert "only older joint states came: their clock is accepted from now on" in node.output()
    assert "before the newest joint state of its joints" in node.output()
    w.wait_matched(diagnostics)
    reports = w.take_until(diagnostics, lambda s: any(
        int(diagnostics_values(d.status[0])["joint_states_older"]) >= first for d in s))
    values = diagnostics_values(reports[-1].status[0])
    assert int(values["joint_states_older"]) == first
    assert int(values["joint_states_dropped"]) == first


# The node in a mount namespace of its own (`unshare -m`), with a full 1 MiB tmpfs and a read-only one, each
# holding an old map, and a directory named like a map file. The test sees its files at /proc/PID/root.
FAULTY_DISKS = """
set -e
cd "$1"; shift
mkdir -p full ro dir.bt
mount -t tmpfs -o size=1m tmpfs full
cp old.bt full/map.bt
dd if=/dev/zero of=full/filler bs=4k 2>/dev/null || true   # until the disk is full
mount -t tmpfs -o size=1m tmpfs ro
cp old.bt ro/map.bt
mount -o remount,ro ro
exec "$@"
"""


def test_save_map_to_a_full_disk_a_read_only_one_or_a_directory_fails_and_keeps_the_old_file(odt_bin, dds, tmp_path):
    (tmp_path / "old.bt").write_bytes(b"an old map, to be kept\n" * 100)
    old = (tmp_path / "old.bt").read_bytes()
    node = LoggedProcess(["unshare", "-m", "sh", "-c", FAULTY_DISKS, "faulty-disks", tmp_path,
                          odt_bin, "run", "--params-file", SHIPPED_PARAMS,
                          "--ros-args", "-p", "node.service_mapping:=cyclonedds"], tmp_path / "node.log")
    try:
        Client(dds).wait_for_node()
        seen = pathlib.Path(f"/proc/{node.proc.pid}/root") / str(tmp_path).lstrip("/")
        for target, cause in [("full/map.bt", "No space left on device"), ("ro/map.bt", "Read-only file system"),
                              ("dir.bt", "directory")]:
            reply = save_map(dds, "/odt/save_map", tmp_path / target)
            assert not reply.success, target
            assert str(tmp_path / target) in reply.message and cause in reply.message, reply.message
            if target.endswith("map.bt"):
                assert (seen / target).read_bytes() == old, target
            else:
                assert (seen / target).is_dir()
            # Nothing half-written is left beside it.
            assert not [p.name for p in (seen / target).parent.iterdir() if p.name.endswith(".partial")], target
        # A good path still saves.
        reply = save_map(dds, "/odt/save_map", tmp_path / "good.bt")
        assert reply.success, reply.message
        assert len(occupied_voxels_from_bt(seen / "good.bt")[0]) > 1000
    finally:
        assert node.stop() == 0, node.output()


MAX_JOINT_NAMES = 10_000  # docs/node.md: "A joint state may name at most 10,000 joints"


def test_a_joint_state_of_the_most_names_allowed_is_answered_and_one_more_is_dropped(nodes, dds):
    node = nodes()
    client = Client(dds)
    client.wait_for_node()
    client.ask(SHIPPED_JOINTS, [0.0] * 6)
    others = [f"other_robot_joint_{k}" for k in range(MAX_JOINT_NAMES - len(SHIPPED_JOINTS))]
    names = [*SHIPPED_JOINTS, *others]
    answer = client.ask(names, [0.01] * len(names))
    assert all(c.status != w.CylinderDistance.NO_POSE for c in answer.cylinders)
    too_many = client.send([*names, "one_more"], [0.02] * (len(names) + 1))
    last = client.send(SHIPPED_JOINTS, [0.03] * 6)
    client.answer(last)
    assert too_many not in [m.header.stamp for m in client.taken]
    wait_until(lambda: f"{MAX_JOINT_NAMES + 1} names, more than the {MAX_JOINT_NAMES}" in node.output())


SUBSCRIBERS = """
import sys, time
sys.path.insert(0, sys.argv[1])
import ros_wire as w
# Each on a participant of its own, all at once.
readers = [w.reader(w.Dds(), w.topic_name("/distances"), w.DistanceArray, depth=10) for _ in range(int(sys.argv[2]))]
for r in readers:
    w.wait_matched(r, timeout=30, settle=0)
print("matched", flush=True)
time.sleep(600)
"""

ASKING_CLIENT = """
import sys
sys.path.insert(0, sys.argv[1])
import ros_wire as w
from node_harness import Client
client = Client(w.Dds())
client.wait_for_node()
for k in range(5):
    client.ask({joints!r}, [0.01 * k] * 6)
print("answered", flush=True)
"""


def test_twenty_subscribers_at_once_one_frozen_and_clients_that_come_and_go(nodes, dds):
    """20 subscribers of `distances` join at once; one more is frozen (SIGSTOP: it never reads nor acknowledges
    again); clients come, ask, and go (their participants deleted) and new ones come: every question is
    answered, and nothing is held up."""
    node = nodes()
    here = str(pathlib.Path(__file__).parent)

    def subscribers(n):
        proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBERS, here, str(n)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "matched"
        return proc

    many, frozen = subscribers(20), subscribers(1)
    try:
        frozen.send_signal(signal.SIGSTOP)
        client = Client(dds)
        client.wait_for_node()
        for k in range(300):
            client.ask(SHIPPED_JOINTS, [0.001 * k] * 6)
        for _ in range(3):  # a client's participant deleted, a new one in its place
            asked = subprocess.run([sys.executable, "-c", ASKING_CLIENT.format(joints=list(SHIPPED_JOINTS)), here],
                                   capture_output=True, text=True, timeout=120)
            assert asked.returncode == 0 and "answered" in asked.stdout, asked.stderr
        client.ask(SHIPPED_JOINTS, [0.0] * 6)
        diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=10)
        w.wait_matched(diagnostics)
        values = diagnostics_values(w.take_until(diagnostics, lambda s: len(s) > 0)[-1].status[0])
        # The frozen one's window never made a publication fail (which would fail it for every subscriber).
        assert values["distances_not_sent"] == "0", values
        assert node.running()
    finally:
        frozen.kill()
        many.kill()
        frozen.wait()
        many.wait()


def test_diagnostics_warn_without_joint_states_and_are_ok_while_they_flow(nodes, dds):
    nodes(ros_args=["-p", "node.joint_state_timeout:=1.0"])
    client = Client(dds)
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
    client.wait_for_node()
    w.wait_matched(diagnostics)
    first = w.take_until(diagnostics, lambda s: any(d.status[0].level == w.DiagnosticStatus.WARN for d in s))
    status = next(d.status[0] for d in first if d.status[0].level == w.DiagnosticStatus.WARN)
    assert "no joint state received yet" in status.message
    assert diagnostics_values(status)["joint_state_age_s"] == "never"
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            client.send(SHIPPED_JOINTS, [0.0] * 6)
            time.sleep(0.02)

    publisher = threading.Thread(target=publish)
    publisher.start()
    try:
        flowing = w.take_until(diagnostics, lambda s: any(d.status[0].level == w.DiagnosticStatus.OK for d in s))
        ok = next(d.status[0] for d in flowing if d.status[0].level == w.DiagnosticStatus.OK)
        assert ok.message == "tracking" and float(diagnostics_values(ok)["joint_state_age_s"]) < 1.0
        assert ok.hardware_id == "generic 6-axis 210 kg class"
    finally:
        stop.set()
        publisher.join()
    client.drain()
    last_sent = client.next_stamp()  # (a stamp later than every one sent)
    late = w.take_until(diagnostics, lambda s: any("no joint state for" in d.status[0].message for d in s))
    status = next(d.status[0] for d in late if "no joint state for" in d.status[0].message)
    assert status.level == w.DiagnosticStatus.WARN and float(diagnostics_values(status)["joint_state_age_s"]) > 1.0
    # The distances stopped with the joint states: none was invented meanwhile (each answers one sent).
    silent = client.drain()
    assert all((m.header.stamp.sec, m.header.stamp.nanosec) < (last_sent.sec, last_sent.nanosec) for m in silent)
    published = int(diagnostics_values(status)["distances_published"])
    assert int(diagnostics_values(status)["distances_in_last_period"]) == 0
    # They resume: answered, and the status is OK again.
    client.ask(SHIPPED_JOINTS, [0.1] * 6)
    again = w.take_until(diagnostics, lambda s: any(d.status[0].level == w.DiagnosticStatus.OK for d in s))
    ok = next(d.status[0] for d in again if d.status[0].level == w.DiagnosticStatus.OK)
    assert int(diagnostics_values(ok)["distances_published"]) > published


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_clean_shutdown_on_signals(nodes, dds, sig):
    node = nodes()
    client = Client(dds)
    client.wait_for_node()
    client.ask(SHIPPED_JOINTS, [0.0] * 6)
    assert node.stop(sig) == 0
    assert "shutting down" in node.output()


@pytest.mark.parametrize("ros_args, env, words", [
    (["-p", "node.bogus:=1"], {}, "unknown parameter 'node.bogus'"),
    (["-p", "node.service_mapping:=zenoh"], {}, "node.service_mapping"),
    (["-p", "distance.max_distance:=-1.0"], {}, "distance.max_distance"),
    (["--params-file", "/nonexistent/odt.yaml"], {}, "/nonexistent/odt.yaml"),
    (["--frobnicate"], {}, "'--frobnicate' is not a ROS argument"),
    (["-r", "__node:=9lives"], {}, "9lives"),
    ([], {"ROS_DOMAIN_ID": "domain-seven"}, "ROS_DOMAIN_ID"),
    ([], {"ROS_LOCALHOST_ONLY": "yes"}, "ROS_LOCALHOST_ONLY"),
    ([], {"ROS_AUTOMATIC_DISCOVERY_RANGE": "GALAXY"}, "ROS_AUTOMATIC_DISCOVERY_RANGE"),
    (["-p", "map.file:=/nonexistent/cell.bt"], {}, "/nonexistent/cell.bt"),
    (["-p", "map.file:={corrupt}"], {}, "{corrupt}"),  # a .bt cut short (its header says more than it holds)
])
def test_bad_start_up_input_is_a_clear_error(odt_bin, tmp_path, ros_args, env, words):
    corrupt = tmp_path / "corrupt.bt"
    corrupt.write_bytes(b"# Octomap OcTree binary file\nid OcTree\nsize 5000\nres 0.05\ndata\n" + b"\x03\xff" * 7)
    ros_args = [a.format(corrupt=corrupt) for a in ros_args]
    words = words.format(corrupt=corrupt)
    node = OdtNode(odt_bin, tmp_path / "node.log", ros_args=ros_args, env=env)
    wait_until(lambda: not node.running())
    assert node.proc.returncode == 1
    assert words in node.output(), node.output()
