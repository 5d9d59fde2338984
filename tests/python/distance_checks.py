"""Checks of ODT's published distances (a DistanceArray) against the tests' certified reference
(distance_reference), shared by the node, cloud and demo tests; the bounds those and the replay's checks
hold ODT to."""
import dataclasses
import math

import numpy as np

import ros_wire as w
import skip_report
from distance_reference import cylinder_world_poses, nearest_voxel
from node_harness import SHIPPED_DESCRIPTION, SHIPPED_URDF

# ODT's distances are certified: never above the true distance, at most 1e-9 m below it.
ACCURACY = 1e-9
# Points are compared with this slack for rounding (the geometry is in metres, at most a few metres out).
POINT_SLACK = 1e-9
SHIPPED_MARGIN = 0.5
WORLD_FRAME = "world"


def point(p):
    return np.array([p.x, p.y, p.z])


def is_nan_point(p):
    return all(math.isnan(v) for v in (p.x, p.y, p.z))


@dataclasses.dataclass
class DistanceCheck:
    """What check_distances compared with the reference, by the reference's answer; sums over calls."""
    ok: int = 0  # a distance within the margin: its value, witnesses and voxel checked
    out_of_range: int = 0  # no voxel within the margin
    no_pose: int = 0  # no pose from the joints given
    # Within the margin or not, the reference cannot decide: not checked (counted and reported).
    ambiguous: int = 0

    @property
    def checked(self):
        return self.ok + self.out_of_range + self.no_pose

    def __add__(self, other):
        return DistanceCheck(*(a + b for a, b in zip(dataclasses.astuple(self), dataclasses.astuple(other))))


def check_distances(message, positions, voxels, margin):
    """Every cylinder of `message` against the reference at `positions` (a dict of the joints given so far)
    over `voxels` (centers, edges). The cylinders whose within-margin decision the reference leaves open are
    skipped, counted in the result and recorded in skip_report; a message none of whose cylinders could be
    checked fails."""
    centers, edges = voxels
    reference = cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions)
    assert message.header.frame_id == WORLD_FRAME
    assert [c.cylinder for c in message.cylinders] == [r["name"] for r in reference]
    assert [c.link for c in message.cylinders] == [r["link"] for r in reference]
    assert message.max_distance == margin
    assert math.isfinite(message.latency) and message.latency > 0
    result = DistanceCheck()
    ok = []
    for got, ref in zip(message.cylinders, reference):
        pose = ref["world_from_cylinder"]
        if pose is None:
            assert got.status == w.CylinderDistance.NO_POSE, got
            assert math.isnan(got.distance) and not got.in_collision
            assert is_nan_point(got.cylinder_point) and is_nan_point(got.obstacle_point)
            result.no_pose += 1
            continue
        nearest = nearest_voxel(pose, ref["radius"], ref["half_height"], centers, edges, margin)
        if nearest is None:
            assert got.status == w.CylinderDistance.OUT_OF_RANGE, (got, ref["name"])
            assert got.distance == math.inf and not got.in_collision
            assert is_nan_point(got.cylinder_point) and is_nan_point(got.voxel_center)
            assert math.isnan(got.voxel_size)
            result.out_of_range += 1
            continue
        if nearest.ambiguous:
            result.ambiguous += 1
            skip_report.record(f"check_distances: {ref['name']} within margin {margin} or not, undecidable")
            continue
        assert got.status == w.CylinderDistance.OK, (got, ref["name"], nearest.lower)
        assert nearest.lower - ACCURACY <= got.distance <= nearest.upper + 1e-12, (ref["name"], got.distance,
                                                                                 nearest.lower, nearest.upper)
        assert got.in_collision == (got.distance == 0.0)
        if got.in_collision:
            assert nearest.lower <= 1e-12
        # The witness on the cylinder lies in the cylinder, the one on the voxel in the voxel, and they are
        # the distance apart.
        local = np.linalg.inv(pose) @ np.append(point(got.cylinder_point), 1.0)
        assert abs(local[2]) <= ref["half_height"] + POINT_SLACK
        assert math.hypot(local[0], local[1]) <= ref["radius"] + POINT_SLACK
        center, size = point(got.voxel_center), got.voxel_size
        assert np.all(np.abs(point(got.obstacle_point) - center) <= size / 2 + POINT_SLACK)
        assert abs(np.linalg.norm(point(got.cylinder_point) - point(got.obstacle_point)) - got.distance) \
            <= POINT_SLACK
        # The reported voxel is an occupied leaf of the map, one of those that can be the nearest.
        matches = np.flatnonzero((np.abs(centers - center).max(axis=1) <= 1e-9) & (np.abs(edges - size) <= 1e-9))
        assert len(matches) == 1, (ref["name"], center, size)
        assert matches[0] in set(nearest.candidates.tolist()), ref["name"]
        ok.append((got.distance, got.cylinder))
        result.ok += 1
    if ok:
        assert message.min_distance == min(ok)[0]
        assert message.closest_cylinder in {name for d, name in ok if d == min(ok)[0]}
    else:
        assert message.min_distance == math.inf and message.closest_cylinder == ""
    # A message left wholly open would pass having checked nothing.
    assert result.checked > 0, ("the reference decided no cylinder of the message", result)
    return result
