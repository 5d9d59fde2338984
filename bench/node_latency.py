#!/usr/bin/env python3
"""The node's joint state -> distance latency on the shared bus scenario, beside a Cyclone-to-Cyclone echo in
the same run. Run it inside the tests' loopback-only network namespace, with the tests' venv (cyclonedds):

    tests/netns-run target/test-venv/bin/python bench/node_latency.py --scenario bus.scn \
        [--resolution 0.02] [--rates 100,1000] [--seconds 10] [--out target/bench]

The robot: every cylinder of the scenario's configurations on a floating chain of its own (x, y, z prismatic,
then yaw, pitch, roll revolute), so a joint state puts it exactly where the scenario does; the map: the
scenario's CAD samples inserted as hits (`odt map insert --hits-only`, as `odt-dev bench` and the OctoMap peer
build it). A cylinder whose half height changes between configurations keeps its largest. The trajectory runs through the configurations (joint values interpolated, 100 steps apart).

For each rate: `odt run` (release build) answers joint states published at that rate for --seconds; then a
Python Cyclone DDS echo process answers the same joint states with a DistanceArray of the same size (it only
copies the stamp). The client stamps each joint state, and a listener takes every answer as it arrives:
round trip = arrival - send (CLOCK_MONOTONIC, one process). Reported: the node's own `latency` field (arrival
at the node -> publication), the round trips of both, and how many joint states were answered."""
import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import threading
import time

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO / "tests" / "python"))

import ros_wire as w  # noqa: E402
from cyclonedds.core import Listener  # noqa: E402

STEPS = 100  # trajectory steps between two configurations
JOINTS = ("x", "y", "z", "yaw", "pitch", "roll")


def read_scenario(path):
    """(margin, configurations as lists of (radius, half height, quaternion wxyz, translation), CAD points)."""
    lines = iter(pathlib.Path(path).read_text().splitlines())
    margin, configs, cad = None, [], None
    for line in lines:
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        if tokens[0] == "margin":
            margin = float(tokens[1])
        elif tokens[0] == "config":
            cylinders = []
            for _ in range(int(tokens[2])):
                v = [float(x) for x in next(lines).split()[1:]]
                cylinders.append((v[0], v[1], v[2:6], v[6:9]))
            configs.append(cylinders)
        elif tokens[0] == "cad_points":
            cad = [next(lines) for _ in range(int(tokens[1]))]
            break
    return margin, configs, cad


def sensor_range(path):
    """The scenario's sensor max range, m (as the map benchmark and the OctoMap peer insert with it)."""
    with open(path) as f:
        for line in f:
            if line.startswith("sensor "):
                return float(line.split()[4])
    raise SystemExit(f"{path}: no sensor in the scenario")


def read_sensor(path):
    """The scenario's depth sensor: (origin, points (N, 3)) in the world frame."""
    import numpy as np
    with open(path) as f:
        for line in f:
            if line.startswith("sensor "):
                origin = np.array([float(v) for v in line.split()[1:4]])
                count = int(next(f).split()[1])
                points = np.loadtxt(f, max_rows=count)
                return origin, points
    raise SystemExit(f"{path}: no sensor in the scenario")


def rpy(q):
    """Roll, pitch, yaw of a unit quaternion (w, x, y, z) with R = Rz(yaw) Ry(pitch) Rx(roll)."""
    qw, qx, qy, qz = q
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    roll = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qz * qx))))
    yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def joint_values(config):
    values = []
    for _radius, _half, q, t in config:
        roll, pitch, yaw = rpy(q)
        values += [t[0], t[1], t[2], yaw, pitch, roll]
    return values


def trajectory(configs):
    """Joint values from each configuration to the next, angles the short way round."""
    points = [joint_values(c) for c in configs]
    steps = []
    for a, b in zip(points, points[1:] + points[:1]):
        delta = [(bj - aj) if i % 6 < 3 else math.remainder(bj - aj, 2 * math.pi)
                 for i, (aj, bj) in enumerate(zip(a, b))]
        steps += [[aj + d * k / STEPS for aj, d in zip(a, delta)] for k in range(STEPS)]
    return steps


def write_robot(out, configs):
    """A URDF with one floating chain per cylinder and the description of the cylinders."""
    # A robot's cylinders keep their sizes: where a configuration changes a half height (the scenario's
    # telescopic first cylinder), the largest one covers them all.
    if any([r for r, *_ in c] != [r for r, *_ in configs[0]] for c in configs):
        raise SystemExit("the scenario's configurations do not share their cylinders' radii")
    sizes = [(configs[0][i][0], max(c[i][1] for c in configs)) for i in range(len(configs[0]))]
    links = ['<link name="base"/>']
    joints = []
    for i in range(len(sizes)):
        parent = "base"
        for name, kind, axis in [("x", "prismatic", "1 0 0"), ("y", "prismatic", "0 1 0"),
                                 ("z", "prismatic", "0 0 1"), ("yaw", "revolute", "0 0 1"),
                                 ("pitch", "revolute", "0 1 0"), ("roll", "revolute", "1 0 0")]:
            child = f"c{i}_{name}" if name != "roll" else f"c{i}"
            links.append(f'<link name="{child}"/>')
            limit = 100.0 if kind == "prismatic" else 7.0
            joints.append(f'<joint name="c{i}_{name}" type="{kind}"><parent link="{parent}"/>'
                          f'<child link="{child}"/><axis xyz="{axis}"/>'
                          f'<limit lower="{-limit}" upper="{limit}" effort="0" velocity="1"/></joint>')
            parent = child
    urdf = out / "floating.urdf"
    urdf.write_text('<?xml version="1.0"?>\n<robot name="floating">\n' + "\n".join(links + joints) + "\n</robot>\n")
    cylinders = "\n".join(
        f'  <cylinder id="{i}" name="c{i}" half_height="{h!r}" radius="{r!r}"><frame id="{i}" name="c{i}"/></cylinder>'
        for i, (r, h) in enumerate(sizes))
    description = out / "floating.xml"
    description.write_text(f'<?xml version="1.0"?>\n<robot brand="bench" model="floating cylinders" '
                           f'root_frame="base">\n{cylinders}\n</robot>\n')
    return urdf, description


def write_map(args, out, cad):
    pcd = out / "bus_cad.pcd"
    with open(pcd, "w") as f:
        f.write("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n")
        f.write(f"WIDTH {len(cad)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(cad)}\nDATA ascii\n")
        f.write("\n".join(cad) + "\n")
    path = out / f"bus_{args.resolution}.ot"
    subprocess.run([args.odt, "map", "insert", "--hits-only", "--resolution", str(args.resolution),
                    "--pcd", str(pcd), "--out", str(path)], check=True, capture_output=True)
    return path


def cpu_model():
    for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return os.uname().machine


def percentile(values, p):
    ordered = sorted(values)
    return ordered[max(0, min(len(ordered) - 1, math.ceil(p * len(ordered)) - 1))] if ordered else math.nan


class Answers(Listener):
    """Takes every answer (a DistanceArray, or a SafetyState) as it arrives and notes when, and the node's
    own latency where the message carries one."""

    def __init__(self):
        super().__init__()
        self.arrived = {}
        self.latency = {}
        self.lock = threading.Lock()

    def on_data_available(self, reader):
        now = time.perf_counter()
        for sample in reader.take(N=1000):
            if isinstance(sample, w.InvalidSample):
                continue
            key = (sample.header.stamp.sec, sample.header.stamp.nanosec)
            with self.lock:
                # The answer to a joint state is the first with its stamp; a new map later publishes the
                # distances again under the same stamp (map_revision tells them apart). The safety timer's
                # verdicts carry the node's clock: they match no joint state.
                if key not in self.arrived:
                    self.arrived[key] = now
                    if hasattr(sample, "latency"):
                        self.latency[key] = sample.latency


def drive(dds, prefix, names, steps, rate, seconds, answer_topic, verdicts=None):
    """Publishes joint states at `rate` for `seconds`; returns (sent {stamp: time}, Answers). With `verdicts`
    (an Answers listener), the node's `safety` topic is read too, as a safety controller would."""
    answers = Answers()
    writer = w.writer(dds, w.topic_name(f"{prefix}joint_states"), w.JointState)
    reader = w.reader(dds, w.topic_name(answer_topic), w.DistanceArray, depth=1000, listener=answers)
    w.wait_matched(writer, 30)
    w.wait_matched(reader, 30)
    if verdicts is not None:
        safety = w.reader(dds, w.topic_name(f"{prefix}safety"), w.SafetyState, depth=1000, listener=verdicts)
        w.wait_matched(safety, 30)
    sent = {}
    period = 1.0 / rate
    count = int(rate * seconds)
    start = time.perf_counter() + 0.1
    for k in range(count):
        deadline = start + k * period
        delay = deadline - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        # Wall-clock stamps (unique at these rates): the node places a cloud with the joint state of its stamp.
        now = time.time_ns()
        stamp = w.Time(sec=now // 10**9, nanosec=now % 10**9)
        message = w.JointState(header=w.Header(stamp=stamp, frame_id="base"), name=names,
                               position=steps[k % len(steps)])
        sent[(stamp.sec, stamp.nanosec)] = time.perf_counter()
        writer.write(message)
    time.sleep(1.0)  # the last answers
    return sent, answers


def summary(sent, answers, node_latency=True, verdicts=None):
    with answers.lock:
        trips = [answers.arrived[k] - t for k, t in sent.items() if k in answers.arrived]
        latencies = [answers.latency[k] for k in sent if k in answers.latency]
    result = {"sent": len(sent), "answered": len(trips), "round_trip_p50_ms": 1e3 * percentile(trips, 0.5),
              "round_trip_p99_ms": 1e3 * percentile(trips, 0.99)}
    if verdicts is not None:
        with verdicts.lock:
            judged = [verdicts.arrived[k] - t for k, t in sent.items() if k in verdicts.arrived]
        result |= {"verdicts": len(judged), "verdict_round_trip_p50_ms": 1e3 * percentile(judged, 0.5),
                   "verdict_round_trip_p99_ms": 1e3 * percentile(judged, 0.99)}
    if node_latency:
        result |= {"node_latency_p50_ms": 1e3 * percentile(latencies, 0.5),
                   "node_latency_p99_ms": 1e3 * percentile(latencies, 0.99)}
    return result


def node_counters(diagnostics, total_sent):
    """The node's /diagnostics values once it has accounted for `total_sent` joint states."""
    def values(report):
        return {kv.key: kv.value for kv in report.status[0].values}

    def done(report):
        v = values(report)
        return int(v["joint_states_received"]) + int(v["joint_states_lost"]) >= total_sent

    reports = w.take_until(diagnostics, lambda got: any(done(d) for d in got), timeout=30)
    return values(next(d for d in reports if done(d)))


def cloud_publisher(args):
    """Publishes the scenario's depth cloud (640x480 points, float32 x, y, z, in the frame 'sensor' at the
    sensor origin) at --clouds Hz: serialised once, its stamp patched in place, written as bytes (Python
    could not serialise 4 MB ten times a second)."""
    import struct

    import numpy as np

    import cloud_reference as cr
    from cyclonedds._clayer import ddspy_write

    origin, points = read_sensor(args.scenario)
    dds = w.Dds()
    tf_static = w.writer(dds, w.topic_name("/tf_static"), w.TFMessage, depth=10, transient_local=True)
    tf_static.write(cr.tf_message([("world", "sensor", w.Time(sec=0, nanosec=0), tuple(origin),
                                    (0.0, 0.0, 0.0, 1.0))]))
    writer = w.writer(dds, w.topic_name("/bench/cloud"), w.PointCloud2, depth=2)
    cloud = cr.pointcloud2((points - origin).astype(np.float32), header=w.Header(frame_id="sensor"),
                           organized_shape=(480, 640))
    data = bytearray(cloud.serialize(use_version_2=False))
    data.extend(bytes(-len(data) % 4))
    w.wait_matched(writer, 30)
    print("ready", flush=True)
    period = 1.0 / args.clouds
    sent = 0
    start = time.perf_counter()
    while not select_ready(sys.stdin):
        now = time.time_ns()
        struct.pack_into("<iI", data, 4, now // 10**9, now % 10**9)  # header.stamp after encapsulation
        ddspy_write(writer._ref, bytes(data))
        sent += 1
        delay = start + sent * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    print(json.dumps({"sent": sent, "seconds": time.perf_counter() - start}), flush=True)


def select_ready(stream):
    import select
    return bool(select.select([stream], [], [], 0)[0])


def echo(args):
    """The baseline's peer: answers each joint state with a DistanceArray of as many cylinders."""
    dds = w.Dds()
    template = [w.CylinderDistance(cylinder=f"c{i}", link=f"c{i}") for i in range(args.cylinders)]
    writer = w.writer(dds, w.topic_name("/echo/distances"), w.DistanceArray)

    class Echo(Listener):
        def on_data_available(self, reader):
            for sample in reader.take(N=1000):
                if isinstance(sample, w.InvalidSample):
                    continue
                writer.write(w.DistanceArray(header=w.Header(stamp=sample.header.stamp, frame_id="world"),
                                             cylinders=template, min_distance=math.inf))

    # Best effort, as the node's subscription.
    joint_states = w.reader(dds, w.topic_name("/echo/joint_states"), w.JointState, reliable=False,
                            listener=Echo())
    print("ready", flush=True)
    sys.stdin.read()  # until the client closes the pipe
    del joint_states


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario")
    ap.add_argument("--resolution", type=float, default=0.02)
    ap.add_argument("--rates", default="100,1000")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--odt", default=str(REPO / "target/release/odt"))
    ap.add_argument("--out", default=str(REPO / "target/bench"))
    ap.add_argument("--clouds", type=float, default=0.0,
                    help="stream the scenario's depth cloud at this rate (Hz) and compare the latency at the "
                         "first rate with and without it")
    ap.add_argument("--cloud-threads", type=int, help="clouds.threads instead of the shipped value")
    ap.add_argument("--margin", type=float, help="distance.max_distance instead of the scenario's margin, m")
    ap.add_argument("--no-pairs", action="store_true",
                    help="pairs.self false: no self pairs (on as shipped: every pair of the chains' cylinders)")
    ap.add_argument("--ssm", action="store_true",
                    help="the verdict by speed and separation monitoring (safety.ssm.enabled) instead of the "
                         "constant thresholds")
    ap.add_argument("--verdicts", action="store_true",
                    help="also read the node's safety topic and time the verdicts' round trips")
    ap.add_argument("--cloud-publisher", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--cylinders", type=int, default=8, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo:
        return echo(args)
    if args.cloud_publisher:
        return cloud_publisher(args)
    if not args.scenario:
        ap.error("--scenario is needed")
    out = pathlib.Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    margin, configs, cad = read_scenario(args.scenario)
    margin = args.margin if args.margin is not None else margin
    urdf, description = write_robot(out, configs)
    map_file = write_map(args, out, cad)
    params = out / "node_latency.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    robot:\n      urdf: {urdf}\n      description: {description}\n"
                      f"    map:\n      resolution: {args.resolution}\n      file: {map_file}\n"
                      f"    distance:\n      max_distance: {margin}\n"
                      + ("    pairs:\n      self: false\n" if args.no_pairs else "")
                      + ("    safety:\n      ssm:\n        enabled: true\n" if args.ssm else "")
                      + ("    clouds:\n      topics: [/bench/cloud]\n      reliable: true\n      wait: 0.5\n"
                         f"      max_range: {sensor_range(args.scenario)}\n" if args.clouds else "")
                      + (f"      threads: {args.cloud_threads}\n" if args.clouds and args.cloud_threads else ""))
    names = [f"c{i}_{j}" for i in range(len(configs[0])) for j in JOINTS]
    steps = trajectory(configs)
    dds = w.Dds()
    results = {"resolution": args.resolution, "margin": margin, "cylinders": len(configs[0]), "ssm": args.ssm,
               "self_pairs": not args.no_pairs,
               "cloud_threads": args.cloud_threads,
               "odt": args.odt,
               "seconds": args.seconds, "machine": cpu_model(), "cpus": os.cpu_count(), "rates": {}}
    log = open(out / "node_latency_odt.log", "w")
    node = subprocess.Popen([args.odt, "run", "--params-file", str(params)], stdout=log, stderr=subprocess.STDOUT)
    peer = subprocess.Popen([sys.executable, __file__, "--echo", "--cylinders", str(len(configs[0]))],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        if peer.stdout.readline().strip() != "ready":
            raise SystemExit("the echo process did not start")
        before = {"joint_states_skipped": 0, "joint_states_lost": 0, "joint_states_dropped": 0}
        total_sent = 0
        diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=100)
        if args.clouds:
            results["clouds"] = with_and_without_clouds(args, dds, names, steps, diagnostics)
            (out / "node_latency_clouds.json").write_text(json.dumps(results, indent=1))
            print(cloud_table(results))
            return
        for rate in [float(r) for r in args.rates.split(",")]:
            verdicts = Answers() if args.verdicts else None
            odt_sent, odt_answers = drive(dds, "/", names, steps, rate, args.seconds, "/distances", verdicts)
            total_sent += len(odt_sent)
            # The node's own account of what it did not answer (its counters are cumulative).
            values = node_counters(diagnostics, total_sent)
            not_answered = {key: int(values[key]) - before[key] for key in before}
            before = {key: int(values[key]) for key in before}
            echo_sent, echo_answers = drive(dds, "/echo/", names, steps, rate, args.seconds, "/echo/distances")
            entry = {"odt": summary(odt_sent, odt_answers, verdicts=verdicts) | not_answered,
                     "echo": summary(echo_sent, echo_answers, node_latency=False)}
            entry["ratio_p50"] = entry["odt"]["round_trip_p50_ms"] / entry["echo"]["round_trip_p50_ms"]
            entry["ratio_p99"] = entry["odt"]["round_trip_p99_ms"] / entry["echo"]["round_trip_p99_ms"]
            results["rates"][str(int(rate))] = entry
            print(f"{rate:>6.0f} Hz  " + json.dumps(entry), flush=True)
    finally:
        node.terminate()
        node.wait(30)
        peer.stdin.close()
        peer.wait(30)
    (out / "node_latency.json").write_text(json.dumps(results, indent=1))
    print(tables(results))
    # At 100 Hz every joint state must be answered.
    slow = [e["odt"] for rate, e in results["rates"].items() if float(rate) <= 100]
    if any(o["answered"] != o["sent"] for o in slow):
        sys.exit("not every joint state was answered at 100 Hz")


def with_and_without_clouds(args, dds, names, steps, diagnostics):
    """Joint states at the first rate, first without clouds, then while the cloud streams."""
    rate = float(args.rates.split(",")[0])
    without_sent, without_answers = drive(dds, "/", names, steps, rate, args.seconds, "/distances")
    # The sensor's driver would run elsewhere; here it shares the two cores, so it yields to the node
    # (nice 10, as the node's own sensing thread).
    publisher = subprocess.Popen(["nice", "-n", "10", sys.executable, __file__, "--cloud-publisher",
                                  "--scenario", args.scenario, "--clouds", str(args.clouds)],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    if publisher.stdout.readline().strip() != "ready":
        raise SystemExit("the cloud publisher did not start")
    samples = []
    stop = threading.Event()

    def sample_diagnostics():
        while not stop.is_set():
            for d in diagnostics.take(N=100):
                if not isinstance(d, w.InvalidSample):
                    samples.append({kv.key: kv.value for kv in d.status[0].values})
            time.sleep(0.2)

    sampler = threading.Thread(target=sample_diagnostics)
    sampler.start()
    time.sleep(2.0)  # the first clouds integrated: the map is at its working size
    before = dict(samples[-1]) if samples else {}
    first = len(samples)
    with_sent, with_answers = drive(dds, "/", names, steps, rate, args.seconds, "/distances")
    after = dict(samples[-1])
    stop.set()
    sampler.join()
    publisher.stdin.close()
    published = json.loads(publisher.stdout.readline())
    publisher.wait(30)
    during = samples[first:]
    integration = [float(s["last_cloud_integration_s"]) for s in during if s.get("clouds_integrated", "0") != "0"]
    to_distance = [float(s["last_cloud_to_distance_s"]) for s in during if s.get("last_cloud_to_distance_s", "never") != "never"]
    integrated = int(after["clouds_integrated"]) - int(before.get("clouds_integrated", 0))
    without = summary(without_sent, without_answers)
    with_clouds = summary(with_sent, with_answers)
    return {
        "rate": rate, "cloud_rate_published": published["sent"] / published["seconds"],
        "without": without, "with": with_clouds,
        "ratio_p50": with_clouds["node_latency_p50_ms"] / without["node_latency_p50_ms"],
        "ratio_p99": with_clouds["node_latency_p99_ms"] / without["node_latency_p99_ms"],
        "clouds_integrated_per_s": integrated / (args.seconds + 1.0),
        "clouds_skipped": int(after["clouds_skipped"]), "clouds_dropped": int(after["clouds_dropped"]),
        "clouds_without_transform": int(after["clouds_without_transform"]),
        "clouds_without_joint_state": int(after["clouds_without_joint_state"]),
        "integration_p50_ms": 1e3 * percentile(integration, 0.5),
        "integration_max_ms": 1e3 * max(integration, default=math.nan),
        "cloud_to_distance_p50_ms": 1e3 * percentile(to_distance, 0.5),
        "cloud_to_distance_max_ms": 1e3 * max(to_distance, default=math.nan),
        "points_per_cloud": int(after["last_cloud_points"]),
        "joint_states_skipped": int(after["joint_states_skipped"]) - int(before.get("joint_states_skipped", 0)),
        "joint_states_lost": int(after["joint_states_lost"]) - int(before.get("joint_states_lost", 0)),
    }


def cloud_table(results):
    c = results["clouds"]
    w_, o = c["with"], c["without"]
    return "\n".join([
        "| resolution | clouds.threads | joint states | node latency p50 / p99 without clouds | with clouds | "
        "ratio p50 / p99 | answered with clouds (skipped, lost) | clouds published / integrated per s | "
        "integration p50 / max | cloud -> distance p50 / max |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {results['resolution']} m | {results.get('cloud_threads') or 'shipped'} | {c['rate']:.0f} Hz | "
        f"{o['node_latency_p50_ms']:.3f} / "
        f"{o['node_latency_p99_ms']:.3f} ms | {w_['node_latency_p50_ms']:.3f} / {w_['node_latency_p99_ms']:.3f} ms | "
        f"{c['ratio_p50']:.2f} / {c['ratio_p99']:.2f} | {w_['answered']}/{w_['sent']} "
        f"({c['joint_states_skipped']}, {c['joint_states_lost']}) | "
        f"{c['cloud_rate_published']:.1f} / {c['clouds_integrated_per_s']:.1f} | "
        f"{c['integration_p50_ms']:.0f} / {c['integration_max_ms']:.0f} ms | "
        f"{c['cloud_to_distance_p50_ms']:.0f} / {c['cloud_to_distance_max_ms']:.0f} ms |",
    ])


def tables(results):
    rows = ["| rate | ODT answered (skipped, lost) | echo answered | node latency p50 / p99 | "
            "round trip ODT p50 / p99 | round trip echo p50 / p99 | ratio p50 / p99 |",
            "|---|---|---|---|---|---|---|"]
    for rate, e in results["rates"].items():
        o, c = e["odt"], e["echo"]
        rows.append(f"| {rate} Hz | {o['answered']}/{o['sent']} ({o['joint_states_skipped']}, "
                    f"{o['joint_states_lost']}) | {c['answered']}/{c['sent']} | "
                    f"{o['node_latency_p50_ms']:.3f} / {o['node_latency_p99_ms']:.3f} ms | "
                    f"{o['round_trip_p50_ms']:.3f} / {o['round_trip_p99_ms']:.3f} ms | "
                    f"{c['round_trip_p50_ms']:.3f} / {c['round_trip_p99_ms']:.3f} ms | "
                    f"{e['ratio_p50']:.2f} / {e['ratio_p99']:.2f} |")
    return "\n".join(rows)


if __name__ == "__main__":
    main()
