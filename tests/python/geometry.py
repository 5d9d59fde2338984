"""Rotations and poses (numpy), and the cylinders of an ODT robot description read with the standard
library's XML parser: shared by the tests and the references, with no code of ODT's."""
import xml.etree.ElementTree as ET

import numpy as np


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


def rotation_angle(a, b):
    """The angle of the rotation between two rotation matrices, rad."""
    c = (np.trace(a.T @ b) - 1) / 2
    # arccos is ill-conditioned near 1: use the skew part for small angles.
    s = np.linalg.norm([a.T @ b - (a.T @ b).T]) / (2 * np.sqrt(2))
    return float(np.arctan2(s, np.clip(c, -1, 1)))


def read_description(path):
    """Reads an ODT robot description: (root frame, [cylinder dict in the file's order])."""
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
