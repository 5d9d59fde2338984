"""The real OctoMap (PyPI octomap-python) as the reference for ODT's maps, and independent geometry."""
import numpy as np
import octomap
from pypcd4 import PointCloud


def read_scan(path):
    """The points of a PCD file as float64 N x 3, NaN holes kept (read by pypcd4, not by ODT)."""
    cloud = PointCloud.from_path(str(path))
    data = cloud.pc_data
    return np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float64)


def write_ascii_pcd(path, points):
    """A PCD file ODT can read, written here (float32 values, as OctoMap stores points)."""
    points = np.asarray(points, dtype=np.float32)
    with open(path, "w") as f:
        f.write("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n")
        f.write(f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(points)}\nDATA ascii\n")
        # Nine significant digits give back every float32 exactly.
        np.savetxt(f, points, fmt="%.9g")


def octomap_insert(resolution, points, origin, max_range=-1.0):
    """OctoMap's insertPointCloud (lazy_eval off, discretize off) of the finite points."""
    tree = octomap.OcTree(resolution)
    finite = points[np.isfinite(points).all(axis=1)]
    tree.insertPointCloud(finite, np.asarray(origin, dtype=np.float64), maxrange=max_range,
                          lazy_eval=False, discretize=False)
    return tree


def read_tree(path):
    path = str(path)
    if path.endswith(".bt"):
        return octomap.OcTree(path.encode())
    return octomap.OcTree.read(path.encode())


def leaves(tree):
    """{(center rounded to 1e-7, depth): log-odds} of every known leaf."""
    out = {}
    for it in tree.begin_leafs():
        center = tuple(np.round(np.asarray(it.getCoordinate(), dtype=np.float64), 7))
        out[(center, it.getDepth())] = it.getValue()
    return out


def occupied_cells(tree):
    """Every occupied full-depth cell, as integer keys (pruned leaves expanded)."""
    res = tree.getResolution()
    cells = []
    for it in tree.begin_leafs():
        if not tree.isNodeOccupied(it):
            continue
        size = it.getSize()
        n = int(round(size / res))
        lower = np.asarray(it.getCoordinate(), dtype=np.float64) - size / 2
        base = np.floor(lower / res + 0.5).astype(np.int64)
        grid = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        cells.append(base + grid)
    return np.concatenate(cells) if cells else np.zeros((0, 3), dtype=np.int64)


def point_triangle_distance(points, triangles):
    """Exact distance from each point to the nearest of the triangles (Ericson's region test)."""
    best = np.full(len(points), np.inf)
    for start in range(0, len(triangles), 256):
        tri = triangles[start:start + 256]
        a, b, c = tri[:, 0][None], tri[:, 1][None], tri[:, 2][None]
        p = points[:, None, :]
        ab, ac, ap = b - a, c - a, p - a
        d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
        bp = p - b
        d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
        cp = p - c
        d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
        va = d3 * d6 - d5 * d4
        vb = d5 * d2 - d1 * d6
        vc = d1 * d4 - d3 * d2
        with np.errstate(divide="ignore", invalid="ignore"):
            denom = va + vb + vc
            v = np.where(denom != 0, vb / denom, 0.0)
            w = np.where(denom != 0, vc / denom, 0.0)
            closest = a + ab * v[..., None] + ac * w[..., None]
            # Edge and vertex regions.
            t_ab = np.clip(d1 / np.where(d1 - d3 != 0, d1 - d3, 1), 0, 1)
            t_ac = np.clip(d2 / np.where(d2 - d6 != 0, d2 - d6, 1), 0, 1)
            t_bc = np.clip((d4 - d3) / np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) + (d5 - d6), 1), 0, 1)
        candidates = [
            closest,
            a + ab * t_ab[..., None],
            a + ac * t_ac[..., None],
            b + (c - b) * t_bc[..., None],
        ]
        inside = (va >= 0) & (vb >= 0) & (vc >= 0) & (denom > 0)
        dist = np.full(inside.shape, np.inf)
        dist = np.where(inside, np.linalg.norm(p - candidates[0], axis=-1), dist)
        for q in candidates[1:]:
            dist = np.minimum(dist, np.linalg.norm(p - q, axis=-1))
        best = np.minimum(best, dist.min(axis=1))
    return best
