#!/usr/bin/env python3
"""What DDS Security costs the node: joint state -> distances latency of the secured node (SROS2 keystore of
tests/sros2_keystore.py, enforced) beside the unsecured one, rounds interleaved in one run. Run it inside the
tests' loopback-only network namespace, with the tests' venv (cyclonedds, to decode the answers):

    tests/netns-run target/test-venv/bin/python bench/security_latency.py --odt target/release/odt \
        --odt-dev target/release/odt-dev [--rounds 5] [--answers 2000] [--rate 100] [--out target/bench-security]

Each round starts `odt run` on the shipped configuration unsecured, then secured, and each time
`odt-dev secure-client` (ros2-client on RustDDS; secured in its driver enclave when the node is) publishes joint
states of the README's configuration at --rate until --answers of them were answered. Reported per mode: the
client's round trip (publish -> answer received, one process's monotonic clock) and the node's own `latency`
field (joint state received -> distances published), medians over the rounds of each round's p50 and p99."""
import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO / "tests" / "python"))

import ros_wire as w  # noqa: E402
from node_latency import percentile  # noqa: E402

POSITIONS = {"joint_1": 0.1, "joint_2": 0.05, "joint_3": 0.6, "joint_4": 0.2, "joint_5": 0.8, "joint_6": 0.0}


def run_round(args, keystore, secured, out):
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
    if secured:
        env.update(ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce", ROS_SECURITY_KEYSTORE=str(keystore))
    mode = "secured" if secured else "unsecured"
    with open(out / f"node-{mode}.log", "w") as log:
        node = subprocess.Popen([args.odt, "run", "--params-file", str(REPO / "config" / "params.yaml"),
                                 "--ros-args", "--enclave", "/odt", "--log-level", "warn"],
                                stdout=log, stderr=subprocess.STDOUT, env=env)
        try:
            report = out / f"client-{mode}.json"
            joints = ",".join(f"{j}={p}" for j, p in POSITIONS.items())
            subprocess.run([args.odt_dev, "secure-client", "--enclave", "/driver", "--joints", joints,
                            "--answers", str(args.answers), "--rate", str(args.rate),
                            "--timeout", str(args.answers / args.rate * 3 + 30), "--json", str(report)],
                           env=env, check=True)
        finally:
            node.terminate()
            node.wait(timeout=30)
    result = json.loads(report.read_text())
    if result["security"] != ("secured: /driver" if secured else "off"):
        sys.exit(f"{mode}: the client ran {result['security']}")
    if len(result["latency_s"]) < args.answers:
        sys.exit(f"{mode}: {len(result['latency_s'])} of {args.answers} joint states answered")
    node_latency = [w.DistanceArray.deserialize(bytes.fromhex(a)).latency for a in result["answers_cdr"]]
    return {"round_trip_s": result["latency_s"], "node_latency_s": node_latency}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--odt", required=True)
    ap.add_argument("--odt-dev", required=True)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--answers", type=int, default=2000)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--out", type=pathlib.Path, default=REPO / "target" / "bench-security")
    args = ap.parse_args()
    w.require_loopback_only()
    args.out.mkdir(parents=True, exist_ok=True)
    keystore = pathlib.Path(tempfile.mkdtemp(prefix="keystore-", dir=args.out))
    subprocess.run([sys.executable, str(REPO / "tests" / "sros2_keystore.py"), str(keystore), "--enclave", "/odt",
                    "--enclave", "/driver:driver"], check=True)
    rounds = {"unsecured": [], "secured": []}
    for k in range(args.rounds):
        for mode in rounds:
            started = time.monotonic()
            rounds[mode].append(run_round(args, keystore, mode == "secured", args.out))
            print(f"round {k + 1} {mode}: {time.monotonic() - started:.1f} s", file=sys.stderr)
    summary = {}
    for mode, results in rounds.items():
        summary[mode] = {
            f"{what}_{name}": statistics.median(percentile(r[what], p) for r in results)
            for what in ("round_trip_s", "node_latency_s") for name, p in (("p50", 0.5), ("p99", 0.99))}
    summary["ratio"] = {key: summary["secured"][key] / summary["unsecured"][key] for key in summary["secured"]}
    document = {"rounds": args.rounds, "answers": args.answers, "rate": args.rate, "summary": summary,
                "per_round": {mode: [{key: [percentile(r[key], 0.5), percentile(r[key], 0.99)] for key in r}
                                     for r in results] for mode, results in rounds.items()}}
    (args.out / "security_latency.json").write_text(json.dumps(document, indent=2))
    print(f"{'':10} {'round trip p50':>15} {'p99':>10} {'node p50':>10} {'p99':>10}  (ms, median of {args.rounds})")
    for mode in ("unsecured", "secured", "ratio"):
        s = summary[mode]
        scale = 1 if mode == "ratio" else 1e3
        print(f"{mode:10} {s['round_trip_s_p50'] * scale:15.3f} {s['round_trip_s_p99'] * scale:10.3f} "
              f"{s['node_latency_s_p50'] * scale:10.3f} {s['node_latency_s_p99'] * scale:10.3f}")


if __name__ == "__main__":
    main()
