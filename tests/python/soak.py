"""The node under a cell's steady load for a bounded time: 1 kHz joint states, 10 Hz 640x480 depth clouds (the PCL
scan, with /tf_static), a slow subscriber of `distances` (it takes one message a second) and a `~/save_map` every
10 s. Samples the node's resident memory every second and every answer's latency; returns them with the counters
at the end. Run inside tests/netns-run. `test_soak.py` runs it for 2 minutes; `bench/soak.py` for an hour.

The publishers and the slow subscriber are processes of their own (`python soak.py joints|clouds|slow ...`), so
that none waits for another's interpreter lock."""
import dataclasses
import json
import pathlib
import struct
import subprocess
import sys
import threading
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import ros_wire as w  # noqa: E402
from cyclonedds.core import Listener  # noqa: E402
from node_harness import SHIPPED_JOINTS, Client, OdtNode, diagnostics_values  # noqa: E402

CLOUD_TOPIC = "/soak/points"
# The camera above the cell's table, looking down (optical z along world -z): the scan's table and mug below it.
CAMERA_AT = (1.6, 0.0, 2.2)
LOOKING_DOWN = (1.0, 0.0, 0.0, 0.0)  # 180 degrees about x (x, y, z, w)


def overlay(path):
    """A params file over the shipped one: the cloud topic (best effort, as camera drivers publish)."""
    path.write_text("/**:\n  ros__parameters:\n    clouds:\n"
                    f"      topics: [{CLOUD_TOPIC}]\n      wait: 0.5\n      max_map_age: 5.0\n")
    return path


@dataclasses.dataclass
class SoakReport:
    seconds: float
    rss_kib: list            # (seconds since start, VmRSS KiB), one a second
    answers: list            # (seconds since start, the node's latency field s), one per answer
    answered_stamps: int     # distinct joint-state stamps answered
    joints_sent: int
    clouds_sent: int
    saves: list              # (seconds since start, success, message)
    slow_taken: int          # messages the slow subscriber took
    counters: dict           # the last /diagnostics values
    log: str

    def per_minute(self):
        """(minute, answers, p50 ms, p99 ms, RSS MiB at its end) for each whole minute."""
        rows = []
        for minute in range(int(self.seconds // 60)):
            lat = sorted(l for t, l in self.answers if minute * 60 <= t < (minute + 1) * 60)
            rss = [kib for t, kib in self.rss_kib if t < (minute + 1) * 60]
            if lat:
                rows.append((minute, len(lat), 1e3 * lat[len(lat) // 2], 1e3 * lat[int(0.99 * (len(lat) - 1))],
                             rss[-1] / 1024 if rss else float("nan")))
        return rows


def rss_kib(pid):
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for {pid}")


def helper(role, *args):
    """One of this module's publisher or subscriber processes; it prints 'ready' once matched."""
    proc = subprocess.Popen([sys.executable, __file__, role, *map(str, args)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    if line != "ready":
        proc.kill()
        raise RuntimeError(f"soak helper {role}: {line!r}")
    return proc


def finish(proc):
    """Closes a helper's stdin (its signal to stop) and returns what it printed last (a JSON object)."""
    out, _ = proc.communicate(input="", timeout=60)
    return json.loads(out.strip().splitlines()[-1])


def run(odt_bin, workdir, scan, seconds, joint_rate=1000.0, cloud_rate=10.0, save_every=10.0):
    """Runs the soak for `seconds` and returns a SoakReport."""
    workdir = pathlib.Path(workdir)
    node = OdtNode(odt_bin, workdir / "soak-node.log", ros_args=["--params-file", overlay(workdir / "soak.yaml")],
                   service_mapping="cyclonedds")
    dds = w.Dds()
    answers, stamps = [], set()
    lock = threading.Lock()
    start = time.monotonic()

    class Answers(Listener):
        def on_data_available(self, reader):
            now = time.monotonic() - start
            for m in reader.take(N=10_000):
                if not isinstance(m, w.InvalidSample):
                    with lock:
                        answers.append((now, m.latency))
                        stamps.add((m.header.stamp.sec, m.header.stamp.nanosec))

    listener = w.reader(dds, w.topic_name("/distances"), w.DistanceArray, depth=10_000, listener=Answers())
    diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=100)
    saver = w.ServiceClient(dds, "/odt/save_map", w.SaveMap_Request, w.SaveMap_Response)
    Client(dds).wait_for_node()
    w.wait_matched(listener)
    w.wait_matched(diagnostics)
    saver.wait_for_service()
    slow = helper("slow")
    clouds = helper("clouds", scan, cloud_rate)
    joints = helper("joints", joint_rate)
    start = time.monotonic()
    rss, saves = [], []
    next_save = save_every
    try:
        while (elapsed := time.monotonic() - start) < seconds:
            rss.append((elapsed, rss_kib(node.proc.pid)))
            if elapsed >= next_save:
                next_save += save_every
                path = workdir / f"soak-{len(saves) % 2}.bt"
                try:
                    reply = saver.call(str(path), timeout=10.0)
                    saves.append((elapsed, reply.success, reply.message))
                except TimeoutError:
                    saves.append((elapsed, False, "no reply within 10 s"))
            time.sleep(max(0.0, start + len(rss) - time.monotonic()))
        joints_sent = finish(joints)["sent"]
        clouds_sent = finish(clouds)["sent"]
        slow_taken = finish(slow)["taken"]
        # Every joint state sent has reached the node or is counted lost (a gap in the sequence numbers).
        deadline = time.monotonic() + 30
        counters = {}
        while time.monotonic() < deadline:
            got = [d for d in diagnostics.take(N=100) if not isinstance(d, w.InvalidSample)]
            if got:
                counters = diagnostics_values(got[-1].status[0])
                if int(counters["joint_states_received"]) + int(counters["joint_states_lost"]) >= joints_sent:
                    break
            time.sleep(0.2)
        time.sleep(0.5)  # the last answers on their way
    finally:
        for proc in (joints, clouds, slow):
            if proc.poll() is None:
                proc.kill()
        rc = node.stop()
    if rc != 0:
        raise RuntimeError(f"the node exited {rc}:\n{node.output()[-3000:]}")
    with lock:
        return SoakReport(seconds, rss, list(answers), len(stamps), joints_sent, clouds_sent, saves, slow_taken,
                          counters, node.output())


# ---------------------------------------------------------------- the helper processes


def stdin_closed():
    import select
    return bool(select.select([sys.stdin], [], [], 0)[0])


def paced(rate, send, burst=1):
    """Calls `send` `rate` times a second until stdin closes, `burst` calls between two looks at the clock (a
    late start catches up); returns how many calls it made."""
    period, sent, start = 1.0 / rate, 0, time.perf_counter()
    while not stdin_closed():
        for _ in range(burst):
            send()
        sent += burst
        delay = start + sent * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    return sent


def joints_role(rate):
    """Joint states at `rate` Hz, stamped with the wall clock, the arm sweeping slowly within its limits."""
    import math
    dds = w.Dds()
    writer = w.writer(dds, w.topic_name("/joint_states"), w.JointState, reliable=True, depth=100)
    w.wait_matched(writer, 30)
    print("ready", flush=True)
    start = time.perf_counter()

    def send():
        a = 0.4 * math.sin(0.5 * (time.perf_counter() - start))
        now = time.time_ns()
        writer.write(w.JointState(header=w.Header(stamp=w.Time(sec=now // 10**9, nanosec=now % 10**9)),
                                  name=list(SHIPPED_JOINTS), position=[a, -0.6 + 0.3 * a, 0.5, a, 0.4, 0.0]))

    print(json.dumps({"sent": paced(rate, send, burst=10)}), flush=True)


def clouds_role(scan, rate):
    """The PCL scan (640x480, float32 x, y, z and rgb) at `rate` Hz: serialised once, its stamp patched, written
    as bytes (Python could not serialise 5 MB ten times a second); the camera on /tf_static."""
    import numpy as np

    import cloud_reference as cr
    from cyclonedds._clayer import ddspy_write
    from octomap_reference import read_scan

    dds = w.Dds()
    tf_static = w.writer(dds, w.topic_name("/tf_static"), w.TFMessage, depth=10, transient_local=True)
    tf_static.write(cr.tf_message([("world", "soak_camera", w.Time(sec=0, nanosec=0), CAMERA_AT, LOOKING_DOWN)]))
    points = read_scan(scan)
    rgb = cr.pack_rgb(np.full(len(points), 200), np.full(len(points), 100), np.full(len(points), 50))
    cloud = cr.pointcloud2(points, header=w.Header(frame_id="soak_camera"), organized_shape=(480, 640),
                           extra_fields=[("rgb", "f4", rgb)])
    data = bytearray(cloud.serialize(use_version_2=False))
    data.extend(bytes(-len(data) % 4))
    writer = w.writer(dds, w.topic_name(CLOUD_TOPIC), w.PointCloud2, reliable=False, depth=2)
    w.wait_matched(writer, 30)
    print("ready", flush=True)

    def send():
        now = time.time_ns()
        struct.pack_into("<iI", data, 4, now // 10**9, now % 10**9)  # header.stamp after the encapsulation
        ddspy_write(writer._ref, bytes(data))

    print(json.dumps({"sent": paced(float(rate), send)}), flush=True)


def slow_role():
    """A reliable subscriber of `distances` that takes one message a second."""
    dds = w.Dds()
    reader = w.reader(dds, w.topic_name("/distances"), w.DistanceArray, depth=10)
    w.wait_matched(reader, 30)
    print("ready", flush=True)
    taken = 0
    while not stdin_closed():
        taken += len([m for m in reader.take(N=1) if not isinstance(m, w.InvalidSample)])
        time.sleep(1.0)
    print(json.dumps({"taken": taken}), flush=True)


if __name__ == "__main__":
    role, args = sys.argv[1], sys.argv[2:]
    {"joints": lambda: joints_role(float(args[0])), "clouds": lambda: clouds_role(args[0], args[1]),
     "slow": slow_role}[role]()
