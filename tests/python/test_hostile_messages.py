"""The node under garbage: 10,000 mutated JointState, PointCloud2 and TFMessage samples streamed at the real
`odt run` over DDS by an rclpy script (raw serialized bytes, published as they are: rclpy's publish of bytes is
rcl's publish_serialized_message), interleaved, with a valid joint state after every 100 of them that the node
must answer. At the end the node still runs and answers, and its /diagnostics account for every joint state and
every cloud it took. A valid cloud sent after the garbage should go into the map; it does not yet (an upstream
finding: see the xfail marker). A joint state stamped years ahead by one flipped bit once had every later cloud
skipped (the joint history forgot each new stamp at once): fixed, and tested in tracking/timed.rs. The storm
runs once, for both tests (about 10 s). The mutations are deterministic (random.Random with a fixed seed); only the
stamps come from the clock (a cloud must be stamped near the node's clock and at a joint state it knows to reach
the decoding of its points). Runs inside tests/netns-run."""
import math
import random
import struct
import time

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from odt_msgs.msg import CylinderDistance
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from distance_reference import cylinder_world_poses
from geometry import read_description
from node_harness import (SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_PARAMS, SHIPPED_URDF, TIMEOUT, OdtNode,
                          diagnostics_values)
from rclpy_harness import Arm, Ros, static_transform

SEED = 20261217
COUNTS = {"joint_states": 4000, "clouds": 3000, "tf": 3000}
BLOCK = 100  # mutated samples between two valid joint states
# The last TFMessages are decodable transforms the node must refuse, on /tf_static (reliable): the newest samples
# of that writer, which no history overflow can push out of the node's reader, so each is surely counted.
TF_TAIL = 20
CLOUD_TOPIC = "/camera/points"
CYLINDERS = [c["name"] for c in read_description(SHIPPED_DESCRIPTION)[1]]
HOME = dict.fromkeys(SHIPPED_JOINTS, 0.0)
POSES = [HOME, dict(zip(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0])),
         dict(zip(SHIPPED_JOINTS, [0.1, 0.0, 0.5, 0.2, 0.8, 0.0]))]
# The camera above the arm looking down (a half turn about x), as in test_rclpy.py.
CAMERA_AT = (1.75, 0.25, 3.0)
LOOKING_DOWN = (1.0, 0.0, 0.0, 0.0)  # x, y, z, w
# The valid cloud at the end: more points than any mutated cloud can decode to (their data holds at most
# 16 points of 12 bytes, 48 if the offsets are all mutated to 0 and point_step to 4), so `last_cloud_points`
# naming this count says that this cloud was the last one integrated.
FINAL_POINTS = 200
CDR_LE = b"\x00\x01\x00\x00"
HUGE = (0x7FFFFFFF, 0xFFFFFFFF, 0x80000000, 0x0FFFFFFF, 0x00010000)
# Other encapsulations: CDR big endian, PL_CDR, XCDR2 (plain, delimited, parameter list, both byte orders),
# and nonsense.
ENCAPSULATIONS = [b"\x00\x00\x00\x00", b"\x00\x02\x00\x00", b"\x00\x03\x00\x00", b"\x00\x06\x00\x00",
                  b"\x00\x07\x00\x00", b"\x00\x08\x00\x00", b"\x00\x09\x00\x00", b"\x00\x0a\x00\x00",
                  b"\x00\x0b\x00\x00", b"\x00\x01\x00\x03", b"\xff\xff\xff\xff", b"\x01\x00\x00\x00"]
BYTE_MUTATIONS = ["bit_flips", "overwrite", "truncate", "append", "length", "random", "empty", "encapsulation",
                  "combined"]
STATUS_NAME = "odt: distance tracker"


# ---------------------------------------------------------------- the CDR layout of the three types


class _Walk:
    """Walks a plain CDR (XCDR1, little endian) sample and records where its string and sequence lengths are."""

    def __init__(self, data):
        self.data, self.pos, self.lengths = data, 4, []

    def align(self, n):
        self.pos = 4 + (self.pos - 4 + n - 1) // n * n

    def count(self):
        self.align(4)
        self.lengths.append(self.pos)
        (n,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return n

    def skip(self, size, n=1):
        if n:
            self.align(size)
            self.pos += size * n

    def string(self):
        n = self.count()
        self.pos += n

    def header(self):
        self.skip(4, 2)
        self.string()

    def sequence(self, element):
        for _ in range(self.count()):
            element()


def length_offsets(kind, data):
    """The offsets of every string and sequence length in `data`, a valid serialized sample of `kind`."""
    w = _Walk(data)
    if kind == "joint_states":
        w.header()
        w.sequence(w.string)
        for _ in range(3):
            w.skip(8, w.count())
    elif kind == "clouds":
        w.header()
        w.skip(4, 2)

        def field():
            w.string()
            w.skip(4)
            w.skip(1)
            w.skip(4)

        w.sequence(field)
        w.skip(1)
        w.skip(4, 2)
        n = w.count()
        w.pos += n
        w.skip(1)
    else:
        def transform():
            w.header()
            w.string()
            w.skip(8, 7)

        w.sequence(transform)
    # rclpy's serialized buffer may run a few bytes past the message (the node ignores them).
    assert w.pos <= len(data) <= w.pos + 8, (kind, len(data), w.pos)
    return w.lengths


# ---------------------------------------------------------------- valid samples, and decodable invalid ones


def joint_state(stamp, names, position, velocity=(), effort=()):
    return JointState(header=Header(stamp=stamp, frame_id="base_link"), name=list(names),
                      position=[float(v) for v in position], velocity=[float(v) for v in velocity],
                      effort=[float(v) for v in effort])


def base_joint_state(rng, stamp):
    names = list(SHIPPED_JOINTS) if rng.random() < 0.7 else rng.sample(SHIPPED_JOINTS, rng.randint(1, 6))
    if rng.random() < 0.2:
        names.insert(rng.randrange(len(names) + 1), "gripper_finger")
    n = len(names)
    velocity = [rng.uniform(-1, 1) for _ in range(n)] if rng.random() < 0.5 else []
    effort = [rng.uniform(-100, 100) for _ in range(n)] if rng.random() < 0.3 else []
    return joint_state(stamp, names, [rng.uniform(-1, 1) for _ in range(n)], velocity, effort)


def invalid_joint_state(rng, stamp):
    """A decodable joint state the node must drop (docs/node.md, "Answering joint states")."""
    n6 = [0.1] * 6
    case = rng.randrange(8)
    if case == 0:
        return joint_state(stamp, SHIPPED_JOINTS, n6[:rng.randrange(6)])          # fewer positions than names
    if case == 1:
        return joint_state(stamp, SHIPPED_JOINTS, n6, velocity=[0.0] * rng.choice((1, 5, 7)))
    if case == 2:
        return joint_state(stamp, SHIPPED_JOINTS, n6, effort=[0.0] * rng.choice((2, 9)))
    if case in (3, 4):
        position = list(n6)
        position[rng.randrange(6)] = rng.choice((math.nan, math.inf, -math.inf))
        return joint_state(stamp, SHIPPED_JOINTS, position)
    if case == 5:
        return joint_state(stamp, ["joint_1", "joint_2", "joint_1"], [0.1, 0.2, 0.3])  # a name given twice
    if case == 6:
        return joint_state(stamp, ["gripper_left", "gripper_right"], [0.01, 0.01])     # none of the robot's
    return joint_state(stamp, [], [])


def cloud_message(stamp, frame, points, point_step=12, height=1, fields=None, data=None, row_step=None):
    points = np.asarray(points, dtype="<f4").reshape(-1, 3)
    width = len(points) // height
    if data is None:
        cells = np.zeros((len(points), point_step), dtype=np.uint8)
        cells[:, :12] = points.view(np.uint8).reshape(-1, 12)
        data = cells.tobytes()
    fields = fields if fields is not None else [
        PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, name in enumerate("xyz")]
    cloud = PointCloud2(header=Header(stamp=stamp, frame_id=frame), height=height, width=width, fields=fields,
                        is_bigendian=False, point_step=point_step,
                        row_step=point_step * width if row_step is None else row_step, is_dense=True)
    cloud.data = bytes(data)
    return cloud


def base_cloud(rng, stamp):
    n = rng.randint(1, 16)
    points = [[rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.5)] for _ in range(n)]
    height = 2 if n % 2 == 0 and rng.random() < 0.5 else 1
    return cloud_message(stamp, "camera", points, point_step=rng.choice((12, 16)), height=height)


def invalid_cloud(rng, stamp):
    """A decodable cloud the node must drop (docs/node.md, "Live depth clouds"), unless a newer one supersedes it."""
    points = [[0.1, 0.2, 1.0]] * 4
    case = rng.randrange(7)
    if case == 0:
        return cloud_message(stamp, "camera", points, data=b"\x00" * 20)          # data shorter than row_step
    if case == 1:
        xy = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xy")]
        return cloud_message(stamp, "camera", points, fields=xy)                  # no z
    if case == 2:
        ints = [PointField(name=n, offset=4 * i, datatype=PointField.INT32, count=1) for i, n in enumerate("xyz")]
        return cloud_message(stamp, "camera", points, fields=ints)                # not float
    if case == 3:
        return cloud_message(stamp, "camera", points, row_step=4)                 # row shorter than its points
    if case == 4:
        cloud = cloud_message(stamp, "camera", points)
        cloud.width = cloud.height = 65535                                        # beyond clouds.max_points
        return cloud
    if case == 5:
        cloud = cloud_message(stamp, "camera", points)
        cloud.width = 0                                                           # no points
        return cloud
    far = Time(sec=max(stamp.sec - 3600, 0), nanosec=stamp.nanosec)              # beyond max_stamp_offset
    return cloud_message(far, "camera", points)


def transform(stamp, parent, child, translation, rotation):
    x, y, z = (float(v) for v in translation)
    qx, qy, qz, qw = (float(v) for v in rotation)
    return TransformStamped(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
                            transform=Transform(translation=Vector3(x=x, y=y, z=z),
                                                rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)))


def base_tf(rng, stamp):
    """Transforms among frames of their own (never `world` as a child, never `camera`)."""
    transforms = []
    for _ in range(rng.randint(1, 3)):
        q = np.array([rng.gauss(0, 1) for _ in range(4)])
        q /= np.linalg.norm(q)
        transforms.append(transform(stamp, rng.choice(("world", "hostile_base")), f"hostile_{rng.randrange(64)}",
                                    [rng.uniform(-3, 3) for _ in range(3)], q))
    return TFMessage(transforms=transforms)


def invalid_tf(rng, stamp):
    """A decodable TFMessage with one transform the node must refuse (bad_transforms)."""
    child = f"hostile_{rng.randrange(64)}"
    unit = (0.0, 0.0, 0.0, 1.0)
    case = rng.randrange(7)
    if case == 0:
        return TFMessage(transforms=[transform(stamp, "world", child, (math.nan, 0, 0), unit)])
    if case == 1:
        return TFMessage(transforms=[transform(stamp, "world", child, (0, math.inf, 0), unit)])
    if case == 2:
        return TFMessage(transforms=[transform(stamp, "world", child, (0, 0, 0), (0, 0, 0, 0))])
    if case == 3:
        return TFMessage(transforms=[transform(stamp, "world", child, (0, 0, 0), (1, 1, 1, 1))])
    if case == 4:
        return TFMessage(transforms=[transform(stamp, "world", "", (0, 0, 0), unit)])
    if case == 5:
        return TFMessage(transforms=[transform(stamp, "", child, (0, 0, 0), unit)])
    return TFMessage(transforms=[transform(stamp, child, child, (0, 0, 0), unit)])


BASES = {"joint_states": base_joint_state, "clouds": base_cloud, "tf": base_tf}
INVALID = {"joint_states": invalid_joint_state, "clouds": invalid_cloud, "tf": invalid_tf}


# ---------------------------------------------------------------- mutations


def mutate(rng, data, lengths, how):
    """`data` (a valid serialized sample whose length fields are at `lengths`) mutated by `how`."""
    b = bytearray(data)
    if how == "bit_flips":
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(4, len(b))] ^= 1 << rng.randrange(8)
    elif how == "overwrite":
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(4, len(b))] = rng.choice((0x00, 0xFF))
    elif how == "truncate":
        b = b[:rng.randrange(len(b))]
    elif how == "append":
        b += rng.randbytes(rng.randint(1, 256))
    elif how == "length":
        at = rng.choice(lengths)
        (old,) = struct.unpack_from("<I", b, at)
        new = rng.choice(HUGE + ((old + 1) % 2**32, (old - 1) % 2**32, (old + 2**16) % 2**32, len(b)))
        struct.pack_into("<I", b, at, new)
    elif how == "random":
        b = bytearray(rng.randbytes(rng.randint(0, 600)))
        if rng.random() < 0.5:
            b[:4] = CDR_LE
    elif how == "empty":
        b = bytearray()
    elif how == "encapsulation":
        b[:4] = rng.choice(ENCAPSULATIONS + [rng.randbytes(4)])
    else:  # combined
        for step in rng.sample(["bit_flips", "overwrite", "length", "append"], rng.randint(2, 3)) + \
                (["truncate"] if rng.random() < 0.3 else []):
            b = bytearray(mutate(rng, bytes(b), [at for at in lengths if at + 4 <= len(b)] or [4], step)) \
                if len(b) > 8 else b
    return bytes(b)


class Hostile:
    """The stream of mutated samples: what each is (for the failure report) and the counts sent."""

    def __init__(self, seed):
        self.rng = random.Random(seed)
        kinds = [k for k, n in COUNTS.items() for _ in range(n - (TF_TAIL if k == "tf" else 0))]
        self.rng.shuffle(kinds)
        self.kinds = kinds + ["tf_tail"] * TF_TAIL
        assert len(self.kinds) == sum(COUNTS.values()) == 10_000
        self.sent = {"joint_states": 0, "clouds": 0, "/tf": 0, "/tf_static": 0}
        self.invalid_joint_states = 0  # decodable ones the node must drop
        self.refused = []  # (what, error): samples the rclpy publisher would not send

    def sample(self, index, stamp):
        """(kind, topic key, bytes, description) of sample `index`; decodable invalid ones about one in ten."""
        rng = self.rng
        kind = self.kinds[index]
        if kind == "tf_tail":
            return "tf", "/tf_static", serialize_message(invalid_tf(rng, stamp)), "invalid tf (tail)"
        topic = kind if kind != "tf" else rng.choice(("/tf", "/tf", "/tf_static"))
        if rng.random() < 0.1:
            return kind, topic, serialize_message(INVALID[kind](rng, stamp)), f"invalid {kind}"
        data = serialize_message(BASES[kind](rng, stamp))
        assert data[:4] == CDR_LE
        how = rng.choice(BYTE_MUTATIONS)
        return kind, topic, mutate(rng, data, length_offsets(kind, data), how), f"{kind} {how}"


# ---------------------------------------------------------------- the storm, once for the module's tests


def latest_status(reports, predicate=lambda status, stamp_ns: True):
    """The newest status of the node's reports that satisfies `predicate(status, report stamp ns)`."""
    for report in reversed(reports):
        stamp_ns = report.header.stamp.sec * 10**9 + report.header.stamp.nanosec
        for status in report.status:
            if status.name == STATUS_NAME and predicate(status, stamp_ns):
                return status
    return None


def final_cloud(stamp):
    """FINAL_POINTS points in the camera frame, 0.5 m above the floor behind the robot (world x, y about -1.5)."""
    grid = [(-3.25 + 0.01 * (i % 20), 1.75 + 0.01 * (i // 20), 2.5) for i in range(FINAL_POINTS)]
    world = np.array([(x + CAMERA_AT[0], -y + CAMERA_AT[1], -z + CAMERA_AT[2]) for x, y, z in grid])
    for cylinder in cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, HOME):
        pose = cylinder["world_from_cylinder"]
        local = (world - pose[:3, 3]) @ pose[:3, :3]
        radial = np.maximum(np.hypot(local[:, 0], local[:, 1]) - cylinder["radius"], 0.0)
        axial = np.maximum(np.abs(local[:, 2]) - cylinder["half_height"], 0.0)
        # Clear of the self filter (0.05 m): every point goes into the map.
        assert np.hypot(radial, axial).min() > 0.2, cylinder["name"]
    return cloud_message(stamp, "camera", grid)


def answer_to(arm, pose):
    """The node's answer to a valid joint state: every cylinder placed, at the stamp asked. Asked again until
    answered: a mutated joint state may be valid but stamped years ahead (a flipped bit), and the node then drops
    the real ones, older, until node.joint_state_timeout passes with nothing newer (docs/faults.md)."""
    answer = arm.ask(pose, keep_asking=True)
    assert answer.header.frame_id == "world" and len(answer.cylinders) == len(CYLINDERS), answer
    assert all(c.status != CylinderDistance.NO_POSE for c in answer.cylinders), answer
    return answer


def save_block(block, directory):
    """Writes the samples since the last answer to files, for the failure report."""
    lines = []
    for index, topic, what, data in block:
        path = directory / f"hostile-{index:05d}-{topic.strip('/').replace('/', '_')}.bin"
        path.write_bytes(data)
        lines.append(f"{path} ({what}, {len(data)} bytes)")
    return "samples since the last answer:\n" + "\n".join(lines)


class Storm:
    """The node, the rclpy script that streamed the garbage at it, and what was sent."""

    def __init__(self, ros, node, arm, reports, publishers, directory):
        self.ros, self.node, self.arm, self.reports, self.publishers = ros, node, arm, reports, publishers
        self.directory = directory
        self.hostile = Hostile(SEED)
        self.answered = None  # the last answer to a valid joint state

    def run(self):
        ros, arm, hostile = self.ros, self.arm, self.hostile
        first = self.answered = answer_to(arm, HOME)
        for topic, publisher in self.publishers.items():
            ros.spin_until(lambda: publisher.get_subscription_count() > 0, f"the node's subscription of {topic}")
        ros.spin_until(lambda: latest_status(self.reports), "the node's /diagnostics")
        # The camera, latched before any garbage: a cloud stamped at a joint state the node answered reaches the
        # decoding of its points. No mutated transform names `camera` (see base_tf).
        self.publishers["/tf_static"].publish(static_transform("world", "camera", first.header.stamp, CAMERA_AT,
                                                               LOOKING_DOWN))
        block = []
        for index in range(len(hostile.kinds)):
            _kind, topic, data, what = hostile.sample(index, self.answered.header.stamp)
            block.append((index, topic, what, data))
            try:
                self.publishers[topic].publish(data)
            except Exception as e:  # noqa: BLE001 - what rclpy refuses to send is reported, not sent
                hostile.refused.append((what, repr(e)))
                continue
            hostile.sent[topic] += 1
            if what == "invalid joint_states":
                hostile.invalid_joint_states += 1
            if len(block) == BLOCK or index == len(hostile.kinds) - 1:
                # A valid joint state with a fresh stamp: the node must answer it, at its stamp.
                try:
                    self.answered = answer_to(arm, POSES[index // BLOCK % len(POSES)])
                except AssertionError as e:
                    raise AssertionError(f"{e}\n{save_block(block, self.directory)}") from e
                if not self.node.running():
                    raise AssertionError(f"the node exited ({self.node.proc.returncode}) during samples "
                                         f"{block[0][0]}..{block[-1][0]}\n{save_block(block, self.directory)}\n"
                                         f"{self.node.output()}")
                block = []
        assert sum(hostile.sent.values()) + len(hostile.refused) == 10_000
        # rmw_fastrtps sends whatever bytes it is given, even none: every sample went out.
        assert not hostile.refused, hostile.refused
        # A valid cloud after the garbage, stamped at the last answered joint state, in the camera latched at the
        # start; the last cloud sent, and the only one with FINAL_POINTS points (see test_a_valid_cloud_...).
        # The counts before it, for telling what became of it.
        self.ros.poll(lambda: None, 1.5)
        self.before_final = diagnostics_values(latest_status(self.reports))
        self.publishers["clouds"].publish(final_cloud(self.answered.header.stamp))
        hostile.sent["clouds"] += 1


@pytest.fixture(scope="module")
def storm(odt_bin, tmp_path_factory):
    """The shipped node with a cloud topic (reliable), after the 10,000 samples and the final valid cloud; still
    running. Stopped at the end: it must exit 0 on SIGTERM."""
    started = time.monotonic()
    directory = tmp_path_factory.mktemp("hostile")
    ros = Ros("hostile_publisher")
    try:
        arm = Arm(ros)
        reports = ros.collect(DiagnosticArray, "/diagnostics", 10)
        reliable = dict(reliability=ReliabilityPolicy.RELIABLE)
        static = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL, **reliable)
        publishers = {
            "joint_states": arm.publisher,  # the valid questions and the mutated joint states: one writer
            "clouds": ros.node.create_publisher(PointCloud2, CLOUD_TOPIC, QoSProfile(depth=100, **reliable)),
            "/tf": ros.node.create_publisher(TFMessage, "/tf", QoSProfile(depth=100, **reliable)),
            "/tf_static": ros.node.create_publisher(TFMessage, "/tf_static", static),
        }
        node = OdtNode(odt_bin, directory / "odt.log", SHIPPED_PARAMS,
                       ["-p", f"clouds.topics:=[{CLOUD_TOPIC}]", "-p", "clouds.reliable:=true"], service_mapping=None)
        ros.processes.append(node)
        try:
            storm = Storm(ros, node, arm, reports, publishers, directory)
            storm.run()
            print(f"\n10,000 hostile samples sent and answered between in {time.monotonic() - started:.1f} s")
            yield storm
        finally:
            ros.processes.remove(node)
            code = node.stop()
            assert code == 0, f"odt exited {code}:\n{node.output()}"
    finally:
        ros.close()
        print(f"\nhostile samples module: {time.monotonic() - started:.1f} s")


# ---------------------------------------------------------------- the tests


def test_under_10000_hostile_samples_the_node_answers_counts_every_drop_and_never_exits(storm):
    ros, arm, hostile, reports = storm.ros, storm.arm, storm.hostile, storm.reports
    # Still answering; the first report made after that answer has counted every joint state sent (the
    # refused transforms at the end of /tf_static are counted by then too, or soon after).
    answer_to(arm, HOME)
    after_ns = time.time_ns()

    def counted(status, stamp_ns):
        return stamp_ns > after_ns and int(diagnostics_values(status)["bad_transforms"]) >= TF_TAIL

    status = ros.poll(lambda: latest_status(reports, counted), TIMEOUT)
    if status is None:
        ros.fail(f"no report after the last answer with {TF_TAIL} refused transforms within {TIMEOUT} s; last "
                 f"report: {diagnostics_values(latest_status(reports))}")
    values = {k: int(v) for k, v in diagnostics_values(status).items() if v.isdigit()}
    assert storm.node.running()

    # Joint states. N samples went out on the arm's one writer (mutated and valid), DDS sequence numbers 1..N;
    # the first and the last were answered (so taken and decoded). The node counts in `received` every sample it
    # took, decodable or not, and follows the sequence numbers of the decodable ones only: `lost` adds every gap
    # between two decodable samples. So every sequence number from the first one decoded to the last (N) is
    # counted once (received, or lost), except the undecodable samples taken, which are counted twice (received,
    # and lost in the gap around them); and each undecodable sample taken is dropped. Whatever DDS lost on the way
    # or pushed out of the node's 100-deep reader is a gap, so lost. The samples before the first decoded one are
    # the only ones it cannot count: at most those sent before the first answer (Arm.maybe_unseen). Hence
    #   N - maybe_unseen <= received + lost <= N + dropped,
    # and received <= N (nothing counted that was not sent).
    n = arm.sent + hostile.sent["joint_states"]
    received, lost = values["joint_states_received"], values["joint_states_lost"]
    dropped, skipped = values["joint_states_dropped"], values["joint_states_skipped"]
    assert n - arm.maybe_unseen <= received + lost <= n + dropped, (n, arm.maybe_unseen, values)
    assert received <= n, (n, values)
    # Every joint state taken is exactly one of: dropped (undecodable, or decoded and refused), skipped (used,
    # superseded in its batch) or answered. An answer is one publication of distances (sent, or refused by a
    # full window); the others are the republications after each map change (map_revision - 1 of them: every
    # change came after the first answer, as a cloud needs a joint state at its stamp, and no map was cleared).
    answers = values["distances_published"] + values["distances_not_sent"] - (values["map_revision"] - 1)
    assert received == dropped + skipped + answers, values
    # The decodable invalid joint states taken were all dropped: at most N - received of them were not taken.
    assert dropped >= hostile.invalid_joint_states - (n - received), (hostile.invalid_joint_states, values)
    assert answers >= len(hostile.kinds) // BLOCK + 2, values  # at least the 102 valid questions, each answered

    # Clouds. `received` counts every cloud the sensing thread took; each ends as exactly one of integrated,
    # skipped (superseded), dropped (undecodable or malformed), without transform or without joint state, or is
    # the one that waits for its transform or joint state (at most one). Clouds pushed out of the node's 2-deep
    # reader are counted nowhere (the node does not follow their sequence numbers), so of the clouds sent only
    # received <= sent is promised.
    outcomes = sum(values[f"clouds_{k}"] for k in
                   ("integrated", "skipped", "dropped", "without_transform", "without_joint_state"))
    assert 0 <= values["clouds_received"] - outcomes <= 1, values
    assert 1 <= values["clouds_received"] <= hostile.sent["clouds"], (hostile.sent, values)
    assert values["clouds_dropped"] >= 1, values  # the decoder met undecodable and malformed clouds
    # Transforms: the TF_TAIL refused ones at least (more among the mutated ones that decoded).
    assert values["bad_transforms"] >= TF_TAIL, values
    print(f"\nsent {hostile.sent}, of which {hostile.invalid_joint_states} decodable invalid joint states; "
          f"valid questions {arm.sent} (maybe unseen {arm.maybe_unseen}); node: {values}")


@pytest.mark.xfail(strict=True, reason="finding (RustDDS 0.15's reliable reader): after an empty serialized payload "
                   "from a writer on the reliable cloud topic, the node receives no more clouds from that writer; "
                   "the same storm with a best-effort reader (clouds.reliable false), or without the empty payloads, "
                   "or the final cloud from a new writer: integrated")
def test_a_valid_cloud_after_the_hostile_samples_is_integrated(storm):
    """The final cloud (a valid one, stamped at an answered joint state, in the camera latched at the start) goes
    into the map: the sensing thread survived the garbage and its map still takes clouds. It is the only cloud
    with FINAL_POINTS points, so `last_cloud_points` saying FINAL_POINTS means it was the last one integrated."""
    def integrated(status, _stamp_ns):
        return diagnostics_values(status)["last_cloud_points"] == str(FINAL_POINTS)

    status = storm.ros.poll(lambda: latest_status(storm.reports, integrated), TIMEOUT)
    if status is None:
        after = diagnostics_values(latest_status(storm.reports))
        changed = {k: (storm.before_final.get(k), v) for k, v in after.items()
                   if k.startswith("clouds_") and storm.before_final.get(k) != v}
        pytest.fail(f"not integrated within {TIMEOUT} s; the cloud counts before it and after: {changed}\n"
                    f"{after}\n{storm.node.output()[-4000:]}")
