#!/usr/bin/env python3
"""ODT's map against the OctoMap peer on one scenario file, in one run: the CAD map built from the
scenario's surface samples and one insertion of its depth cloud, at each resolution.

    python3 bench/map_vs_peer.py --peer BUILD/odt_peer --scenario bus.scn [--reps 5] [--out DIR]
    python3 bench/map_vs_peer.py --tables-only --out DIR      # the tables of a run already made

Runs the peer (OctoMap, single-threaded) and then `odt-dev map-bench` on the same file, and prints a
Markdown table: medians, ratios, occupied leaves of both (the same occupancy), and memory per
occupied leaf (OctoMap's memoryUsage() as the peer prints it, ODT's live node bytes)."""
import json
import pathlib
import platform
import re
import statistics
import subprocess
import sys

import peer_args


def main():
    args, out = peer_args.parse(default_reps=5)
    peer_json = out / "peer_map.json"
    odt_json = out / "odt_map.json"
    if not args.tables_only:
        run(args, out, peer_json, odt_json)
    tables(args, out, peer_json, odt_json)


def run(args, out, peer_json, odt_json):
    peer_text = subprocess.run(
        [args.peer, args.scenario, "--reps", "1", "--reps-all", "1", "--no-all", "--no-native",
         "--reps-insert", str(min(args.reps, 3)), "--json", str(peer_json)],
        check=True, capture_output=True, text=True).stdout
    (out / "peer_map.txt").write_text(peer_text)
    # The peer times its CAD map once per run: more runs (without the long insertion) for a median.
    builds = {}
    for i in range(args.reps):
        extra = out / f"peer_build_{i}.json"
        subprocess.run([args.peer, args.scenario, "--reps", "1", "--reps-all", "1", "--no-all", "--no-native",
                        "--no-insert", "--json", str(extra)], check=True, capture_output=True, text=True)
        for r in json.loads(extra.read_text())["resolutions"]:
            builds.setdefault(str(r["res"]), []).append(r["build_s"])
    (out / "peer_builds.json").write_text(json.dumps(builds))
    subprocess.run([args.odt_dev, "map-bench", "--scenario", args.scenario, "--reps", str(args.reps),
                    "--json", str(odt_json)], check=True, capture_output=True, text=True)


def tables(args, out, peer_json, odt_json):
    peer_text = (out / "peer_map.txt").read_text()
    peer = json.loads(peer_json.read_text())
    ours = json.loads(odt_json.read_text())
    builds_file = out / "peer_builds.json"
    builds = json.loads(builds_file.read_text()) if builds_file.exists() else {}
    # The peer prints its CAD tree's memoryUsage() per resolution.
    memory = {float(r): float(mb) * 1048576 for r, mb in re.findall(
        r"## resolution ([0-9.]+): build .*?tree memory ([0-9.]+) MB", peer_text)}

    print(f"Scenario `{pathlib.Path(ours['scenario']).name}`, {platform.machine()}, "
          f"{ours['threads']} threads for ODT, OctoMap single-threaded; medians of {ours['reps']} (ODT) "
          f"and up to 3 (OctoMap) runs.\n")
    print("| res m | OctoMap build s | ODT build s | ratio | OctoMap insert points/s | ODT insert points/s "
          "| ratio | occupied leaves after insert OctoMap / ODT | CAD map bytes per occupied leaf OctoMap / ODT |")
    print("|---|---|---|---|---|---|---|---|---|")
    for theirs in peer["resolutions"]:
        res = theirs["res"]
        mine = next((r for r in ours["resolutions"] if abs(r["res"] - res) < 1e-12), None)
        if mine is None:
            continue
        insert = next(i for i in theirs.get("insert", []) if i["discretize"] == 0)
        runs = builds.get(str(res), []) + [theirs["build_s"]]
        peer_build = statistics.median(runs)
        build_ratio = peer_build / mine["build"]["median_s"]
        insert_ratio = mine["insert"]["points_per_s"] / insert["points_per_s"]
        occupied = mine["build"]["occupied_leaves"]
        octomap_bytes = memory.get(res, float("nan")) / theirs["occupied_leaves"]
        print(f"| {res:g} | {peer_build:.4f} ({len(runs)} runs) | {mine['build']['median_s']:.4f} | {build_ratio:.1f}x "
              f"| {insert['points_per_s']:.0f} | {mine['insert']['points_per_s']:.0f} | {insert_ratio:.1f}x "
              f"| {insert['occupied_leaves']} / {mine['insert']['occupied_leaves']} "
              f"| {octomap_bytes:.1f} / {mine['build']['bytes'] / occupied:.1f} |")
        if theirs["occupied_leaves"] != occupied:
            print(f"\nnote: CAD map occupied leaves differ at {res}: OctoMap {theirs['occupied_leaves']}, "
                  f"ODT {occupied}", file=sys.stderr)
    print("\nODT's default CAD mode, exact voxelization of the scenario's beams (no OctoMap counterpart):\n")
    print("| res m | triangles | ODT voxelize s | occupied leaves | CAD samples outside the voxelized cells |")
    print("|---|---|---|---|---|")
    for mine in ours["resolutions"]:
        v = mine.get("voxelize")
        if v:
            print(f"| {mine['res']:g} | {v['triangles']} | {v['median_s']:.4f} | {v['occupied_leaves']} "
                  f"| {v['samples_outside']} |")


if __name__ == "__main__":
    main()
