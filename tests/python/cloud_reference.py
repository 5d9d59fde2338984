"""The tests' independent reference for live point clouds with TF: packing points into sensor_msgs/PointCloud2
with any field layout, decoding them again, and the rigid-transform arithmetic tf2 does (quaternions, slerp,
interpolation between two stamped transforms, composition). numpy only; nothing here comes from ODT.

Conventions:
- A transform is a pair `(translation, q_xyzw)`: a 3-vector and a quaternion in ROS order (x, y, z, w). It
  maps child-frame coordinates into the parent frame, `p_parent = R(q) p_child + translation`, as a
  geometry_msgs/TransformStamped with `header.frame_id` = parent and `child_frame_id` = child does.
- Quaternions are normalised wherever they are used; q and -q are the same rotation.
- A stamp is a ros_wire.Time or seconds (float or int); internally integer nanoseconds, as tf2 keeps them.
"""
import math

import numpy as np

import ros_wire as w

# ---------------------------------------------------------------- PointField datatypes

PF = w.PointField
# PointField datatype -> (numpy kind, size in bytes)
DATATYPES = {
    PF.INT8: ("i", 1), PF.UINT8: ("u", 1), PF.INT16: ("i", 2), PF.UINT16: ("u", 2),
    PF.INT32: ("i", 4), PF.UINT32: ("u", 4), PF.FLOAT32: ("f", 4), PF.FLOAT64: ("f", 8),
}
_CODES = {kind_size: code for code, kind_size in DATATYPES.items()}


def datatype_code(dtype):
    """The PointField datatype for a numpy dtype (or dtype string such as "f4", "u2"), or an int code as is."""
    if isinstance(dtype, (int, np.integer)) and not isinstance(dtype, bool):
        if int(dtype) not in DATATYPES:
            raise ValueError(f"no PointField datatype {dtype}")
        return int(dtype)
    d = np.dtype(dtype)
    try:
        return _CODES[(d.kind, d.itemsize)]
    except KeyError:
        raise ValueError(f"no PointField datatype for numpy {d}") from None


def numpy_dtype(code, big_endian=False):
    kind, size = DATATYPES[code]
    return np.dtype(f"{'>' if big_endian else '<'}{kind}{size}")


def pack_rgb(r, g, b):
    """PCL's packed `rgb` field: the float32 whose bits are 0x00RRGGBB (r, g, b: ints 0..255, or arrays)."""
    bits = (np.asarray(r, np.uint32) << 16) | (np.asarray(g, np.uint32) << 8) | np.asarray(b, np.uint32)
    return np.asarray(bits, np.uint32).view(np.float32)


# ---------------------------------------------------------------- packing


def pointcloud2(points, *, header, organized_shape=None, dtype="f4", offsets=None, point_step=None,
                row_padding=0, big_endian=False, extra_fields=(), field_order=("x", "y", "z"), is_dense=None,
                filler=0xEE):
    """A ros_wire.PointCloud2 holding `points` ((N, 3) floats, NaN allowed) with the layout asked for.

    - `dtype`: "f4" or "f8" (or any PointField type) for x, y and z.
    - `offsets`: byte offsets of x, y, z (in that order); default contiguous, x first.
    - `extra_fields`: (name, dtype, values) or (name, dtype, values, offset) each; `values` is one per point
      (or a scalar, or None for zeros). Without an offset a field goes after every field placed so far,
      aligned to its own size.
    - `field_order`: the order of the entries of `cloud.fields` (names left out follow, x, y, z, extras).
    - `point_step`: default the end of the last field; must cover every field.
    - `row_step` = width * point_step + `row_padding`.
    - `organized_shape` (height, width), points given row by row; default one row of N points.
    - `is_dense`: default True when no coordinate is NaN.
    - Bytes no field covers (gaps in a point, row padding) are `filler`, so that a decoder reading them gets
      garbage, not zeros.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    if organized_shape is None:
        height, width = 1, n
    else:
        height, width = (int(v) for v in organized_shape)
        if height * width != n:
            raise ValueError(f"{n} points do not fill {height} x {width}")

    xyz_code = datatype_code(dtype)
    xyz_size = DATATYPES[xyz_code][1]
    if offsets is None:
        offsets = (0, xyz_size, 2 * xyz_size)
    if len(offsets) != 3:
        raise ValueError("offsets: one each for x, y, z")
    # name -> (datatype, offset, per-point values)
    layout = {name: (xyz_code, int(off), pts[:, i]) for i, (name, off) in enumerate(zip("xyz", offsets))}
    end = max(off for _code, off, _v in layout.values()) + xyz_size
    for extra in extra_fields:
        name, ftype, values = extra[:3]
        if name in layout:
            raise ValueError(f"field {name!r} twice")
        code = datatype_code(ftype)
        size = DATATYPES[code][1]
        off = int(extra[3]) if len(extra) > 3 else -(-end // size) * size
        vals = np.zeros(n) if values is None else np.broadcast_to(np.asarray(values).reshape(-1), (n,))
        layout[name] = (code, off, vals)
        end = max(end, off + size)

    spans = sorted((off, off + DATATYPES[code][1], name) for name, (code, off, _v) in layout.items())
    for (_a0, a1, a), (b0, _b1, b) in zip(spans, spans[1:]):
        if b0 < a1:
            raise ValueError(f"fields {a!r} and {b!r} overlap")
    if spans[0][0] < 0:
        raise ValueError("negative offset")
    if point_step is None:
        point_step = end
    if point_step < end:
        raise ValueError(f"point_step {point_step} < {end}, the end of the fields")
    if row_padding < 0:
        raise ValueError("row_padding < 0")

    names = list(layout)
    dt = np.dtype({"names": names,
                   "formats": [numpy_dtype(layout[k][0], big_endian) for k in names],
                   "offsets": [layout[k][1] for k in names],
                   "itemsize": point_step})
    buf = bytearray([filler]) * (n * point_step)
    cells = np.frombuffer(buf, dtype=dt)
    for name in names:
        code, _off, vals = layout[name]
        if DATATYPES[code][0] == "f":
            cells[name] = vals
        else:
            cells[name] = np.asarray(vals).astype(numpy_dtype(code), casting="unsafe")
    row_step = width * point_step + row_padding
    if row_padding:
        rows = np.full((height, row_step), filler, dtype=np.uint8)
        rows[:, : width * point_step] = np.frombuffer(buf, np.uint8).reshape(height, width * point_step)
        data = rows.tobytes()
    else:
        data = bytes(buf)

    unknown = sorted(set(field_order) - set(layout))
    if unknown:
        raise ValueError(f"field_order names unknown fields {unknown}")
    order = list(dict.fromkeys(field_order)) + [k for k in names if k not in field_order]
    fields = [w.PointField(name=k, offset=layout[k][1], datatype=layout[k][0], count=1) for k in order]
    if is_dense is None:
        is_dense = not bool(np.isnan(pts).any())
    return w.PointCloud2(header=header, height=height, width=width, fields=fields, is_bigendian=big_endian,
                         point_step=point_step, row_step=row_step, data=data, is_dense=is_dense)


# ---------------------------------------------------------------- decoding (independent of the packer)


def _point_bytes(cloud):
    """The cloud's points as a (height * width, point_step) uint8 array, row padding dropped."""
    data = cloud.data
    raw = np.frombuffer(data if isinstance(data, (bytes, bytearray, memoryview)) else bytes(data), np.uint8)
    h, wd, step, row = cloud.height, cloud.width, cloud.point_step, cloud.row_step
    if row < wd * step:
        raise ValueError(f"row_step {row} < width {wd} * point_step {step}")
    if raw.size != h * row:
        raise ValueError(f"{raw.size} data bytes, not height {h} * row_step {row}")
    rows = raw.reshape(h, row)[:, : wd * step]
    return np.ascontiguousarray(rows).reshape(h * wd, step)


def unpack_field(cloud, name):
    """Field `name` of every point (row by row), as float64 for float fields and int64 otherwise. Cuts each
    field's bytes out of every point and reads them with the cloud's byte order: no structured dtype, so
    it shares nothing with `pointcloud2`'s packing."""
    matches = [f for f in cloud.fields if f.name == name]
    if len(matches) != 1:
        raise KeyError(f"{len(matches)} fields named {name!r}")
    f = matches[0]
    if f.count != 1:
        raise ValueError(f"field {name!r} has count {f.count}")
    kind, size = DATATYPES[f.datatype]
    cells = _point_bytes(cloud)
    if f.offset + size > cloud.point_step:
        raise ValueError(f"field {name!r} ends past point_step")
    column = np.ascontiguousarray(cells[:, f.offset: f.offset + size])
    values = column.view(numpy_dtype(f.datatype, cloud.is_bigendian)).reshape(-1)
    return values.astype(np.float64 if kind == "f" else np.int64)


def unpack_xyz(cloud):
    """(height * width, 3) float64: x, y, z of every point, row by row (NaN holes kept)."""
    return np.stack([unpack_field(cloud, k) for k in "xyz"], axis=1).reshape(-1, 3)


# ---------------------------------------------------------------- stamps


def stamp_ns(stamp):
    """Integer nanoseconds of a ros_wire.Time or of seconds (float or int)."""
    if isinstance(stamp, w.Time):
        return stamp.sec * 1_000_000_000 + stamp.nanosec
    return round(stamp * 1e9) if isinstance(stamp, float) else int(stamp) * 1_000_000_000


def ros_time(stamp):
    """A ros_wire.Time for a ros_wire.Time or seconds."""
    ns = stamp_ns(stamp)
    return w.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# ---------------------------------------------------------------- quaternions and transforms


def normalised(q):
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q)
    if not norm > 0:
        raise ValueError(f"quaternion {q} has no direction")
    return q / norm


def quaternion_matrix(q_xyzw):
    """The 3x3 rotation matrix of a quaternion (x, y, z, w), normalised first."""
    x, y, z, qw = normalised(q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw)],
        [2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw)],
        [2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_about(axis, angle):
    """(x, y, z, w) of a rotation by `angle` radians about `axis` (right hand)."""
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return np.append(axis * math.sin(angle / 2), math.cos(angle / 2))


def quaternion_multiply(a, b):
    """The Hamilton product a * b (rotate by b, then by a), both (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def slerp(q0, q1, t):
    """Spherical linear interpolation from q0 (t = 0) to q1 (t = 1) along the shorter arc (q1 is negated when
    q0 . q1 < 0, as tf2's Quaternion::slerp does); the result is normalised."""
    a, b = normalised(q0), normalised(q1)
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 1 - 1e-12:  # (almost) the same rotation: sin(theta) ~ 0
        return normalised((1 - t) * a + t * b)
    theta = math.acos(min(d, 1.0))
    s = math.sin(theta)
    return normalised((math.sin((1 - t) * theta) / s) * a + (math.sin(t * theta) / s) * b)


def interpolate_transform(t0, transform0, t1, transform1, t):
    """The transform at stamp `t` between `transform0` at `t0` and `transform1` at `t1`, as tf2's TimeCache
    does: ratio = (t - t0) / (t1 - t0) (0 when t0 == t1), translation interpolated linearly, rotation by
    slerp. Raises ValueError outside [t0, t1]: tf2 does not extrapolate."""
    n0, n1, n = stamp_ns(t0), stamp_ns(t1), stamp_ns(t)
    if n0 > n1:
        (n0, transform0), (n1, transform1) = (n1, transform1), (n0, transform0)
    if not n0 <= n <= n1:
        raise ValueError(f"stamp {n} ns outside [{n0}, {n1}] ns: tf2 would not extrapolate")
    ratio = 0.0 if n1 == n0 else (n - n0) / (n1 - n0)
    (tr0, q0), (tr1, q1) = transform0, transform1
    tr0, tr1 = np.asarray(tr0, dtype=np.float64), np.asarray(tr1, dtype=np.float64)
    return tr0 + ratio * (tr1 - tr0), slerp(q0, q1, ratio)


def compose(a, b):
    """a after b: with a = parent <- middle and b = middle <- child, the transform parent <- child."""
    (ta, qa), (tb, qb) = a, b
    return (np.asarray(ta, dtype=np.float64) + quaternion_matrix(qa) @ np.asarray(tb, dtype=np.float64),
            normalised(quaternion_multiply(normalised(qa), normalised(qb))))


def inverse(a):
    """The transform child <- parent of a = parent <- child."""
    ta, qa = a
    qa = normalised(qa)
    q_inv = np.array([-qa[0], -qa[1], -qa[2], qa[3]])
    return -(quaternion_matrix(q_inv) @ np.asarray(ta, dtype=np.float64)), q_inv


def matrix(transform):
    """The 4x4 homogeneous matrix of a transform."""
    tr, q = transform
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(q)
    m[:3, 3] = tr
    return m


def apply(transform, points):
    """(N, 3) points (child frame) -> (N, 3) float64 in the parent frame; NaN stays NaN."""
    tr, q = transform
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return pts @ quaternion_matrix(q).T + np.asarray(tr, dtype=np.float64)


def from_msg(transform):
    """(translation, q_xyzw) of a ros_wire.Transform or TransformStamped."""
    if isinstance(transform, w.TransformStamped):
        transform = transform.transform
    tr, q = transform.translation, transform.rotation
    return np.array([tr.x, tr.y, tr.z]), np.array([q.x, q.y, q.z, q.w])


def transform_stamped(parent, child, stamp, translation, q_xyzw):
    x, y, z = (float(v) for v in translation)
    qx, qy, qz, qw = (float(v) for v in q_xyzw)
    return w.TransformStamped(
        header=w.Header(stamp=ros_time(stamp), frame_id=parent), child_frame_id=child,
        transform=w.Transform(translation=w.Vector3(x, y, z), rotation=w.Quaternion(qx, qy, qz, qw)))


def tf_message(entries):
    """A ros_wire.TFMessage of (parent, child, stamp, translation, q_xyzw) entries (quaternions sent as
    given: normalise them first if the receiver should not have to)."""
    return w.TFMessage(transforms=[transform_stamped(*entry) for entry in entries])
