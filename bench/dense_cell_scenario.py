#!/usr/bin/env python3
"""A large, dense cell for the distance benchmarks, in the scenario format the OctoMap + FCL peer reads
(`odt_scenario 1`, as the shared bus scenario): many voxels at almost the same distance from the robot.

    python3 bench/dense_cell_scenario.py --out target/bench/dense_cell.scn [--spacing 0.01]

The scene (world frame, z up, metres; the slab's top at z = 0 before the whole scene is shifted by --offset, as the
bus is, so that faces do not sit on voxel borders):
- a 10 x 7 m floor slab, 2 cm thick, under the robot;
- a 6-axis arm (7 cylinders: base, column, shoulder, upper arm, forearm, wrist, tool) whose base cylinder's bottom
  is 0.15 m above the slab, in 6 configurations computed here from its joint angles;
- a fixture of 5 cm square tubes: a frame of legs and rails beside the arm, and for four of the configurations a
  tube parallel to the forearm 0.07 m from its surface;
- hall columns (0.3 m square, 6 m high) and two runway beams (0.3 x 0.5 m, 10 m long) at 5.5 m.
Every box is sampled on its surface at --spacing (the CAD samples the peer and `odt-dev bench` build the map from).
No depth cloud (its sensor has no points)."""
import argparse
import math
import sys

import numpy as np

SLAB = (10.0, 7.0, 0.02)
BASE_GAP = 0.15  # the base cylinder's bottom above the slab's top
TUBE = 0.05  # the fixture's square tubes
GAP = 0.07  # between a forearm's surface and the tube beside it
# The arm: (radius, length) per link from the shoulder on; the base and column stand on the slab.
BASE = (0.16, 0.20)
COLUMN = (0.12, 0.30)
SHOULDER_RADIUS = 0.10
UPPER = (0.08, 0.70)
FORE = (0.065, 0.60)
WRIST = (0.05, 0.12)
TOOL = (0.03, 0.18)
# Joint angles (base yaw, shoulder elevation, elbow, wrist), radians: reaches down towards the slab, over the
# fixture and out to the side; and whether a tube of the fixture runs beside the forearm (not where the fixture's
# frame is, in the yaws around 0, nor where another configuration's arm would go through it).
CONFIGS = [
    ("low_reach", (0.75, 0.35, -1.30, -0.45), True),
    ("fixture", (-0.15, 0.75, -1.20, -0.55), False),
    ("floor_sweep", (1.9, 0.20, -0.95, -0.60), True),
    ("folded", (2.9, 1.10, -2.30, -0.30), True),
    ("outstretched", (-1.4, 0.05, -0.10, -0.20), True),
    ("over_fixture", (0.1, 0.80, -1.60, -0.90), False),
]


class Box:
    def __init__(self, centre, half, rotation=None):
        self.centre = np.asarray(centre, float)
        self.half = np.asarray(half, float)
        self.rotation = np.eye(3) if rotation is None else np.asarray(rotation, float)


def frame_along(direction):
    """A rotation whose local z is `direction` (unit)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def quaternion(rotation):
    """(w, x, y, z) of a rotation matrix."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        return (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
    q = [0.0, 0.0, 0.0, 0.0]
    q[0] = (m[k, j] - m[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (m[j, i] + m[i, j]) / s
    q[1 + k] = (m[k, i] + m[i, k]) / s
    return tuple(q)


def arm(joints):
    """The arm's cylinders, (radius, half length, rotation, centre), and its forearm's axis (start, direction)."""
    yaw, shoulder, elbow, wrist = joints
    base_bottom = BASE_GAP
    cylinders = [(BASE[0], BASE[1] / 2, np.eye(3), np.array([0.0, 0.0, base_bottom + BASE[1] / 2]))]
    column_bottom = base_bottom + BASE[1]
    cylinders.append((COLUMN[0], COLUMN[1] / 2, np.eye(3), np.array([0.0, 0.0, column_bottom + COLUMN[1] / 2])))
    s = np.array([0.0, 0.0, column_bottom + COLUMN[1] + SHOULDER_RADIUS])
    across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    cylinders.append((SHOULDER_RADIUS, SHOULDER_RADIUS, frame_along(across), s))

    def direction(elevation):
        return np.array([math.cos(yaw) * math.cos(elevation), math.sin(yaw) * math.cos(elevation),
                         math.sin(elevation)])

    start = s
    fore_axis = None
    for (radius, length), elevation in ((UPPER, shoulder), (FORE, shoulder + elbow),
                                        (WRIST, shoulder + elbow + wrist), (TOOL, shoulder + elbow + wrist)):
        d = direction(elevation)
        cylinders.append((radius, length / 2, frame_along(d), start + d * length / 2))
        if (radius, length) == FORE:
            fore_axis = (start, d)
        start = start + d * length
    return cylinders, fore_axis


def tube_between(a, b):
    """A square tube from point a to point b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return Box((a + b) / 2, (TUBE / 2, TUBE / 2, np.linalg.norm(b - a) / 2), frame_along(b - a))


def scene():
    boxes = [Box((0.0, 0.0, -SLAB[2] / 2), (SLAB[0] / 2, SLAB[1] / 2, SLAB[2] / 2))]
    # The fixture frame beside the arm: four legs and the rails between their tops.
    corners = [(1.1, -0.6), (2.1, -0.6), (2.1, 0.6), (1.1, 0.6)]
    height = 0.75
    for x, y in corners:
        boxes.append(tube_between((x, y, 0.0), (x, y, height)))
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1]):
        boxes.append(tube_between((x0, y0, height), (x1, y1, height)))
        boxes.append(tube_between((x0, y0, 0.25), (x1, y1, 0.25)))
    for x in (1.35, 1.6, 1.85):
        boxes.append(tube_between((x, -0.6, height), (x, 0.6, height)))
    configs = []
    for name, joints, beside in CONFIGS:
        cylinders, (start, d) = arm(joints)
        configs.append((name, cylinders))
        if not beside:
            continue
        # A tube parallel to the forearm, beside it (across the arm's plane), GAP from its surface.
        across = np.cross(d, np.array([0.0, 0.0, 1.0]))
        across /= np.linalg.norm(across)
        offset = across * (FORE[0] + TUBE / 2 + GAP)
        boxes.append(tube_between(start + offset - 0.1 * d, start + offset + (FORE[1] + 0.1) * d))
    # The hall: columns along both long sides, runway beams on them.
    for x in (-4.5, -1.5, 1.5, 4.5):
        for y in (-3.3, 3.3):
            boxes.append(Box((x, y, 3.0), (0.15, 0.15, 3.0)))
    for y in (-3.3, 3.3):
        boxes.append(Box((0.0, y, 6.25), (5.0, 0.15, 0.25)))
    return boxes, configs


def sample_surface(box, spacing):
    """Points on the six faces of a box on a grid of about `spacing`, edges included."""
    points = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        nu = max(1, math.ceil(2 * box.half[u] / spacing))
        nv = max(1, math.ceil(2 * box.half[v] / spacing))
        gu = np.linspace(-box.half[u], box.half[u], nu + 1)
        gv = np.linspace(-box.half[v], box.half[v], nv + 1)
        uu, vv = np.meshgrid(gu, gv, indexing="ij")
        for side in (-1.0, 1.0):
            local = np.zeros((uu.size, 3))
            local[:, u] = uu.ravel()
            local[:, v] = vv.ravel()
            local[:, axis] = side * box.half[axis]
            points.append(local @ box.rotation.T + box.centre)
    return np.vstack(points)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--spacing", type=float, default=0.01, help="surface sampling spacing, m")
    ap.add_argument("--resolutions", type=float, nargs="+", default=[0.05, 0.02, 0.01])
    ap.add_argument("--margin", type=float, default=0.5)
    ap.add_argument("--offset", type=float, nargs=3, default=[0.00314, 0.00159, 0.00265])
    args = ap.parse_args()
    offset = np.asarray(args.offset, float)
    boxes, configs = scene()
    for box in boxes:
        box.centre = box.centre + offset
    cad = np.vstack([sample_surface(b, args.spacing) for b in boxes])
    with open(args.out, "w") as f:
        f.write(f"# generated by bench/dense_cell_scenario.py {' '.join(sys.argv[1:])}\n")
        f.write("odt_scenario 1\nname dense_cell\n")
        f.write("resolutions %s\n" % " ".join("%g" % r for r in args.resolutions))
        f.write("margin %g\nspacing %g\n" % (args.margin, args.spacing))
        f.write("beams %d\n" % len(boxes))
        for b in boxes:
            f.write("b %.6f %.6f %.6f %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n"
                    % (*b.centre, *b.half, *quaternion(b.rotation)))
        f.write("configs %d\n" % len(configs))
        for name, cylinders in configs:
            f.write("config %s %d\n" % (name, len(cylinders)))
            for radius, half, rotation, centre in cylinders:
                f.write("c %.6f %.6f %.9f %.9f %.9f %.9f %.6f %.6f %.6f\n"
                        % (radius, half, *quaternion(rotation), *(centre + offset)))
        f.write("cad_points %d\n" % len(cad))
        np.savetxt(f, cad, fmt="%.5f")
        f.write("sensor %.6f %.6f %.6f 8\nsensor_points 0\nend\n" % tuple(np.array([0.0, 0.0, 3.0]) + offset))
    print(f"wrote {args.out}: {len(boxes)} boxes, {len(cad)} CAD samples, {len(configs)} configurations",
          file=sys.stderr)


if __name__ == "__main__":
    main()
