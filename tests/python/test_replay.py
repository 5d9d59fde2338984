"""`odt replay` (a recorded motion through the node's logic, offline) against the tests' own references: the
shipped demo trajectory interpolated here at 50 Hz, given as a CSV and as rosbag2 MCAP recordings written by
rosbags; every distance of the output CSV against distance_reference (certified bounds over the occupied
voxels of `odt map build`'s map, read by octomap-python; cylinder poses by yourdfpy); the summary's minima and
violation spans recomputed from the reference distances; the SVG plot parsed; a depth cloud in the recording
against OctoMap's own insertPointCloud of the same points; and every kind of bad input a clear error."""
import dataclasses
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

import cloud_reference as cr
import ros_wire as w
import skip_report
from distance_checks import ACCURACY, POINT_SLACK, SHIPPED_MARGIN, WORLD_FRAME
from distance_reference import (cylinder_world_poses, nearest_voxel, occupied_voxels_from_bt,
                                occupied_voxels_from_tree)
from geometry import read_description
from node_harness import SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_PARAMS, SHIPPED_URDF
from octomap_reference import leaves, read_tree
from odt_cli import run_odt
from wire_reference import store, to_rosbags

DEMO = SHIPPED_PARAMS.parent / "trajectories" / "demo.csv"
# The recordings' rate and the epoch their stamps start at (a real clock's, far from 0: a zero stamp means
# "unstamped").
STEP_NS = 20_000_000
T0_NS = 1_700_000_000 * 10**9
JOINT_STATE = "sensor_msgs/msg/JointState"
# config/params.yaml's safety section: (warning, stop) per cylinder, m.
SHIPPED_THRESHOLDS = (0.2, 0.05)
SHIPPED_OWN_THRESHOLDS = {"flange": (0.1, 0.02)}
ZERO_THRESHOLDS = ["-p", "safety.warning_distance:=0.0", "-p", "safety.stop_distance:=0.0",
                   "-p", "safety.cylinders.flange.warning_distance:=0.0",
                   "-p", "safety.cylinders.flange.stop_distance:=0.0"]
CYLINDER_NAMES = [c["name"] for c in read_description(SHIPPED_DESCRIPTION)[1]]
CYLINDER_LINKS = [c["link"] for c in read_description(SHIPPED_DESCRIPTION)[1]]
# At most this many (sample, cylinder) pairs may be left open by the reference in a whole recording: its
# interval is ~1e-12 m wide, so a distance within it of a threshold or the margin is a rare accident.
MAX_OPEN = 3


def seconds_text(ns):
    """Integer ns as seconds with nine decimals (ns >= 0)."""
    return f"{ns // 10**9}.{ns % 10**9:09d}"


def thresholds(name):
    return SHIPPED_OWN_THRESHOLDS.get(name, SHIPPED_THRESHOLDS)


# ---------------------------------------------------------------- the motion and its reference distances


@dataclasses.dataclass
class Motion:
    """The demo trajectory at 50 Hz: times (ns from 0), joint positions (samples x 6, SHIPPED_JOINTS order)
    and the cylinders placed by yourdfpy at each sample."""
    t_ns: np.ndarray
    positions: np.ndarray
    poses: list


def demo_motion():
    lines = [line.strip() for line in DEMO.read_text().splitlines()]
    lines = [line for line in lines if line and not line.startswith("#")]
    header = lines[0].split(",")
    data = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    knots = data[:, header.index("time")]
    t_ns = np.arange(int(round(knots[-1] * 1e9)) // STEP_NS + 1, dtype=np.int64) * STEP_NS
    positions = np.stack([np.interp(t_ns * 1e-9, knots, data[:, header.index(j)]) for j in SHIPPED_JOINTS],
                         axis=1)
    poses = [cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, dict(zip(SHIPPED_JOINTS, map(float, q))))
             for q in positions]
    return Motion(t_ns, positions, poses)


@dataclasses.dataclass
class Ref:
    """The reference for one cylinder at one sample. kind: "ok" (the distance is in [lower, upper]), "out"
    (no voxel within the margin), "open" (within the margin or not is not certain; lower bounds it) or
    "nopose". `candidates`: (centers, edges) of the voxels that may be the nearest."""
    kind: str
    lower: float
    upper: float
    candidates: tuple = None


def could_be_within(entry, centers, edges, bound):
    """Which voxels may be within `bound` of the cylinder: the cube lies in the ball of its half diagonal
    around its center, the cylinder in the ball of radius hypot(r, h) around its own."""
    pose = entry["world_from_cylinder"]
    reach = math.hypot(entry["radius"], entry["half_height"])
    gap = np.linalg.norm(centers - pose[:3, 3], axis=1) - np.sqrt(3.0) / 2 * edges - reach
    return gap <= bound + 1e-6


def reference_distance(entry, voxels, margin=SHIPPED_MARGIN):
    """distance_reference.nearest_voxel over the voxels that can be within the margin (the others cannot
    change the answer: each is certainly farther than the margin)."""
    if entry["world_from_cylinder"] is None:
        return Ref("nopose", math.nan, math.nan)
    centers, edges = voxels
    near = np.flatnonzero(could_be_within(entry, centers, edges, margin))
    nearest = nearest_voxel(entry["world_from_cylinder"], entry["radius"], entry["half_height"],
                            centers[near], edges[near], margin)
    if nearest is None:
        return Ref("out", margin, math.inf)
    if nearest.ambiguous:
        return Ref("open", nearest.lower, math.inf)
    chosen = near[nearest.candidates]
    return Ref("ok", nearest.lower, nearest.upper, (centers[chosen], edges[chosen]))


def check_row(values, refs, where, names=CYLINDER_NAMES):
    """One CSV row's distances against the reference; returns how many the reference leaves open (of those,
    only the lower bound is checked), recorded in skip_report too."""
    assert len(values) == len(refs) == len(names)
    left_open = 0
    for name, value, ref in zip(names, values, refs):
        if ref.kind == "nopose":
            assert math.isnan(value), (where, name, value)
        elif ref.kind == "out":
            assert value == math.inf, (where, name, value)
        elif ref.kind == "open":
            left_open += 1
            assert value == math.inf or value >= ref.lower - ACCURACY, (where, name, value, ref)
        else:
            assert ref.lower - ACCURACY <= value <= ref.upper + 1e-12, (where, name, value, ref)
    skip_report.record("check_row: within the margin or not, undecidable (lower bound checked only)", left_open)
    return left_open


def at_or_below(ref, threshold):
    """Whether the cylinder's distance is at or below `threshold` by the reference: True, False, or None when
    its interval straddles the threshold."""
    if ref.kind == "nopose":
        return False
    if ref.kind == "ok" and ref.upper + 1e-12 <= threshold:
        return True
    if ref.lower - ACCURACY > threshold:
        return False
    return None


# ---------------------------------------------------------------- files: CSV trajectories, bags, outputs


def write_trajectory_csv(path, t_ns, positions, joints=SHIPPED_JOINTS):
    with open(path, "w") as f:
        f.write("# the demo trajectory at 50 Hz, written by test_replay\n")
        f.write(",".join(["time", *joints]) + "\n")
        for t, row in zip(t_ns, positions):
            f.write(",".join([seconds_text(int(t)), *map(repr, map(float, row))]) + "\n")
    return path


def read_output_csv(path):
    """(header, time texts, distances (rows x cylinders))."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    assert all(len(r) == len(header) for r in rows)
    return header, [r[0] for r in rows], np.array([[float(v) for v in r[1:]] for r in rows]).reshape(
        len(rows), len(header) - 1)


def stamp(ns):
    return w.Time(sec=int(ns) // 10**9, nanosec=int(ns) % 10**9)


def joint_state(names, positions, stamp_ns):
    types = store().types
    return types[JOINT_STATE](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](
            sec=int(stamp_ns) // 10**9, nanosec=int(stamp_ns) % 10**9), frame_id=""),
        name=list(names), position=np.asarray(positions, dtype=np.float64),
        velocity=np.zeros(0), effort=np.zeros(0))


def text_message(text):
    return store().types["std_msgs/msg/String"](data=text)


def write_bag(path, messages, storage=StoragePlugin.MCAP):
    """A rosbag2 recording written by rosbags: `messages` are (topic, type, log time ns, rosbags message), in
    the order they go into the file."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {}
        for topic, msgtype, _t, _m in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store())
        for topic, msgtype, log_ns, message in messages:
            writer.write(connections[topic], int(log_ns), bytes(store().serialize_cdr(message, msgtype)))
    return path


def joint_messages(motion, stamped=True, topic="/joint_states", joints=SHIPPED_JOINTS, count=None):
    """The motion's joint states, log time = stamp (or stamp zero and the log time carrying it)."""
    columns = [SHIPPED_JOINTS.index(j) for j in joints]
    out = []
    for t, row in list(zip(motion.t_ns, motion.positions))[:count]:
        ns = T0_NS + int(t)
        out.append((topic, JOINT_STATE, ns, joint_state(joints, row[columns], ns if stamped else 0)))
    return out


def replay(odt_bin, tmp_path, source, *extra, name="out", check=False):
    """Runs `odt replay` on a bag (a path) or a CSV (("csv", path)) with the shipped params; returns the
    result and the paths of its outputs."""
    out = {"csv": tmp_path / f"{name}.csv", "summary": tmp_path / f"{name}.json", "plot": tmp_path / f"{name}.svg"}
    kind, path = source if isinstance(source, tuple) else ("bag", source)
    result = run_odt(odt_bin, "replay", "--params-file", SHIPPED_PARAMS, f"--{kind}", path, "--out-csv",
                     out["csv"], "--summary-json", out["summary"], "--plot", out["plot"], *extra, check=check)
    return result, out


# ---------------------------------------------------------------- module fixtures: computed once


@pytest.fixture(scope="module")
def motion():
    return demo_motion()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("replay")


@pytest.fixture(scope="module")
def cad_map(odt_bin, work):
    """The shipped cell's map as `odt map build` writes it, and its occupied voxels read by octomap-python."""
    path = work / "cad.ot"
    run_odt(odt_bin, "map", "build", "--params-file", SHIPPED_PARAMS, "--out", path)
    voxels = occupied_voxels_from_bt(path)
    assert len(voxels[0]) > 1000
    return path, voxels


@pytest.fixture(scope="module")
def reference(motion, cad_map):
    """The reference distance of every cylinder at every sample of the motion, over the CAD map."""
    return [[reference_distance(entry, cad_map[1]) for entry in poses] for poses in motion.poses]


@pytest.fixture(scope="module")
def csv_run(odt_bin, work, motion):
    """The motion replayed from a CSV file with the shipped params (thresholds 0.2/0.05, flange 0.1/0.02)."""
    path = write_trajectory_csv(work / "demo50.csv", motion.t_ns, motion.positions)
    result, out = replay(odt_bin, work, ("csv", path), name="csv")
    return path, result, out


def expected_spans(times_ns, refs, values, threshold):
    """The maximal runs of consecutive samples at or below `threshold` by the reference; where its interval
    straddles the threshold (counted in the second value returned), ODT's own distance decides."""
    flags, straddling = [], 0
    for ref, value in zip(refs, values):
        side = at_or_below(ref, threshold)
        if side is None:
            straddling += 1
            side = bool(value <= threshold)
        flags.append(side)
    spans, start = [], None
    for k, flag in enumerate(flags + [False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            spans.append((start, k - 1))
            start = None
    return spans, straddling


def check_summary_against(summary, times_ns, values, refs, poses, voxels, time_tolerance=1e-9):
    """The summary's per-cylinder minima, witnesses, counts and violation spans against the CSV's distances
    and, independently, the reference distances of every sample. Returns the number of spans."""
    assert [c["name"] for c in summary["cylinders"]] == CYLINDER_NAMES
    assert [c["link"] for c in summary["cylinders"]] == CYLINDER_LINKS
    centers, edges = voxels
    total_spans, straddling, open_minima = 0, 0, 0
    for i, c in enumerate(summary["cylinders"]):
        name = c["name"]
        column = values[:, i]
        column_refs = [r[i] for r in refs]
        assert (c["warning_distance"], c["stop_distance"]) == thresholds(name)
        assert c["samples_without_distance"] == int(np.isnan(column).sum())
        assert c["out_of_range_samples"] == int(np.isinf(column).sum())
        out = sum(r.kind == "out" for r in column_refs)
        open_ = sum(r.kind == "open" for r in column_refs)
        assert out <= c["out_of_range_samples"] <= out + open_, name
        finite = np.isfinite(column)
        if not finite.any():
            assert c["min_distance"] is None and c["min_time"] is None and c["voxel_center"] is None
            assert c["violations"] == []
            continue
        # The minimum of the CSV column, at the first sample that has it ...
        k = int(np.flatnonzero(column == column[finite].min())[0])
        assert c["min_distance"] == column[k], name
        assert c["min_time"] == pytest.approx(times_ns[k] * 1e-9, abs=time_tolerance), name
        # ... and the reference's minimum over all samples.
        ok = [r for r in column_refs if r.kind == "ok"]
        assert ok, name
        assert min(r.lower for r in ok) - ACCURACY <= c["min_distance"] <= min(r.upper for r in ok) + 1e-12
        # The witnesses: a point of the cylinder at that sample, a point of an occupied voxel that may be
        # the nearest, the distance apart.
        pose = poses[k][i]["world_from_cylinder"]
        local = np.linalg.inv(pose) @ np.append(c["cylinder_point"], 1.0)
        assert abs(local[2]) <= poses[k][i]["half_height"] + POINT_SLACK, name
        assert math.hypot(local[0], local[1]) <= poses[k][i]["radius"] + POINT_SLACK, name
        center, size = np.array(c["voxel_center"]), c["voxel_size"]
        assert np.all(np.abs(np.array(c["obstacle_point"]) - center) <= size / 2 + POINT_SLACK), name
        assert abs(np.linalg.norm(np.subtract(c["cylinder_point"], c["obstacle_point"])) - c["min_distance"]) \
            <= POINT_SLACK, name
        leaf = np.flatnonzero((np.abs(centers - center).max(axis=1) <= 1e-9) & (np.abs(edges - size) <= 1e-9))
        assert len(leaf) == 1, (name, center, size)
        if column_refs[k].kind == "ok":
            candidates, sizes = column_refs[k].candidates
            assert np.any((np.abs(candidates - center).max(axis=1) <= 1e-9) & (np.abs(sizes - size) <= 1e-9)), name
        else:
            # The reference leaves that sample open: it names no candidates to find the voxel among.
            open_minima += 1
        assert c["in_collision"] == (c["min_distance"] == 0.0)
        # The violation spans, recomputed from the reference.
        expected = []
        for level, threshold in zip(("warning", "stop"), thresholds(name)):
            spans, s = expected_spans(times_ns, column_refs, column, threshold)
            straddling += s
            for a, b in spans:
                span_refs = [r for r in column_refs[a:b + 1] if r.kind == "ok"]
                smallest = float(column[a:b + 1].min())
                assert min(r.lower for r in span_refs) - ACCURACY <= smallest \
                    <= min(r.upper for r in span_refs) + 1e-12
                expected.append((level, times_ns[a] * 1e-9, times_ns[b] * 1e-9, b - a + 1, smallest))
        got = [(v["level"], v["start"], v["end"], v["samples"], v["min_distance"]) for v in c["violations"]]
        assert sorted(got, key=lambda v: (v[1], v[0] == "stop")) == got, "sorted by start, warning first"
        expected.sort(key=lambda v: (v[1], v[0] == "stop"))
        assert [(v[0], v[3], v[4]) for v in got] == [(v[0], v[3], v[4]) for v in expected], name
        for g, e in zip(got, expected):
            assert g[1] == pytest.approx(e[1], abs=time_tolerance) and g[2] == pytest.approx(e[2], abs=time_tolerance)
        total_spans += len(got)
    skip_report.record("check_summary_against: threshold straddled by the reference, ODT's distance decided",
                       straddling)
    skip_report.record("check_summary_against: minimum at an open sample, its voxel not checked against "
                       "the candidates", open_minima)
    assert straddling <= MAX_OPEN
    assert summary["violated"] == (total_spans > 0)
    return total_spans


# ---------------------------------------------------------------- the CSV replay against the reference


def test_every_distance_of_a_csv_replay_equals_the_reference(csv_run, motion, reference):
    path, result, out = csv_run
    # The demo gets within the flange's warning distance of the cell: the shipped thresholds are violated.
    flange = CYLINDER_NAMES.index("flange")
    assert any(r[flange].kind == "ok" and r[flange].upper < 0.1 for r in reference)
    assert result.returncode == 2, result.stderr
    assert "threshold" in result.stderr
    header, times, values = read_output_csv(out["csv"])
    assert header == ["time", *CYLINDER_NAMES]
    assert times == [seconds_text(int(t)) for t in motion.t_ns]
    left_open = sum(check_row(values[k], reference[k], times[k]) for k in range(len(times)))
    assert left_open <= MAX_OPEN
    # Both kinds of rows occur: distances within the margin and beyond it.
    assert np.isfinite(values).any() and np.isinf(values).any() and not np.isnan(values).any()
    assert not list(out["csv"].parent.glob("*.partial"))  # (hidden files too: pathlib matches them)


def test_the_summary_has_the_references_minima_and_violation_spans(csv_run, motion, reference, cad_map):
    path, result, out = csv_run
    summary = json.loads(out["summary"].read_text())
    _header, _times, values = read_output_csv(out["csv"])
    spans = check_summary_against(summary, motion.t_ns, values, reference, motion.poses, cad_map[1])
    assert spans >= 2 and summary["violated"]
    assert summary["samples"] == len(motion.t_ns)
    assert summary["start"] == 0.0 and summary["end"] == pytest.approx(motion.t_ns[-1] * 1e-9, abs=1e-9)
    assert summary["recorded_seconds"] == pytest.approx(motion.t_ns[-1] * 1e-9, abs=1e-9)
    assert summary["max_distance"] == SHIPPED_MARGIN
    assert summary["unverified_samples"] == 0
    assert summary["input"] == str(path)
    assert summary["world_frame"] == WORLD_FRAME
    root = ET.parse(SHIPPED_DESCRIPTION).getroot()
    assert summary["robot"] == f"{root.get('brand')} {root.get('model')}"
    assert summary["map_revision"] == 1
    assert summary["clouds_integrated"] == 0
    assert summary["clouds_skipped"] == {"count": 0, "first": []}
    assert summary["bad_transforms"] == {"count": 0, "first": []}
    assert summary["joint_states_ignored"] == 0
    assert summary["processing_seconds"] > 0 and summary["speed_factor"] > 0


SVG = "{http://www.w3.org/2000/svg}"


def polyline_points(element):
    return np.array([[float(v) for v in p.split(",")] for p in element.get("points").split()]).reshape(-1, 2)


def check_plot(path, summary):
    """The SVG: one or more distance polylines for each cylinder with a distance, none for the others, all
    inside the view box; a threshold line per distinct (level, value); a shaded rect per violation span.
    Returns the threshold lines ((level, value) -> (x1, x2, y)) and the polylines' points by cylinder."""
    root = ET.parse(path).getroot()
    assert root.tag == f"{SVG}svg"
    x0, y0, width, height = map(float, root.get("viewBox").split())
    lines = {}
    for line in root.iter(f"{SVG}line"):
        if line.get("class") == "threshold":
            key = (line.get("data-level"), float(line.get("data-value")))
            assert key not in lines, key
            assert line.get("y1") == line.get("y2")
            lines[key] = (float(line.get("x1")), float(line.get("x2")), float(line.get("y1")))
    expected_lines = {(level, v) for c in summary["cylinders"]
                      for level, v in (("warning", c["warning_distance"]), ("stop", c["stop_distance"]))}
    assert set(lines) == expected_lines
    # Smaller distances lower down, on one linear scale.
    by_value = sorted({(v, y) for (_level, v), (_x1, _x2, y) in lines.items()})
    assert len({v for v, _y in by_value}) == len(by_value), "one height per value"
    ys = [y for _v, y in by_value]
    assert ys == sorted(ys, reverse=True) and len(set(ys)) == len(ys)
    if len(by_value) >= 2:
        (va, ya), (vb, yb) = by_value[0], by_value[-1]
        scale = (ya - yb) / (vb - va)
        for v, y in by_value:
            assert abs(ya - (v - va) * scale - y) <= 0.02, (v, y)
    left = min(x1 for x1, _x2, _y in lines.values())
    right = max(x2 for _x1, x2, _y in lines.values())
    polylines = {}
    for p in root.iter(f"{SVG}polyline"):
        if p.get("class") == "distance":
            points = polyline_points(p)
            assert len(points) >= 1
            assert np.all((points[:, 0] >= x0) & (points[:, 0] <= x0 + width)), p.get("data-cylinder")
            assert np.all((points[:, 1] >= y0) & (points[:, 1] <= y0 + height)), p.get("data-cylinder")
            assert np.all((points[:, 0] >= left - 0.01) & (points[:, 0] <= right + 0.01))
            assert np.all(np.diff(points[:, 0]) >= 0), "time runs left to right"
            polylines.setdefault(p.get("data-cylinder"), []).append(points)
    with_distance = {c["name"] for c in summary["cylinders"] if c["samples_without_distance"] < summary["samples"]}
    assert set(polylines) == with_distance
    rects = [(r.get("data-cylinder"), r.get("data-level")) for r in root.iter(f"{SVG}rect")
             if r.get("class") == "violation"]
    spans = [(c["name"], v["level"]) for c in summary["cylinders"] for v in c["violations"]]
    assert sorted(rects) == sorted(spans)
    for r in root.iter(f"{SVG}rect"):
        if r.get("class") == "violation":
            x, wd = float(r.get("x")), float(r.get("width"))
            assert x0 <= x and wd > 0 and x + wd <= x0 + width + 1.0
    return lines, polylines


def test_the_plot_shows_every_cylinder_the_thresholds_and_the_violations(csv_run):
    _path, _result, out = csv_run
    summary = json.loads(out["summary"].read_text())
    lines, polylines = check_plot(out["plot"], summary)
    assert set(lines) == {("warning", 0.2), ("stop", 0.05), ("warning", 0.1), ("stop", 0.02)}
    assert summary["violated"] and any(c["violations"] for c in summary["cylinders"])
    # Each cylinder's lowest point is its minimum on the thresholds' scale.
    by_value = sorted((v, y) for (_l, v), (_a, _b, y) in lines.items())
    (va, ya), (vb, yb) = by_value[0], by_value[-1]
    for c in summary["cylinders"]:
        if c["min_distance"] is None:
            continue
        lowest = max(points[:, 1].max() for points in polylines[c["name"]])
        assert lowest == pytest.approx(ya - (c["min_distance"] - va) * (ya - yb) / (vb - va), abs=0.02), c["name"]


def test_thresholds_of_zero_pass_the_demo(odt_bin, tmp_path, csv_run, reference):
    """With every threshold 0 only a collision violates them: the reference finds none in the demo."""
    assert all(r.lower > ACCURACY for refs in reference for r in refs if r.kind == "ok")
    path = csv_run[0]
    result, out = replay(odt_bin, tmp_path, ("csv", path), *ZERO_THRESHOLDS)
    assert result.returncode == 0, result.stderr
    summary = json.loads(out["summary"].read_text())
    assert not summary["violated"]
    assert all(c["violations"] == [] and (c["warning_distance"], c["stop_distance"]) == (0.0, 0.0)
               for c in summary["cylinders"])
    # The thresholds change nothing else.
    assert out["csv"].read_text() == csv_run[2]["csv"].read_text()
    root = ET.parse(out["plot"]).getroot()
    assert not [r for r in root.iter(f"{SVG}rect") if r.get("class") == "violation"]


# ---------------------------------------------------------------- bags: the same motion recorded


def jittered(messages, seed=3):
    """Log times a few ms after the stamps, and the file order shuffled within groups of three: a recorder
    whose threads write slightly out of order."""
    rng = np.random.default_rng(seed)
    late = [(t, ty, log + int(rng.integers(0, 4_000_000)), m) for t, ty, log, m in messages]
    out = []
    for start in range(0, len(late), 3):
        group = late[start:start + 3]
        out += [group[i] for i in rng.permutation(len(group))]
    assert [m[2] for m in out] != sorted(m[2] for m in out)
    return out


def with_other_topics(messages):
    """A /chatter topic at 10 Hz and another robot's joint states on the same topic, interleaved."""
    out = []
    for k, m in enumerate(messages):
        out.append(m)
        if k % 5 == 0:
            out.append(("/chatter", "std_msgs/msg/String", m[2] + 1000, text_message(f"hello {k}")))
        if k % 50 == 0:
            out.append(("/joint_states", JOINT_STATE, m[2] + 2000,
                        joint_state(["gripper_left", "gripper_right"], [0.01, 0.01], m[2] + 2000)))
    return out


def split_bag(path, messages):
    """One recording in two MCAP files, as `ros2 bag record --max-bag-size` splits it: metadata.yaml lists
    both, in order (written as two bags by rosbags, the second's file moved into the first)."""
    half = len(messages) // 2
    first = write_bag(path.parent / "part0", messages[:half])
    second = write_bag(path.parent / "part1", messages[half:])
    path.mkdir()
    (first / "part0.mcap").rename(path / "part0.mcap")
    (second / "part1.mcap").rename(path / "part1.mcap")
    metadata = (first / "metadata.yaml").read_text()
    assert "  relative_file_paths:\n  - part0.mcap\n" in metadata
    (path / "metadata.yaml").write_text(metadata.replace(
        "  relative_file_paths:\n  - part0.mcap\n", "  relative_file_paths:\n  - part0.mcap\n  - part1.mcap\n"))
    return path


VARIANTS = {
    "ordered": lambda m, path: write_bag(path, joint_messages(m)),
    "jittered": lambda m, path: write_bag(path, jittered(joint_messages(m))),
    "other_topics": lambda m, path: write_bag(path, with_other_topics(joint_messages(m))),
    "unstamped": lambda m, path: write_bag(path, joint_messages(m, stamped=False)),
    "one_mcap_file": lambda m, path: next(write_bag(path, joint_messages(m)).glob("*.mcap")),
    "split_files": lambda m, path: split_bag(path, joint_messages(m)),
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_a_bag_of_the_motion_gives_the_csvs_distances(odt_bin, tmp_path, motion, csv_run, variant):
    source = VARIANTS[variant](motion, tmp_path / "bag")
    result, out = replay(odt_bin, tmp_path, source)
    assert result.returncode == 2, result.stderr
    header, times, values = read_output_csv(out["csv"])
    csv_header, _csv_times, csv_values = read_output_csv(csv_run[2]["csv"])
    assert header == csv_header
    # The stamps (or, unstamped, the log times) in order, the same distances to the bit.
    assert times == [seconds_text(T0_NS + int(t)) for t in motion.t_ns]
    assert np.array_equal(values, csv_values)
    summary = json.loads(out["summary"].read_text())
    assert summary["input"] == str(source)
    assert summary["samples"] == len(motion.t_ns)
    assert summary["joint_states_ignored"] == (len(range(0, len(motion.t_ns), 50)) if variant == "other_topics"
                                              else 0)
    # The span of the recording's log times (a few ms later than the stamps when jittered).
    assert summary["recorded_seconds"] == pytest.approx(motion.t_ns[-1] * 1e-9, abs=5e-3)
    # The same minima and spans as the CSV's, shifted to the recording's clock.
    csv_summary = json.loads(csv_run[2]["summary"].read_text())
    for mine, theirs in zip(summary["cylinders"], csv_summary["cylinders"]):
        assert mine["min_distance"] == theirs["min_distance"]
        if theirs["min_time"] is None:
            assert mine["min_time"] is None
        else:
            assert mine["min_time"] == pytest.approx(theirs["min_time"] + T0_NS * 1e-9, abs=1e-6)
        assert [(v["level"], v["samples"], v["min_distance"]) for v in mine["violations"]] == \
            [(v["level"], v["samples"], v["min_distance"]) for v in theirs["violations"]]


def test_a_joint_never_recorded_leaves_its_cylinders_unverified(odt_bin, tmp_path, motion, cad_map):
    """joint_6 is not in the recording: the cylinders after it have no pose, so nothing about them is verified
    (exit 1, naming them), while the others' distances are still written and right."""
    count = 20
    bag = write_bag(tmp_path / "bag", joint_messages(motion, joints=SHIPPED_JOINTS[:5], count=count))
    result, out = replay(odt_bin, tmp_path, bag)
    assert result.returncode == 1
    placed = [cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, dict(zip(SHIPPED_JOINTS[:5], map(float, q))))
              for q in motion.positions[:count, :5]]
    unplaced = [e["name"] for e in placed[0] if e["world_from_cylinder"] is None]
    assert unplaced == ["flange"]
    assert "not verified" in result.stderr and f"flange ({count} samples)" in result.stderr, result.stderr
    assert str(bag) in result.stderr
    _header, times, values = read_output_csv(out["csv"])
    assert len(times) == count
    left_open = sum(check_row(values[k], [reference_distance(e, cad_map[1]) for e in placed[k]], times[k])
                    for k in range(count))
    assert left_open <= MAX_OPEN
    summary = json.loads(out["summary"].read_text())
    assert summary["unverified_samples"] == count
    flange = summary["cylinders"][CYLINDER_NAMES.index("flange")]
    assert flange["samples_without_distance"] == count and flange["min_distance"] is None
    _lines, polylines = check_plot(out["plot"], summary)
    assert "flange" not in polylines


# ---------------------------------------------------------------- a cell of two robots

# The right arm faces the left one 2.6 m along x (x, yaw); both arms stand in the shipped cell's map.
RIGHT_AT = (2.6, math.pi)


def cell_params(path, cad_map_path):
    """Two shipped arms, left at the origin and right at RIGHT_AT, each on its own joint-state topic, on the
    shipped cell's map (as `odt map build` wrote it) and margin."""
    arm = f"        urdf: {SHIPPED_URDF}\n        description: {SHIPPED_DESCRIPTION}\n"
    path.write_text("odt:\n  ros__parameters:\n    robots:\n      names: [left, right]\n"
                    f"      left:\n{arm}      right:\n{arm}        world_from_root:\n"
                    f"          translation: [{RIGHT_AT[0]}, 0.0, 0.0]\n"
                    f"          rotation_rpy: [0.0, 0.0, {RIGHT_AT[1]}]\n"
                    f"    map:\n      resolution: 0.05\n      file: {cad_map_path}\n"
                    f"    distance:\n      max_distance: {SHIPPED_MARGIN}\n")
    return path


def test_a_cell_is_replayed_from_each_robots_topic_and_from_a_csv_of_both(odt_bin, tmp_path, motion, cad_map):
    """The left arm runs the demo motion while the right one turns its first joint slowly, each recorded on its
    own topic: every row of the output (one per joint state) has both arms' distances to the map as the reference
    has them, each arm at its newest joint state; a CSV trajectory of both arms' joints gives the same distances."""
    count = 40
    params = cell_params(tmp_path / "cell.yaml", cad_map[0])
    right_positions = np.zeros((count, 6))
    right_positions[:, 0] = np.linspace(0.0, 0.6, count)
    messages = []
    for k, (t, row) in enumerate(zip(motion.t_ns[:count], motion.positions[:count])):
        ns = T0_NS + int(t)
        # The right arm's joint state first, then the left's at the same stamp.
        messages.append(("/right/joint_states", JOINT_STATE, ns, joint_state(SHIPPED_JOINTS, right_positions[k], ns)))
        messages.append(("/left/joint_states", JOINT_STATE, ns, joint_state(SHIPPED_JOINTS, row, ns)))
    bag = write_bag(tmp_path / "bag", messages)
    out = tmp_path / "cell.csv"
    result = run_odt(odt_bin, "replay", "--params-file", params, "--bag", bag, "--out-csv", out, check=False)
    # The first answer, to the right arm, has the left arm (but its base) without a pose: not verified.
    assert result.returncode == 1 and "left/turret (1 samples)" in result.stderr, result.stderr
    header, times, values = read_output_csv(out)
    names = [f"{robot}/{c}" for robot in ("left", "right") for c in CYLINDER_NAMES]
    assert header == ["time", *names]
    assert len(times) == 2 * count
    mount = np.eye(4)
    mount[:3, :3] = [[math.cos(RIGHT_AT[1]), -math.sin(RIGHT_AT[1]), 0],
                     [math.sin(RIGHT_AT[1]), math.cos(RIGHT_AT[1]), 0], [0, 0, 1]]
    mount[:3, 3] = [RIGHT_AT[0], 0.0, 0.0]
    left_open = 0
    for k in range(count):
        right = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION,
                                     dict(zip(SHIPPED_JOINTS, map(float, right_positions[k]))), mount)
        # Row 2k answers the right arm's joint state: the left arm is still at sample k - 1 (no pose at first).
        left_before = motion.poses[k - 1] if k else cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, {})
        for row, left in ((2 * k, left_before), (2 * k + 1, motion.poses[k])):
            refs = [reference_distance(e, cad_map[1]) for e in left + right]
            left_open += check_row(values[row], refs, times[row], names)
    assert left_open <= MAX_OPEN
    assert np.isfinite(values).any(), "some cylinder near the cell's structure"
    # The same motion as a CSV of the cell's joints: the same distances as the bag's rows of the left arm.
    columns = [f"left/{j}" for j in SHIPPED_JOINTS] + [f"right/{j}" for j in SHIPPED_JOINTS]
    trajectory = write_trajectory_csv(tmp_path / "cell_trajectory.csv", motion.t_ns[:count],
                                      np.hstack([motion.positions[:count], right_positions]), columns)
    out_csv = tmp_path / "cell_from_csv.csv"
    result = run_odt(odt_bin, "replay", "--params-file", params, "--csv", trajectory, "--out-csv", out_csv,
                     check=False)
    assert result.returncode in (0, 2), result.stderr
    _header, _times, from_csv = read_output_csv(out_csv)
    assert np.array_equal(from_csv, values[1::2])
    # --topic names the one robot's topic: refused for a cell, saying why.
    result = run_odt(odt_bin, "replay", "--params-file", params, "--bag", bag, "--topic", "/joint_states",
                     "--out-csv", out, check=False)
    assert result.returncode != 0 and "robots.NAME.joint_states" in result.stderr, result.stderr


# ---------------------------------------------------------------- a depth cloud in the recording

CLOUD_TOPIC = "/camera/points"
# The sensor, above and beside the arm, looking at a wall across the arm's path to the pillar (the flange
# runs into it at t ~ 10.3 s, the wrist comes within its warning distance); binary fractions, so that every
# point is exact in float32 in the camera frame and in the world frame alike.
SENSOR_AT = (0.0, 0.25, 2.0)
# The cloud is stamped 1.8 s before it is recorded (a slow pipeline): the self filter must place the arm
# at the stamp, where the cloud also sees its flange and wrist, not where the last joint state has it.
CLOUD_STAMP_NS = 200_000_000
CLOUD_LOG_NS = 2_003_000_000
SELF_FILTER_PADDING = 0.05  # map.self_filter_padding in config/params.yaml
TF_LOG_NS = 2_111_000_000  # the cloud waits for its transform (clouds.wait 0.2 s)
STRAY_LOG_NS = 12_003_000_000  # a cloud in a frame no transform reaches: waits, then skipped
BAD_TF_LOG_NS = 5_001_000_000


def wall_points():
    step = 1.0 / 64
    xs, zs = np.meshgrid(np.arange(-0.5, 0.5, step), np.arange(1.0, 2.0, step))
    return np.stack([xs.ravel(), np.full(xs.size, 1.71875), zs.ravel()], axis=1)


def on_cylinder_surfaces(entries, names):
    """Points on the side and the caps of the named cylinders, in the world."""
    out = []
    for e in (e for e in entries if e["name"] in names):
        r, h = e["radius"], e["half_height"]
        angle, z = np.meshgrid(np.linspace(0, 2 * np.pi, 48, endpoint=False), np.linspace(-h, h, 5))
        side = np.stack([r * np.cos(angle.ravel()), r * np.sin(angle.ravel()), z.ravel()], axis=1)
        rho, angle = np.meshgrid(np.linspace(0, r, 4), np.linspace(0, 2 * np.pi, 24, endpoint=False))
        caps = [np.stack([rho.ravel() * np.cos(angle.ravel()), rho.ravel() * np.sin(angle.ravel()),
                          np.full(rho.size, s * h)], axis=1) for s in (-1, 1)]
        local = np.vstack([side, *caps])
        pose = e["world_from_cylinder"]
        out.append(local @ pose[:3, :3].T + pose[:3, 3])
    return np.vstack(out)


def distance_to_cylinder(points, entry):
    local = (points - entry["world_from_cylinder"][:3, 3]) @ entry["world_from_cylinder"][:3, :3]
    radial = np.maximum(np.hypot(local[:, 0], local[:, 1]) - entry["radius"], 0.0)
    axial = np.maximum(np.abs(local[:, 2]) - entry["half_height"], 0.0)
    return np.hypot(radial, axial)


@pytest.fixture(scope="module")
def cloud_run(odt_bin, work, motion):
    world = wall_points()
    camera = world - np.array(SENSOR_AT)
    assert np.array_equal(camera.astype(np.float32).astype(np.float64) + np.array(SENSOR_AT), world)
    k_stamp = int(np.flatnonzero(motion.t_ns == CLOUD_STAMP_NS)[0])
    arm = on_cylinder_surfaces(motion.poses[k_stamp], {"wrist", "flange"})
    seen = np.vstack([camera, arm - np.array(SENSOR_AT)])
    cloud = cr.pointcloud2(seen, header=w.Header(stamp=stamp(T0_NS + CLOUD_STAMP_NS), frame_id="camera"))
    stray = cr.pointcloud2(camera, header=w.Header(stamp=stamp(T0_NS + STRAY_LOG_NS), frame_id="nowhere"))
    tf = cr.tf_message([("world", "camera", stamp(T0_NS), SENSOR_AT, (0.0, 0.0, 0.0, 1.0))])
    # A transform no one can use (its rotation is not a unit quaternion): ignored, and said so.
    bad_tf = cr.tf_message([("world", "gripper_camera", stamp(T0_NS + BAD_TF_LOG_NS), (0.0, 0.0, 1.0),
                             (0.0, 0.0, 0.0, 2.0))])
    messages = joint_messages(motion) + [
        (CLOUD_TOPIC, "sensor_msgs/msg/PointCloud2", T0_NS + CLOUD_LOG_NS,
         to_rosbags("sensor_msgs/msg/PointCloud2", cloud)),
        ("/tf_static", "tf2_msgs/msg/TFMessage", T0_NS + TF_LOG_NS, to_rosbags("tf2_msgs/msg/TFMessage", tf)),
        ("/tf", "tf2_msgs/msg/TFMessage", T0_NS + BAD_TF_LOG_NS, to_rosbags("tf2_msgs/msg/TFMessage", bad_tf)),
        (CLOUD_TOPIC, "sensor_msgs/msg/PointCloud2", T0_NS + STRAY_LOG_NS,
         to_rosbags("sensor_msgs/msg/PointCloud2", stray)),
    ]
    messages.sort(key=lambda m: m[2])
    bag = write_bag(work / "cloud_bag", messages)
    # The recording's one cloud stands for the whole motion: its map's age would otherwise make the verdict
    # UNKNOWN after safety.max_map_age (test_a_map_older_than_max_map_age_is_not_verified).
    result, out = replay(odt_bin, work, bag, "-p", f"clouds.topics:=[{CLOUD_TOPIC}]", "-p",
                         "safety.max_map_age:=1000.0", name="cloud")
    return world, arm, result, out


@pytest.fixture(scope="module")
def wall_map(work, cad_map, cloud_run):
    """OctoMap's map of the cell with the wall: the CAD map read by octomap-python, then its own
    insertPointCloud of the wall's world points from the sensor origin. (ODT keeps CAD cells static; no ray
    of this cloud crosses one, checked here, so OctoMap's updates apply unchanged.)"""
    world = cloud_run[0]  # the self filter drops the arm's points (checked in the test)
    tree = read_tree(cad_map[0])
    before = leaves(tree)
    tree.insertPointCloud(world.astype(np.float32).astype(np.float64), np.array(SENSOR_AT, dtype=np.float64),
                          maxrange=-1.0, lazy_eval=False, discretize=False)
    after = leaves(tree)
    assert all(key in after and after[key] >= value for key, value in before.items())
    voxels = occupied_voxels_from_tree(tree)
    assert len(voxels[0]) > len(cad_map[1][0]) + 200
    # The wall's voxels: those that are not the CAD map's (all of which are still there).
    key = lambda centers, edges: [tuple(np.round([*c, e], 9)) for c, e in zip(centers, edges)]  # noqa: E731
    cad = set(key(*cad_map[1]))
    mine = key(*voxels)
    assert cad <= set(mine)
    new = np.array([k not in cad for k in mine])
    return voxels, (voxels[0][new], voxels[1][new])


def test_a_map_older_than_max_map_age_is_not_verified(cloud_run, odt_bin, work, motion):
    """The recording above with the default safety.max_map_age (1 s): with clouds configured, a sample whose map
    has not changed for longer is UNKNOWN, so the replay is not verified (exit 1, the cause named). The map counts
    from the recording's first event: the first UNKNOWN sample is the first one more than 1 s after it."""
    result, out = replay(odt_bin, work, work / "cloud_bag", "-p", f"clouds.topics:=[{CLOUD_TOPIC}]", name="stale")
    assert result.returncode == 1, result.stderr
    assert "not verified" in result.stderr and "safety.max_map_age" in result.stderr, result.stderr
    summary = json.loads(out["summary"].read_text())
    unknown = [v for v in summary["verdicts"] if v["state"] == "UNKNOWN"]
    assert unknown and all(any("safety.max_map_age" in r for r in v["reasons"]) for v in unknown), unknown
    first_ns = T0_NS + int(motion.t_ns[0])  # the first event: a joint state (log time = stamp)
    assert first_ns < T0_NS + CLOUD_LOG_NS
    first_stale_ns = min(T0_NS + int(t) for t in motion.t_ns if T0_NS + int(t) - first_ns > 10**9)
    assert math.isclose(unknown[0]["start"], first_stale_ns * 1e-9, abs_tol=1e-6), (unknown[0], first_stale_ns)
    assert summary["unknown_samples"] == sum(v["samples"] for v in unknown)


def test_a_recorded_cloud_lowers_the_distances_as_octomaps_map_says(cloud_run, wall_map, motion, reference, csv_run):
    world, arm, result, out = cloud_run
    assert result.returncode == 2, result.stderr
    # The self filter, with the arm at the cloud's stamp, drops the points on the arm and keeps the wall's
    # (the reference map has the wall only). Where the last joint state before the cloud's integration has
    # the arm, most of those points would be off it: kept, they would be obstacles next to the flange.
    k_stamp = int(np.flatnonzero(motion.t_ns == CLOUD_STAMP_NS)[0])
    arm32 = arm.astype(np.float32).astype(np.float64)
    at_stamp = np.min([distance_to_cylinder(arm32, e) for e in motion.poses[k_stamp]], axis=0)
    assert at_stamp.max() < 1e-5
    assert min(distance_to_cylinder(world, e).min() for e in motion.poses[k_stamp]) > 0.5
    k_latest = int(np.flatnonzero(motion.t_ns < TF_LOG_NS)[-1])
    at_latest = np.min([distance_to_cylinder(arm32, e) for e in motion.poses[k_latest]], axis=0)
    assert (at_latest > SELF_FILTER_PADDING + 0.02).sum() > 200
    header, times, values = read_output_csv(out["csv"])
    csv_values = read_output_csv(csv_run[2]["csv"])[2]
    joint_times = [seconds_text(T0_NS + int(t)) for t in motion.t_ns]
    # One sample more than the joint states: the new map answered with the last joint state, when the
    # cloud's transform came (the cloud waited for it), between that joint state and the next.
    assert len(times) == len(joint_times) + 1
    extra = next(k for k, (a, b) in enumerate(zip(times, joint_times)) if a != b)
    assert times[:extra] + times[extra + 1:] == joint_times
    extra_ns = int(times[extra].replace(".", ""))
    assert T0_NS + CLOUD_LOG_NS <= extra_ns <= T0_NS + CLOUD_LOG_NS + 200_000_000
    assert extra_ns == T0_NS + TF_LOG_NS
    last = extra - 1
    assert T0_NS + motion.t_ns[last] <= extra_ns < T0_NS + motion.t_ns[last + 1]
    # Up to the cloud's integration: the CAD map, the CSV replay's distances.
    assert np.array_equal(values[:extra], csv_values[:extra])
    # From then on: the map with the wall, by the reference over OctoMap's map (where none of the wall's
    # voxels can be nearer than the CAD map's nearest, or within the margin, the CAD map's reference holds).
    voxels, wall_voxels = wall_map

    def wall_reference(k, i):
        entry, cad = motion.poses[k][i], reference[k][i]
        bound = cad.upper if cad.kind == "ok" else SHIPPED_MARGIN
        if cad.kind == "nopose" or not could_be_within(entry, *wall_voxels, bound).any():
            return cad
        return reference_distance(entry, voxels)

    after = [last] + list(range(last + 1, len(motion.t_ns)))
    rows = [extra] + [k + 1 for k in after[1:]]
    refs = {k: [wall_reference(k, i) for i in range(len(CYLINDER_NAMES))] for k in after}
    left_open = sum(check_row(values[row], refs[k], times[row]) for row, k in zip(rows, after))
    assert left_open <= MAX_OPEN
    # The wall matters: some distances drop well below the CAD map's, and ODT's with them; the flange hits it.
    dropped = [(row, i) for row, k in zip(rows, after) for i in range(len(CYLINDER_NAMES))
               if refs[k][i].kind == "ok" and refs[k][i].upper < reference[k][i].lower - 0.05]
    assert len(dropped) > 20
    assert all(values[row, i] < csv_values[row - 1, i] - 0.05 for row, i in dropped)
    flange = CYLINDER_NAMES.index("flange")
    assert any(refs[k][flange].kind == "ok" and refs[k][flange].upper == 0.0 for k in after)
    # The summary: the cloud counted, the stray one skipped, minima and spans from both references.
    summary = json.loads(out["summary"].read_text())
    assert summary["clouds_integrated"] == 1 and summary["map_revision"] == 2
    skipped = summary["clouds_skipped"]
    assert skipped["count"] == 1 and len(skipped["first"]) == 1, skipped
    assert "nowhere" in skipped["first"][0] and CLOUD_TOPIC in skipped["first"][0], skipped
    bad = summary["bad_transforms"]
    assert bad["count"] == 1 and len(bad["first"]) == 1, bad
    assert "/tf:" in bad["first"][0] and "gripper_camera" in bad["first"][0], bad
    assert summary["cylinders"][flange]["in_collision"]
    assert any(v["level"] == "stop" for v in summary["cylinders"][flange]["violations"])
    assert "nowhere" in result.stderr
    sample_ns = [T0_NS + int(t) for t in motion.t_ns[:extra]] + [extra_ns] + \
        [T0_NS + int(t) for t in motion.t_ns[extra:]]
    sample_refs = reference[:extra] + [refs[k] for k in after]
    sample_poses = motion.poses[:extra] + [motion.poses[k] for k in after]
    # The minima's voxels are in the map with the wall (the CAD cells are all still there).
    check_summary_against(summary, np.array(sample_ns), values, sample_refs, sample_poses, voxels,
                          time_tolerance=1e-6)


# ---------------------------------------------------------------- bad input: exit 1, the culprit named


def failing(odt_bin, tmp_path, source, *extra):
    result, out = replay(odt_bin, tmp_path, source, *extra)
    assert result.returncode == 1, (result.returncode, result.stdout, result.stderr)
    assert "odt: error:" in result.stderr
    assert not out["csv"].exists() and not out["summary"].exists() and not out["plot"].exists()
    assert not list(tmp_path.glob("*.partial"))
    return result.stderr


def test_a_truncated_mcap_file_is_an_error_naming_it(odt_bin, tmp_path, motion):
    bag = write_bag(tmp_path / "bag", joint_messages(motion))
    whole = next(bag.glob("*.mcap")).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[: len(whole) // 2])
    message = failing(odt_bin, tmp_path, cut)
    assert str(cut) in message and "truncated or corrupt" in message, message


def test_a_bag_without_the_joint_states_lists_its_topics(odt_bin, tmp_path):
    bag = write_bag(tmp_path / "bag", [("/chatter", "std_msgs/msg/String", T0_NS + k, text_message("hi"))
                                       for k in range(5)])
    message = failing(odt_bin, tmp_path, bag)
    assert str(bag) in message and "/joint_states" in message, message
    assert "/chatter (std_msgs/msg/String)" in message, message


def test_a_joint_topic_of_another_type_is_an_error(odt_bin, tmp_path, motion):
    bag = write_bag(tmp_path / "bag", with_other_topics(joint_messages(motion, count=20)))
    message = failing(odt_bin, tmp_path, bag, "--topic", "/chatter")
    assert "/chatter" in message and "std_msgs/msg/String" in message and JOINT_STATE in message, message


def test_joint_states_far_out_of_time_order_are_an_error(odt_bin, tmp_path, motion):
    """The reader sorts what a recorder wrote slightly out of order (within 1 s), not more."""
    messages = joint_messages(motion, count=300)
    late = messages.pop(100)  # recorded at 2.0 s, written after the one of 4.0 s
    messages.insert(200, late)
    message = failing(odt_bin, tmp_path, write_bag(tmp_path / "bag", messages))
    assert "out of time order" in message and "/joint_states" in message, message
    assert seconds_text(late[2]) in message, message


def test_a_sqlite3_bag_is_refused_with_its_storage_named(odt_bin, tmp_path, motion):
    bag = write_bag(tmp_path / "bag", joint_messages(motion, count=20), storage=StoragePlugin.SQLITE3)
    assert "sqlite3" in (bag / "metadata.yaml").read_text()
    message = failing(odt_bin, tmp_path, bag)
    assert str(bag / "metadata.yaml") in message and "sqlite3" in message and "mcap" in message, message


@pytest.mark.parametrize("edit, words", [
    ("drop_joint_6", ["no column for joint(s) joint_6"]),
    ("unknown_column", ["line 2", "column 'joint_7'"]),
    ("not_a_number", ["line 5", "column 'joint_3'", "'0.3x'"]),
], ids=["missing_joint", "unknown_column", "not_a_number"])
def test_a_bad_csv_trajectory_is_an_error_naming_the_place(odt_bin, tmp_path, motion, edit, words):
    path = write_trajectory_csv(tmp_path / "t.csv", motion.t_ns[:5], motion.positions[:5])
    lines = path.read_text().splitlines()
    # Line 1 is a comment, line 2 the header, line 3 onwards the samples.
    if edit == "drop_joint_6":
        lines = [",".join(line.split(",")[:-1]) if not line.startswith("#") else line for line in lines]
    elif edit == "unknown_column":
        lines = [line + (",joint_7" if k == 1 else ",0.0") if k else line for k, line in enumerate(lines)]
    else:
        cells = lines[4].split(",")
        cells[3] = "0.3x"
        lines[4] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    message = failing(odt_bin, tmp_path, ("csv", path))
    assert str(path) in message
    for word in words:
        assert word in message, (word, message)


def test_a_plot_path_that_is_not_svg_is_an_error_naming_it(odt_bin, tmp_path, csv_run):
    result = run_odt(odt_bin, "replay", "--params-file", SHIPPED_PARAMS, "--csv", csv_run[0], "--out-csv",
                     tmp_path / "out.csv", "--plot", tmp_path / "plot.png", check=False)
    assert result.returncode == 1
    assert str(tmp_path / "plot.png") in result.stderr and "SVG" in result.stderr, result.stderr
    # Refused before the replay: nothing is written.
    assert not (tmp_path / "plot.png").exists() and not (tmp_path / "out.csv").exists()


def test_the_summarys_times_are_the_csv_rows_times(csv_run):
    """A minimum's or a span's time in the summary is the time of a CSV row, as a reader of the CSV parses it
    (the double nearest to the nine-decimal text), so that the row can be found by its time."""
    _path, _result, out = csv_run
    summary = json.loads(out["summary"].read_text())
    _header, times, values = read_output_csv(out["csv"])
    row_times = [float(t) for t in times]
    assert summary["start"] == row_times[0] and summary["end"] == row_times[-1]
    for i, c in enumerate(summary["cylinders"]):
        if c["min_time"] is None:
            continue
        k = int(np.flatnonzero(values[:, i] == c["min_distance"])[0])
        assert c["min_time"] == row_times[k], (c["name"], c["min_time"], times[k])
        for v in c["violations"]:
            assert v["start"] in row_times and v["end"] in row_times, (c["name"], v)
