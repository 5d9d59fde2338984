"""Cylinders derived from URDF collision geometry are conservative: every collision vertex (or surface point of a
primitive) lies inside its cylinder. Meshes are read with trimesh, the URDF with yourdfpy, ODT's output with the
standard XML parser: none of them is ODT's code."""
import numpy as np
import pytest
import trimesh
import yourdfpy

from geometry import read_description
from odt_cli import run_odt

INSIDE_TOLERANCE_M = 1e-9


def collision_elements(urdf_path):
    reference = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_collision_scene_graph=False,
                                   load_collision_meshes=False)
    for link in reference.robot.links:
        for collision in link.collisions:
            origin = collision.origin if collision.origin is not None else np.eye(4)
            yield link.name, origin, collision.geometry


def derive(odt_bin, urdf, robot_data, out, *extra):
    run_odt(odt_bin, "robot", "cylinders", "--urdf", urdf, "--package",
            f"example-robot-data={robot_data}", "--out", out, *extra)
    return read_description(out)[1]


def geometry_points(geometry, robot_data, rng):
    """Points of the collision shape in its own frame: every mesh vertex, or samples of a primitive's surface
    (with its extreme points)."""
    if geometry.mesh is not None:
        filename = geometry.mesh.filename.replace("package://example-robot-data/", str(robot_data) + "/")
        mesh = trimesh.load(filename, force="mesh")
        scale = np.asarray(geometry.mesh.scale if geometry.mesh.scale is not None else [1, 1, 1], dtype=float)
        return np.asarray(mesh.vertices, dtype=float) * scale
    angles = rng.uniform(0, 2 * np.pi, 2000)
    if geometry.cylinder is not None:
        r, h = geometry.cylinder.radius, geometry.cylinder.length / 2
        z = rng.choice([-h, h], 2000)
        return np.column_stack([r * np.cos(angles), r * np.sin(angles), z])
    if geometry.sphere is not None:
        v = rng.normal(size=(2000, 3))
        v = np.vstack([v, np.eye(3), -np.eye(3)])
        return geometry.sphere.radius * v / np.linalg.norm(v, axis=1, keepdims=True)
    if geometry.box is not None:
        half = np.asarray(geometry.box.size) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return corners * half
    raise AssertionError(f"unexpected geometry {geometry}")


def in_cylinder_frame(points_in_link, cylinder):
    return (np.linalg.inv(cylinder["link_from_cylinder"]) @ np.column_stack(
        [points_in_link, np.ones(len(points_in_link))]).T).T[:, :3]


def largest_angular_gap(angles):
    """The largest angle between consecutive directions around the axis, rad."""
    angles = np.sort(angles)
    if len(angles) == 0:
        return 2 * np.pi
    return float(max(np.max(np.diff(angles), initial=0.0), angles[0] + 2 * np.pi - angles[-1]))


@pytest.mark.parametrize("urdf", [
    "robots/ur_description/urdf/ur5_robot.urdf",
    "robots/ur_description/urdf/ur10_robot.urdf",
    "robots/panda_description/urdf/panda_collision.urdf",
])
def test_every_collision_point_inside_its_cylinder(urdf, odt_bin, robot_data, tmp_path):
    urdf = robot_data / urdf
    cylinders = derive(odt_bin, urdf, robot_data, tmp_path / "c.xml")
    elements = list(collision_elements(urdf))
    assert len(cylinders) == len(elements), "one cylinder per collision element"
    rng = np.random.default_rng(11)
    for cylinder, (link, origin, geometry) in zip(cylinders, elements):
        assert cylinder["link"] == link
        points = geometry_points(geometry, robot_data, rng)
        in_link = (origin @ np.column_stack([points, np.ones(len(points))]).T).T[:, :3]
        local = in_cylinder_frame(in_link, cylinder)
        radial, along = np.hypot(local[:, 0], local[:, 1]), local[:, 2]
        assert radial.max() <= cylinder["radius"] + INSIDE_TOLERANCE_M, cylinder["name"]
        assert np.abs(along).max() <= cylinder["half_height"] + INSIDE_TOLERANCE_M, cylinder["name"]
        # Tight as well as conservative. The height: the shape reaches both ends. The radius: the points on the
        # side leave no gap of more than half a turn around the axis, which holds only for the smallest circle
        # around the cross-section (the tolerance covers the float32 rounding of mesh files).
        assert along.min() <= -cylinder["half_height"] + 1e-6, cylinder["name"]
        assert along.max() >= cylinder["half_height"] - 1e-6, cylinder["name"]
        on_side = radial >= cylinder["radius"] - 1e-6
        gap = largest_angular_gap(np.arctan2(local[on_side, 1], local[on_side, 0]))
        assert gap <= np.pi + 1e-5, (cylinder["name"], gap)
        if geometry.cylinder is not None:
            assert cylinder["radius"] == pytest.approx(geometry.cylinder.radius, abs=1e-12)
            assert cylinder["half_height"] == pytest.approx(geometry.cylinder.length / 2, abs=1e-12)
        if geometry.sphere is not None:
            assert cylinder["radius"] == pytest.approx(geometry.sphere.radius, abs=1e-12)
            assert cylinder["half_height"] == pytest.approx(geometry.sphere.radius, abs=1e-12)


def test_mesh_cylinders_follow_the_principal_axis(odt_bin, robot_data, tmp_path):
    """The UR5 upper arm is long along its link's z: its cylinder's axis is (nearly) that direction."""
    cylinders = derive(odt_bin, robot_data / "robots/ur_description/urdf/ur5_robot.urdf", robot_data,
                       tmp_path / "c.xml")
    upper_arm = next(c for c in cylinders if c["link"] == "upper_arm_link")
    axis = upper_arm["link_from_cylinder"][:3, 2]
    assert abs(axis[2]) > 0.99
    assert upper_arm["half_height"] > 2 * upper_arm["radius"]


def test_mesh_padding_grows_mesh_cylinders_only(odt_bin, robot_data, tmp_path):
    urdf = robot_data / "robots/ur_description/urdf/ur5_robot.urdf"
    plain = derive(odt_bin, urdf, robot_data, tmp_path / "a.xml")
    padded = derive(odt_bin, urdf, robot_data, tmp_path / "b.xml", "--mesh-padding", "0.02")
    elements = list(collision_elements(urdf))
    for a, b, (_, _, geometry) in zip(plain, padded, elements):
        grow = 0.02 if geometry.mesh is not None else 0.0
        assert b["radius"] == pytest.approx(a["radius"] + grow, abs=1e-12)
        assert b["half_height"] == pytest.approx(a["half_height"] + grow, abs=1e-12)
        np.testing.assert_allclose(b["link_from_cylinder"], a["link_from_cylinder"], atol=1e-12)


def test_unresolvable_package_is_a_clear_error(odt_bin, robot_data, tmp_path):
    result = run_odt(odt_bin, "robot", "cylinders", "--urdf",
                     robot_data / "robots/ur_description/urdf/ur5_robot.urdf", "--out", tmp_path / "c.xml",
                     check=False)
    assert result.returncode == 1
    assert "ur5_robot.urdf" in result.stderr
    assert "package 'example-robot-data' is not in the package map" in result.stderr
    assert "base_link" in result.stderr
    assert not (tmp_path / "c.xml").exists()
