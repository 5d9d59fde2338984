#!/usr/bin/env python3
"""The search's cost per configuration against the map's resolution and against the margin, from runs of
bench/distance_vs_peer.py (each a directory of its JSON), beside the paper's method (the peer's bounding box)
of the first run, as an SVG plot; also the narrow-phase pairs and the nodes opened per cylinder.

    python3 bench/search_cost_plot.py --run before=DIR --run after=DIR --out docs/search_cost.svg"""

import argparse
import json
import pathlib
import statistics

import svg_plot
from distance_vs_peer import MARGINS, by_res

COLOURS = [("grey", "#7f8c8d"), ("blue", "#2e64b5"), ("green", "#27ae60"), ("purple", "#8e44ad")]
PEER = "#c0392b"


def median_search_us(document):
    """Per resolution, the median over the configurations of each one's median search time, microseconds."""
    return {float(res): 1e3 * statistics.median(c["t_search_ms"] for c in r["configs"])
            for res, r in by_res(document).items()}


def median_peer_us(document):
    return {float(res): 1e3 * statistics.median(c["t_loop_bbox_ms"] + c["t_collect_bbx_ms"] for c in r["configs"])
            for res, r in by_res(document).items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True, help="LABEL=DIR of a distance_vs_peer.py run")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    runs = [(label, pathlib.Path(d)) for label, d in (r.split("=", 1) for r in args.run)]
    read = lambda path: json.loads(path.read_text())
    first = runs[0][1]
    peer = median_peer_us(read(first / "peer_distance.json"))
    peer.update(median_peer_us(read(first / "peer_distance_fine.json")))
    by_resolution = [([(res, us) for res, us in peer.items()], PEER, True)]
    by_margin = []
    for i, (label, directory) in enumerate(runs):
        colour = COLOURS[i % len(COLOURS)][1]
        by_resolution.append((sorted(median_search_us(read(directory / "odt_distance.json")).items()), colour, False))
        margins = {m: median_search_us(read(directory / f"odt_margin_{m}.json")) for m in MARGINS}
        for j, res in enumerate(sorted(next(iter(margins.values())), reverse=True)):
            by_margin.append(([(m, margins[m][res]) for m in MARGINS], colour, j > 0))
        print(f"\n{label} ({directory}): narrow-phase pairs / inner nodes opened per cylinder, each alone\n")
        print("| res (m) | configuration | pairs per cylinder | nodes opened per cylinder |")
        print("|---|---|---|---|")
        for res, r in by_res(read(directory / "odt_distance.json")).items():
            for c in r["configs"]:
                cells = [" ".join(map(str, c[k])) if k in c else "-"
                         for k in ("pairs_per_cylinder", "nodes_opened_per_cylinder")]
                print(f"| {res} | {c['name']} | {cells[0]} | {cells[1]} |")
    labels = ", ".join(f"{label} ({COLOURS[i % len(COLOURS)][0]})" for i, (label, _) in enumerate(runs))
    figure = svg_plot.Figure(760, 380, "Distances per configuration (medians over the configurations), "
                                       "microseconds, log-log")
    figure.log_panel((80, 50, 290, 260), "resolution, m (paper's method: red, dashed)", "µs", by_resolution)
    figure.log_panel((450, 50, 290, 260), "margin d, m (solid 0.05 m, dashed 0.02 m)", "µs", by_margin)
    figure.write(pathlib.Path(args.out), f"the search: {labels}")


if __name__ == "__main__":
    main()
