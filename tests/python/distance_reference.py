"""An independent reference for ODT's published distances (numpy only, no code shared with the node).

* `cylinder_cube_distance`: certified bounds on the Euclidean distance between a solid cylinder and a solid
  axis-aligned cube, with witness points. The upper bound is always |p_cyl - p_cube| for a point of each solid;
  the lower bound is always the support-function gap along a unit direction n,
  min over the cube of n.x - max over the cylinder of n.x, which no pair of points can beat.
  The pair is found by an exact enumeration of the cube's features (8 vertices; 12 edges, each minimised by
  bisection on the derivative of the convex distance along it; 6 faces through the cylinder's support point
  along the face normal), with overlap decided by the cylinder's center lying in the cube or by a point of the
  cylinder lying in a face. Alternating projections (the method the Rust tests' reference uses) are the
  fallback when that leaves a gap, and an independent second method for the tests.
* `nearest_voxel`: the minimum over ALL given voxels, pruned only by certified lower bounds.
* `occupied_voxels_from_bt`: the occupied leaves of an OctoMap file, read by octomap-python.
* `cylinder_world_poses`: the cylinders of an ODT robot description placed by yourdfpy's forward kinematics.
"""
import dataclasses
import pathlib

import numpy as np

from geometry import read_description

# Below this the two solids are taken as touching: the distance is reported as exactly 0.
TOUCH = 1e-12
# A pair is settled when its upper and lower bounds are this close.
SETTLED = 1e-12
# Bisection steps along an edge: the interval shrinks by 2^-64, past the resolution of a double.
EDGE_STEPS = 64
# Alternating-projection budgets of the fallback, tried in turn on the pairs still unsettled.
FALLBACK_ITERATIONS = (2_000, 50_000)

_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
# The 12 edges: (axis along the edge, the two other axes, their signs).
_EDGES = [(k, [j for j in range(3) if j != k], (si, sj)) for k in range(3) for si in (-1, 1) for sj in (-1, 1)]
_FACES = [(k, s) for k in range(3) for s in (-1.0, 1.0)]


def _split(world_from_cylinder):
    m = np.asarray(world_from_cylinder, dtype=np.float64)
    return m[:3, :3], m[:3, 3]


def _project_local(x, r, h):
    """The nearest point of the canonical solid cylinder (axis z, center 0, |z| <= h, radius r)."""
    rho = np.hypot(x[..., 0], x[..., 1])
    outside = rho > r
    s = np.where(outside, r / np.where(outside, rho, 1.0), 1.0)
    return np.stack([x[..., 0] * s, x[..., 1] * s, np.clip(x[..., 2], -h, h)], axis=-1)


def _gradient_local(x, r, h):
    """The direction of the gradient of the distance to the canonical cylinder at x (0 inside it), computed
    per region so that its sign along any direction stays right as the distance goes to 0 (the difference
    x - P(x) carries rounding of the size of x in every component)."""
    rho = np.hypot(x[..., 0], x[..., 1])
    safe = np.where(rho > 0, rho, 1.0)
    d_rho = np.maximum(rho - r, 0.0)
    d_z = np.maximum(np.abs(x[..., 2]) - h, 0.0)
    side = (d_rho > 0) & (d_z == 0)
    cap = (d_rho == 0) & (d_z > 0)
    norm = np.hypot(d_rho, d_z)
    scale = np.where(side, 1.0, np.where(norm > 0, d_rho / np.where(norm > 0, norm, 1.0), 0.0))
    axial = np.where(cap, 1.0, np.where(norm > 0, d_z / np.where(norm > 0, norm, 1.0), 0.0))
    return np.stack([scale * x[..., 0] / safe, scale * x[..., 1] / safe, axial * np.sign(x[..., 2])], axis=-1)


def _support_local(m, r, h):
    """A point of the canonical cylinder maximising m.x (the middle of the set when it is not unique)."""
    mr = np.hypot(m[..., 0], m[..., 1])
    has = mr > 0
    safe = np.where(has, mr, 1.0)
    return np.stack([np.where(has, r * m[..., 0] / safe, 0.0), np.where(has, r * m[..., 1] / safe, 0.0),
                     h * np.sign(m[..., 2])], axis=-1)


def _gap(n, delta, half, axis, r, h):
    """The certified lower bound along world directions n (normalised here): min over the cube of n.x minus
    max over the cylinder of n.x, with delta = cube center - cylinder center. -inf where n vanishes."""
    norm = np.linalg.norm(n, axis=-1)
    ok = norm > 0
    n = n / np.where(ok, norm, 1.0)[..., None]
    na = n @ axis
    # The radial part as a norm: r * sqrt(1 - na^2) loses half the digits near the axis.
    radial = np.linalg.norm(n - na[..., None] * axis, axis=-1)
    value = (n * delta).sum(-1) - half * np.abs(n).sum(-1) - h * np.abs(na) - r * radial
    return np.where(ok, value, -np.inf)


def _best_gap(d_world, p_local, rot, delta, half, axis, r, h):
    """The best certified lower bound over directions derived from the witnesses p (on the cylinder, given
    in its frame) and q (on the cube), d = q - p in the world. Any direction gives a valid bound, so this
    tries several: d itself, whose rounding error grows as 1/|d| for nearly touching pairs, and directions
    from the normal cones of the witnesses' features (the cylinder's side normal at p, its axis, a cube face
    normal, and their combinations for rims and edges), which are as accurate as the points themselves."""
    variants = [d_world]
    sign_a = np.sign(d_world @ axis)[..., None]
    variants.append(d_world - (d_world @ axis)[..., None] * axis)  # side: n perpendicular to the axis
    variants.append(sign_a * axis)  # cap
    rho = np.hypot(p_local[..., 0], p_local[..., 1])
    has = (rho > 0)[..., None]
    radial_local = np.stack([p_local[..., 0], p_local[..., 1], np.zeros_like(rho)], axis=-1)
    radial = np.where(has, radial_local / np.where(has, rho[..., None], 1.0), 0.0) @ rot.T
    variants.append(radial)  # the side's normal at p
    # A rim: n in the plane of the radial direction and the axis (against a cube vertex), and also
    # perpendicular to a cube edge along world axis k (against that edge).
    variants.append((d_world * radial).sum(-1)[..., None] * radial + (d_world @ axis)[..., None] * axis)
    plane_normal = np.cross(radial, axis)
    for k in range(3):
        e_k = np.eye(3)[k]
        zeroed = d_world.copy()
        zeroed[..., k] = 0.0
        variants.append(zeroed)  # a cube edge along axis k
        for w in (np.cross(e_k, axis), np.cross(plane_normal, e_k)):  # edge and side; edge and rim
            variants.append(np.sign((d_world * w).sum(-1))[..., None] * w)
    largest = np.argmax(np.abs(d_world), axis=-1)
    face = np.zeros_like(d_world)
    np.put_along_axis(face, largest[..., None], np.take_along_axis(np.sign(d_world), largest[..., None], -1), -1)
    variants.append(face)  # a cube face
    return np.max([_gap(v, delta, half, axis, r, h) for v in variants], axis=0)


def _exact(rot, c, r, h, centers, half):
    """Feature enumeration for M pairs: (upper, p_local, q_local), points in the cylinder's frame."""
    cc = (centers - c) @ rot  # cube centers in the cylinder's frame
    ax = rot  # row k: world axis k in the cylinder's frame
    values, ps, qs = [], [], []

    # The cube's vertices.
    v = cc[:, None, :] + half[:, None, None] * (_SIGNS @ ax)[None]
    p = _project_local(v, r, h)
    values.append(np.linalg.norm(v - p, axis=-1))
    ps.append(p)
    qs.append(v)

    # The cube's edges: the distance to the cylinder is convex and C1 along each one (outside the cylinder),
    # so bisect on the sign of its derivative, the distance's gradient (by region) . direction.
    base = np.empty((len(cc), len(_EDGES), 3))
    direction = np.empty((len(_EDGES), 3))
    for e, (k, (i, j), (si, sj)) in enumerate(_EDGES):
        base[:, e] = cc + half[:, None] * (si * ax[i] + sj * ax[j])
        direction[e] = ax[k]
    lo = np.repeat(-half[:, None], len(_EDGES), axis=1)
    hi = -lo
    for _ in range(EDGE_STEPS):
        mid = 0.5 * (lo + hi)
        q = base + mid[..., None] * direction
        g = (_gradient_local(q, r, h) * direction).sum(-1)
        hi = np.where(g >= 0, mid, hi)
        lo = np.where(g <= 0, mid, lo)
    t = 0.5 * (lo + hi)
    q = base + t[..., None] * direction
    p = _project_local(q, r, h)
    values.append(np.linalg.norm(q - p, axis=-1))
    ps.append(p)
    qs.append(q)

    def cube_coords(x):
        return (x - cc[:, None, :] if x.ndim == 3 else x - cc) @ ax.T

    # The cube's faces: where the nearest point of the cube is inside a face, the direction is that face's
    # normal and the cylinder's nearest point is its support point along it.
    for k, s in _FACES:
        m = np.broadcast_to(-s * ax[k], cc.shape)
        p = _support_local(m, r, h)
        rel = cube_coords(p)
        depth = s * rel[:, k] - half  # distance of the support point outside the face's plane
        others = [j for j in range(3) if j != k]
        inside = (np.abs(rel[:, others]) <= half[:, None]).all(axis=1)
        q = p - (s * depth)[:, None] * ax[k]
        values.append(np.where(inside & (depth >= 0), depth, np.inf)[:, None])
        ps.append(p[:, None])
        qs.append(q[:, None])
        # A point of the cylinder inside this face (the cylinder crosses the face's plane): overlap.
        p_far = _support_local(-m, r, h)
        low, high = s * rel[:, k], s * cube_coords(p_far)[:, k]
        crosses = (low <= half) & (half <= high)
        span = np.where(high > low, high - low, 1.0)
        lam = np.clip(np.where(high > low, (half - low) / span, 0.0), 0.0, 1.0)
        x = p + lam[:, None] * (p_far - p)
        x_rel = cube_coords(x)
        pierce = crosses & (np.abs(x_rel[:, others]) <= half[:, None]).all(axis=1)
        values.append(np.where(pierce, 0.0, np.inf)[:, None])
        ps.append(x[:, None])
        qs.append(x[:, None])

    # The cylinder's center inside the cube: overlap.
    inside = (np.abs(c - centers) <= half[:, None]).all(axis=1)
    values.append(np.where(inside, 0.0, np.inf)[:, None])
    ps.append(np.zeros((len(cc), 1, 3)))
    qs.append(np.zeros((len(cc), 1, 3)))

    values = np.concatenate(values, axis=1)
    ps = np.concatenate(ps, axis=1)
    qs = np.concatenate(qs, axis=1)
    best = np.argmin(values, axis=1)
    rows = np.arange(len(cc))
    return values[rows, best], ps[rows, best], qs[rows, best]


def _alternating(rot, c, r, h, centers, half, q, iterations):
    """Alternating projections for M pairs from cube points q (world): (lower, upper, p, q) in the world,
    stopping each pair once settled or touching. Returns the best pair and the best lower bound seen."""
    axis = rot[:, 2]
    delta = centers - c
    lo, hi = delta - half[:, None], delta + half[:, None]
    y = np.clip(q - c, lo, hi)
    best_upper = np.full(len(y), np.inf)
    best_lower = np.zeros(len(y))
    best_p, best_q = y.copy(), y.copy()
    active = np.arange(len(y))
    for step in range(iterations):
        p = _project_local(y[active] @ rot, r, h) @ rot.T
        qn = np.clip(p, lo[active], hi[active])
        d = qn - p
        dist = np.linalg.norm(d, axis=1)
        better = dist < best_upper[active]
        idx = active[better]
        best_upper[idx], best_p[idx], best_q[idx] = dist[better], p[better], qn[better]
        best_lower[active] = np.maximum(best_lower[active], _gap(d, delta[active], half[active], axis, r, h))
        y[active] = qn
        if step % 8 == 7 or step == iterations - 1:
            done = (best_upper[active] < TOUCH) | (best_upper[active] - best_lower[active] <= SETTLED)
            active = active[~done]
            if len(active) == 0:
                break
    return best_lower, best_upper, best_p + c, best_q + c


def pair_bounds(world_from_cylinder, radius, half_height, centers, edges, method="exact"):
    """Certified bounds for M cylinder-cube pairs at once: (lower (M,), upper (M,), p_cyl (M,3), p_cube (M,3)).

    method "exact": the feature enumeration, then alternating projections where a gap remains;
    method "alternating": alternating projections only (from the cube point nearest the cylinder's center),
    the same budget, as an independent check of the other."""
    rot, c = _split(world_from_cylinder)
    r, h = float(radius), float(half_height)
    centers = np.atleast_2d(np.asarray(centers, dtype=np.float64))
    half = 0.5 * np.broadcast_to(np.asarray(edges, dtype=np.float64), (len(centers),))
    axis = rot[:, 2]
    delta = centers - c
    if method == "exact":
        upper, p_l, q_l = _exact(rot, c, r, h, centers, half)
        p, q = c + p_l @ rot.T, c + q_l @ rot.T
        lower = np.maximum(_best_gap((q_l - p_l) @ rot.T, p_l, rot, delta, half, axis, r, h), 0.0)
        upper = np.linalg.norm(q - p, axis=1)
    elif method == "alternating":
        lower = np.zeros(len(centers))
        upper = np.full(len(centers), np.inf)
        p, q = np.zeros_like(centers), np.zeros_like(centers)
    else:
        raise ValueError(f"unknown method {method!r}")
    for iterations in FALLBACK_ITERATIONS:
        open_ = np.flatnonzero((upper >= TOUCH) & (upper - lower > SETTLED))
        if len(open_) == 0:
            break
        starts = np.clip(np.broadcast_to(c, (len(open_), 3)), centers[open_] - half[open_, None],
                         centers[open_] + half[open_, None])
        lo2, up2, p2, q2 = _alternating(rot, c, r, h, centers[open_], half[open_], starts, iterations)
        lower[open_] = np.maximum(lower[open_], lo2)
        better = up2 < upper[open_]
        idx = open_[better]
        upper[idx], p[idx], q[idx] = up2[better], p2[better], q2[better]
    touching = upper < TOUCH
    p[touching] = q[touching]
    lower[touching] = 0.0
    upper[touching] = 0.0
    # Both bounds are certified up to rounding (1e-15 m): keep them ordered.
    lower = np.minimum(lower, upper)
    return lower, upper, p, q


def cylinder_cube_distance(world_from_cylinder, radius, half_height, cube_center, cube_edge, method="exact"):
    """Certified distance between a solid cylinder (its frame's z axis, centered on its origin, +-half_height)
    and a solid axis-aligned cube: (lower, upper, p_cyl, p_cube) with upper = |p_cyl - p_cube|, p_cyl in the
    cylinder and p_cube in the cube; (0, 0, p, p) when they overlap or touch (closer than 1e-12 m)."""
    lower, upper, p, q = pair_bounds(world_from_cylinder, radius, half_height,
                                     np.asarray(cube_center, dtype=np.float64)[None], [cube_edge], method)
    return float(lower[0]), float(upper[0]), p[0], q[0]


@dataclasses.dataclass
class Nearest:
    """The nearest voxel to one cylinder: the true minimum distance over all voxels is in [lower, upper]."""
    lower: float
    upper: float
    index: int  # the voxel attaining `upper`
    p_cyl: np.ndarray
    p_cube: np.ndarray
    # Whether the nearest voxel is within the margin is not certain: not (upper == 0 or upper < margin - 1e-12)
    # while lower <= margin + 1e-12 (above that, nearest_voxel returns None). The caller should skip the case.
    ambiguous: bool
    # Every voxel that may be the nearest (its lower bound <= `upper`): ties of a flat wall, for instance.
    candidates: np.ndarray
    evaluated: int  # voxels given the certified pair computation (the others were pruned)

    @property
    def distance(self):
        return self.upper


def _cheap_bounds(rot, c, r, h, centers, half):
    """Certified bounds for every voxel from two alternating-projection steps started at its center."""
    axis = rot[:, 2]
    delta = centers - c
    p0 = _project_local(delta @ rot, r, h) @ rot.T
    # The cube lies in the ball of its half diagonal around its center.
    lower = np.linalg.norm(delta - p0, axis=1) - np.sqrt(3.0) * half
    q = np.clip(p0, delta - half[:, None], delta + half[:, None])
    for _ in range(2):
        p = _project_local(q @ rot, r, h) @ rot.T
        q = np.clip(p, delta - half[:, None], delta + half[:, None])
    d = q - p
    upper = np.linalg.norm(d, axis=1)
    lower = np.maximum(lower, _gap(d, delta, half, axis, r, h))
    return lower, upper


def nearest_voxel(world_from_cylinder, radius, half_height, centers, edges, margin=np.inf, prune=True):
    """The voxel nearest to the cylinder, by brute force over all voxels, or None when none is within `margin`
    (every voxel's certified lower bound is above margin + 1e-12 m) or there are no voxels.

    Every voxel gets cheap certified bounds (two alternating-projection steps from its center, the support gap
    along their direction, the distance of its center minus its half diagonal). Voxels then get the certified
    pair computation in the order of their cheap lower bound while that is below the best certified lower
    bound found so far (less 1e-12 m) and below the best upper bound: a voxel above the best upper bound cannot
    be the nearest, and one above the best lower bound cannot lower it, so [lower, upper] still holds the true
    minimum over all voxels, and `upper` is within (upper - lower) + 1e-12 of the best voxel's own upper bound.
    prune=False computes every pair."""
    rot, c = _split(world_from_cylinder)
    r, h = float(radius), float(half_height)
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    half = 0.5 * np.broadcast_to(np.asarray(edges, dtype=np.float64), (len(centers),))
    if len(centers) == 0:
        return None
    # bound: the best certified lower bound known per voxel (exact where evaluated).
    bound, cheap_upper = _cheap_bounds(rot, c, r, h, centers, half)
    if prune and bound.min() > margin + SETTLED:
        return None
    upper = np.full(len(centers), np.inf)
    p_all, q_all = np.zeros_like(centers), np.zeros_like(centers)
    evaluated = np.zeros(len(centers), dtype=bool)

    def evaluate(batch):
        lo, up, p, q = pair_bounds(world_from_cylinder, r, h, centers[batch], 2 * half[batch])
        bound[batch], upper[batch], p_all[batch], q_all[batch] = np.maximum(bound[batch], lo), up, p, q
        evaluated[batch] = True

    if not prune:
        evaluate(np.arange(len(centers)))
    else:
        best_upper = cheap_upper.min()
        order = np.argsort(bound, kind="stable")
        order = order[bound[order] <= best_upper + SETTLED]
        best_lower, chunk = np.inf, 64
        while len(order):
            # `order` is sorted by bound, so this takes a prefix.
            take = order[(bound[order] <= best_upper + SETTLED) & (bound[order] < best_lower - SETTLED)][:chunk]
            if len(take) == 0:
                break
            evaluate(take)
            order = order[~evaluated[order]]
            best_upper = min(best_upper, upper[take].min())
            best_lower = min(best_lower, bound[take].min())
            chunk = 512
            if best_upper == 0.0:
                break
    index = int(np.argmin(upper))
    best_upper = float(upper[index])
    best_lower = 0.0 if best_upper == 0.0 else float(min(bound.min(), best_upper))
    if best_lower > margin + SETTLED:
        return None
    within = best_upper == 0.0 or best_upper < margin - SETTLED
    candidates = np.flatnonzero(bound <= best_upper + SETTLED)
    return Nearest(lower=best_lower, upper=best_upper, index=index, p_cyl=p_all[index], p_cube=q_all[index],
                   ambiguous=not within, candidates=candidates, evaluated=int(evaluated.sum()))


def occupied_voxels_from_tree(tree):
    """(centers (N,3), edges (N,)) of the occupied leaves of an octomap-python OcTree; a pruned leaf is one
    bigger cube. Centers are OctoMap's double coordinates (getX/Y/Z), not the float32 getCoordinate."""
    centers, edges = [], []
    for leaf in tree.begin_leafs():
        if tree.isNodeOccupied(leaf):
            centers.append((leaf.getX(), leaf.getY(), leaf.getZ()))
            edges.append(leaf.getSize())
    return np.array(centers, dtype=np.float64).reshape(-1, 3), np.array(edges, dtype=np.float64)


def read_octree(path):
    """An OctoMap file read by octomap-python: `.bt` (binary, occupancy bits) or `.ot` (full values)."""
    import octomap

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(path)
    if path.suffix == ".ot":
        return octomap.OcTree.read(str(path).encode())
    tree = octomap.OcTree(0.1)  # readBinary sets the file's resolution
    if not tree.readBinary(str(path).encode()):
        raise ValueError(f"{path}: not an OctoMap binary tree")
    return tree


def occupied_voxels_from_bt(path):
    """(centers (N,3), edges (N,)) of the occupied leaves of an OctoMap `.bt` or `.ot` file."""
    return occupied_voxels_from_tree(read_octree(path))


_URDFS = {}


def _load_urdf(urdf_path):
    import yourdfpy

    key = str(pathlib.Path(urdf_path).resolve())
    if key not in _URDFS:
        _URDFS[key] = yourdfpy.URDF.load(key, build_scene_graph=True, load_meshes=False,
                                         build_collision_scene_graph=False, load_collision_meshes=False)
    return _URDFS[key]


def _chain_joints(urdf, a, b):
    """The joints on the kinematic tree's path between links a and b."""
    parent_joint = {j.child: j for j in urdf.robot.joints}

    def up(link):
        joints = []
        while link in parent_joint:
            joints.append(parent_joint[link])
            link = parent_joint[link].parent
        return joints

    ja, jb = up(a), up(b)
    names_b = {j.name for j in jb}
    names_a = {j.name for j in ja}
    return [j for j in ja if j.name not in names_b] + [j for j in jb if j.name not in names_a]


def _leader(urdf, joint):
    seen = set()
    while joint.mimic is not None and joint.name not in seen:
        seen.add(joint.name)
        joint = urdf.joint_map[joint.mimic.joint]
    return joint


def cylinder_world_poses(urdf_path, description_path, joint_values, world_from_root=None):
    """The cylinders of an ODT robot description placed in the world by yourdfpy's forward kinematics:
    world_from_root . root_from_link . link_from_cylinder. A list in the description's order of dicts with
    name, link, radius, half_height and world_from_cylinder (4x4), which is None when the chain from the
    description's root frame to the cylinder's link has a moving joint (a mimic joint: its leader) that
    `joint_values` does not give. Names in joint_values that are not actuated joints are ignored."""
    urdf = _load_urdf(urdf_path)
    root_frame, cylinders = read_description(description_path)
    world_from_root = np.eye(4) if world_from_root is None else np.asarray(world_from_root, dtype=np.float64)
    actuated = set(urdf.actuated_joint_names)
    # Every actuated joint set (0 where unknown) so that no state is left from an earlier call; links that
    # depend on an unknown joint get no pose.
    urdf.update_cfg({name: float(joint_values.get(name, 0.0)) for name in urdf.actuated_joint_names})
    out = []
    for spec in cylinders:
        missing = [j.name for j in _chain_joints(urdf, root_frame, spec["link"])
                   if j.type != "fixed" and _leader(urdf, j).name not in joint_values]
        pose = None
        if not missing:
            if any(_leader(urdf, j).name not in actuated for j in _chain_joints(urdf, root_frame, spec["link"])
                   if j.type != "fixed"):
                raise ValueError(f"{spec['name']}: a joint on its chain is neither actuated nor mimics one")
            pose = world_from_root @ urdf.get_transform(spec["link"], root_frame) @ spec["link_from_cylinder"]
        out.append({"name": spec["name"], "link": spec["link"], "radius": spec["radius"],
                    "half_height": spec["half_height"], "world_from_cylinder": pose})
    return out
