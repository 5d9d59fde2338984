"""Forward kinematics of real robots (example-robot-data) against yourdfpy, an independent URDF implementation."""
import json
import zlib

import numpy as np
import pytest
import yourdfpy

from geometry import pose_matrix, read_description, rotation_angle, rpy_to_matrix
from odt_cli import run_odt

ROBOTS = {
    "ur5": "robots/ur_description/urdf/ur5_robot.urdf",
    "ur10": "robots/ur_description/urdf/ur10_robot.urdf",
    "panda": "robots/panda_description/urdf/panda_collision.urdf",
}
CONFIGURATIONS = 25
TOLERANCE_M = 1e-9
TOLERANCE_RAD = 1e-9


def load_reference(path):
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False,
                              load_collision_meshes=False)


def random_configuration(reference, rng):
    values = {}
    for name in reference.actuated_joint_names:
        joint = reference.joint_map[name]
        if joint.type == "continuous" or joint.limit is None:
            values[name] = rng.uniform(-2 * np.pi, 2 * np.pi)
        else:
            lower, upper = joint.limit.lower, joint.limit.upper
            # Also a little outside the limits: ODT warns but computes.
            span = upper - lower
            values[name] = rng.uniform(lower - 0.05 * span, upper + 0.05 * span)
    return values


def odt_poses(odt_bin, urdf, description, robot_data, values):
    joints = ",".join(f"{name}={value!r}" for name, value in values.items())
    args = ["robot", "poses", "--urdf", urdf, "--package", f"example-robot-data={robot_data}",
            "--joints", joints, "--json"]
    if description is not None:
        args += ["--description", description]
    return json.loads(run_odt(odt_bin, *args).stdout)


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request, robot_data, odt_bin, tmp_path_factory):
    urdf = robot_data / ROBOTS[request.param]
    description = tmp_path_factory.mktemp(request.param) / "cylinders.xml"
    run_odt(odt_bin, "robot", "cylinders", "--urdf", urdf, "--package",
            f"example-robot-data={robot_data}", "--out", description)
    return request.param, urdf, description, load_reference(urdf)


def test_link_and_cylinder_poses_match_yourdfpy(robot, odt_bin, robot_data):
    name, urdf, description, reference = robot
    root_frame, cylinders = read_description(description)
    assert root_frame == reference.base_link
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    worst_m, worst_rad = 0.0, 0.0
    for _ in range(CONFIGURATIONS):
        values = random_configuration(reference, rng)
        reference.update_cfg(values)
        out = odt_poses(odt_bin, urdf, description, robot_data, values)
        assert set(out["links"]) == set(reference.link_map)
        for link, pose in out["links"].items():
            expected = reference.get_transform(link, reference.base_link)
            got = pose_matrix(pose["translation"], pose["rotation_xyzw"])
            worst_m = max(worst_m, np.linalg.norm(got[:3, 3] - expected[:3, 3]))
            worst_rad = max(worst_rad, rotation_angle(got[:3, :3], expected[:3, :3]))
        assert [c["name"] for c in out["cylinders"]] == [c["name"] for c in cylinders]
        for got_cylinder, spec in zip(out["cylinders"], cylinders):
            expected = reference.get_transform(spec["link"], reference.base_link) @ spec["link_from_cylinder"]
            got = pose_matrix(got_cylinder["translation"], got_cylinder["rotation_xyzw"])
            assert got_cylinder["link"] == spec["link"]
            assert got_cylinder["radius"] == spec["radius"]
            assert got_cylinder["half_height"] == spec["half_height"]
            worst_m = max(worst_m, np.linalg.norm(got[:3, 3] - expected[:3, 3]))
            worst_rad = max(worst_rad, rotation_angle(got[:3, :3], expected[:3, :3]))
    assert worst_m <= TOLERANCE_M, f"{name}: translation off by {worst_m} m"
    assert worst_rad <= TOLERANCE_RAD, f"{name}: rotation off by {worst_rad} rad"


def test_world_from_root_moves_everything(robot, odt_bin, robot_data):
    name, urdf, description, reference = robot
    values = random_configuration(reference, np.random.default_rng(3))
    reference.update_cfg(values)
    translation, rpy = [0.4, -1.25, 0.8], [0.1, -0.2, 2.5]
    joints = ",".join(f"{k}={v!r}" for k, v in values.items())
    out = json.loads(run_odt(
        odt_bin, "robot", "poses", "--urdf", urdf, "--description", description,
        "-p", f"world_from_root.translation:={translation}", "-p", f"world_from_root.rotation_rpy:={rpy}",
        "-p", "world_frame:=cell", "--joints", joints, "--json").stdout)
    world_from_root = np.eye(4)
    world_from_root[:3, :3] = rpy_to_matrix(*rpy)
    world_from_root[:3, 3] = translation
    assert out["world_frame"] == "cell"
    for link, pose in out["links"].items():
        expected = world_from_root @ reference.get_transform(link, reference.base_link)
        got = pose_matrix(pose["translation"], pose["rotation_xyzw"])
        assert np.linalg.norm(got[:3, 3] - expected[:3, 3]) <= TOLERANCE_M
        assert rotation_angle(got[:3, :3], expected[:3, :3]) <= TOLERANCE_RAD


def test_unknown_joints_leave_dependent_links_without_pose(robot, odt_bin, robot_data):
    name, urdf, description, reference = robot
    values = random_configuration(reference, np.random.default_rng(5))
    actuated = reference.actuated_joint_names
    withheld = actuated[len(actuated) // 2]
    given = {k: v for k, v in values.items() if k != withheld}
    out = odt_poses(odt_bin, urdf, description, robot_data, given)
    # The links downstream of the withheld joint, by the reference's own tree.
    downstream = set()
    frontier = [reference.joint_map[withheld].child]
    while frontier:
        link = frontier.pop()
        downstream.add(link)
        frontier += [j.child for j in reference.robot.joints if j.parent == link]
    assert downstream, "the withheld joint moves something"
    for link, pose in out["links"].items():
        if link in downstream:
            assert pose is None, f"{name}: link {link} depends on {withheld} but has a pose"
        else:
            assert pose is not None, f"{name}: link {link} does not depend on {withheld} but has no pose"
    _, cylinders = read_description(description)
    for got, spec in zip(out["cylinders"], cylinders):
        assert (got["translation"] is None) == (spec["link"] in downstream)
