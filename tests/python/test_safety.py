"""The safety verdict on the node's `safety` topic (odt_msgs/SafetyState), at the wire level: speed and separation
monitoring against the protective separation distance of ISO/TS 15066 (5.5.4) written out here, with the
cylinders' velocities from yourdfpy's forward kinematics by finite differences, along motions that approach static
(CAD) and sensed (depth cloud) obstacles at several speeds; UNKNOWN on each of its causes; the hysteresis; and the
Deadline QoS that tells an rclpy subscriber when the verdicts stop. Runs inside tests/netns-run."""
import itertools
import math
import signal
import threading
import time

import numpy as np
import pytest

import cloud_reference as cr
import ros_wire as w
from distance_reference import cylinder_world_poses
from geometry import read_description
from node_harness import SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_URDF, TIMEOUT, Client, OdtNode

OK, WARNING, STOP, UNKNOWN = (w.SafetyState.OK, w.SafetyState.WARNING, w.SafetyState.PROTECTIVE_STOP,
                              w.SafetyState.UNKNOWN)
NAMES = {OK: "OK", WARNING: "WARNING", STOP: "PROTECTIVE_STOP", UNKNOWN: "UNKNOWN"}
# Across cylinders: PROTECTIVE_STOP > UNKNOWN > WARNING > OK.
PRECEDENCE = {OK: 0, WARNING: 1, UNKNOWN: 2, STOP: 3}
CYLINDERS = [c["name"] for c in read_description(SHIPPED_DESCRIPTION)[1]]
SHIPPED_CELL = SHIPPED_URDF.parents[2] / "scenes" / "cell.obj"
CLOUD_TOPIC = "/camera/points"
# The separation parameters of these tests (ISO/TS 15066, 5.5.4); the formula is written out in `separation`.
SSM = dict(reaction_time=0.1, stopping_time=0.3, human_speed=0.3, intrusion_distance=0.1, sensor_uncertainty=0.05,
           robot_uncertainty=0.02, warning_margin=0.2)
# Home over the work table, and down to it (the shipped demo's first move).
ABOVE_TABLE = np.array([0.0, -1.2, 1.2, 0.0, 0.5, 0.0])
AT_TABLE = np.array([0.0, -0.3, 0.9, 0.0, 0.9, 0.0])
DOMAINS = itertools.count(60)
# Verdicts that follow the distances at once, and a margin that puts every cylinder within range.
NO_HYSTERESIS = "      hysteresis: 0.0\n      hold_time: 0.0\n"
FAR_MARGIN = "    distance:\n      max_distance: 3.0\n"


def write_params(path, cad=True, clouds=False, ssm=False, safety="", extra=""):
    """A params file for the shipped arm: the shipped cell as CAD (or no CAD), optionally a cloud topic, SSM on
    with this module's parameters, `safety` lines (YAML under safety, 6 spaces in), then `extra` lines (YAML
    under ros__parameters, 4 spaces in)."""
    text = ("/**:\n  ros__parameters:\n"
            f"    robot:\n      urdf: {SHIPPED_URDF}\n      description: {SHIPPED_DESCRIPTION}\n"
            "    map:\n      resolution: 0.05\n")
    if cad:
        text += f"      cad:\n        models: [cell]\n        cell:\n          file: {SHIPPED_CELL}\n"
    if clouds:
        text += f"    clouds:\n      topics: [{CLOUD_TOPIC}]\n      reliable: true\n      wait: 1.0\n"
    if safety or ssm:
        text += "    safety:\n" + safety
    if ssm:
        text += "      ssm:\n        enabled: true\n"
        text += "".join(f"        {k}: {v}\n" for k, v in SSM.items())
    path.write_text(text + extra)
    return path


def now_stamp(offset=0.0):
    return cr.ros_time(time.time() + offset)


def stamp_key(stamp):
    return stamp.sec, stamp.nanosec


class Cell:
    """The node and the test's side of it: a joint-state client, a reader of `safety` and of the distances."""

    def __init__(self, odt_bin, tmp_path, params, ros_args=(), name="node"):
        self.domain = next(DOMAINS)
        self.node = OdtNode(odt_bin, tmp_path / f"{name}.log", params_file=params, ros_args=ros_args,
                            env={"ROS_DOMAIN_ID": str(self.domain)})
        self.dds = w.Dds(domain_id=self.domain)
        self.client = Client(self.dds)
        self.safety = w.reader(self.dds, w.topic_name("/safety"), w.SafetyState, depth=10_000)
        self.verdicts = []  # every SafetyState taken, with the wall time it was taken at
        self.last_sent = None  # the positions and stamp (ns) of the last joint state sent
        self.client.wait_for_node()
        w.wait_matched(self.safety)

    def close(self):
        if self.node.running():
            assert self.node.stop() == 0, self.node.output()

    def take(self):
        got = [(time.time(), s) for s in self.safety.take(N=100_000) if not isinstance(s, w.InvalidSample)]
        self.verdicts.extend(got)
        return got

    def verdict_until(self, predicate, what, timeout=TIMEOUT, send=None):
        """The first SafetyState (from now on) that satisfies `predicate` (`send()` called before each look)."""
        deadline = time.monotonic() + timeout
        while True:
            if send is not None:
                send()
            for _, verdict in self.take():
                if predicate(verdict):
                    return verdict
            if time.monotonic() > deadline:
                seen = [(NAMES[v.state], v.reasons) for _, v in self.verdicts[-5:]]
                raise AssertionError(f"no verdict {what} within {timeout} s; last ones: {seen}\n"
                                     f"{self.node.output()}")
            time.sleep(0.01)

    def answered(self, stamp, timeout=TIMEOUT):
        """The verdict of the joint state stamped `stamp` (the one published with its distances), and the
        wall time it was taken at."""
        deadline = time.monotonic() + timeout
        while True:
            for taken, verdict in self.verdicts:
                if stamp_key(verdict.header.stamp) == stamp_key(stamp):
                    return taken, verdict
            if time.monotonic() > deadline:
                raise AssertionError(f"no verdict for the joint state {stamp} within {timeout} s")
            self.take()
            time.sleep(0.005)

    def send_until_answered(self, names, positions, velocity=(), sent=None):
        """Sends a joint state stamped now, again until one is answered (the node's writer may match this
        client after its first ones); `sent(stamp_ns)` is told of each one sent. Returns (its distances, its
        verdict, the wall time the verdict was taken at, the stamp in ns)."""
        for _ in range(10):
            stamp = now_stamp()
            self.client.send(names, [float(p) for p in positions], stamp=stamp,
                             velocity=[float(v) for v in velocity])
            if sent is not None:
                sent(cr.stamp_ns(stamp))
            try:
                distances = self.client.answer(stamp, timeout=2.0 if not self.client._answered else TIMEOUT)
                self.client._answered = True
            except TimeoutError:
                continue
            taken, verdict = self.answered(stamp)
            return distances, verdict, taken, cr.stamp_ns(stamp)
        raise AssertionError(f"no answer to 10 joint states\n{self.node.output()}")

    def ask_names(self, names, positions):
        """A joint state of only `names`; returns as `ask` (without a velocity)."""
        return (*self.send_until_answered(names, positions), None)

    def ask(self, positions, velocity=()):
        """Sends a joint state stamped now; returns (its distances, its verdict, the wall time the verdict was
        taken at, the stamp in ns, the joint velocity the node has: the one sent, or else the difference of
        the positions over the stamps since the joint state before)."""
        positions = np.asarray(positions, dtype=float)
        rates = []

        def sent(stamp_ns):
            rate = np.asarray(velocity, dtype=float) if len(velocity) else None
            if rate is None and self.last_sent is not None:
                rate = (positions - self.last_sent[0]) / ((stamp_ns - self.last_sent[1]) * 1e-9)
            self.last_sent = (positions, stamp_ns)
            rates.append(rate)

        return (*self.send_until_answered(SHIPPED_JOINTS, positions, velocity, sent), rates[-1])


@pytest.fixture
def cells(odt_bin, tmp_path):
    started = []

    def start(params, ros_args=()):
        cell = Cell(odt_bin, tmp_path, params, ros_args, name=f"node{len(started)}")
        started.append(cell)
        return cell

    yield start
    for cell in started:
        cell.close()


# ---------------------------------------------------------------- the independent separation distance


def separation(approach_speed, delay, sensed):
    """S_p = S_h + S_r + S_s + C + Z_d + Z_r (ISO/TS 15066, 5.5.4) for a robot approaching at `approach_speed`
    (m/s), with ODT's `delay` (s) added to the reaction time; C and Z_d only for sensed obstacles."""
    t_r = SSM["reaction_time"] + delay
    t_s = SSM["stopping_time"]
    s_h = SSM["human_speed"] * (t_r + t_s)
    s_r = approach_speed * t_r
    s_s = approach_speed * t_s
    c, z_d = (SSM["intrusion_distance"], SSM["sensor_uncertainty"]) if sensed else (0.0, 0.0)
    return s_h + s_r + s_s + c + z_d + SSM["robot_uncertainty"]


def point_velocity(positions, velocity, cylinder, point, step=1e-5):
    """The velocity (m/s) of the world point `point` fixed to cylinder `cylinder` (its index), by central
    differences of yourdfpy's forward kinematics along the joint velocity."""
    def pose(q):
        return cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, dict(zip(SHIPPED_JOINTS, q)))[cylinder][
            "world_from_cylinder"]
    local = np.linalg.solve(pose(positions), np.append(point, 1.0))
    ahead = pose(positions + velocity * step) @ local
    behind = pose(positions - velocity * step) @ local
    return (ahead[:3] - behind[:3]) / (2 * step)


def reference_verdict(distances, verdict, positions, velocity, sensed):
    """The state, deciding cylinder and threshold the reference gives for `distances` (every cylinder within
    the margin), with the delays the node reports in `verdict` (the joint state's age, the map's)."""
    delay = verdict.joint_state_age + (verdict.map_age if sensed else 0.0)
    rows = []
    for index, c in enumerate(distances.cylinders):
        assert c.status == w.CylinderDistance.OK, f"{c.cylinder}: the scenario puts every cylinder in range"
        p = np.array([c.cylinder_point.x, c.cylinder_point.y, c.cylinder_point.z])
        o = np.array([c.obstacle_point.x, c.obstacle_point.y, c.obstacle_point.z])
        v = point_velocity(positions, velocity, index, p)
        towards = o - p
        if c.in_collision or np.linalg.norm(towards) < 1e-12:
            v_r = float(np.linalg.norm(v))
        else:
            v_r = max(0.0, float(v @ towards / np.linalg.norm(towards)))
        stop = separation(v_r, delay, sensed)
        warning = stop + SSM["warning_margin"]
        state = STOP if c.distance <= stop else WARNING if c.distance <= warning else OK
        rows.append((state, c.cylinder, c.distance, stop, warning))
    worst = max(PRECEDENCE[r[0]] for r in rows)
    state = next(s for s, p in PRECEDENCE.items() if p == worst)
    level = 3 if state == STOP else 4
    ranked = sorted((r[2] - r[level], r[1], r[level]) for r in rows if r[0] == state)
    return state, ranked


def approach(cell, duration, with_velocity, start=ABOVE_TABLE, end=AT_TABLE, rate=20.0):
    """Drives the arm from `start` to `end` in `duration` s of real time, a joint state every 1/rate s stamped
    with its time; the joint velocity in each message, or not (the node then takes the differences of the
    positions over the stamps). Returns [(distances, verdict, taken, stamp in ns, positions, joint velocity)]."""
    speed = (end - start) / duration
    out = []
    begun = time.time()
    while True:
        t = min(time.time() - begun, duration)
        positions = start + speed * t
        distances, verdict, taken, stamp_ns, velocity = cell.ask(positions, speed if with_velocity else ())
        out.append((distances, verdict, taken, stamp_ns, positions, velocity))
        if t >= duration:
            return out
        time.sleep(max(0.0, begun + len(out) / rate - time.time()))


def check_against_reference(samples, sensed):
    """Every verdict of `samples` against the reference; returns the states seen."""
    seen = set()
    for index, (distances, verdict, taken, stamp_ns, positions, velocity) in enumerate(samples):
        assert 0.0 <= verdict.joint_state_age <= taken - stamp_ns * 1e-9 + 1e-3, (
            verdict.joint_state_age, taken - stamp_ns * 1e-9)
        state, ranked = reference_verdict(distances, verdict, positions, velocity, sensed)
        assert verdict.state == state, (index, NAMES[verdict.state], NAMES[state], verdict.reasons, ranked[:2])
        margin, name, threshold = ranked[0]
        tied = [r for r in ranked if r[0] - margin < 1e-6]
        assert verdict.cylinder in [r[1] for r in tied], (index, verdict.cylinder, ranked[:3])
        mine = next(r for r in tied if r[1] == verdict.cylinder)
        assert math.isclose(verdict.threshold, mine[2], rel_tol=0, abs_tol=1e-5), (index, verdict.threshold, mine)
        assert verdict.obstacle == ("sensed" if sensed else "static")
        seen.add(state)
    return seen


# ---------------------------------------------------------------- speed and separation monitoring


def test_the_verdict_follows_the_separation_distance_to_static_obstacles(cells, tmp_path):
    """The arm goes down to the cell's table at three speeds (joint velocities given, and once only positions):
    each verdict is the state, cylinder and S_p (plus the warning margin where it warns) the reference computes
    with yourdfpy's velocities; the faster the approach, the larger the separation it needs."""
    params = write_params(tmp_path / "p.yaml", ssm=True, safety=NO_HYSTERESIS, extra=FAR_MARGIN)
    cell = cells(params)
    seen = set()
    first_thresholds = []
    for duration, with_velocity in [(4.0, True), (2.0, True), (1.0, True), (2.0, False)]:
        samples = approach(cell, duration, with_velocity)
        seen |= check_against_reference(samples, sensed=False)
        if with_velocity:
            first_thresholds.append((samples[0][1].cylinder, samples[0][1].threshold))
    assert seen == {OK, WARNING, STOP}, [NAMES[s] for s in seen]
    # At the same start, the faster the approach, the larger the separation it needs.
    assert len({c for c, _ in first_thresholds}) == 1, first_thresholds
    assert first_thresholds[0][1] < first_thresholds[1][1] < first_thresholds[2][1], first_thresholds


def test_the_verdict_follows_the_separation_distance_to_sensed_obstacles(cells, tmp_path):
    """The same approach towards a wall a depth camera sees (published at 10 Hz): sensed obstacles add C and Z_d,
    and the map's age to the reaction time."""
    params = write_params(tmp_path / "p.yaml", cad=False, clouds=True, ssm=True, safety=NO_HYSTERESIS,
                          extra=FAR_MARGIN)
    cell = cells(params)
    camera = w.writer(cell.dds, w.topic_name(CLOUD_TOPIC), w.PointCloud2, depth=2)
    tf_static = w.writer(cell.dds, w.topic_name("/tf_static"), w.TFMessage, depth=10, transient_local=True)
    w.wait_matched(camera)
    camera_at = np.array([3.0, 0.0, 1.0])
    tf_static.write(cr.tf_message([("world", "camera", now_stamp(), tuple(camera_at), (0.0, 0.0, 0.0, 1.0))]))
    ys, zs = np.meshgrid(np.arange(-1.5, 1.5, 0.02), np.arange(0.0, 2.5, 0.02))
    wall = np.stack([np.full(ys.size, 1.8), ys.ravel(), zs.ravel()], axis=1) - camera_at
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            camera.write(cr.pointcloud2(wall, header=w.Header(stamp=now_stamp(-0.05), frame_id="camera")))
            time.sleep(0.1)

    publisher = threading.Thread(target=publish, daemon=True)
    # Joint states must exist at the clouds' stamps (the self filter): some before the first cloud.
    cell.ask(ABOVE_TABLE)
    publisher.start()
    try:
        seen = set()
        for duration in (3.0, 1.5):
            # At the start until the clouds (which wait for joint states at their stamps) keep the map fresh.
            start = time.monotonic()
            while cell.ask(np.zeros(6), np.zeros(6))[1].map_age > 0.3:
                assert time.monotonic() - start < TIMEOUT, cell.node.output()
                time.sleep(0.05)
            samples = approach(cell, duration, True, start=np.zeros(6), end=np.array([0.0, 0.6, -0.3, 0.0, 0.0, 0.0]))
            assert all(0.0 <= sample[1].map_age < 1.0 for sample in samples), [s[1].map_age for s in samples]
            seen |= check_against_reference(samples, sensed=True)
        assert WARNING in seen or STOP in seen, [NAMES[s] for s in seen]
    finally:
        stop.set()
        publisher.join()


# ---------------------------------------------------------------- UNKNOWN, each cause


def unknown_because(cell, text, what, send=None):
    """The first verdict that is UNKNOWN with a reason containing `text` (`send()` called before each look)."""
    return cell.verdict_until(lambda v: v.state == UNKNOWN and any(text in r for r in v.reasons),
                              f"UNKNOWN for {what} ({text!r})", send=send)


def test_unknown_before_joint_states_without_a_pose_a_velocity_or_a_fresh_map_and_beyond_the_margin(cells, tmp_path):
    """With SSM and a cloud topic that never brings a cloud: UNKNOWN before any joint state (the timer), for
    cylinders without a pose, before a velocity is known, when out of range proves nothing (the threshold is
    beyond distance.max_distance), when the map is older than safety.max_map_age, and when joint states stop
    for node.joint_state_timeout (the timer, stamped with the node's clock); never OK meanwhile."""
    params = write_params(tmp_path / "p.yaml", clouds=True, ssm=True, extra=(
        "    distance:\n      max_distance: 0.5\n    node:\n      joint_state_timeout: 0.5\n"))
    cell = cells(params)
    first = unknown_because(cell, "no joint state received yet", "before any joint state")
    assert math.isnan(first.joint_state_age) and first.cylinder == ""
    # joint_1 alone places the base and the turret; the others have no pose.
    distances, verdict, _, _, _ = cell.ask_names(["joint_1"], [0.0])
    assert verdict.state == UNKNOWN
    assert any("no pose (joints never received: joint_2" in r for r in verdict.reasons), verdict.reasons
    assert verdict.cylinder in CYLINDERS
    # A whole joint state without velocities, the first: nothing to take differences from.
    distances, verdict, _, _, _ = cell.ask(ABOVE_TABLE)
    assert all(c.status != w.CylinderDistance.NO_POSE for c in distances.cylinders)
    assert verdict.state == UNKNOWN and any("no velocity yet" in r for r in verdict.reasons), verdict.reasons
    # Fast: the separation of some cylinder out of range exceeds the margin.
    fast = np.array([2.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    distances, verdict, _, _, _ = cell.ask(ABOVE_TABLE, fast)
    assert any(c.status == w.CylinderDistance.OUT_OF_RANGE for c in distances.cylinders)
    assert verdict.state in (UNKNOWN, STOP)
    assert any("out of range proves nothing" in r for r in verdict.reasons), verdict.reasons
    # No cloud ever integrated: the map is older than safety.max_map_age (1 s) after a second.
    stale = unknown_because(cell, "safety.max_map_age", "a stale map", send=lambda: cell.ask(ABOVE_TABLE, np.zeros(6)))
    assert stale.map_age > 1.0
    # Joint states stop: the timer says so, stamped with the node's clock, with the age of the last one.
    _, last, _, stamp_ns, _ = cell.ask(ABOVE_TABLE, np.zeros(6))
    quiet = unknown_because(cell, "no joint state for", "joint states that stopped")
    assert cr.stamp_ns(quiet.header.stamp) > stamp_ns
    assert quiet.joint_state_age > 0.5
    assert all(v.state != OK for _, v in cell.verdicts), "never OK without current data"


def test_unknown_without_a_map(cells, tmp_path):
    """No CAD and no file: NO_MAP everywhere, the verdict UNKNOWN naming it."""
    cell = cells(write_params(tmp_path / "p.yaml", cad=False))
    distances, verdict, _, _, _ = cell.ask(ABOVE_TABLE)
    assert all(c.status == w.CylinderDistance.NO_MAP for c in distances.cylinders)
    assert verdict.state == UNKNOWN
    assert sum("no map yet" in r for r in verdict.reasons) == len(CYLINDERS), verdict.reasons


def test_unknown_when_a_distance_computation_runs_past_the_watchdog(cells, tmp_path):
    """A computation slower than safety.watchdog (the paper's box method over a whole fine map): the timer's
    verdicts meanwhile are UNKNOWN, naming the watchdog; the distances still come."""
    params = write_params(tmp_path / "p.yaml", safety="      watchdog: 0.05\n", extra=(
        "    distance:\n      max_distance: 5.0\n      method: bounding_box\n"))
    cell = cells(params, ros_args=["-p", "map.resolution:=0.01"])
    verdict = unknown_because(cell, "safety.watchdog", "a slow computation",
                              send=lambda: cell.client.send(SHIPPED_JOINTS, list(ABOVE_TABLE), stamp=now_stamp()))
    assert any("the distance computation has run for" in r for r in verdict.reasons)
    w.take_until(cell.client.distance_reader, lambda s: len(s) > 0)


# ---------------------------------------------------------------- hysteresis


def test_leaving_a_stop_needs_the_distance_above_it_plus_the_hysteresis_for_the_hold_time(cells, tmp_path):
    """Constant thresholds (warning 0.3 m, stop 0.15 m, hysteresis 0.1 m, hold 1 s) down to the table and back:
    a stop is entered with the first joint state at or below its distance; within the hysteresis it holds however
    long; above it the first verdict still holds and a later one leaves, to WARNING (not OK) where the warning
    distance is still violated; then the same for the warning."""
    params = write_params(tmp_path / "p.yaml", safety=(
        "      warning_distance: 0.3\n      stop_distance: 0.15\n      hysteresis: 0.1\n      hold_time: 1.0\n"))
    cell = cells(params)
    path = [ABOVE_TABLE + (AT_TABLE - ABOVE_TABLE) * s for s in np.linspace(0.0, 1.0, 51)]
    nearest = [cell.ask(p)[0].min_distance for p in path]

    def pose(low, high):
        return next(p for p, d in zip(path, nearest) if low < d <= high)

    clear, stop = pose(0.4, math.inf), pose(-math.inf, 0.15)
    band, warn = pose(0.15, 0.25), pose(0.25, 0.3)
    cell.take()
    until = time.monotonic() + TIMEOUT
    while cell.ask(clear)[1].state != OK:
        assert time.monotonic() < until, "never OK away from the table"
    assert cell.ask(stop)[1].state == STOP, "entering is immediate"
    held = [cell.ask(band)[1] for _ in range(int(2.5 / 0.05)) if time.sleep(0.05) is None]
    assert all(v.state == STOP for v in held), [NAMES[v.state] for v in held]
    assert any("PROTECTIVE_STOP held" in r for r in held[-1].reasons), held[-1].reasons
    assert cell.ask(warn)[1].state == STOP, "the hold starts with the first joint state above the hysteresis"
    left = []
    while not left or left[-1].state == STOP:
        left.append(cell.ask(warn)[1])
        time.sleep(0.05)
        assert time.monotonic() < until + TIMEOUT, "the stop was never left"
    assert left[-1].state == WARNING, NAMES[left[-1].state]
    assert cell.ask(clear)[1].state == WARNING
    while cell.ask(clear)[1].state == WARNING:
        time.sleep(0.05)
        assert time.monotonic() < until + 2 * TIMEOUT, "the warning was never left"
    assert cell.verdicts[-1][1].state == OK


# ---------------------------------------------------------------- the Deadline QoS, as rclpy sees it


def test_an_rclpy_subscriber_that_requests_the_deadline_learns_that_the_verdicts_stopped(odt_bin, tmp_path):
    """The safety topic offers a deadline of two timer periods (40 ms at the default 50 Hz). An rclpy subscriber
    (rmw_fastrtps_cpp) that requests 0.2 s gets the verdicts, the timer's before any joint state, and a
    requested-deadline-missed event once the node is stopped; one that requests less than offered (10 ms) is
    refused the match (an incompatible-QoS event, no verdicts): it could never learn of the silence."""
    from rclpy.duration import Duration
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from odt_msgs.msg import SafetyState
    from rclpy_harness import Ros

    ros = Ros("safety_monitor")
    node = OdtNode(odt_bin, tmp_path / "node.log", service_mapping=None)
    ros.processes.append(node)
    try:
        verdicts, missed, short, refused = [], [], [], []
        watching = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, deadline=Duration(seconds=0.2))
        ros.node.create_subscription(SafetyState, "/safety", verdicts.append, watching,
                                     event_callbacks=SubscriptionEventCallbacks(deadline=missed.append))
        too_short = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, deadline=Duration(seconds=0.01))
        ros.node.create_subscription(SafetyState, "/safety", short.append, too_short,
                                     event_callbacks=SubscriptionEventCallbacks(incompatible_qos=refused.append))
        ros.spin_until(lambda: len(verdicts) >= 5, "verdicts from the timer")
        assert all(v.state == SafetyState.UNKNOWN for v in verdicts)
        assert any("no joint state received yet" in r for r in verdicts[0].reasons)
        ros.spin_until(lambda: refused, "an incompatible-QoS event for the 10 ms deadline")
        missed_before = len(missed)
        assert node.stop() == 0, node.output()
        ros.spin_until(lambda: len(missed) > missed_before, "a requested-deadline-missed event")
        assert missed[-1].total_count >= 1
        assert not short, "a subscriber that requests less than the offered deadline is not matched"
    finally:
        if node.running():
            node.stop()
        ros.close()
