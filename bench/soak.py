#!/usr/bin/env python3
"""The hour-long soak of the node (tests/python/soak.py: 1 kHz joint states, 10 Hz 640x480 PCL clouds, a slow
subscriber, a ~/save_map every 10 s), with the release build. Run inside the tests' loopback-only network
namespace, with the tests' venv and data:

    tests/netns-run target/test-venv/bin/python bench/soak.py --odt target/release/odt \\
        --scan target/test-data/pcl/table_scene_mug_stereo_textured.pcd [--seconds 3600] [--out target/bench]

Writes OUT/soak.json (every sample), OUT/soak.svg (resident memory and latency p99 per minute) and prints the
per-minute table and the counters at the end, as BENCHMARKS.md quotes them."""
import argparse
import json
import pathlib
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

import soak  # noqa: E402


def polyline(points, x_max, y_max, box):
    """An SVG polyline of (x, y) points scaled into box (left, top, width, height)."""
    left, top, width, height = box
    coords = " ".join(f"{left + width * x / x_max:.1f},{top + height * (1 - y / y_max):.1f}" for x, y in points)
    return f'<polyline fill="none" stroke="#1f77b4" stroke-width="1.5" points="{coords}"/>'


def panel(title, unit, points, x_max, box):
    left, top, width, height = box
    y_max = max(y for _, y in points) * 1.15 or 1.0
    parts = [f'<rect x="{left}" y="{top}" width="{width}" height="{height}" fill="none" stroke="#999"/>',
             f'<text x="{left}" y="{top - 6}" font-size="13">{title}</text>',
             f'<text x="{left - 6}" y="{top + 4}" font-size="11" text-anchor="end">{y_max:.0f} {unit}</text>',
             f'<text x="{left - 6}" y="{top + height}" font-size="11" text-anchor="end">0</text>',
             polyline(points, x_max, y_max, box)]
    for minute in range(0, int(x_max) + 1, max(1, int(x_max) // 6)):
        x = left + width * minute / x_max
        parts.append(f'<text x="{x:.1f}" y="{top + height + 14}" font-size="11" text-anchor="middle">{minute}</text>')
    return parts


def plot(report, path):
    minutes = report.seconds / 60
    rss = [(t / 60, kib / 1024) for t, kib in report.rss_kib]
    p99 = [(m + 0.5, row_p99) for m, _, _, row_p99, _ in report.per_minute()]
    parts = ['<svg xmlns="http://www.w3.org/2000/svg" width="720" height="420" font-family="sans-serif">',
             '<rect width="720" height="420" fill="white"/>']
    parts += panel("odt run: resident memory (MiB) over the soak, minutes", "MiB", rss, minutes, (70, 30, 620, 140))
    parts += panel("joint state -> distance latency p99 per minute (the node's own), ms", "ms", p99, minutes,
                   (70, 240, 620, 140))
    parts.append("</svg>")
    path.write_text("\n".join(parts) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--odt", required=True)
    ap.add_argument("--scan", required=True)
    ap.add_argument("--seconds", type=float, default=3600.0)
    ap.add_argument("--out", default="target/bench")
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        report = soak.run(args.odt, work, args.scan, args.seconds)
    rows = report.per_minute()
    (out / "soak.json").write_text(json.dumps({
        "seconds": report.seconds, "rss_kib": report.rss_kib, "per_minute": rows, "counters": report.counters,
        "joints_sent": report.joints_sent, "clouds_sent": report.clouds_sent, "answered_stamps": report.answered_stamps,
        "saves": report.saves, "slow_taken": report.slow_taken,
        "errors": [l for l in report.log.splitlines() if l.startswith(("[ERROR]", "[FATAL]"))],
        "warnings": [l for l in report.log.splitlines() if l.startswith("[WARN]")][:200]}, indent=1))
    plot(report, out / "soak.svg")
    print("| minute | answers | latency p50 (ms) | latency p99 (ms) | RSS at its end (MiB) |")
    print("|---:|---:|---:|---:|---:|")
    for row in rows:
        print("| %d | %d | %.3f | %.3f | %.1f |" % row)
    print(json.dumps(report.counters))
    print(f"joint states sent {report.joints_sent}, answered {report.answered_stamps}; clouds sent "
          f"{report.clouds_sent}; saves {sum(ok for _, ok, _ in report.saves)} of {len(report.saves)}; slow "
          f"subscriber took {report.slow_taken}")


if __name__ == "__main__":
    main()
