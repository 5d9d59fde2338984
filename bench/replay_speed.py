"""How much faster than real time `odt replay` verifies a recording: the shipped demo trajectory sampled at
--rate Hz for --minutes, written as a rosbag2 MCAP recording by `rosbags`, replayed with ODT's default search
and, side by side in the same run, with the seed paper's bounding_box method. Prints one JSON document.

    target/test-venv/bin/python bench/replay_speed.py --odt target/release/odt [--minutes 10 --rate 100 --reps 3]
"""
import argparse
import json
import pathlib
import platform
import statistics
import subprocess
import tempfile
import time

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

REPO = pathlib.Path(__file__).resolve().parents[1]
PARAMS = REPO / "config" / "params.yaml"
TRAJECTORY = REPO / "config" / "trajectories" / "demo.csv"


def waypoints():
    rows = [r for r in TRAJECTORY.read_text().splitlines() if r and not r.startswith("#")]
    header = rows[0].split(",")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    return header[1:], data[:, 0], data[:, 1:]


def write_bag(path, minutes, rate):
    store = get_typestore(Stores.ROS2_JAZZY)
    JointState, Header, Time = (store.types[n] for n in
                                ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    names, times, values = waypoints()
    period = times[-1] - times[0]
    count = int(minutes * 60 * rate)
    start_ns = 1_700_000_000_000_000_000
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
        for i in range(count):
            t = i / rate
            positions = np.array([np.interp(times[0] + t % period, times, values[:, j]) for j in range(len(names))])
            stamp_ns = start_ns + int(round(t * 1e9))
            message = JointState(header=Header(stamp=Time(sec=stamp_ns // 1_000_000_000,
                                                          nanosec=stamp_ns % 1_000_000_000), frame_id=""),
                                 name=names, position=positions, velocity=np.array([], dtype=np.float64),
                                 effort=np.array([], dtype=np.float64))
            writer.write(connection, stamp_ns, store.serialize_cdr(message, JointState.__msgtype__))
    return count


def replay(odt, bag, out, method):
    started = time.perf_counter()
    result = subprocess.run([str(odt), "replay", "--params-file", str(PARAMS), "-p", f"distance.method:={method}",
                             "--bag", str(bag), "--out-csv", str(out / f"{method}.csv"),
                             "--summary-json", str(out / f"{method}.json")], capture_output=True, text=True)
    wall = time.perf_counter() - started
    if result.returncode not in (0, 2):
        raise SystemExit(f"odt replay failed:\n{result.stderr}")
    summary = json.loads((out / f"{method}.json").read_text())
    return {"wall_seconds": wall, "processing_seconds": summary["processing_seconds"],
            "recorded_seconds": summary["recorded_seconds"], "samples": summary["samples"],
            "speed_factor": summary["speed_factor"], "violated": summary["violated"]}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--odt", default=str(REPO / "target" / "release" / "odt"))
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        bag = tmp / "bag"
        samples = write_bag(bag, args.minutes, args.rate)
        bag_bytes = sum(f.stat().st_size for f in bag.iterdir())
        runs = {"search": [], "bounding_box": []}
        for _ in range(args.reps):
            for method in runs:
                runs[method].append(replay(args.odt, bag, tmp, method))
        # The two methods must agree on what they verified.
        assert runs["search"][0]["samples"] == runs["bounding_box"][0]["samples"] == samples
    report = {"machine": platform.platform(), "samples": samples, "rate_hz": args.rate, "bag_bytes": bag_bytes,
              "runs": runs}
    for method, results in runs.items():
        report[f"{method}_median_speed_factor"] = statistics.median(r["speed_factor"] for r in results)
        report[f"{method}_median_wall_seconds"] = statistics.median(r["wall_seconds"] for r in results)
    report["ratio_search_over_bounding_box"] = (report["search_median_speed_factor"]
                                                / report["bounding_box_median_speed_factor"])
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
