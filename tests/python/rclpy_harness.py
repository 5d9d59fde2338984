"""The real rclpy (ROS 2 Jazzy, on its default middleware rmw_fastrtps_cpp) as an ODT user's test script uses it:
one context, one node, an executor spun by the caller; publishers, subscriptions and service clients. The tests
start `odt run` as a user starts it, without `node.service_mapping` (node_harness.OdtNode with
`service_mapping=None`), so the services are carried as rmw_fastrtps expects (the node's default). Every user runs inside tests/netns-run: Ros refuses DDS anywhere else (ros_wire's guard)."""
import array
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from odt_msgs.msg import DistanceArray
from rcl_interfaces.msg import Log
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

import ros_wire
from node_harness import TIMEOUT

# A joint state not answered within this is sent again (with a new stamp): discovery is asymmetric, the node's
# writer may match this process's reader after this process's writer matched the node's reader, and a volatile
# writer never resends what it wrote before.
AGAIN_AFTER = 2.0
# A service request is reliable: one the server drops because it has not yet discovered the client is repaired at
# the client's next heartbeat (3 s in Fast DDS). Asking again sooner would only duplicate requests that do things.
REQUEST_AGAIN_AFTER = 5.0
# What rcl's /rosout publishers offer (reliable, transient local): a reader asking for it gets the last line a
# node logged before the reader was discovered.
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
# What tf2_ros's StaticTransformBroadcaster offers: the latched static transforms.
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


def joined(namespace, name):
    """`name` under `namespace` ("/" or "/ns"), as rcl resolves a relative name."""
    return f"{namespace.rstrip('/')}/{name}"


class Ros:
    """One rclpy context with one node and its executor; the node collects /rosout from the start, so that a
    node started afterwards is heard from its first line."""

    def __init__(self, name="odt_user_test"):
        ros_wire.require_loopback_only()
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.processes = []  # whose output a failure shows
        self._clients = {}
        self.requests_sent = {}
        self.rosout = self.collect(Log, "/rosout", ROSOUT_QOS)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    def fail(self, what):
        logs = "\n".join(f"--- {p.log_path.name} ({' '.join(p.args)}):\n{p.output()}" for p in self.processes)
        raise AssertionError(f"{what}\n{logs}")

    def collect(self, msg_type, topic, qos=100):
        """A subscription whose messages are appended, in order of arrival, to the list returned."""
        got = []
        self.node.create_subscription(msg_type, topic, got.append, qos)
        return got

    def poll(self, condition, timeout):
        """Spins until `condition()` is true and returns its value, or None after `timeout` s."""
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value or time.monotonic() > deadline:
                return value or None
            self.executor.spin_once(timeout_sec=0.05)

    def spin_until(self, condition, what, timeout=TIMEOUT):
        """As poll, but giving up is a failure that names `what` and shows the started processes' output."""
        value = self.poll(condition, timeout)
        if value is None:
            self.fail(f"gave up after {timeout} s waiting for {what}")
        return value

    def client(self, srv_type, service):
        """This node's client of `service` (one per service). Create it early: a request sent before the server
        has discovered the client waits for the client's next heartbeat (3 s in Fast DDS) to be repaired."""
        if service not in self._clients:
            self._clients[service] = self.node.create_client(srv_type, service)
        return self._clients[service]

    def call(self, srv_type, service, request, timeout=TIMEOUT):
        """The reply to `request` from `service`. The request is sent again when no reply came within
        REQUEST_AGAIN_AFTER s (a reply is lost if the server's reply writer had not yet matched this client);
        `requests_sent[service]` counts every request, so that a caller can account for a repeated one."""
        client = self.client(srv_type, service)
        deadline = time.monotonic() + timeout
        if not client.wait_for_service(timeout_sec=timeout):
            self.fail(f"{service} not available within {timeout} s")
        sent = []
        while True:
            sent.append(client.call_async(request))
            self.requests_sent[service] = self.requests_sent.get(service, 0) + 1
            self.executor.spin_until_future_complete(sent[-1], timeout_sec=REQUEST_AGAIN_AFTER)
            done = [f for f in sent if f.done()]
            if done:
                return done[0].result()
            if time.monotonic() > deadline:
                self.fail(f"no reply from {service} to {len(sent)} requests within {timeout} s")


class Arm:
    """A robot driver's joint-state publisher (on `topic`) for the node in `namespace`, and a subscription to that
    node's distances."""

    def __init__(self, ros, namespace="/", qos=10, topic="joint_states"):
        self.ros = ros
        self.publisher = ros.node.create_publisher(JointState, joined(namespace, topic), qos)
        self.answers = ros.collect(DistanceArray, joined(namespace, "distances"), 100)
        self.sent = 0  # joint states published, every one
        # Those sent before the first answer that were not answered: the node's reader may not have matched this
        # publisher yet, so it may never have seen them (and a sequence gap before its first sample is no loss).
        self.maybe_unseen = 0
        self._last_ns = 0
        self._answered = False

    def stamp(self):
        """The clock's time, later than every stamp this arm used: each question has a stamp of its own."""
        ns = max(self.ros.node.get_clock().now().nanoseconds, self._last_ns + 1)
        self._last_ns = ns
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)

    def send(self, positions, stamp=None):
        """Publishes `positions` (joint name -> value) and returns the stamp it carries."""
        stamp = stamp or self.stamp()
        self.publisher.publish(JointState(header=Header(stamp=stamp, frame_id="base_link"),
                                          name=list(positions), position=[float(v) for v in positions.values()]))
        self.sent += 1
        return stamp

    def ask(self, positions, timeout=TIMEOUT, keep_asking=False):
        """The node's answer to `positions`. Until this arm has been answered once (always, with `keep_asking`), a
        question not answered within AGAIN_AFTER s is asked again with a new stamp; after that a missing answer
        is a failure."""
        deadline = time.monotonic() + timeout
        asked = set()
        while True:
            stamp = self.send(positions)
            asked.add((stamp.sec, stamp.nanosec))
            left = deadline - time.monotonic()
            wait = left if self._answered and not keep_asking else min(left, AGAIN_AFTER)
            answer = self._first(lambda m: (m.header.stamp.sec, m.header.stamp.nanosec) in asked, wait)
            if answer is not None:
                if not self._answered:
                    self.maybe_unseen = len(asked) - 1
                self._answered = True
                return answer
            if (self._answered and not keep_asking) or time.monotonic() > deadline:
                self.ros.fail(f"no answer to the joint state(s) {sorted(asked)} within {timeout} s")

    def answer(self, predicate, what, timeout=TIMEOUT):
        """The first distances received that satisfy `predicate`."""
        return self.ros.spin_until(lambda: self._first(predicate, 0.0), f"distances: {what}", timeout)

    def _first(self, predicate, timeout):
        return self.ros.poll(lambda: next((m for m in self.answers if predicate(m)), None), max(timeout, 0.0))


def depth_cloud(points, stamp, frame_id, height, width):
    """An organized PointCloud2 as a depth camera's driver fills it: float32 x, y, z and a packed rgb (zero),
    16 bytes a point, row by row, NaN where the camera saw nothing."""
    cells = np.zeros(height * width, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<f4")])
    for i, axis in enumerate("xyz"):
        cells[axis] = points[:, i]
    fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, name in enumerate(["x", "y", "z", "rgb"])]
    cloud = PointCloud2(header=Header(stamp=stamp, frame_id=frame_id), height=height, width=width, fields=fields,
                        is_bigendian=False, point_step=16, row_step=16 * width, is_dense=False)
    cloud.data = array.array("B", cells.tobytes())
    return cloud


def static_transform(parent, child, stamp, translation, rotation_xyzw):
    """A TFMessage with one transform, as tf2_ros's StaticTransformBroadcaster sends it."""
    x, y, z = (float(v) for v in translation)
    qx, qy, qz, qw = (float(v) for v in rotation_xyzw)
    return TFMessage(transforms=[TransformStamped(
        header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
        transform=Transform(translation=Vector3(x=x, y=y, z=z), rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)))])
