#!/usr/bin/env python3
"""What the safety verdict costs the node: bench/node_latency.py's joint state -> distances latency on the shared
bus scenario, for a build without the verdict (--base, e.g. the commit before it), this build with the constant
thresholds, and this build with speed and separation monitoring; interleaved run by run, in one call. Run it
inside the tests' loopback-only network namespace, with the tests' venv:

    tests/netns-run target/test-venv/bin/python bench/verdict_overhead.py --scenario bus.scn --base OLD/odt \
        [--runs 3] [--rates 100,1000] [--seconds 5] [--margin M] [--out target/bench-verdict]

Prints, per rate, the node's own latency p50 (its `latency` field: DDS's reception of the joint state -> the
publication of its distances) of each run and variant, their medians, and the ratios to the base."""
import argparse
import json
import pathlib
import statistics
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--base", required=True, help="an odt binary built without the verdict")
    ap.add_argument("--odt", default=str(REPO / "target/release/odt"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--rates", default="100,1000")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--margin", type=float, help="distance.max_distance instead of the scenario's margin, m")
    ap.add_argument("--out", default=str(REPO / "target/bench-verdict"))
    args = ap.parse_args()
    # This build's variants read the verdicts too (a safety controller's subscriber: the node then sends them).
    variants = {"base": [args.base], "constant": [args.odt, "--verdicts"], "ssm": [args.odt, "--ssm", "--verdicts"]}
    results = {name: [] for name in variants}
    for run in range(1, args.runs + 1):
        for name, (odt, *flags) in variants.items():
            out = pathlib.Path(args.out) / f"{name}-{run}"
            subprocess.run([sys.executable, str(HERE / "node_latency.py"), "--scenario", args.scenario,
                            "--rates", args.rates, "--seconds", str(args.seconds), "--odt", odt, "--out", str(out),
                            *(["--margin", str(args.margin)] if args.margin is not None else []), *flags],
                           check=True, stdout=subprocess.DEVNULL)
            rates = json.loads((out / "node_latency.json").read_text())["rates"]
            results[name].append({rate: entry["odt"] for rate, entry in rates.items()})
            print(f"run {run} {name}: " + json.dumps(results[name][-1]), flush=True)
    p50 = "node_latency_p50_ms"
    (pathlib.Path(args.out) / "verdict_overhead.json").write_text(json.dumps(results, indent=1))
    print("\n| rate | variant | node latency p50 per run (ms) | median (ms) | median / base | verdict round trip p50 "
          "(ms), median | distances round trip p50 (ms), median |")
    print("|---|---|---|---|---|---|---|")
    for rate in args.rates.split(","):
        base = statistics.median(r[rate][p50] for r in results["base"])
        for name in variants:
            values = [r[rate][p50] for r in results[name]]
            median = statistics.median(values)
            runs = ", ".join(f"{v:.3f}" for v in values)
            verdict = [r[rate]["verdict_round_trip_p50_ms"] for r in results[name] if "verdicts" in r[rate]]
            verdict = f"{statistics.median(verdict):.3f}" if verdict else "-"
            trip = statistics.median(r[rate]["round_trip_p50_ms"] for r in results[name])
            print(f"| {rate} Hz | {name} | {runs} | {median:.3f} | {median / base:.2f} | {verdict} | {trip:.3f} |")


if __name__ == "__main__":
    main()
