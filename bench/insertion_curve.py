#!/usr/bin/env python3
"""How a depth cloud's insertion grows with the cloud: ODT beside the OctoMap peer in one run, for clouds of
20 k to 1.2 M points (the bus scenario's camera at 160 x 120 to 1280 x 960, 8 m max range) and for max ranges of
2 to 16 m (640 x 480), at one resolution.

    python3 bench/insertion_curve.py --peer BUILD/odt_peer [--resolution 0.05] [--reps 3] [--out DIR]

For each cloud: the shared scenario generator writes the scenario (the same seed and scene, only the sensor
changes), the peer times OctoMap's insertPointCloud (discretize off, as ODT inserts) and `odt-dev map-bench`
times ODT's, each into an empty map, medians of the repetitions. Beside the times: the distinct cells the rays
touched (ODT's report: free and occupied cells; the same cells as OctoMap's) and the steps of the rays' walks
(the cells between the origin's cell and each ray's last cell along the three axes, summed over the rays, as
OctoMap's walk takes one step per cell). Writes DIR/curve.json and DIR/insertion_curve.svg (time against
steps and against distinct cells, both logarithmic) and prints a Markdown table."""
import argparse
import json
import pathlib
import platform
import subprocess
import sys

import numpy as np

import svg_plot

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
SIZES = [(160, 120), (320, 240), (640, 480), (1280, 960)]
RANGES = [2.0, 4.0, 16.0]  # and 8 m, the sizes' range


def read_sensor(path):
    """(origin, max range, points as N x 3 float32) of a scenario file."""
    with open(path) as f:
        for line in f:
            if line.startswith("sensor "):
                v = line.split()
                origin, max_range = np.array([float(x) for x in v[1:4]], dtype=np.float32), float(v[4])
            elif line.startswith("sensor_points "):
                count = int(line.split()[1])
                points = np.loadtxt([next(f) for _ in range(count)], dtype=np.float64, ndmin=2)
                return origin, max_range, points.astype(np.float32)
    raise SystemExit(f"{path}: no sensor")


def walk_steps(origin, max_range, points, resolution):
    """Steps of OctoMap's walks: per ray, the key distance between its ends' cells summed over the axes."""
    points = points[np.isfinite(points).all(axis=1)].astype(np.float64)
    direction = points - origin
    length = np.linalg.norm(direction, axis=1)
    cut = length > max_range
    ends = points.copy()
    ends[cut] = origin + direction[cut] / length[cut, None] * max_range
    key = lambda p: np.floor(p / resolution).astype(np.int64)
    return int(np.abs(key(ends) - key(origin[None, :])).sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--peer", required=True)
    ap.add_argument("--odt-dev", default=str(REPO / "target/release/odt-dev"))
    ap.add_argument("--generator", default=str(REPO.parent / "shared/peers/scenario.py"),
                    help="the shared scenario generator")
    ap.add_argument("--resolution", type=float, default=0.05)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--out", default=str(REPO / "target/bench/curve"))
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cases = [(w, h, 8.0) for w, h in SIZES] + [(640, 480, r) for r in RANGES]
    rows = []
    for width, height, max_range in cases:
        scenario = out / f"cloud_{width}x{height}_{max_range:g}m.scn"
        if not scenario.exists():
            subprocess.run([sys.executable, args.generator, "--out", str(scenario), "--sensor-w", str(width),
                            "--sensor-h", str(height), "--sensor-maxrange", str(max_range),
                            "--resolutions", str(args.resolution)], check=True, capture_output=True)
        peer_json = scenario.with_suffix(".peer.json")
        subprocess.run([args.peer, str(scenario), "--no-all", "--no-native", "--reps", "1", "--reps-all", "1",
                        "--reps-insert", str(args.reps), "--res", str(args.resolution), "--json", str(peer_json)],
                       check=True, capture_output=True)
        odt_json = scenario.with_suffix(".odt.json")
        subprocess.run([args.odt_dev, "map-bench", "--scenario", str(scenario), "--resolution",
                        str(args.resolution), "--reps", str(args.reps), "--json", str(odt_json)],
                       check=True, capture_output=True)
        theirs = next(i for i in json.loads(peer_json.read_text())["resolutions"][0]["insert"]
                      if i["discretize"] == 0)
        ours = json.loads(odt_json.read_text())["resolutions"][0]["insert"]
        origin, sensor_range, points = read_sensor(scenario)
        row = {"width": width, "height": height, "max_range": max_range, "points": ours["points"],
               "steps": walk_steps(origin, sensor_range, points, args.resolution),
               "cells": ours["free_cells"] + ours["occupied_cells"],
               "octomap_s": theirs["median_s"], "odt_s": ours["median_s"],
               "nodes_octomap": theirs["nodes"], "nodes_odt": ours["nodes"]}
        rows.append(row)
        print(json.dumps(row), flush=True)
    (out / "curve.json").write_text(json.dumps({"resolution": args.resolution, "reps": args.reps,
                                                "machine": platform.processor() or platform.machine(),
                                                "rows": rows}, indent=1))
    plot(rows, args.resolution, out / "insertion_curve.svg")
    print(f"\n| camera | max range m | points | walk steps | distinct cells | steps per cell | OctoMap s | ODT s "
          f"| ratio | ODT ns per step | ODT ns per cell | tree nodes OctoMap / ODT |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['width']} x {r['height']} | {r['max_range']:g} | {r['points']} | {r['steps']} | {r['cells']} "
              f"| {r['steps'] / r['cells']:.1f} | {r['octomap_s']:.3f} | {r['odt_s']:.4f} "
              f"| {r['octomap_s'] / r['odt_s']:.1f}x | {r['odt_s'] / r['steps'] * 1e9:.2f} "
              f"| {r['odt_s'] / r['cells'] * 1e9:.1f} | {r['nodes_octomap']} / {r['nodes_odt']} |")


def plot(rows, resolution, path):
    """Two log-log panels: seconds against walk steps, and against distinct cells, OctoMap and ODT."""
    figure = svg_plot.Figure(760, 360, f"Insertion of one depth cloud at {resolution:g} m (bus scenario), "
                                       "seconds, log-log: OctoMap (red) and ODT (blue)")
    groups = (rows[:len(SIZES)], [r for r in rows if (r["width"], r["height"]) == (640, 480)])
    for i, (key, label) in enumerate((("steps", "walk steps (rays x their cells)"),
                                      ("cells", "distinct cells the rays touch"))):
        lines = [([(r[key], r[series]) for r in group], colour, group[0]["max_range"] != group[-1]["max_range"])
                 for series, colour in (("octomap_s", "#c0392b"), ("odt_s", "#2e64b5")) for group in groups]
        figure.log_panel((70 + i * 370, 50, 300, 250), label, "s", lines)
    figure.write(path, "solid: 20 k to 1.2 M points at 8 m; dashed: 640 x 480 at 2 to 16 m max range")


if __name__ == "__main__":
    main()
