#!/usr/bin/env python3
"""ODT's distance engine against the OctoMap + FCL peer (the seed paper's bounding-box method) on one
scenario file, in one run.

    python3 bench/distance_vs_peer.py --peer BUILD/odt_peer --scenario bus.scn [--reps 9] [--out DIR]
    python3 bench/distance_vs_peer.py --tables-only --out DIR      # the tables of a run already made

Runs, in this order: the peer with its certified reference distances (`--verify`, over every
occupied voxel) at the scenario's resolutions and margin, and at 0.01 m without them; `odt-dev bench`
at 0.05, 0.02 and 0.01 m; the
peer and `odt-dev bench` at each margin of the sweep. Checks every ODT distance against the peer's
certified `d_ref` (1e-9 m, out of range exactly where d_ref is beyond the margin), and prints
Markdown tables: medians per configuration (all cylinders together, one core), ratios, trajectory
p50/p99, and the time against the margin."""
import json
import os
import statistics
import subprocess
import sys

import peer_args

MARGINS = [0.1, 0.25, 1.0, 2.0, 5.0]
RESOLUTIONS = [0.05, 0.02, 0.01]


def main():
    args, out = peer_args.parse(default_reps=9)
    if not args.tables_only:
        run(args, out)
    failures = check(out)
    tables(out)
    if failures:
        print("\n".join(failures), file=sys.stderr)
        sys.exit(1)


def odt_bench(args, json_path, *extra):
    subprocess.run([args.odt_dev, "bench", "--scenario", args.scenario, "--reps", str(args.reps),
                    "--json", str(json_path), *extra], check=True, capture_output=True, text=True)


def peer(args, json_path, *extra):
    subprocess.run([args.peer, args.scenario, "--reps", str(args.reps), "--no-all", "--no-native",
                    "--no-insert", "--json", str(json_path), *extra], check=True, capture_output=True, text=True)


def run(args, out):
    peer(args, out / "peer_distance.json", "--verify")
    peer(args, out / "peer_distance_fine.json", "--res", str(RESOLUTIONS[-1]))
    odt_bench(args, out / "odt_distance.json", *[a for r in RESOLUTIONS for a in ("--resolution", str(r))])
    for m in MARGINS:
        peer(args, out / f"peer_margin_{m}.json", "--margin", str(m))
        odt_bench(args, out / f"odt_margin_{m}.json", "--margin", str(m), "--steps", "20")
    (out / "distance_machine.txt").write_text(machine())


def machine():
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    return f"{cpu}, {os.cpu_count()} cores"


def by_res(document):
    return {round(r["res"], 6): r for r in document["resolutions"]}


def check(out):
    """Every ODT distance against the peer's certified reference."""
    failures = []
    peer_doc = json.loads((out / "peer_distance.json").read_text())
    odt_doc = json.loads((out / "odt_distance.json").read_text())
    margin = peer_doc["margin"]
    compared, worst = 0, 0.0
    odt_res = by_res(odt_doc)
    for res, p in by_res(peer_doc).items():
        o = odt_res[res]
        for pc, oc in zip(p["configs"], o["configs"]):
            for i, (pcyl, ocyl) in enumerate(zip(pc["cyl"], oc["cylinders"])):
                ref, got = pcyl["d_ref"], ocyl["distance"]
                where = f"{res} m {pc['name']} cylinder {i}"
                if ref > margin:
                    if ocyl["status"] != "OUT_OF_RANGE":
                        failures.append(f"{where}: d_ref {ref} beyond the margin, ODT {got}")
                    continue
                compared += 1
                if got is None or abs(got - ref) > 1e-9:
                    failures.append(f"{where}: ODT {got}, d_ref {ref}")
                else:
                    worst = max(worst, abs(got - ref))
    print(f"ODT against the peer's certified d_ref: {compared} cylinders within the margin, "
          f"largest difference {worst:.2e} m, {len(failures)} failures")
    return failures


def ms(x):
    return f"{x:.3f}" if x >= 0.1 else f"{x:.4f}"


def tables(out):
    peer_doc = json.loads((out / "peer_distance.json").read_text())
    odt_doc = json.loads((out / "odt_distance.json").read_text())
    machine_file = out / "distance_machine.txt"
    if machine_file.exists():
        print(f"\nMachine: {machine_file.read_text().strip()}\n")
    peer_res = by_res(peer_doc)
    fine = out / "peer_distance_fine.json"
    if fine.exists():
        peer_res.update(by_res(json.loads(fine.read_text())))
    print(f"Margin {peer_doc['margin']} m; medians over {peer_doc['reps']} runs per configuration, "
          "all 8 cylinders together, one core.\n")
    print("| res (m) | configuration | voxels in box | peer bbox (ms) | ODT bounding_box (ms) | ODT search (ms) "
          "| peer bbox / ODT search |")
    print("|---|---|---|---|---|---|---|")
    for res, o in by_res(odt_doc).items():
        p = peer_res.get(res)
        for i, oc in enumerate(o["configs"]):
            pc = p["configs"][i] if p else None
            peer_ms = pc["t_loop_bbox_ms"] + pc["t_collect_bbx_ms"] if pc else None
            ratio = f"{peer_ms / oc['t_search_ms']:.0f}x" if pc else "-"
            print(f"| {res} | {oc['name']} | {oc['voxels_in_box']} | {ms(peer_ms) if pc else '-'} | "
                  f"{ms(oc['t_bounding_box_ms'])} | {ms(oc['t_search_ms'])} | {ratio} |")
    print("\nTrajectory (every cylinder moves every step, smooth interpolation through the configurations):\n")
    print("| res (m) | steps | ODT search p50 / p99 (ms) | ODT bounding_box p50 / p99 (ms) |")
    print("|---|---|---|---|")
    for res, o in by_res(odt_doc).items():
        t = o["trajectory"]
        print(f"| {res} | {t['steps']} | {ms(t['t_search_p50_ms'])} / {ms(t['t_search_p99_ms'])} | "
              f"{ms(t['t_bounding_box_p50_ms'])} / {ms(t['t_bounding_box_p99_ms'])} |")
    rows = []
    for m in MARGINS:
        pf, of = out / f"peer_margin_{m}.json", out / f"odt_margin_{m}.json"
        if pf.exists() and of.exists():
            rows.append((m, by_res(json.loads(pf.read_text())), by_res(json.loads(of.read_text()))))
    if rows:
        print("\nAgainst the margin d (medians over the configurations of each configuration's median; "
              "trajectory p50 / p99):\n")
        print("| d (m) | res (m) | voxels in box (median) | peer bbox (ms) | ODT bounding_box (ms) | ODT search (ms) "
              "| ODT search trajectory p50 / p99 (ms) |")
        print("|---|---|---|---|---|---|---|")
        for m, p, o in rows:
            for res, oo in o.items():
                pc = p[res]["configs"]
                oc = oo["configs"]
                t = oo["trajectory"]
                print(f"| {m} | {res} | {statistics.median(c['voxels_in_box'] for c in oc):.0f} | "
                      f"{ms(statistics.median(c['t_loop_bbox_ms'] + c['t_collect_bbx_ms'] for c in pc))} | "
                      f"{ms(statistics.median(c['t_bounding_box_ms'] for c in oc))} | "
                      f"{ms(statistics.median(c['t_search_ms'] for c in oc))} | "
                      f"{ms(t['t_search_p50_ms'])} / {ms(t['t_search_p99_ms'])} |")


if __name__ == "__main__":
    main()
