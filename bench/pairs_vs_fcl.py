#!/usr/bin/env python3
"""Robot and self pairs beside FCL's distance of the same pairs, in one run (issue 20's benchmark).

Two 8-cylinder arms on the shared bus scenario (its arm on its motion, and a copy beside it shifted along x, half a
motion later): `odt-dev pairs-bench` times the map distances of all 16 cylinders alone and with every cylinder's
nearest partner of each kind (robot, self), interleaved, and writes every step's cylinders and the 106 counted
pairs; `fcl_pairs` (bench/fcl_pairs.cpp, Debian's libfcl-dev as the shared peer uses it) times fcl::distance for the
same pairs at the same steps. The nearest distances are compared: ODT's certified ones against the least of FCL's.

    python3 bench/pairs_vs_fcl.py --odt-dev target/release/odt-dev --fcl target/bench-pairs/fcl_pairs \\
        --scenario target/bench-ssm/bus.scn --out target/bench-pairs
"""
import argparse
import json
import math
import pathlib
import statistics
import subprocess

# FCL's GJK (libccd) stops at its distance tolerance (1e-6); its distances may be above the true ones by about that.
FCL_TOLERANCE = 1e-5


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--odt-dev", required=True)
    ap.add_argument("--fcl", required=True, help="the fcl_pairs binary")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--resolution", type=float, action="append", default=None)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--offset", type=float, default=0.6)
    ap.add_argument("--runs", type=int, default=3, help="whole runs, in turn; medians over them")
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    resolutions = args.resolution or [0.05, 0.02]
    runs = []
    for run in range(args.runs):
        poses, odt_json = out / "poses.txt", out / f"odt_{run}.json"
        command = [args.odt_dev, "pairs-bench", "--scenario", args.scenario, "--steps", str(args.steps), "--reps",
                   str(args.reps), "--offset", str(args.offset), "--json", str(odt_json), "--poses", str(poses)]
        for r in resolutions:
            command += ["--resolution", str(r)]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        fcl = json.loads(subprocess.run([args.fcl, str(poses), str(args.reps)], check=True, capture_output=True,
                                        text=True).stdout)
        runs.append((json.loads(odt_json.read_text()), fcl))
    odt, fcl = runs[-1]
    margin = odt["margin"]
    # Agreement, on the last run's nearest distances (the same every run).
    agree, off, worst = 0, 0, 0.0
    result = odt["results"][0]
    for step, least in zip(result["nearest"], fcl["least_by_cylinder_and_kind"]):
        for entry in step:
            theirs = least[2 * entry["cylinder"] + (0 if entry["kind"] == "ROBOT" else 1)]
            theirs = math.inf if theirs is None else max(theirs, 0.0)
            if entry["status"] == "OK":
                difference = theirs - entry["distance"]
            else:
                difference = 0.0 if theirs >= margin - FCL_TOLERANCE else margin - theirs
            worst = max(worst, abs(difference)) if math.isfinite(difference) else worst
            if abs(difference) <= FCL_TOLERANCE:
                agree += 1
            else:
                off += 1
    lines = [f"{'res (m)':>8} | {'map alone p50 / p99 (ms)':>24} | {'map + pairs p50 / p99 (ms)':>26} | "
             f"{'ratio p50 / p99':>15} | {'ODT pairs p50 (ms)':>18} | {'FCL pairs p50 (ms)':>18} | FCL / ODT"]
    for k, resolution in enumerate(resolutions):
        def med(key, q):
            return statistics.median(r[0]["results"][k][key][q] for r in runs)
        fcl_p50 = statistics.median(r[1]["t_pairs_ms"]["p50"] for r in runs)
        lines.append(f"{resolution:>8} | {med('t_map_ms', 'p50'):>10.4f} / {med('t_map_ms', 'p99'):.4f} | "
                     f"{med('t_map_and_pairs_ms', 'p50'):>12.4f} / {med('t_map_and_pairs_ms', 'p99'):.4f} | "
                     f"{med('t_map_and_pairs_ms', 'p50') / med('t_map_ms', 'p50'):>7.2f}x / "
                     f"{med('t_map_and_pairs_ms', 'p99') / med('t_map_ms', 'p99'):.2f}x | "
                     f"{med('t_pairs_ms', 'p50'):>18.4f} | {fcl_p50:>18.4f} | {fcl_p50 / med('t_pairs_ms', 'p50'):.1f}x")
    summary = {"runs": args.runs, "steps": result["steps"], "pairs": result["pairs"],
               "entries": agree + off, "agree_within": FCL_TOLERANCE, "agree": agree, "off": off,
               "largest_difference_m": worst, "table": lines}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print("\n".join(lines))
    print(f"nearest distances: {agree} of {agree + off} agree with FCL's within {FCL_TOLERANCE} m "
          f"(largest difference {worst:.3g} m)")


if __name__ == "__main__":
    main()
