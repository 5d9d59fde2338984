"""ODT's `distances` judged as ROSMonitoring judges a topic (docs/integrations.md): the real `odt run` node with its
default service mapping, a real rclpy node (Fast DDS, odt_msgs built by rosidl) that publishes joint states and
receives the DistanceArrays, each turned into the JSON event a monitor logs, the docs' own property module, and
reelay's dense-time monitor as the TL oracle drives it. The predicate `clear` is also computed per event from the
tests' certified reference, and the oracle's verdicts are held to the property's definition over those reference
predicates. Runs inside tests/netns-run (loopback only)."""
import json
import time
from fractions import Fraction

import pytest
from builtin_interfaces.msg import Time
from odt_msgs.msg import DistanceArray
from odt_msgs.srv import SaveMap
from sensor_msgs.msg import JointState

import monitor_events as me
from distance_checks import ACCURACY, check_distances
from distance_reference import cylinder_world_poses, nearest_voxel, occupied_voxels_from_bt
from node_harness import SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_URDF, TIMEOUT, OdtNode
from rclpy_harness import Ros

# The docs' example, which the expected verdicts below are derived for.
PROPERTY = "once[0:0.5]{clear: true}"
WINDOW = Fraction(1, 2)  # s, the property's bound
THRESHOLD = 0.2  # m, the docs' example's
TOPIC = "distances"  # the monitor's `name:` in the docs' YAML
# Joint states 8 times a second of simulated time: 1/8 s and every stamp on its grid are exact binary
# fractions, so the oracle's times (stamp seconds minus the first's) are exact and a window's end falls exactly
# on an event: the dense-time verdicts do not depend on rounding.
PERIOD = Fraction(1, 8)
START_SEC = 1000
# The shipped arm along the line from home to a pose that reaches into the cell's structure: s = 0 is 0.47 m
# from it, 0.25 is 0.24 m (clear), 0.3 is 0.19 m, 0.4 is 0.08 m (within 0.2 m).
NEAR = [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]
FAR = 0.0
TRAJECTORY = [0.0, 0.05, 0.1, 0.15, 0.2, 0.25,
              0.3, 0.35, 0.3,  # a visit within 0.2 m of 3 joint states (0.375 s): shorter than the window
              0.25, 0.2, 0.25,
              0.3, 0.35, 0.4, 0.4, 0.4, 0.4, 0.4, 0.35, 0.3,  # within 0.2 m for 9 joint states (1.125 s)
              0.25, 0.2, 0.15, 0.1, 0.05, 0.0, 0.0]


def grid_stamp(k):
    ticks = int(k * PERIOD * 10**9)
    return Time(sec=START_SEC + ticks // 10**9, nanosec=ticks % 10**9)


def stamp_key(stamp):
    return stamp.sec, stamp.nanosec


def configuration(s):
    return dict(zip(SHIPPED_JOINTS, [s * q for q in NEAR]))


@pytest.fixture
def odt_node(odt_bin, tmp_path):
    """`odt run` on the shipped params, nothing overridden: the default service mapping (Fast DDS's, rclpy's)."""
    node = OdtNode(odt_bin, tmp_path / "odt.log", service_mapping=None)
    yield node
    if node.running():
        rc = node.stop()
        assert rc == 0, node.output()


@pytest.fixture
def ros(odt_node, tmp_path, monkeypatch):
    """An rclpy node in a context of its own, with its log files under tmp_path; spun by the test alone, so
    callbacks run only while it waits. A failure shows the node's output."""
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros-log"))
    ros = Ros("runtime_monitor_test")
    ros.processes.append(odt_node)
    yield ros
    ros.close()


def reference_clear(positions, voxels, margin):
    """Whether the docs' predicate `clear` must hold for the joint positions, by the certified reference:
    every cylinder placed and the minimum distance above THRESHOLD. ODT may be up to ACCURACY below the true
    distance, so only a reference minimum at least that far above the threshold is clear; one near the threshold
    is a failure of the trajectory's design, not a case to skip."""
    assert margin > THRESHOLD  # a cylinder beyond the margin is then clear
    reference = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions)
    if any(r["world_from_cylinder"] is None for r in reference):
        return False
    nearest = [nearest_voxel(r["world_from_cylinder"], r["radius"], r["half_height"], *voxels, margin)
               for r in reference]
    within = [n for n in nearest if n is not None]
    if not within:
        return True
    lower, upper = min(n.lower for n in within), min(n.upper for n in within)
    if lower - ACCURACY > THRESHOLD:
        return True
    assert upper <= THRESHOLD, ("the trajectory comes too near the threshold", lower, upper)
    return False


def once_holds(t, times, clear):
    """once[0:WINDOW] clear at time t, by its definition over the signal the events make in dense time: event
    i's value holds from its time up to the next event's (the last one's on), nothing before the first; the
    property holds when clear holds at some instant of [t - WINDOW, t]."""
    for i, value in enumerate(clear):
        end = times[i + 1] if i + 1 < len(times) else None
        if value and times[i] <= t and (end is None or end > t - WINDOW):
            return True
    return False


def expected_verdicts(times, clear):
    """The oracle's verdict on each event from the property's definition: the first event closes no interval
    (the oracle's initial true); event i (i >= 1) gets the property's value on [times[i-1], times[i]), which is
    the value reelay reports once event i closes that interval. The trajectory keeps that value constant over
    each interval (it can change only at an event's time, or a window after one): checked, so the value at the
    interval's start is the verdict."""
    verdicts = [True]
    for i in range(1, len(times)):
        a, b = times[i - 1], times[i]
        value = once_holds(a, times, clear)
        changes = [c for t in times for c in (t, t + WINDOW) if a < c < b]
        assert all(once_holds(c, times, clear) == value for c in changes), (a, b)
        verdicts.append(value)
    return verdicts


def expected_changes(times, clear):
    """Where the property's value changes, by its definition, up to the last event's time (reelay reports the
    interval before it last): (time, new value), the first at time 0. It can change only at an event's time
    or a window after one."""
    candidates = sorted({c for t in times for c in (t, t + WINDOW) if c < times[-1]})
    changes = []
    for c in candidates:
        value = once_holds(c, times, clear)
        if not changes or changes[-1][1] != value:
            changes.append((c, value))
    return changes


def episodes(clear):
    """The runs of events where clear does not hold: (first index, index of the next clear event)."""
    runs, start = [], None
    for i, value in enumerate(clear + [True]):
        if not value and start is None:
            start = i
        elif value and start is not None:
            runs.append((start, i))
            start = None
    return runs


def test_rosmonitoring_tl_oracle_judges_the_distances_as_the_property_says(odt_node, ros, tmp_path):
    clearance = me.property_module_from_docs()
    assert (clearance.PROPERTY, clearance.THRESHOLD, clearance.TOPIC) == (PROPERTY, THRESHOLD, TOPIC)
    received = ros.collect(DistanceArray, "/distances", 100)
    joint_states = ros.node.create_publisher(JointState, "/joint_states", 10)
    sent = {}  # stamp -> joint positions

    def send(k, s):
        stamp = grid_stamp(k)
        sent[stamp_key(stamp)] = configuration(s)
        message = JointState(name=list(SHIPPED_JOINTS), position=list(configuration(s).values()))
        message.header.stamp, message.header.frame_id = stamp, "base_link"
        joint_states.publish(message)
        return stamp_key(stamp)

    def answered(key):
        return lambda: any(stamp_key(m.header.stamp) == key for m in received)

    # Until the node's distance writer has matched this reader, its answers are lost: the far pose is sent
    # again (next stamp on the grid) until one is answered. Once one is, every later one is delivered.
    k, deadline = 0, time.monotonic() + TIMEOUT
    while not received:
        last = send(k, FAR)
        k += 1
        if ros.poll(lambda: received, 1.0) is None and time.monotonic() >= deadline:
            ros.fail("no distances from the node")
    ros.spin_until(answered(last), f"the answer to {last}")
    saved = ros.call(SaveMap, "/odt/save_map", SaveMap.Request(path=str(tmp_path / "map.bt")))
    assert saved.success, saved.message
    # The trajectory, each joint state sent when the previous one is answered (none is skipped by the node).
    trajectory = []
    for s in TRAJECTORY:
        trajectory.append(send(k, s))
        k += 1
        ros.spin_until(answered(trajectory[-1]), f"the answer to {trajectory[-1]}")
    keys = [stamp_key(m.header.stamp) for m in received]
    assert keys == sorted(set(keys)) and set(keys) <= set(sent) and keys[-len(trajectory):] == trajectory

    # The monitor: one event per message that reached it (the warm-up's too), logged as JSON Lines; the oracle
    # judges each line in turn.
    log = tmp_path / "odt_separation.jsonl"
    log.write_text("".join(me.log_line(me.topic_event(m, TOPIC)) + "\n" for m in received))
    oracle = me.DenseOracle(clearance)
    lines = log.read_text().splitlines()
    verdicts_text = [oracle.judge(line) for line in lines]
    judged = list(zip([json.loads(line) for line in lines], oracle.predicates, verdicts_text))

    # Every event's time is its joint state's stamp, exactly on the grid relative to the first.
    times = [Fraction(sec) + Fraction(nanosec, 10**9) - Fraction(keys[0][0]) - Fraction(keys[0][1], 10**9)
             for sec, nanosec in keys]
    for (event, predicates, _), t, message in zip(judged, times, received):
        assert event["topic"] == TOPIC and event["min_distance"] == message.min_distance
        assert Fraction(predicates["time"]) == t and t % PERIOD == 0

    # `clear` per event from the reference, and ODT's numbers checked against it once per configuration.
    voxels = occupied_voxels_from_bt(tmp_path / "map.bt")
    margin = received[0].max_distance
    by_configuration = {}
    for message, key in zip(received, keys):
        positions = tuple(sent[key].values())
        if positions not in by_configuration:
            check_distances(message, sent[key], voxels, margin)
            by_configuration[positions] = (reference_clear(sent[key], voxels, margin), message.min_distance)
        assert message.min_distance == by_configuration[positions][1]  # same pose, same answer
    clear = [by_configuration[tuple(sent[key].values())][0] for key in keys]
    odt_clear = [predicates["clear"] for _, predicates, _ in judged]
    assert odt_clear == clear, "ODT's clear flag disagrees with the reference"

    verdicts = [verdict == "currently_true" for _, _, verdict in judged]
    assert {verdict for _, _, verdict in judged} <= {"currently_true", "currently_false"}
    # The trajectory's two visits within THRESHOLD, as the reference sees them: one shorter than the window,
    # one longer.
    (short_in, short_out), (long_in, long_out) = episodes(clear)
    assert times[short_out] - times[short_in] < WINDOW < times[long_out] - times[long_in]
    # True before, and through the short visit.
    first_false = verdicts.index(False)
    assert all(verdicts[:first_false]) and first_false > long_in
    # False at the first event within one period of 0.5 s after the robot came close.
    assert abs(times[first_false] - (times[long_in] + WINDOW)) <= PERIOD, (times[first_false], times[long_in])
    # True again at the first event after it is clear that closes an interval where clear held: within one
    # period of its clearing, and from then on.
    true_again = verdicts.index(True, first_false)
    assert not any(verdicts[first_false:true_again]) and all(verdicts[true_again:])
    assert times[long_out] <= times[true_again] <= times[long_out] + PERIOD
    # The whole sequence as the property's definition gives it over the reference's predicates; and reelay's
    # dense-time signal itself: false exactly a window after the robot came close, true exactly when clear.
    assert verdicts == expected_verdicts(times, clear), (verdicts, clear)
    assert [(Fraction(t), value) for t, value in oracle.segments] == expected_changes(times, clear)
    assert (times[long_in] + WINDOW, False) in expected_changes(times, clear)
    assert (times[long_out], True) in expected_changes(times, clear)
    assert odt_node.running(), odt_node.output()
