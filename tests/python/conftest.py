"""Shared fixtures: the odt binary, the real robot data, and helpers to run odt and read its outputs."""
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest


def _env_path(name):
    value = os.environ.get(name)
    if not value:
        pytest.exit(f"{name} is not set: run the tests through tests/run", returncode=2)
    return pathlib.Path(value)


@pytest.fixture(scope="session")
def odt_bin():
    return _env_path("ODT_BIN")


@pytest.fixture(scope="session")
def robot_data():
    """The directory that holds the `example-robot-data` package (for package:// URIs)."""
    return _env_path("ODT_TEST_DATA") / "example-robot-data"


def run_odt(odt_bin, *args, check=True):
    result = subprocess.run([str(odt_bin), *map(str, args)], capture_output=True, text=True)
    if check and result.returncode != 0:
        raise AssertionError(f"odt {' '.join(map(str, args))} failed:\n{result.stderr}")
    return result


def quat_xyzw_to_matrix(q):
    x, y, z, w = q
    n = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rpy_to_matrix(roll, pitch, yaw):
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def pose_matrix(translation, rotation_xyzw):
    m = np.eye(4)
    m[:3, :3] = quat_xyzw_to_matrix(rotation_xyzw)
    m[:3, 3] = translation
    return m


def read_description(path):
    """Reads an ODT robot description with the standard library's XML parser: name -> cylinder dict."""
    root = ET.parse(path).getroot()
    cylinders = []
    for c in root.findall("cylinder"):
        t = c.find("translation")
        q = c.find("quaternion")
        r = c.find("rotation")
        m = np.eye(4)
        if t is not None:
            m[:3, 3] = [float(t.get(k, 0)) for k in "xyz"]
        if q is not None:
            m[:3, :3] = quat_xyzw_to_matrix([float(q.get(k)) for k in "xyzw"])
        elif r is not None:
            m[:3, :3] = rpy_to_matrix(*(float(r.get(k, 0)) for k in ("roll", "pitch", "yaw")))
        cylinders.append({
            "name": c.get("name"),
            "link": c.find("frame").get("name"),
            "radius": float(c.get("radius")),
            "half_height": float(c.get("half_height")),
            "link_from_cylinder": m,
        })
    return root.get("root_frame"), cylinders


def rotation_angle(a, b):
    """The angle of the rotation between two rotation matrices, rad."""
    c = (np.trace(a.T @ b) - 1) / 2
    # arccos is ill-conditioned near 1: use the skew part for small angles.
    s = np.linalg.norm([a.T @ b - (a.T @ b).T]) / (2 * np.sqrt(2))
    return float(np.arctan2(s, np.clip(c, -1, 1)))


@pytest.fixture(scope="session")
def pcl_scan():
    """The PCL tutorial's organized 640x480 stereo scan (binary_compressed, NaN holes)."""
    return _env_path("ODT_TEST_DATA") / "pcl" / "table_scene_mug_stereo_textured.pcd"


@pytest.fixture(scope="session")
def hpp_meshes():
    """The meshes of `hpp-environments` (real scene structures)."""
    return _env_path("ODT_TEST_DATA") / "hpp-environments"
