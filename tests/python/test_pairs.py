"""Self pairs: which of a robot's cylinder pairs count, and their distances.

The pairs that count are derived here from the URDF (yourdfpy: fixed joints make one body, a moving joint makes
two adjacent ones) and the SRDF (the standard XML parser), as MoveIt's allowed-collision matrix has it, for the
Panda of example-robot-data and its own SRDF. The distances are checked against a certified cylinder-cylinder
distance written for the tests (cylinder_reference.py), each cylinder's nearest partner among those that count."""
import json
import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yourdfpy

import skip_report
from cylinder_reference import Solid, check_nearest, distance
from odt_cli import run_odt

PANDA = "robots/panda_description/urdf/panda_collision.urdf"
PANDA_SRDF = "robots/panda_description/srdf/panda.srdf"
MARGIN_M = 0.5


def panda_args(robot_data):
    return ["--urdf", robot_data / PANDA, "--package", f"example-robot-data={robot_data}",
            "-p", f"robot.srdf:={robot_data / PANDA_SRDF}", "-p", f"distance.max_distance:={MARGIN_M}"]


def expected_exclusions(urdf_path, srdf_path, adjacent=False):
    """{(link a, link b): why} for the link pairs whose cylinders do not count, and a function giving a pair's."""
    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_collision_scene_graph=False,
                               load_collision_meshes=False).robot
    body = {link.name: link.name for link in robot.links}

    def root(name):
        while body[name] != name:
            name = body[name]
        return name
    for joint in robot.joints:
        if joint.type == "fixed":
            body[root(joint.child)] = root(joint.parent)
    neighbours = {frozenset((root(j.parent), root(j.child))) for j in robot.joints if root(j.parent) != root(j.child)}
    disabled = {}
    for element in ET.parse(srdf_path).getroot().iter("disable_collisions") if srdf_path else []:
        disabled.setdefault(frozenset((element.get("link1"), element.get("link2"))), element.get("reason"))

    def why(link_a, link_b):
        if root(link_a) == root(link_b):
            return "same body"
        if frozenset((link_a, link_b)) in disabled:
            return "srdf: " + disabled[frozenset((link_a, link_b))]
        if not adjacent and frozenset((root(link_a), root(link_b))) in neighbours:
            return "adjacent"
        return ""
    return why


def odt_pairs(odt_bin, robot_data, *extra):
    out = run_odt(odt_bin, "robot", "pairs", *panda_args(robot_data), *extra, "--json").stdout
    return json.loads(out)


@pytest.mark.parametrize("srdf", [True, False])
@pytest.mark.parametrize("adjacent", [False, True])
def test_the_pairs_that_count_follow_the_urdf_and_the_panda_srdf(srdf, adjacent, odt_bin, robot_data):
    options = ["-p", f"pairs.adjacent:={str(adjacent).lower()}"]
    if not srdf:
        options += ["-p", "robot.srdf:="]
    pairs = odt_pairs(odt_bin, robot_data, *options)
    why = expected_exclusions(robot_data / PANDA, robot_data / PANDA_SRDF if srdf else None, adjacent)
    names = {name for p in pairs for name in p["cylinders"]}
    assert len(pairs) == len(names) * (len(names) - 1) // 2, "every pair once"
    reasons = set()
    for pair in pairs:
        expected = why(*pair["links"])
        # ODT names the SRDF's line as well: "srdf line N: REASON".
        got = re.sub(r"^srdf line \d+: ", "srdf: ", pair["why"])
        assert (pair["counted"], got) == (expected == "", expected), pair
        reasons.add(expected.split(":")[0])
    # The case is not trivial: the exclusions asked for occur, and pairs still count. (The Panda's SRDF disables
    # every adjacent pair itself, for the reason "Adjacent".)
    assert {"", "same body"} <= reasons and ("srdf" in reasons) == srdf, reasons
    assert ("adjacent" in reasons) == (not adjacent and not srdf), reasons
    assert sum(p["counted"] for p in pairs) >= 5


def test_a_link_the_urdf_lacks_is_an_error_naming_the_parameter(odt_bin, robot_data):
    result = run_odt(odt_bin, "robot", "pairs", *panda_args(robot_data), "-p", 'pairs.disabled:=["panda_link1 gripper"]',
                     check=False)
    assert result.returncode != 0
    assert "parameter 'pairs.disabled': link 'gripper' is not a link of the robot's URDF" in result.stderr


def random_joints(robot, rng):
    """Values within the limits of the actuated joints of `robot` (yourdfpy's)."""
    values = {}
    for joint in robot.joints:
        if joint.type in ("revolute", "prismatic") and joint.mimic is None:
            values[joint.name] = float(rng.uniform(joint.limit.lower, joint.limit.upper))
    return values


def test_each_cylinders_nearest_self_partner_is_the_certified_distance(odt_bin, robot_data):
    partners = {}
    for pair in odt_pairs(odt_bin, robot_data):
        if pair["counted"]:
            a, b = pair["cylinders"]
            partners.setdefault(a, []).append(b)
            partners.setdefault(b, []).append(a)
    robot = yourdfpy.URDF.load(str(robot_data / PANDA), load_meshes=False, build_collision_scene_graph=False,
                               load_collision_meshes=False).robot
    rng = np.random.default_rng(20)
    checked, ok_entries, ambiguous = 0, 0, 0
    for _ in range(3):
        joints = ",".join(f"{k}={v}" for k, v in random_joints(robot, rng).items())
        poses = json.loads(run_odt(odt_bin, "robot", "poses", *panda_args(robot_data), "--joints", joints,
                                   "--json").stdout)
        solids = {c["name"]: Solid.from_pose(c["translation"], c["rotation_xyzw"], c["radius"], c["half_height"])
                  for c in poses["cylinders"]}
        message = json.loads(run_odt(odt_bin, "query", *panda_args(robot_data), "--joints", joints, "--pairs",
                                     "--json").stdout)
        assert message["header"]["frame_id"] == "world" and message["max_distance"] == MARGIN_M
        assert message["robots"] == [""] and len(message["joint_state_stamps"]) == 1
        order = [c["name"] for c in poses["cylinders"] if c["name"] in partners]
        assert [e["cylinder"] for e in message["pairs"]] == order
        # Eight entries a configuration (the reference takes about 0.1 s a pair).
        for index in rng.choice(len(message["pairs"]), size=8, replace=False):
            entry = message["pairs"][index]
            assert entry["kind"] == 1, "SELF"
            outcome = check_nearest(entry, solids, partners[entry["cylinder"]], MARGIN_M)
            if outcome == "ambiguous":
                skip_report.record("reference bounds more than 1e-9 m apart")
                ambiguous += 1
                continue
            checked += 1
            ok_entries += outcome == "ok"
    assert checked >= 20 and ok_entries >= 10, (checked, ok_entries, ambiguous)


@pytest.mark.parametrize("case", ["parallel", "crossing", "end_to_end", "rims", "touching", "overlapping"])
def test_the_reference_itself_on_pairs_whose_distance_is_known(case):
    z = [0, 0, 1]
    a = Solid([0, 0, 0], z, 0.1, 0.5)
    b, expected = {
        "parallel": (Solid([0.5, 0, 0.2], z, 0.2, 0.3), 0.2),
        "crossing": (Solid([0, 0.6, 0.1], [1, 0, 0], 0.1, 2.0), 0.4),
        "end_to_end": (Solid([0, 0, 1.3], z, 0.3, 0.5), 0.3),
        "rims": (Solid([0.5, 0, 1.2], z, 0.15, 0.5), math.hypot(0.25, 0.2)),
        "touching": (Solid([0.25, 0, 0], z, 0.15, 0.5), 0.0),
        "overlapping": (Solid([0.1, 0.05, 0.3], [1, 1, 0], 0.2, 0.5), 0.0),
    }[case]
    lower, upper, p, q = distance(a, b)
    assert lower - 1e-12 <= expected <= upper + 1e-12 and upper - lower <= 1e-10, (lower, upper)
    assert a.contains(p, 1e-12) and b.contains(q, 1e-12)
