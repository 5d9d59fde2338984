"""`odt demo`, the newcomer's first command: the shipped arm and cell built into the binary, the shipped
trajectory played as joint states over DDS to the real node, its distances shown. A Cyclone DDS client
listens to the demo's topics as anyone could: the joint states follow the shipped trajectory, every
distance it shows is one the node published, and the published distances equal the tests' certified
reference over the map the node saved through ~/save_map. Runs inside tests/netns-run (loopback only)."""
import math
import os
import pty
import re
import select
import subprocess
import time

import numpy as np
import pytest

import ros_wire as w
from distance_checks import SHIPPED_MARGIN, DistanceCheck, check_distances
from distance_reference import occupied_voxels_from_bt
from node_harness import (REPO, SHIPPED_JOINTS, SHIPPED_PARAMS, TIMEOUT, LoggedProcess, save_map,
                          shipped_thresholds, wait_until)

SHIPPED_TRAJECTORY = REPO / "config" / "trajectories" / "demo.csv"
LINE = re.compile(r"^stamp=(\d+)\.(\d{9}) t=(\S+) revision=(\d+) closest=(\S+) min_distance=(\S+) verdict=(\S+) "
                  r"\|(.*)$")
STATE_NAMES = {w.SafetyState.OK: "OK", w.SafetyState.WARNING: "WARNING", w.SafetyState.PROTECTIVE_STOP: "PROTECTIVE_STOP",
               w.SafetyState.UNKNOWN: "UNKNOWN"}


def shipped_trajectory():
    rows = [line for line in SHIPPED_TRAJECTORY.read_text().splitlines() if line and not line.startswith("#")]
    header = rows[0].split(",")
    data = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(header)}


def parse_lines(text):
    lines = {}
    for line in text.splitlines():
        match = LINE.match(line)
        if match:
            sec, nsec, t, revision, closest, minimum, verdict, rest = match.groups()
            cylinders = {}
            for token in rest.split():
                name, value = token.split("=", 1)
                distance, level = value.rsplit(":", 1)
                cylinders[name] = (float(distance), level)
            lines[(int(sec), int(nsec))] = dict(t=float(t), closest=closest, min_distance=float(minimum),
                                                cylinders=cylinders, revision=int(revision), verdict=verdict)
    return lines


# The demo's tests on DDS domains of their own: no other test's participants see them.
DEMO_DOMAIN = 60
TABLE_DOMAIN = 61


def test_the_demo_plays_the_shipped_trajectory_and_shows_the_nodes_reference_distances(odt_bin, tmp_path):
    dds = w.Dds(domain_id=DEMO_DOMAIN)
    joints = w.reader(dds, w.topic_name("/joint_states"), w.JointState, depth=10_000)
    distances = w.reader(dds, w.topic_name("/distances"), w.DistanceArray, depth=10_000)
    safety = w.reader(dds, w.topic_name("/safety"), w.SafetyState, depth=10_000)
    # From a directory without the repository's files: the demo carries its own.
    demo = LoggedProcess([odt_bin, "demo", "--headless", "--duration", "9", "-p", "node.service_mapping:=cyclonedds"],
                         tmp_path / "demo.log", env={"ROS_DOMAIN_ID": str(DEMO_DOMAIN)}, cwd=tmp_path)
    received_joints, received, verdicts = [], [], []

    def collect():
        received_joints.extend(s for s in joints.take(N=10_000) if not isinstance(s, w.InvalidSample))
        received.extend(s for s in distances.take(N=10_000) if not isinstance(s, w.InvalidSample))
        verdicts.extend(s for s in safety.take(N=10_000) if not isinstance(s, w.InvalidSample))
        return received

    wait_until(collect, TIMEOUT)
    saved = tmp_path / "demo_map.bt"
    assert save_map(dds, "/odt/save_map", saved).success
    demo.proc.wait(TIMEOUT + 9)
    collect()
    output = demo.output()
    assert demo.proc.returncode == 0, output
    # The lines from the first joint state and distances this client received on (it may match the demo's
    # endpoints after the node does); from there on, reliable: every one shown was received here too.
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in received_joints}
    by_answer = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in received}
    assert by_stamp and by_answer, output
    first = max(min(by_stamp), min(by_answer))
    lines = {stamp: line for stamp, line in parse_lines(output).items() if stamp >= first}
    assert len(lines) >= 10, output

    # The joint states follow the shipped trajectory, in a loop from its start.
    trajectory = shipped_trajectory()
    for stamp, line in lines.items():
        state = by_stamp[stamp]
        assert list(state.name) == SHIPPED_JOINTS
        for name, value in zip(state.name, state.position):
            # The line's trajectory time is rounded to 1 ms; the arm moves under 1 rad/s.
            assert abs(value - np.interp(line["t"], trajectory["time"], trajectory[name])) < 2e-3, (name, line)

    # Every line shows a published message, its numbers and levels as the thresholds say.
    default, own = shipped_thresholds()
    for stamp, line in lines.items():
        message = by_answer[stamp]
        assert line["closest"] == (message.closest_cylinder or "-")
        assert line["min_distance"] == message.min_distance
        assert line["revision"] == message.map_revision
        assert list(line["cylinders"]) == [c.cylinder for c in message.cylinders]
        for c in message.cylinders:
            distance, level = line["cylinders"][c.cylinder]
            assert distance == c.distance or (math.isnan(distance) and math.isnan(c.distance))
            warning, stop = own.get(c.cylinder, default)
            expected = ("ok" if c.status == w.CylinderDistance.OUT_OF_RANGE else
                        "STOP" if c.distance <= stop else "warning" if c.distance <= warning else "ok")
            assert level == expected, (c.cylinder, c.distance, level)
    # The trajectory reaches over the table: some line shows a warning.
    assert any(level == "warning" for line in lines.values() for _, level in line["cylinders"].values())
    # The verdict shown is the node's on /safety for the same joint state (when it came before the next distances).
    by_verdict = {(v.header.stamp.sec, v.header.stamp.nanosec): v for v in verdicts}
    shown = [(stamp, line["verdict"]) for stamp, line in lines.items() if line["verdict"] != "-"]
    assert len(shown) >= len(lines) // 2, output
    for stamp, state in shown:
        if stamp in by_verdict:
            assert state == STATE_NAMES[by_verdict[stamp].state], (stamp, state)
    assert {state for _, state in shown} >= {"OK", "WARNING"}, shown

    # The published distances equal the reference at the joint states they answer.
    voxels = occupied_voxels_from_bt(saved)
    answered = [m for m in received if (m.header.stamp.sec, m.header.stamp.nanosec) in by_stamp]
    assert len(answered) >= 0.9 * len(received) > 0
    checked = DistanceCheck()
    for message in answered[:: max(1, len(answered) // 40)]:
        state = by_stamp[(message.header.stamp.sec, message.header.stamp.nanosec)]
        checked += check_distances(message, dict(zip(state.name, state.position)), voxels, SHIPPED_MARGIN)
    assert checked.ambiguous <= 2, checked


def test_the_table_is_drawn_in_place_on_a_terminal(odt_bin, tmp_path):
    master, slave = pty.openpty()
    proc = subprocess.Popen([str(odt_bin), "demo", "--duration", "3"], stdin=slave, stdout=slave,
                            stderr=subprocess.STDOUT, cwd=tmp_path,
                            env={**{k: v for k, v in os.environ.items() if not k.startswith("ROS_")},
                                 "ROS_DOMAIN_ID": str(TABLE_DOMAIN)})
    os.close(slave)
    chunks = []
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        ready, _, _ = select.select([master], [], [], 0.5)
        if ready:
            try:
                data = os.read(master, 65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        elif proc.poll() is not None:
            break
    proc.wait(TIMEOUT)
    os.close(master)
    text = b"".join(chunks).decode()
    assert proc.returncode == 0, text
    # Redrawn in place: the cursor goes back up over the table, lines are cleared, the cursor comes back.
    assert text.count("\x1b[2K") > 2 * 14, text[-2000:]
    assert re.search(r"\x1b\[\d+A", text), text[-2000:]
    assert text.startswith("\x1b[?25l") and text.rstrip().endswith("\x1b[?25h"), text[-200:]
    # The closest cylinder's row is highlighted (reverse video) and marked; every cylinder has a row.
    last = text.split("\x1b[?25l")[-1].split("Ctrl-C to stop")[-2]
    for name in ["base", "turret", "upper_arm", "elbow", "forearm", "wrist", "flange"]:
        assert f"\x1b[2K{name} " in last or f"\x1b[2K\x1b[1;7m{name} " in last, name
    assert re.search(r"\x1b\[1;7m\w+ .*<- closest", last), last


CELL_TRAJECTORY = REPO / "config" / "cell" / "demo.csv"
CELL_DOMAIN = 62


def test_the_cell_demo_drives_each_arm_on_its_own_topic_and_the_node_combines_them(odt_bin, tmp_path):
    """`odt demo --cell`: two arms, each driver publishing its own joints (unprefixed) on its own topic, as the
    cell's trajectory has them; the node shows both arms' cylinders, and pair_distances combines both arms'
    joint states (their stamps) into robot pairs."""
    dds = w.Dds(domain_id=CELL_DOMAIN)
    readers = {robot: w.reader(dds, w.topic_name(f"/{robot}/joint_states"), w.JointState, depth=10_000)
               for robot in ("left", "right")}
    pairs = w.reader(dds, w.topic_name("/pair_distances"), w.PairDistanceArray, depth=10_000)
    demo = LoggedProcess([odt_bin, "demo", "--cell", "--headless", "--duration", "6"], tmp_path / "demo.log",
                         env={"ROS_DOMAIN_ID": str(CELL_DOMAIN)}, cwd=tmp_path)
    received = {robot: [] for robot in readers}
    arrays = []

    def collect():
        for robot, reader in readers.items():
            received[robot].extend(s for s in reader.take(N=10_000) if not isinstance(s, w.InvalidSample))
        arrays.extend(s for s in pairs.take(N=10_000) if not isinstance(s, w.InvalidSample))
        return all(received.values()) and arrays

    wait_until(collect, TIMEOUT)
    demo.proc.wait(TIMEOUT + 6)
    collect()
    output = demo.output()
    assert demo.proc.returncode == 0, output
    rows = [line for line in CELL_TRAJECTORY.read_text().splitlines() if line and not line.startswith("#")]
    header = rows[0].split(",")
    data = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    lines = parse_lines(output)
    assert len(lines) >= 10, output
    stamps = {}
    for robot, states in received.items():
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in states}
        stamps[robot] = set(by_stamp)
        for stamp, line in lines.items():
            if stamp not in by_stamp:
                continue
            state = by_stamp[stamp]
            assert list(state.name) == SHIPPED_JOINTS
            for name, value in zip(state.name, state.position):
                column = header.index(f"{robot}/{name}")
                assert abs(value - np.interp(line["t"], data[:, 0], data[:, column])) < 2e-3, (robot, name, line)
    # One stamp a tick for both drivers.
    assert len(stamps["left"] & stamps["right"]) >= 10
    for line in lines.values():
        assert [n.split("/")[0] for n in line["cylinders"]] == ["left"] * 7 + ["right"] * 7, line
    published = stamps["left"] | stamps["right"]
    for array in arrays:
        assert list(array.robots) == ["left", "right"]
        combined = [(t.sec, t.nanosec) for t in array.joint_state_stamps]
        assert (array.header.stamp.sec, array.header.stamp.nanosec) in combined
        # Each a stamp a driver published (zero: none from that arm yet), from this client's first one on.
        assert all(stamp in published or stamp == (0, 0) or stamp < min(published) for stamp in combined), combined
        assert {p.kind for p in array.pairs} == {w.PairDistance.ROBOT, w.PairDistance.SELF}
    # The right arm reaches over the table towards the left one: some robot pair comes within the margin.
    assert any(p.kind == w.PairDistance.ROBOT and p.status == w.PairDistance.OK for a in arrays for p in a.pairs)


@pytest.mark.parametrize("args, message", [
    (["--params-file", SHIPPED_PARAMS], "needs --trajectory"),
    (["--rate", "0"], "--rate 0"),
])
def test_bad_demo_requests_are_refused_with_a_clear_message(odt_bin, args, message):
    result = subprocess.run([str(odt_bin), "demo", "--headless", "--duration", "1", *map(str, args)],
                            capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 1 and message in result.stderr, result.stderr


def test_a_trajectory_without_every_joint_is_refused_naming_the_joint(odt_bin, tmp_path):
    csv = tmp_path / "short.csv"
    csv.write_text("time,joint_1,joint_2,joint_3,joint_4,joint_5\n0,0,0,0,0,0\n")
    result = subprocess.run([str(odt_bin), "demo", "--headless", "--params-file", SHIPPED_PARAMS,
                             "--trajectory", csv], capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 1, result.stderr
    assert str(csv) in result.stderr and "joint_6" in result.stderr, result.stderr
