"""A certified distance between two solid cylinders, written for the tests apart from ODT's.

The upper bound: two points of the solids' surfaces, found by a search over each pair of surface features (the
side by its height and angle, a cap by its polar coordinates), a coarse grid then a pattern search. The lower bound:
the support functions along a direction (nothing of one solid lies beyond its support, nothing of the other before
its own), the direction refined by a pattern search on the sphere from the best pair's, and tried across and along
the axes (where a cylinder's support has a kink). Certified when the two bounds meet."""
import itertools
import math

import numpy as np

from geometry import quat_xyzw_to_matrix


class Solid:
    def __init__(self, center, axis, radius, half_height):
        self.c = np.asarray(center, dtype=float)
        self.a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        self.r = float(radius)
        self.h = float(half_height)
        helper = np.array([1.0, 0, 0]) if abs(self.a[0]) < 0.6 else np.array([0, 1.0, 0])
        self.e1 = np.cross(self.a, helper)
        self.e1 /= np.linalg.norm(self.e1)
        self.e2 = np.cross(self.a, self.e1)

    @staticmethod
    def from_pose(translation, quaternion_xyzw, radius, half_height):
        # The rotation's third column: the cylinder's z axis.
        return Solid(translation, quat_xyzw_to_matrix(quaternion_xyzw)[:, 2], radius, half_height)

    def support(self, n):
        along = float(n @ self.a)
        return float(n @ self.c) + self.h * abs(along) + self.r * float(np.linalg.norm(n - along * self.a))

    def contains(self, p, tolerance):
        d = np.asarray(p) - self.c
        along = float(d @ self.a)
        return abs(along) <= self.h + tolerance and np.linalg.norm(d - along * self.a) <= self.r + tolerance

    def features(self):
        """Each surface feature as a map from two parameters in [0, 1]^2 to a point (plain floats: these run
        many times)."""
        c, a, e1, e2, r, h = (tuple(map(float, v)) for v in (self.c, self.a, self.e1, self.e2, [self.r], [self.h]))
        (r,), (h,) = r, h

        def at(height, radial, angle):
            cos, sin = math.cos(angle), math.sin(angle)
            return tuple(c[k] + height * a[k] + radial * (cos * e1[k] + sin * e2[k]) for k in range(3))

        def side(u, v):
            return at((2 * u - 1) * h, r, 2 * math.pi * v)

        def cap(sign):
            return lambda u, v: at(sign * h, u * r, 2 * math.pi * v)
        return [side, cap(1.0), cap(-1.0)]


def lower_bound(a, b, n):
    n = n / np.linalg.norm(n)
    return -b.support(-n) - a.support(n)


def _clamp(u):
    return min(1.0, max(0.0, u))


def _search(f, start, step=0.05, smallest=1e-13, rounds=20_000):
    """A pattern search over [0, 1]^4 (the angles wrap, the others are clamped): the smallest value found."""
    x = list(start)
    best = f(x)
    for _ in range(rounds):
        if step <= smallest:
            break
        improved = False
        for i in range(4):
            for delta in (step, -step):
                y = list(x)
                y[i] = y[i] + delta
                y[i] = y[i] % 1.0 if i in (1, 3) else _clamp(y[i])
                value = f(y)
                if value < best:
                    x, best, improved = y, value, True
        if not improved:
            step /= 2
    return best, x


def _direction_search(a, b, n, step=0.05, smallest=1e-13):
    """A pattern search on the sphere for the direction of the largest lower bound, from `n`."""
    n = n / np.linalg.norm(n)
    best = lower_bound(a, b, n)
    helper = np.array([1.0, 0, 0]) if abs(n[0]) < 0.6 else np.array([0, 1.0, 0])
    while step > smallest:
        t1 = np.cross(n, helper)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        improved = False
        for d in (t1, -t1, t2, -t2, t1 + t2, t1 - t2, -t1 + t2, -t1 - t2):
            m = n + step * d
            m /= np.linalg.norm(m)
            value = lower_bound(a, b, m)
            if value > best:
                n, best, improved = m, value, True
        if not improved:
            step /= 2
    return best, n


def distance(a, b):
    """(lower, upper, point of a, point of b): lower <= the true distance <= upper = |point b - point a|; both 0
    with a common point where the solids overlap."""
    # One solid holds a point of the other's axis: they overlap.
    for s in np.linspace(-1, 1, 41):
        for solid, other in ((a, b), (b, a)):
            point = solid.c + s * solid.h * solid.a
            if other.contains(point, 0.0):
                return 0.0, 0.0, point, point
    best = (math.inf, None, None)
    grid = [0.05, 0.25, 0.5, 0.75, 0.95]
    for fa, fb in itertools.product(a.features(), b.features()):
        def gap(x, fa=fa, fb=fb):
            p, q = fa(x[0], x[1]), fb(x[2], x[3])
            return math.sqrt((q[0] - p[0]) ** 2 + (q[1] - p[1]) ** 2 + (q[2] - p[2]) ** 2)
        starts = sorted(((gap(x), x) for x in itertools.product(grid, grid[:4], grid, grid[:4])),
                        key=lambda s: s[0])[:2]
        for _, start in starts:
            value, x = _search(gap, list(start))
            if value < best[0]:
                best = (value, np.array(fa(x[0], x[1])), np.array(fb(x[2], x[3])))
    upper, p, q = best
    if upper <= 1e-12:
        return 0.0, upper, p, q
    n = (q - p) / upper
    candidates = [n, n - (n @ a.a) * a.a, n - (n @ b.a) * b.a, np.cross(a.a, b.a), a.a, b.a]
    lower = -math.inf
    for m in candidates:
        norm = np.linalg.norm(m)
        if norm < 1e-15:
            continue
        m = m / norm
        if m @ n < 0:
            m = -m
        value, _ = _direction_search(a, b, m)
        lower = max(lower, value, lower_bound(a, b, m))
    return max(lower, 0.0), upper, p, q


def _ball_gap(a, b):
    return float(np.linalg.norm(a.c - b.c)) - math.hypot(a.r, a.h) - math.hypot(b.r, b.h)


def check_nearest(entry, solids, partners, margin):
    """Checks one cylinder's nearest partner as ODT reports it against the reference over its partners (nearest
    first by the balls about the centers, until the balls lie beyond the nearest or the margin). `entry`: a dict
    with cylinder, other, status (0 OK, 1 OUT_OF_RANGE), distance (m; inf or None beyond the margin),
    in_collision, cylinder_point and other_point ([x, y, z]). Returns "ok", "out of range", or "ambiguous" where
    the reference's bounds lie more than 1e-9 m apart (nothing checked)."""
    name = entry["cylinder"]
    references = {}
    for other in sorted(partners, key=lambda o: _ball_gap(solids[name], solids[o])):
        best = min((r[1] for r in references.values()), default=math.inf)
        if _ball_gap(solids[name], solids[other]) > min(best, margin):
            break
        references[other] = distance(solids[name], solids[other])
    reported = math.inf if entry["distance"] is None else entry["distance"]
    if not references or min(r[1] for r in references.values()) > margin:
        if references and min(r[0] for r in references.values()) <= margin:
            return "ambiguous"
        assert entry["status"] == 1 and reported == math.inf, entry
        return "out of range"
    nearest = min(references, key=lambda o: references[o][1])
    lower, upper = references[nearest][0], references[nearest][1]
    if upper - lower > 1e-9:
        return "ambiguous"
    assert entry["status"] == 0, entry
    # Never above the true distance, at most 1e-10 m below it.
    assert lower - 1e-10 <= reported <= upper + 1e-12, (entry, lower, upper)
    assert entry["in_collision"] == (upper <= 1e-10), entry
    # The partner named is a nearest one (another within the reference's gap may be named).
    named = references.get(entry["other"]) or distance(solids[name], solids[entry["other"]])
    assert named[0] <= reported + 1e-9, (entry, named)
    p, q = np.array(entry["cylinder_point"]), np.array(entry["other_point"])
    assert solids[name].contains(p, 1e-9) and solids[entry["other"]].contains(q, 1e-9), entry
    assert np.linalg.norm(q - p) <= reported + 1e-9, entry
    return "ok"
