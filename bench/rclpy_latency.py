#!/usr/bin/env python3
"""Joint state -> distances as an rclpy user gets them: a joint state published by rclpy, the DistanceArray
received by rclpy, both on rmw_fastrtps_cpp with its default transports, beside an rclpy echo node (JointState
in, JointState out, a process of its own: what a user's own relay node costs), in the same run. Run it inside the
tests' loopback-only network namespace with the tests' venv (the ros-jazzy-* wheels, odt_msgs):

    tests/netns-run target/test-venv/bin/python bench/rclpy_latency.py [--rates 100,500,1000] [--runs 5]
        [--seconds 5] [--odt target/release/odt] [--out target/bench/rclpy_latency.json]

The node is `odt run` on the shipped params (the shipped arm in its cell). For each rate and run, ODT and the
echo take turns (interleaved): the process under test is started, asked until it answers (discovery), then
joint states are published at the rate for --seconds, each stamped in header.stamp with its send time
(CLOCK_MONOTONIC) by an rclpy timer, in one thread with the subscriptions (a SingleThreadedExecutor, as a user's
script spins); the round trip of an answer is its arrival in the client's subscription callback minus the send
time of the stamp it carries. Reported per rate: the medians over the runs of each run's p50 and p99, and
the joint states answered, and ODT's own part (its `latency` field: from the joint state's arrival in
the node to the publication). ODT answers joint states that arrive together once, at the last one (the others are
skipped, and counted); the echo answers each."""
import argparse
import json
import os
import pathlib
import signal
import statistics
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO / "tests" / "python"))

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from odt_msgs.msg import DistanceArray  # noqa: E402

import ros_wire  # noqa: E402

JOINTS = [f"joint_{i}" for i in range(1, 7)]
# The README's configuration: the flange near the cell's structure, so cylinders have distances to compute.
POSITIONS = [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]
ECHO = '''
import rclpy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("joint_state_echo")
echo = node.create_publisher(JointState, "/joint_states_echo", 10)
node.create_subscription(JointState, "/joint_states", echo.publish, 10)
rclpy.spin(node)
'''


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


class Client:
    """The user's rclpy side, as a script writes it: one node, one executor spun in the script's thread, a timer
    that publishes joint states, subscriptions that note when each answer arrives, by the stamp it carries."""

    def __init__(self):
        rclpy.init()
        self.node = rclpy.create_node("latency_client")
        self.publisher = self.node.create_publisher(JointState, "/joint_states", 10)
        self.arrivals = {}
        self.node_latency = {}  # ODT's own part: its `latency` field, ms
        self.node.create_subscription(DistanceArray, "/distances", self.arrived, 10)
        self.node.create_subscription(JointState, "/joint_states_echo", self.arrived, 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown()

    def arrived(self, message):
        now = time.monotonic_ns()
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        self.arrivals.setdefault(stamp, now)
        if isinstance(message, DistanceArray):
            self.node_latency.setdefault(stamp, message.latency * 1e3)

    def send(self):
        """Publishes a joint state stamped with its send time (ns); returns the stamp."""
        message = JointState(name=JOINTS, position=POSITIONS)
        now = time.monotonic_ns()
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.publisher.publish(message)
        return now

    def spin_for(self, seconds, until=lambda: False):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not until():
            self.executor.spin_once(timeout_sec=0.01)

    def wait_answered(self, timeout=30.0):
        """Asks until the process under test answers (its subscription and publisher matched)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            stamp = self.send()
            self.spin_for(0.5, lambda: stamp in self.arrivals)
            if stamp in self.arrivals:
                return
        raise TimeoutError("no answer")

    def measure(self, rate, seconds):
        """Publishes from a timer at `rate` for `seconds`; (round trips in ms, ODT's own latencies in ms, sent,
        answered)."""
        self.spin_for(0.5)
        self.arrivals.clear()
        self.node_latency.clear()
        sent = []
        count = int(rate * seconds)

        def tick():
            if len(sent) < count:
                sent.append(self.send())

        timer = self.node.create_timer(1.0 / rate, tick)
        self.spin_for(seconds * 10, lambda: len(sent) >= count)
        timer.cancel()
        self.node.destroy_timer(timer)
        self.spin_for(1.0)  # the last answers
        trips = [(self.arrivals[s] - s) / 1e6 for s in sent if s in self.arrivals]
        return trips, [self.node_latency[s] for s in sent if s in self.node_latency], len(sent), len(trips)


def run_once(client, which, rate, seconds, odt, log_dir):
    if which == "odt":
        args = [odt, "run", "--params-file", str(REPO / "config" / "params.yaml")]
    else:
        args = [sys.executable, "-c", ECHO]
    log = open(log_dir / f"{which}.log", "w")
    process = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    try:
        client.wait_answered()
        trips, own, sent, answered = client.measure(rate, seconds)
    finally:
        # As ros2 launch stops its processes; one that does not exit is killed.
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        log.close()
    result = {"p50": percentile(trips, 0.5), "p99": percentile(trips, 0.99), "sent": sent, "answered": answered}
    if own:
        result.update(node_p50=percentile(own, 0.5), node_p99=percentile(own, 0.99))
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rates", default="100,500,1000")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--odt", default=str(REPO / "target" / "release" / "odt"))
    parser.add_argument("--out", default=str(REPO / "target" / "bench" / "rclpy_latency.json"))
    args = parser.parse_args()
    ros_wire.require_loopback_only()
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    client = Client()
    results = {}
    for rate in [int(r) for r in args.rates.split(",")]:
        runs = {"odt": [], "echo": []}
        for run in range(args.runs):
            for which in ("odt", "echo"):
                r = run_once(client, which, rate, args.seconds, args.odt, out.parent)
                runs[which].append(r)
                print(f"{rate} Hz run {run + 1} {which}: p50 {r['p50']:.3f} ms p99 {r['p99']:.3f} ms, "
                      f"answered {r['answered']}/{r['sent']}", flush=True)
        summary = {}
        for which, rs in runs.items():
            summary[which] = {
                "p50_ms": statistics.median(r["p50"] for r in rs),
                "p99_ms": statistics.median(r["p99"] for r in rs),
                "answered": sum(r["answered"] for r in rs),
                **({"node_p50_ms": statistics.median(r["node_p50"] for r in rs),
                    "node_p99_ms": statistics.median(r["node_p99"] for r in rs)} if which == "odt" else {}),
                "sent": sum(r["sent"] for r in rs),
                "runs": rs,
            }
        o, e = summary["odt"], summary["echo"]
        print(f"{rate} Hz median of {args.runs}: ODT p50 {o['p50_ms']:.3f} / p99 {o['p99_ms']:.3f} ms "
              f"(node {o['node_p50_ms']:.3f} / {o['node_p99_ms']:.3f} ms), "
              f"answered {o['answered']}/{o['sent']}; echo p50 {e['p50_ms']:.3f} / p99 {e['p99_ms']:.3f} ms, "
              f"answered {e['answered']}/{e['sent']}; ratio p50 {o['p50_ms'] / e['p50_ms']:.2f}, "
              f"p99 {o['p99_ms'] / e['p99_ms']:.2f}", flush=True)
        results[rate] = summary
    out.write_text(json.dumps({"machine": os.uname().release, "cpus": os.cpu_count(), "results": results},
                              indent=1))
    print(f"wrote {out}")
    client.close()


if __name__ == "__main__":
    main()
