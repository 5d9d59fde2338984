"""The distance reference itself (tests/python/distance_reference.py) against closed forms, against its own
second method (alternating projections), against sampled bounds, and on an OctoMap file it did not write."""
import pathlib
import xml.etree.ElementTree as ET

import numpy as np
import octomap
import pytest

from distance_reference import (cylinder_cube_distance, cylinder_world_poses, nearest_voxel,
                                occupied_voxels_from_bt, pair_bounds)
from geometry import rpy_to_matrix

GAP = 1e-9  # the certificate the wire tests rely on: upper - lower, metres
EXACT = 1e-12  # agreement with a closed form, metres (on top of 1e-15 relative rounding)
ROBOTS = pathlib.Path(__file__).resolve().parents[2] / "config" / "robots"


def pose(rotation=np.eye(3), translation=(0.0, 0.0, 0.0)):
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def assert_witnesses(world_from_cylinder, radius, half_height, center, edge, lower, upper, p, q, tol=1e-12):
    local = (p - world_from_cylinder[:3, 3]) @ world_from_cylinder[:3, :3]
    scale = max(1.0, np.abs(world_from_cylinder[:3, 3]).max(), radius, half_height)
    assert np.hypot(local[0], local[1]) <= radius + tol * scale, "cylinder witness off the cylinder"
    assert abs(local[2]) <= half_height + tol * scale, "cylinder witness off the cylinder"
    assert np.abs(q - np.asarray(center)).max() <= edge / 2 + tol * scale, "cube witness off the cube"
    assert abs(np.linalg.norm(p - q) - upper) <= 1e-15 * scale + 4e-16 * upper
    assert 0.0 <= lower <= upper


def check_closed_form(world_from_cylinder, radius, half_height, center, edge, expected):
    lower, upper, p, q = cylinder_cube_distance(world_from_cylinder, radius, half_height, center, edge)
    assert_witnesses(world_from_cylinder, radius, half_height, center, edge, lower, upper, p, q)
    scale = max(1.0, np.abs(center).max(), radius, half_height)
    assert abs(upper - expected) <= EXACT * scale and abs(lower - expected) <= EXACT * scale, (lower, upper, expected)
    if expected == 0.0:
        assert lower == upper == 0.0 and np.array_equal(p, q)
    # The other method, alternating projections alone, agrees.
    lo2, up2, _, _ = cylinder_cube_distance(world_from_cylinder, radius, half_height, center, edge,
                                            method="alternating")
    assert lo2 <= expected + EXACT * scale and up2 >= expected - EXACT * scale
    assert up2 - lo2 <= GAP
    return lower, upper, p, q


# -- closed forms ---------------------------------------------------------------------------------

@pytest.mark.parametrize("gap", [0.37, 1e-3, 1e-7])
def test_side_to_face(gap):
    r, h, e = 0.2, 0.5, 0.1
    # The axis along z, then tilted in the y-z plane: the side's nearest line stays at x = r.
    for tilt in (0.0, 0.3, -1.1, np.pi / 2):
        m = pose(rpy_to_matrix(tilt, 0.0, 0.0), (0.4, -0.3, 1.2))
        center = (0.4 + r + gap + e / 2, -0.3 + 0.01, 1.2 - 0.02)
        _, _, p, q = check_closed_form(m, r, h, center, e, gap)
        assert abs(q[0] - (0.4 + r + gap)) <= 1e-15 and abs(p[0] - (0.4 + r)) <= 1e-15


@pytest.mark.parametrize("gap", [0.25, 1e-4, 1e-9])
def test_cap_to_corner(gap):
    r, h, e = 0.3, 0.15, 0.08
    corner = np.array([0.1, -0.12, h + gap])  # above the cap's interior
    check_closed_form(pose(), r, h, corner + e / 2, e, gap)
    # The same below the other cap, with the cylinder turned upside down and moved.
    flip = pose(rpy_to_matrix(np.pi, 0.0, 0.0), (1.0, 2.0, 3.0))
    corner = np.array([1.1, 2.12, 3.0 - h - gap])
    check_closed_form(flip, r, h, corner + np.array([e, -e, -e]) / 2, e, gap)


@pytest.mark.parametrize("a,b", [(0.03, 0.04), (1e-6, 2e-6), (0.5, 1e-3)])
def test_rim_to_edge(a, b):
    r, h, e = 0.2, 0.4, 0.25
    # A cube edge along y at x = r + a, z = h + b, the cube outward in x and z: nearest to the rim at (r, 0, h).
    center = (r + a + e / 2, 0.03, h + b + e / 2)
    check_closed_form(pose(), r, h, center, e, np.hypot(a, b))


@pytest.mark.parametrize("gap", [0.2, 1e-5])
def test_side_to_corner(gap):
    r, h, e = 0.1, 0.3, 0.05
    d = r + gap
    corner = np.array([d / np.sqrt(2), d / np.sqrt(2), 0.1])
    check_closed_form(pose(), r, h, corner + e / 2, e, gap)


def test_overlapping_is_zero():
    r, h = 0.2, 0.5
    m = pose(random_rotation(np.random.default_rng(1)), (0.3, 0.1, -0.2))
    axis = m[:3, 2]
    # The cube's center in the cylinder; the cylinder inside a big cube; touching face to side.
    check_closed_form(m, r, h, m[:3, 3] + 0.3 * axis, 0.05, 0.0)
    check_closed_form(m, r, h, m[:3, 3] + 0.01, 5.0, 0.0)
    check_closed_form(pose(translation=(0, 0, 0)), r, h, (r + 0.5, 0.0, 0.0), 1.0, 0.0)
    # A cap poking 1 mm into the middle of a big cube's face: no edge or vertex of the cube touches it,
    # and the cylinder's center is outside.
    check_closed_form(pose(), r, h, (0.0, 0.0, h - 1e-3 + 2.0), 4.0, 0.0)
    # A thin skewer through two opposite faces, its center outside the cube.
    skewer = pose(rpy_to_matrix(0.0, np.pi / 2, 0.0), (0.0, 0.0, 0.0))
    check_closed_form(skewer, 0.01, 2.0, (0.9, 0.0, 0.0), 0.4, 0.0)


def test_tiny_and_huge_cylinders():
    # 1 mm cylinder, 1 mm cube, 1 mm apart side to face (in the cylinder's tilted frame the side's extreme
    # line along x stays at r).
    m = pose(rpy_to_matrix(0.7, 0.0, 0.0), (5.0, -3.0, 2.0))
    check_closed_form(m, 1e-3, 1e-3, (5.0 + 1e-3 + 1e-3 + 5e-4, -3.0, 2.0), 1e-3, 1e-3)
    # A 10 m cylinder, a 5 cm voxel above its cap's interior.
    check_closed_form(pose(translation=(1.0, 1.0, 1.0)), 10.0, 10.0, (2.0 + 0.025, 1.0 + 0.025, 11.0 + 0.37 + 0.025),
                      0.05, 0.37)
    # And the rim of a 10 m cylinder against a cube edge, 1e-6 m off.
    a, b = 6e-7, 8e-7
    check_closed_form(pose(), 10.0, 3.0, (10.0 + a + 0.025, 0.01, 3.0 + b + 0.025), 0.05, 1e-6)


# -- random pairs ---------------------------------------------------------------------------------

def random_pairs(rng, count):
    """Random cylinders (scales 1e-3 .. 10 m) and cubes around them, some overlapping."""
    for _ in range(count):
        scale = np.exp(rng.uniform(np.log(1e-3), np.log(10.0)))
        m = pose(random_rotation(rng), rng.uniform(-5, 5, 3))
        r, h = scale * rng.uniform(0.05, 1.0), scale * rng.uniform(0.05, 1.0)
        centers = m[:3, 3] + rng.normal(size=(40, 3)) * 1.5 * scale
        edges = scale * np.exp(rng.uniform(-3.0, 0.5, 40))
        yield m, r, h, centers, edges


def test_random_pairs_are_certified_and_both_methods_agree():
    rng = np.random.default_rng(20261213)
    overlapping = 0
    for m, r, h, centers, edges in random_pairs(rng, 40):
        lower, upper, p, q = pair_bounds(m, r, h, centers, edges)
        lo2, up2, _, _ = pair_bounds(m, r, h, centers, edges, method="alternating")
        assert (upper - lower).max() <= GAP and (up2 - lo2).max() <= GAP
        assert (upper - lower).max() <= 1e-13 * max(1.0, np.abs(centers).max())
        # Each certified interval holds the other's.
        tol = 1e-14 * max(1.0, np.abs(centers).max())
        assert (lower <= up2 + tol).all() and (lo2 <= upper + tol).all()
        for i in range(len(centers)):
            assert_witnesses(m, r, h, centers[i], edges[i], lower[i], upper[i], p[i], q[i])
        overlapping += int((upper == 0).sum())
    assert overlapping > 20, "the sample should hold overlapping pairs"


def test_random_pairs_against_sampled_bounds():
    """Independent of either method: sampled point pairs bound the true distance from above (so neither bound
    may exceed them), sampled directions' support gaps bound it from below (so the upper bound may not be
    below them)."""
    rng = np.random.default_rng(7)
    for m, r, h, centers, edges in random_pairs(rng, 12):
        lower, upper, p, q = pair_bounds(m, r, h, centers, edges)
        for i in np.flatnonzero(upper > 0)[:4]:
            # Points of both solids, and the same shrunk towards the witnesses (inside by convexity).
            u = rng.uniform(size=(2000, 3))
            local = np.stack([r * np.sqrt(u[:, 0]) * np.cos(2 * np.pi * u[:, 1]),
                              r * np.sqrt(u[:, 0]) * np.sin(2 * np.pi * u[:, 1]), h * (2 * u[:, 2] - 1)], 1)
            cyl = m[:3, 3] + local @ m[:3, :3].T
            cube = centers[i] + edges[i] * (rng.uniform(size=(2000, 3)) - 0.5)
            cyl = np.concatenate([cyl, p[i] + 1e-3 * (cyl - p[i])])
            cube = np.concatenate([cube, q[i] + 1e-3 * (cube - q[i])])
            sampled = np.min(np.linalg.norm(cyl[:, None, :] - cube[None, ::4, :], axis=2))
            tol = 1e-13 * max(1.0, np.abs(centers[i]).max())
            assert lower[i] <= upper[i] <= sampled + tol
            # Support gaps along random directions near the witnesses' direction.
            n = (q[i] - p[i]) / upper[i] + rng.normal(size=(5000, 3)) * 10.0 ** rng.uniform(-8, 0, (5000, 1))
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            a = m[:3, 2]
            na = n @ a
            gaps = (n @ (centers[i] - m[:3, 3]) - edges[i] / 2 * np.abs(n).sum(1) - h * np.abs(na)
                    - r * np.linalg.norm(n - na[:, None] * a, axis=1))
            assert gaps.max() <= upper[i] + tol


@pytest.mark.parametrize("target", [1e-2, 1e-6, 1e-10, 3e-12])
def test_nearly_touching_pairs_stay_certified(target):
    """A separated pair's cube moved towards the cylinder along the witness direction by all but `target`:
    the distance is then exactly `target`."""
    rng = np.random.default_rng(int(-np.log10(target)))
    for m, r, h, centers, edges in random_pairs(rng, 15):
        lower, upper, p, q = pair_bounds(m, r, h, centers, edges)
        apart = lower > 0
        n = (q[apart] - p[apart]) / upper[apart, None]
        moved = centers[apart] - (upper[apart] - target)[:, None] * n
        lo2, up2, _, _ = pair_bounds(m, r, h, moved, edges[apart])
        scale = max(1.0, np.abs(moved).max())
        assert np.abs(up2 - target).max() <= 1e-14 * scale
        assert np.abs(lo2 - target).max() <= 1e-14 * scale


# -- the nearest voxel ----------------------------------------------------------------------------

def grid_voxels(rng, resolution, count):
    keys = np.unique(rng.integers(-20, 20, size=(count, 3)), axis=0)
    big = rng.integers(-10, 10, size=(count // 20, 3)) * 2  # pruned leaves: 2x2x2 cells, aligned
    centers = np.concatenate([(keys + 0.5) * resolution, (big + 1.0) * resolution])
    edges = np.concatenate([np.full(len(keys), resolution), np.full(len(big), 2 * resolution)])
    return centers, edges


def test_nearest_voxel_equals_an_unpruned_loop():
    rng = np.random.default_rng(3)
    for case in range(6):
        resolution = rng.choice([0.013, 0.05, 0.1])
        centers, edges = grid_voxels(rng, resolution, 300)
        m = pose(random_rotation(rng), rng.uniform(-30, 30, 3) * resolution)
        r = np.exp(rng.uniform(np.log(1e-3), np.log(1.0)))
        h = np.exp(rng.uniform(np.log(1e-3), np.log(1.5)))
        loop = [cylinder_cube_distance(m, r, h, c, e) for c, e in zip(centers, edges)]
        lowers = np.array([b[0] for b in loop])
        uppers = np.array([b[1] for b in loop])
        found = nearest_voxel(m, r, h, centers, edges)
        unpruned = nearest_voxel(m, r, h, centers, edges, prune=False)
        # Batches and single pairs round differently in the last bit (matrix products of other shapes).
        ulp = 1e-14
        assert abs(unpruned.upper - uppers.min()) <= ulp and abs(unpruned.lower - lowers.min()) <= ulp
        # Pruned: voxels whose cheap lower bound is within 1e-12 m of the best lower bound are not computed.
        assert uppers.min() - ulp <= found.upper <= uppers.min() + 1e-12 + ulp
        assert lowers.min() - 1e-12 - ulp <= found.lower <= lowers.min() + ulp
        assert found.upper - found.lower <= GAP
        assert abs(uppers[found.index] - found.upper) <= ulp
        assert found.index in found.candidates and np.argmin(uppers) in found.candidates
        assert np.allclose(found.p_cube, loop[found.index][3], rtol=0, atol=ulp)
        assert np.allclose(found.p_cyl, loop[found.index][2], rtol=0, atol=ulp)
        assert found.evaluated <= len(centers) and unpruned.evaluated == len(centers)
        # Margins: 1e-12 m below the lower bound nothing is within; 1e-12 m above the upper bound the nearest
        # is, unambiguously; in between the decision is left to the caller.
        if found.lower > 1e-9:
            assert nearest_voxel(m, r, h, centers, edges, margin=found.lower - 1e-9) is None
        within = nearest_voxel(m, r, h, centers, edges, margin=found.upper + 2e-12)
        assert within is not None and not within.ambiguous
        at = nearest_voxel(m, r, h, centers, edges, margin=found.upper)
        assert at is not None and at.ambiguous == (found.upper > 0)


def test_nearest_voxel_edge_cases():
    m = pose()
    assert nearest_voxel(m, 0.1, 0.1, np.zeros((0, 3)), np.zeros(0)) is None
    # Overlapping at margin 0: within, not ambiguous.
    touching = nearest_voxel(m, 0.1, 0.1, [[0.1, 0.0, 0.0], [3.0, 0.0, 0.0]], [0.05, 0.05], margin=0.0)
    assert touching.upper == touching.lower == 0.0 and touching.index == 0 and not touching.ambiguous
    assert nearest_voxel(m, 0.1, 0.1, [[3.0, 0.0, 0.0]], [0.05], margin=1.0) is None
    # Ties: a wall of voxels facing the cylinder's cap: every voxel under the cap is a candidate.
    xs = (np.arange(-5, 5) + 0.5) * 0.05
    wall = np.array([(x, y, 0.5 + 0.025) for x in xs for y in xs])
    found = nearest_voxel(m, 0.3, 0.2, wall, 0.05)
    assert abs(found.upper - 0.3) <= 1e-15 and found.lower == pytest.approx(0.3, abs=1e-15)
    assert len(found.candidates) == len(wall)


def test_nearest_voxel_is_fast_on_50k_voxels():
    import time
    rng = np.random.default_rng(9)
    keys = np.unique(rng.integers(-60, 60, size=(60_000, 3)), axis=0)[:50_000]
    centers, edges = (keys + 0.5) * 0.05, np.full(len(keys), 0.05)
    worst = 0.0
    for _ in range(5):
        m = pose(random_rotation(rng), rng.uniform(-3.5, 3.5, 3))
        start = time.perf_counter()
        found = nearest_voxel(m, rng.uniform(0.01, 1.0), rng.uniform(0.01, 1.5), centers, edges)
        worst = max(worst, time.perf_counter() - start)
        assert found.upper - found.lower <= GAP
    assert worst < 2.0, f"{worst:.2f} s for 50k voxels"


# -- OctoMap files --------------------------------------------------------------------------------

def test_occupied_voxels_from_a_tree_octomap_wrote(tmp_path):
    resolution = 0.1
    tree = octomap.OcTree(resolution)
    singles = [(0.05, 0.05, 0.05), (-0.35, 0.25, 1.05), (2.15, -1.05, -0.45)]
    for p in singles:
        tree.updateNode(np.array(p), 10.0)  # clamped at the occupied maximum
    # A 2x2x2 block aligned to 0.2 m that OctoMap prunes into one leaf of edge 0.2.
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                tree.updateNode(np.array([0.45 + 0.1 * dx, 0.45 + 0.1 * dy, -0.75 + 0.1 * dz]), 10.0)
    tree.updateNode(np.array([1.05, 1.05, 1.05]), -10.0)  # free: not returned
    path = tmp_path / "small.bt"
    assert tree.writeBinary(str(path).encode())
    centers, edges = occupied_voxels_from_bt(path)
    got = sorted(zip(map(tuple, np.round(centers, 12)), edges))
    expected = sorted([(p, resolution) for p in singles] + [((0.5, 0.5, -0.7), 0.2)])
    assert len(got) == len(expected)
    for (c, e), (c2, e2) in zip(got, expected):
        assert np.allclose(c, c2, atol=1e-12) and abs(e - e2) <= 1e-15
    # The full-value format reads the same.
    ot = tmp_path / "small.ot"
    assert tree.write(str(ot).encode())
    centers2, edges2 = occupied_voxels_from_bt(ot)
    assert np.array_equal(np.sort(centers2, axis=0), np.sort(centers, axis=0)) and sorted(edges2) == sorted(edges)
    with pytest.raises((FileNotFoundError, ValueError)):
        occupied_voxels_from_bt(tmp_path / "missing.bt")


# -- cylinder poses -------------------------------------------------------------------------------

def independent_link_pose(urdf_path, link, values):
    """root_from_link of a serial chain by hand from the URDF's XML (revolute and prismatic joints)."""
    joints = {j.find("child").get("link"): j for j in ET.parse(urdf_path).getroot().findall("joint")}
    m = np.eye(4)
    while link in joints:
        j = joints[link]
        origin = j.find("origin")
        step = np.eye(4)
        if origin is not None:
            step[:3, :3] = rpy_to_matrix(*map(float, origin.get("rpy", "0 0 0").split()))
            step[:3, 3] = list(map(float, origin.get("xyz", "0 0 0").split()))
        axis = np.array(list(map(float, j.find("axis").get("xyz").split()))) if j.find("axis") is not None else None
        mimic = j.find("mimic")
        q = values.get(j.get("name"), 0.0)
        if mimic is not None:
            q = values[mimic.get("joint")] * float(mimic.get("multiplier", 1)) + float(mimic.get("offset", 0))
        motion = np.eye(4)
        if j.get("type") in ("revolute", "continuous"):
            k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            motion[:3, :3] = np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * k @ k
        elif j.get("type") == "prismatic":
            motion[:3, 3] = q * axis
        m = step @ motion @ m
        link = j.find("parent").get("link")
    return m


def test_cylinder_world_poses_and_missing_joints(tmp_path):
    urdf = ROBOTS / "arm7" / "arm7.urdf"
    description = tmp_path / "arm7.xml"
    description.write_text(
        '<robot brand="b" model="m" root_frame="link_0">'
        '<cylinder id="0" name="base" half_height="0.1" radius="0.1"><frame id="0" name="link_0"/>'
        '<translation x="0" y="0" z="0.08"/></cylinder>'
        '<cylinder id="1" name="wrist" half_height="0.05" radius="0.04"><frame id="1" name="link_7"/>'
        '<translation x="0.01" y="0" z="0.02"/><rotation roll="0.3" pitch="0" yaw="0.2"/></cylinder>'
        '<cylinder id="2" name="mirror" half_height="0.02" radius="0.01"><frame id="2" name="gripper_finger_mirror"/>'
        '<translation x="0" y="-0.01" z="0.03"/></cylinder>'
        '</robot>')
    names = [j.get("name") for j in ET.parse(urdf).getroot().findall("joint") if j.find("mimic") is None
             and j.get("type") != "fixed"]
    rng = np.random.default_rng(4)
    values = {n: float(rng.uniform(-1, 1)) for n in names}
    values["finger"] = 0.03
    world_from_root = pose(rpy_to_matrix(0.1, -0.2, 2.5), (0.4, -1.25, 0.8))
    out = cylinder_world_poses(urdf, description, values, world_from_root)
    assert [c["name"] for c in out] == ["base", "wrist", "mirror"]
    link_from_cylinder = [pose(translation=(0, 0, 0.08)), pose(rpy_to_matrix(0.3, 0, 0.2), (0.01, 0, 0.02)),
                          pose(translation=(0, -0.01, 0.03))]
    for c, lfc in zip(out, link_from_cylinder):
        expected = world_from_root @ independent_link_pose(urdf, c["link"], values) @ lfc
        assert np.abs(c["world_from_cylinder"] - expected).max() <= 1e-12
    # The leader of the mimic joint withheld: the mirror finger has no pose; a wrist joint withheld: neither
    # the wrist nor the finger; the base never depends on a joint.
    without_finger = {k: v for k, v in values.items() if k != "finger"}
    poses = [c["world_from_cylinder"] for c in cylinder_world_poses(urdf, description, without_finger)]
    assert poses[0] is not None and poses[1] is not None and poses[2] is None
    without_a3 = {k: v for k, v in values.items() if k != "a3"}
    poses = [c["world_from_cylinder"] for c in cylinder_world_poses(urdf, description, without_a3)]
    assert poses[0] is not None and poses[1] is None and poses[2] is None
