"""Cells of several robots: every robot placed where the params file puts it, every pair of two robots' cylinders
counted (ROBOT), each robot's own pairs by its own rules (SELF), and each cylinder's nearest partner of each kind.

Real arms of example-robot-data: a UR5 and a UR10 facing each other, and a three-robot cell with the Panda and its
SRDF. The poses are checked against yourdfpy's forward kinematics composed with each robot's mount, which pairs count
against an independent derivation (test_pairs.expected_exclusions), the distances against the certified reference of
cylinder_reference.py, and that reference against python-fcl's distance where FCL's GJK meets its own tolerance."""
import json
import math

import fcl
import numpy as np
import pytest
import yourdfpy

import skip_report
from cylinder_reference import Solid, check_nearest, distance
from geometry import pose_matrix, rpy_to_matrix
from odt_cli import run_odt
from test_pairs import PANDA, PANDA_SRDF, expected_exclusions, random_joints

UR5 = "robots/ur_description/urdf/ur5_robot.urdf"
UR10 = "robots/ur_description/urdf/ur10_robot.urdf"
MARGIN_M = 0.5
# name: (URDF, translation of its root in the world, roll pitch yaw, SRDF)
FACING = {
    "ur5": (UR5, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], None),
    "ur10": (UR10, [0.9, 0.0, 0.0], [0.0, 0.0, math.pi], None),
}
THREE = {
    **FACING,
    "panda": (PANDA, [0.65, 0.9, 0.0], [0.0, 0.0, -math.pi / 2], PANDA_SRDF),
}


def cell_file(tmp_path, robot_data, robots):
    """A params file of the cell `robots` (as FACING), margin MARGIN_M."""
    lines = ["odt:", "  ros__parameters:", "    robots:", f"      names: [{', '.join(robots)}]"]
    for name, (urdf, translation, rpy, srdf) in robots.items():
        lines += [f"      {name}:", f"        urdf: {robot_data / urdf}",
                  f"        packages: [\"example-robot-data={robot_data}\"]",
                  "        world_from_root:", f"          translation: {translation}",
                  f"          rotation_rpy: {rpy}"]
        if srdf:
            lines.append(f"        srdf: {robot_data / srdf}")
    lines += ["    distance:", f"      max_distance: {MARGIN_M}"]
    path = tmp_path / "cell.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def urdfs(robot_data, robots):
    return {name: yourdfpy.URDF.load(str(robot_data / urdf), load_meshes=False, load_collision_meshes=False)
            for name, (urdf, _t, _r, _s) in robots.items()}


def cell_joints(models, rng):
    """Random values within the limits for every robot's joints, by the cell's names (ROBOT/JOINT)."""
    return {f"{name}/{joint}": value for name, model in models.items()
            for joint, value in random_joints(model.robot, rng).items()}


def as_flag(joints):
    return ",".join(f"{k}={v}" for k, v in joints.items())


def robot_of(name):
    return name.split("/", 1)[0]


@pytest.mark.parametrize("robots", [FACING, THREE], ids=["ur5+ur10", "three"])
def test_every_pair_of_two_robots_counts_and_each_robots_own_by_its_rules(robots, tmp_path, odt_bin, robot_data):
    params = cell_file(tmp_path, robot_data, robots)
    pairs = json.loads(run_odt(odt_bin, "robot", "pairs", "--params-file", params, "--json").stdout)
    names = {name for p in pairs for name in p["cylinders"]}
    assert len(pairs) == len(names) * (len(names) - 1) // 2, "every pair once"
    assert {robot_of(n) for n in names} == set(robots)
    rules = {name: expected_exclusions(robot_data / urdf, robot_data / srdf if srdf else None)
             for name, (urdf, _t, _r, srdf) in robots.items()}
    kinds = {"ROBOT": 0, "SELF": 0}
    for pair in pairs:
        (a, b), (link_a, link_b) = pair["cylinders"], pair["links"]
        if robot_of(a) != robot_of(b):
            assert (pair["kind"], pair["counted"]) == ("ROBOT", True), pair
        else:
            why = rules[robot_of(a)](link_a.split("/", 1)[1], link_b.split("/", 1)[1])
            assert (pair["kind"], pair["counted"]) == ("SELF", why == ""), pair
        kinds[pair["kind"]] += pair["counted"]
    sizes = [sum(robot_of(n) == r for n in names) for r in robots]
    assert kinds["ROBOT"] == (sum(sizes) ** 2 - sum(s * s for s in sizes)) // 2 and kinds["SELF"] >= 10, kinds


def test_every_robot_stands_where_the_params_file_puts_it(tmp_path, odt_bin, robot_data):
    params = cell_file(tmp_path, robot_data, THREE)
    models = urdfs(robot_data, THREE)
    rng = np.random.default_rng(7)
    joints = cell_joints(models, rng)
    poses = json.loads(run_odt(odt_bin, "robot", "poses", "--params-file", params, "--joints", as_flag(joints),
                               "--json").stdout)
    checked = 0
    for name, model in models.items():
        _urdf, translation, rpy, _srdf = THREE[name]
        world_from_root = np.eye(4)
        world_from_root[:3, :3] = rpy_to_matrix(*rpy)
        world_from_root[:3, 3] = translation
        own = {k.split("/", 1)[1]: v for k, v in joints.items() if robot_of(k) == name}
        model.update_cfg(own)
        for link in model.link_map:
            expected = world_from_root @ model.get_transform(link, model.base_link)
            got = poses["links"][f"{name}/{link}"]
            assert np.allclose(pose_matrix(got["translation"], got["rotation_xyzw"]), expected, atol=1e-9), link
            checked += 1
    assert checked == len(poses["links"]) - 1, "every robot's link, and the world's"
    assert poses["links"]["world"] == {"translation": [0.0, 0.0, 0.0], "rotation_xyzw": [0.0, 0.0, 0.0, 1.0]}


def partners_of(pairs):
    """{cylinder: {kind: [partners]}} of the counted pairs."""
    partners = {}
    for pair in pairs:
        if pair["counted"]:
            a, b = pair["cylinders"]
            kind = 0 if pair["kind"] == "ROBOT" else 1
            partners.setdefault(a, {}).setdefault(kind, []).append(b)
            partners.setdefault(b, {}).setdefault(kind, []).append(a)
    return partners


@pytest.mark.parametrize("robots,configurations", [(FACING, 3), (THREE, 1)], ids=["ur5+ur10", "three"])
def test_each_cylinders_nearest_partner_of_each_kind_is_the_certified_distance(robots, configurations, tmp_path,
                                                                               odt_bin, robot_data):
    params = cell_file(tmp_path, robot_data, robots)
    partners = partners_of(json.loads(run_odt(odt_bin, "robot", "pairs", "--params-file", params,
                                              "--json").stdout))
    models = urdfs(robot_data, robots)
    rng = np.random.default_rng(21)
    outcomes = {0: {"ok": 0, "out of range": 0}, 1: {"ok": 0, "out of range": 0}}
    for _ in range(configurations):
        joints = as_flag(cell_joints(models, rng))
        poses = json.loads(run_odt(odt_bin, "robot", "poses", "--params-file", params, "--joints", joints,
                                   "--json").stdout)
        solids = {c["name"]: Solid.from_pose(c["translation"], c["rotation_xyzw"], c["radius"], c["half_height"])
                  for c in poses["cylinders"]}
        message = json.loads(run_odt(odt_bin, "query", "--params-file", params, "--joints", joints, "--pairs",
                                     "--json").stdout)
        assert message["robots"] == list(robots) and len(message["joint_state_stamps"]) == len(robots)
        expected = [(c["name"], kind) for c in poses["cylinders"] for kind in (0, 1)
                    if kind in partners.get(c["name"], {})]
        assert [(e["cylinder"], e["kind"]) for e in message["pairs"]] == expected
        by_kind = {kind: [e for e in message["pairs"] if e["kind"] == kind] for kind in (0, 1)}
        for kind, entries in by_kind.items():
            # The nearest first: the entries that decide; then a few at random.
            entries = sorted(entries, key=lambda e: math.inf if e["distance"] is None else e["distance"])
            picked = entries[:3] + [entries[i] for i in rng.choice(range(3, len(entries)), size=3, replace=False)]
            for entry in picked:
                if entry["kind"] == 0:
                    assert robot_of(entry["cylinder"]) != robot_of(entry["other"] or "-"), entry
                outcome = check_nearest(entry, solids, partners[entry["cylinder"]][kind], MARGIN_M)
                if outcome == "ambiguous":
                    skip_report.record("reference bounds more than 1e-9 m apart")
                    continue
                outcomes[kind][outcome] += 1
    assert outcomes[0]["ok"] >= configurations and outcomes[1]["ok"] >= configurations, outcomes


def fcl_distance(solid):
    """The python-fcl object of a reference solid (FCL's cylinder lies along its local z, centered, as ODT's)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, solid.a)
    angle = math.atan2(np.linalg.norm(axis), float(z @ solid.a))
    rotation = np.eye(3)
    if np.linalg.norm(axis) > 1e-15:
        k = axis / np.linalg.norm(axis)
        cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        rotation = np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross
    return fcl.CollisionObject(fcl.Cylinder(solid.r, 2 * solid.h), fcl.Transform(rotation, solid.c))


def test_the_reference_agrees_with_python_fcl_where_fcl_meets_its_tolerance():
    """FCL's GJK stops at a tolerance (1e-6 by default) and its witness points are points of the solids: its distance
    is never below the true one by more than that tolerance, so the reference's lower bound may not exceed it. Most
    of the time FCL also meets the true distance to its tolerance; the cases where it does not are counted."""
    # This seed's pairs take the reference about 2 s in all: on a few pairs of other seeds its direction search
    # crawls for minutes.
    rng = np.random.default_rng(6)
    request = fcl.DistanceRequest(enable_nearest_points=True)
    agreed, off = 0, 0
    for _ in range(20):
        solids = []
        for _ in range(2):
            axis = rng.normal(size=3)
            solids.append(Solid(rng.uniform(-0.4, 0.4, size=3), axis, rng.uniform(0.03, 0.2), rng.uniform(0.05, 0.4)))
        lower, upper, _p, _q = distance(*solids)
        result = fcl.DistanceResult()
        theirs = fcl.distance(fcl_distance(solids[0]), fcl_distance(solids[1]), request, result)
        if upper <= 1e-10:
            # In contact: FCL reports no distance but a penetration (0 or negative).
            assert theirs <= 1e-6, (theirs, lower, upper)
            continue
        assert lower <= theirs + 1e-6, (theirs, lower, upper)
        if abs(theirs - upper) <= 1e-5:
            agreed += 1
        else:
            skip_report.record("python-fcl off by more than 1e-5 m")
            off += 1
    assert agreed >= 14, (agreed, off)
