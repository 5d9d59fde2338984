"""The real `odt run` node in a child process, and a Cyclone DDS client that plays the rclpy test script:
publishes joint states, collects what the node publishes, calls its save_map service, reads its diagnostics.
Used by the node tests and the latency benchmark; every user runs inside tests/netns-run (ros_wire refuses
DDS anywhere else)."""
import itertools
import os
import pathlib
import signal
import subprocess
import time

import ros_wire as w

REPO = pathlib.Path(__file__).resolve().parents[2]
SHIPPED_PARAMS = REPO / "config" / "params.yaml"
SHIPPED_URDF = REPO / "config" / "robots" / "kr210" / "kr210.urdf"
SHIPPED_DESCRIPTION = REPO / "config" / "robots" / "kr210" / "kr210.xml"
SHIPPED_JOINTS = [f"joint_{i}" for i in range(1, 7)]
TIMEOUT = 30.0  # s; only for giving up, never an assertion about speed


def shipped_thresholds():
    """The shipped params file's constant safety thresholds, read here with ruamel.yaml (rosbags' YAML):
    (warning, stop) for every cylinder, and {name: (warning, stop)} for those with their own."""
    from ruamel.yaml import YAML
    safety = YAML(typ="safe").load(SHIPPED_PARAMS.read_text())["/**"]["ros__parameters"]["safety"]
    default = (safety["warning_distance"], safety["stop_distance"])
    own = {name: (safety["cylinders"][name]["warning_distance"], safety["cylinders"][name]["stop_distance"])
           for name in safety["cylinders"]["names"]}
    return default, own


class LoggedProcess:
    """A child process (any command line) with its output kept in a log file, run without the caller's
    ROS_* variables (plus those of `env`)."""

    def __init__(self, args, log_path, env=None, cwd=None):
        self.args = [str(a) for a in args]
        self.log_path = pathlib.Path(log_path)
        self._log = open(self.log_path, "w")
        full_env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
        full_env.update(env or {})
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT, env=full_env,
                                     cwd=cwd)

    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def running(self):
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGTERM, timeout=TIMEOUT):
        """Sends `sig` and returns the exit code (killing the process if it does not exit in `timeout` s)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                raise AssertionError(f"{' '.join(self.args)} did not exit on {sig!r}:\n{self.output()}")
        self._log.close()
        return self.proc.returncode


class OdtNode(LoggedProcess):
    """`odt run`, its output kept in a log file. By default with the service mapping of the Cyclone DDS clients
    (rmw_cyclonedds's); `service_mapping=None` leaves the node's own default (fastrtps), as rclpy users on
    rmw_fastrtps_cpp start it (then only the caller's --ros-args are given)."""

    def __init__(self, odt_bin, log_path, params_file=SHIPPED_PARAMS, ros_args=(), env=None,
                 service_mapping="cyclonedds"):
        if service_mapping is not None:
            ros_args = ["-p", f"node.service_mapping:={service_mapping}", *ros_args]
        ros_args = ["--ros-args", *ros_args] if ros_args else []
        super().__init__([odt_bin, "run", "--params-file", params_file, *ros_args], log_path, env)


class Client:
    """Joint states to the node, its distances (and whatever else is asked for) back."""

    def __init__(self, dds, joint_states="/joint_states", distances="/distances", reliable=True):
        self.dds = dds
        self.joint_writer = w.writer(dds, w.topic_name(joint_states), w.JointState, reliable=reliable)
        self.distance_reader = w.reader(dds, w.topic_name(distances), w.DistanceArray, depth=1000)
        self.taken = []
        self.sent = 0  # joint states written, every one (a question asked again counts again)
        self._answered = False

    def wait_for_node(self, timeout=TIMEOUT):
        w.wait_matched(self.joint_writer, timeout)
        w.wait_matched(self.distance_reader, timeout)

    # Shared by every client of the process: the node drops a joint state stamped before the newest of its joints.
    _stamps = itertools.count(1)

    def next_stamp(self):
        """A stamp no earlier message of this process used: (sec, nanosec)."""
        stamp = next(Client._stamps)
        return w.Time(sec=1_000 + stamp, nanosec=stamp * 1_000)

    def send(self, names, positions, stamp=None, velocity=(), effort=()):
        stamp = stamp or self.next_stamp()
        self.sent += 1
        self.joint_writer.write(w.JointState(header=w.Header(stamp=stamp, frame_id="base_link"),
                                             name=list(names), position=list(positions),
                                             velocity=list(velocity), effort=list(effort)))
        return stamp

    def answer(self, stamp, timeout=TIMEOUT):
        """The DistanceArray whose header carries `stamp`; every message taken on the way is kept in
        `self.taken`, in the order of arrival."""
        return self._answer_to_any([stamp], timeout)

    def _answer_to_any(self, stamps, timeout):
        got = w.take_until(self.distance_reader,
                           lambda s: any(m.header.stamp in stamps for m in s), timeout)
        self.taken.extend(got)
        self._answered = True
        return next(m for m in got if m.header.stamp in stamps)

    def ask(self, names, positions, timeout=TIMEOUT, again_after=2.0):
        """Sends a joint state and returns the node's answer to it. Until the node has answered this
        client once, a question not answered within `again_after` s is sent again with a new stamp:
        matching is not symmetric, the node's writer can match this client's reader after the reader
        matched it, and a volatile writer does not resend what it wrote before. After a first answer a
        missing one is a failure (`timeout`); `self.sent` counts every message sent."""
        deadline = time.monotonic() + timeout
        asked = []
        while True:
            asked.append(self.send(names, positions))
            left = deadline - time.monotonic()
            wait = left if self._answered else min(left, again_after)
            try:
                return self._answer_to_any(asked, max(wait, 0.0))
            except TimeoutError:
                if self._answered or time.monotonic() >= deadline:
                    raise

    def ask_with(self, reader, stamp_of, names, positions, tries=10):
        """Asks until `reader` (another of the node's outputs, e.g. its markers) carries a sample whose
        `stamp_of(sample)` is the stamp of an answered message; returns that message and that sample.
        Asking again is needed because matching is not symmetric: the node's writer can match `reader`
        after the first answer was written, and a volatile writer does not resend it."""
        asked = {}
        for _ in range(tries):
            message = self.ask(names, positions)
            asked[(message.header.stamp.sec, message.header.stamp.nanosec)] = message

            def key(sample):
                return stamp_of(sample).sec, stamp_of(sample).nanosec

            try:
                got = w.take_until(reader, lambda s: any(key(m) in asked for m in s), timeout=2.0)
            except TimeoutError:
                continue
            sample = next(m for m in got if key(m) in asked)
            return asked[key(sample)], sample
        raise TimeoutError(f"{reader.topic.name}: nothing for any of {tries} answered messages")

    def drain(self):
        """Takes what has arrived (kept in `self.taken` too)."""
        got = [s for s in self.distance_reader.take(N=100_000) if not isinstance(s, w.InvalidSample)]
        self.taken.extend(got)
        return got


def save_map(dds, service, path):
    """Calls the node's save_map service (`service`, its full name) for `path`; returns the reply."""
    client = w.ServiceClient(dds, service, w.SaveMap_Request, w.SaveMap_Response)
    return client.call(str(path), timeout=TIMEOUT)


def diagnostics_values(status):
    """A DiagnosticStatus's key/value pairs as a dict."""
    return {kv.key: kv.value for kv in status.values}


def wait_until(predicate, timeout=TIMEOUT, step=0.05):
    """Polls `predicate` until true (returns its value) or raises TimeoutError."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met")
        time.sleep(step)
