"""Tests of cloud_reference (the tests' PointCloud2 packer and decoder and their tf2-style transform
arithmetic) against independent facts: bytes written out by hand with struct, closed forms of rotations,
hand-written matrices, and rosbags' CDR serialiser for the messages."""
import math
import random
import struct
import time

import numpy as np
import pytest

import cloud_reference as cr
import ros_wire as w
from wire_reference import random_struct, same, store, to_rosbags

HEADER = w.Header(stamp=w.Time(sec=7, nanosec=250_000_000), frame_id="camera_depth_optical_frame")
FILL = 0xEE


def rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rx(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def homogeneous(rotation, translation):
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def random_points(n, seed, nan_every=0):
    pts = np.random.default_rng(seed).uniform(-5, 5, (n, 3))
    if nan_every:
        pts[::nan_every] = np.nan
    return pts


# ---------------------------------------------------------------- packing, checked against bytes by hand


def test_float32_little_endian_is_three_packed_floats_per_point():
    pts = [(1.0, -2.5, 3.25), (0.1, math.nan, 1e30)]
    cloud = cr.pointcloud2(pts, header=HEADER)
    assert (cloud.height, cloud.width, cloud.point_step, cloud.row_step) == (1, 2, 12, 24)
    assert not cloud.is_bigendian and not cloud.is_dense
    assert [(f.name, f.offset, f.datatype, f.count) for f in cloud.fields] == [
        ("x", 0, w.PointField.FLOAT32, 1), ("y", 4, w.PointField.FLOAT32, 1), ("z", 8, w.PointField.FLOAT32, 1)]
    assert cloud.data == b"".join(struct.pack("<3f", *p) for p in pts)
    assert cloud.header is HEADER


def test_float64_big_endian_at_odd_offsets_with_gaps():
    pts = [(1.5, 2.5, -3.5), (math.pi, -math.e, 1e-300)]
    cloud = cr.pointcloud2(pts, header=HEADER, dtype="f8", offsets=(9, 1, 17), point_step=27, big_endian=True,
                           field_order=("z", "x", "y"))
    assert cloud.is_bigendian and cloud.is_dense and (cloud.point_step, cloud.row_step) == (27, 54)
    assert [(f.name, f.offset, f.datatype) for f in cloud.fields] == [
        ("z", 17, w.PointField.FLOAT64), ("x", 9, w.PointField.FLOAT64), ("y", 1, w.PointField.FLOAT64)]
    want = b"".join(bytes([FILL]) + struct.pack(">d", y) + struct.pack(">d", x) + struct.pack(">d", z)
                    + bytes([FILL, FILL]) for x, y, z in pts)
    assert cloud.data == want
    np.testing.assert_array_equal(cr.unpack_xyz(cloud), np.array(pts))


def test_extra_fields_fill_the_rest_aligned():
    pts = [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)]
    rgb = cr.pack_rgb([255, 1], [128, 2], [0, 3])
    cloud = cr.pointcloud2(pts, header=HEADER, point_step=32,
                           extra_fields=[("rgb", "f4", rgb, 16), ("ring", "u2", [7, 65535]),
                                         ("intensity", "f4", 0.5)])
    assert [(f.name, f.offset, f.datatype) for f in cloud.fields] == [
        ("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("rgb", 16, 7), ("ring", 20, 4), ("intensity", 24, 7)]
    first = cloud.data[:32]
    assert first == (struct.pack("<3f", 1, 2, 3) + bytes([FILL] * 4) + struct.pack("<I", 0xFF8000)
                     + struct.pack("<H", 7) + bytes([FILL] * 2) + struct.pack("<f", 0.5) + bytes([FILL] * 4))
    np.testing.assert_array_equal(cr.unpack_field(cloud, "ring"), [7, 65535])
    np.testing.assert_array_equal(cr.unpack_field(cloud, "intensity"), [0.5, 0.5])
    bits = cr.unpack_field(cloud, "rgb").astype(np.float32).view(np.uint32)
    assert bits.tolist() == [0xFF8000, 0x010203]


def test_row_padding_sits_after_each_row():
    pts = random_points(6, 1)
    cloud = cr.pointcloud2(pts, header=HEADER, organized_shape=(2, 3), row_padding=5)
    assert (cloud.height, cloud.width, cloud.point_step, cloud.row_step) == (2, 3, 12, 41)
    assert len(cloud.data) == 82
    for row in range(2):
        start = row * 41
        assert cloud.data[start + 36: start + 41] == bytes([FILL] * 5)
        want = b"".join(struct.pack("<3f", *p) for p in pts[3 * row: 3 * row + 3])
        assert cloud.data[start: start + 36] == want
    np.testing.assert_array_equal(cr.unpack_xyz(cloud), pts.astype(np.float32))
    # A reader ignoring row_step would read the padding as the second row's start.
    naive = np.frombuffer(cloud.data[:72], "<f4").reshape(-1, 3)
    assert not np.array_equal(naive, pts.astype(np.float32))


@pytest.mark.parametrize("dtype", ["f4", "f8"])
@pytest.mark.parametrize("big_endian", [False, True])
@pytest.mark.parametrize("layout", [
    {},
    {"offsets": "reversed", "field_order": ("y", "z", "x")},
    {"offsets": "odd", "point_step": "odd"},
    {"row_padding": 3, "organized": True},
    {"extras": True, "point_step": "odd", "row_padding": 1, "organized": True},
])
def test_pack_unpack_round_trip(dtype, big_endian, layout):
    size = np.dtype(dtype).itemsize
    offsets = {None: None, "reversed": (2 * size, size, 0), "odd": (1, 2 * size + 3, size + 1)}[layout.get("offsets")]
    point_step = {None: None, "odd": 4 * size + 7}[layout.get("point_step")]
    extras = [("rgb", "f4", cr.pack_rgb(np.arange(20) % 256, 0, 9)), ("ring", "u2", np.arange(20)),
              ("tag", "i1", -3)] if layout.get("extras") else ()
    if extras and point_step is not None:
        point_step += 12
    pts = random_points(20, 2, nan_every=3)
    cloud = cr.pointcloud2(pts, header=HEADER, organized_shape=(4, 5) if layout.get("organized") else None,
                           dtype=dtype, offsets=offsets, point_step=point_step, big_endian=big_endian,
                           row_padding=layout.get("row_padding", 0), extra_fields=extras,
                           field_order=layout.get("field_order", ("x", "y", "z")))
    assert len(cloud.data) == cloud.height * cloud.row_step
    assert cloud.row_step == cloud.width * cloud.point_step + layout.get("row_padding", 0)
    assert not cloud.is_dense
    np.testing.assert_array_equal(cr.unpack_xyz(cloud), pts.astype(dtype))
    if extras:
        np.testing.assert_array_equal(cr.unpack_field(cloud, "ring"), np.arange(20))
        np.testing.assert_array_equal(cr.unpack_field(cloud, "tag"), [-3] * 20)
    # The same cloud through CDR: cyclonedds hands back `data` as a list of ints.
    back = w.PointCloud2.deserialize(cloud.serialize(use_version_2=False))
    np.testing.assert_array_equal(cr.unpack_xyz(back), pts.astype(dtype))


def test_organized_cloud_keeps_nan_holes_in_place():
    h, wd = 4, 5
    grid = np.stack(np.meshgrid(np.arange(wd), np.arange(h)), axis=-1).reshape(-1, 2)  # (u, v) row by row
    pts = np.column_stack([grid[:, 0] * 0.1, grid[:, 1] * 0.2, np.full(h * wd, 2.0)])
    holes = [0, 6, 7, 19]
    pts[holes] = np.nan
    cloud = cr.pointcloud2(pts, header=HEADER, organized_shape=(h, wd))
    assert (cloud.height, cloud.width, cloud.is_dense) == (4, 5, False)
    got = cr.unpack_xyz(cloud)
    assert np.flatnonzero(np.isnan(got[:, 0])).tolist() == holes
    assert got[8].tolist() == pytest.approx([0.3, 0.2, 2.0])  # row 1, column 3
    assert cr.pointcloud2(pts[8:9], header=HEADER).is_dense


def test_empty_cloud():
    cloud = cr.pointcloud2(np.zeros((0, 3)), header=HEADER)
    assert (cloud.height, cloud.width, cloud.row_step, cloud.data, cloud.is_dense) == (1, 0, 0, b"", True)
    assert cr.unpack_xyz(cloud).shape == (0, 3)


def test_bad_layouts_are_refused():
    pts = random_points(4, 3)
    with pytest.raises(ValueError):
        cr.pointcloud2(pts, header=HEADER, offsets=(0, 2, 8))  # x and y overlap
    with pytest.raises(ValueError):
        cr.pointcloud2(pts, header=HEADER, point_step=11)
    with pytest.raises(ValueError):
        cr.pointcloud2(pts, header=HEADER, organized_shape=(3, 2))
    with pytest.raises(ValueError):
        cr.pointcloud2(pts, header=HEADER, extra_fields=[("rgb", "f4", 0, 10)])  # over z
    with pytest.raises(ValueError):
        cr.pointcloud2(pts, header=HEADER, field_order=("x", "y", "z", "w"))
    cloud = cr.pointcloud2(pts, header=HEADER)
    cloud.row_step = 11
    with pytest.raises(ValueError):
        cr.unpack_xyz(cloud)


def test_datatypes_are_the_ros_definition():
    # sensor_msgs/PointField: INT8=1 UINT8=2 INT16=3 UINT16=4 INT32=5 UINT32=6 FLOAT32=7 FLOAT64=8.
    assert [cr.DATATYPES[code] for code in range(1, 9)] == [
        ("i", 1), ("u", 1), ("i", 2), ("u", 2), ("i", 4), ("u", 4), ("f", 4), ("f", 8)]
    assert (w.PointField.INT8, w.PointField.FLOAT64) == (1, 8)
    assert cr.datatype_code("u2") == w.PointField.UINT16 and cr.datatype_code(np.float64) == 8


# ---------------------------------------------------------------- the messages against rosbags


def test_new_messages_are_in_the_rosbags_comparison():
    for cls in (w.PointField, w.PointCloud2, w.Transform, w.TransformStamped, w.TFMessage):
        assert cls in w.MESSAGE_TYPES  # so test_ros_wire compares random values byte for byte
    assert random_struct(random.Random(0), w.PointCloud2).fields is not None


def _same_as_rosbags(msg):
    name = msg.ROS_TYPE
    mine = msg.serialize(use_version_2=False)
    theirs = bytes(store().serialize_cdr(to_rosbags(name, msg), name))
    assert mine == theirs
    assert same(store().deserialize_cdr(mine, name), to_rosbags(name, msg))
    return mine


def test_packed_clouds_serialise_as_rosbags_does():
    pts = random_points(12, 4, nan_every=5)
    for kwargs in [{}, {"dtype": "f8", "big_endian": True, "row_padding": 3, "organized_shape": (3, 4)},
                   {"extra_fields": [("rgb", "f4", 1.0), ("ring", "u2", 5)], "point_step": 21}]:
        cloud = cr.pointcloud2(pts, header=HEADER, **kwargs)
        mine = _same_as_rosbags(cloud)
        # The payload sits in the CDR stream as a uint32 length then the bytes.
        at = mine.find(cloud.data)
        assert struct.unpack("<I", mine[at - 4: at])[0] == len(cloud.data)


def test_tf_message():
    q = cr.quaternion_about([0, 0, 1], math.pi / 2)
    msg = cr.tf_message([("base_link", "camera_link", 12.5, (0.1, -0.2, 0.3), q),
                         ("world", "base_link", w.Time(sec=3, nanosec=4), [0, 0, 0], [0, 0, 0, 1])])
    first, second = msg.transforms
    assert (first.header.frame_id, first.child_frame_id) == ("base_link", "camera_link")
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (12, 500_000_000)
    assert (second.header.stamp.sec, second.header.stamp.nanosec) == (3, 4)
    tr, rot = cr.from_msg(first)
    assert tr.tolist() == [0.1, -0.2, 0.3] and rot.tolist() == q.tolist()
    _same_as_rosbags(msg)
    assert same(w.TFMessage.deserialize(msg.serialize(use_version_2=False)), msg)


def test_stamps():
    assert (cr.ros_time(1.5).sec, cr.ros_time(1.5).nanosec) == (1, 500_000_000)
    assert cr.stamp_ns(2) == 2_000_000_000
    assert cr.stamp_ns(w.Time(sec=1, nanosec=7)) == 1_000_000_007
    assert cr.stamp_ns(0.000000001) == 1


# ---------------------------------------------------------------- rotations and transforms


def test_quaternion_matrix_of_quarter_turns():
    s = math.sqrt(0.5)
    np.testing.assert_allclose(cr.quaternion_matrix([0, 0, s, s]), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(cr.quaternion_matrix([s, 0, 0, s]), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(cr.quaternion_matrix([0, s, 0, s]), [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(cr.quaternion_matrix([0, 0, 0, 5]), np.eye(3))  # normalised first
    np.testing.assert_allclose(cr.quaternion_matrix([0, 0, 0, -1]), np.eye(3))
    np.testing.assert_allclose(cr.quaternion_matrix([1, 0, 0, 0]), rx(math.pi), atol=1e-15)
    for angle in (0.3, -2.0, 3.0):
        np.testing.assert_allclose(cr.quaternion_matrix(cr.quaternion_about([0, 0, 1], angle)), rz(angle),
                                   atol=1e-15)
        np.testing.assert_allclose(cr.quaternion_matrix(cr.quaternion_about([0, 2, 0], angle)), ry(angle),
                                   atol=1e-15)


def test_slerp_closed_forms():
    identity = [0, 0, 0, 1]
    quarter_z = cr.quaternion_about([0, 0, 1], math.pi / 2)
    half = cr.slerp(identity, quarter_z, 0.5)
    np.testing.assert_allclose(half, [0, 0, math.sin(math.pi / 8), math.cos(math.pi / 8)], atol=1e-15)
    np.testing.assert_allclose(cr.quaternion_matrix(half), rz(math.pi / 4), atol=1e-15)
    np.testing.assert_allclose(cr.slerp(identity, quarter_z, 0.0), identity, atol=1e-15)
    np.testing.assert_allclose(cr.slerp(identity, quarter_z, 1.0), quarter_z, atol=1e-15)
    # Constant angular speed about a fixed axis.
    axis = np.array([1.0, -2.0, 0.5])
    q0, q1 = cr.quaternion_about(axis, 0.2), cr.quaternion_about(axis, 2.2)
    for t in (0.1, 0.25, 0.7, 0.9):
        np.testing.assert_allclose(cr.slerp(q0, q1, t), cr.quaternion_about(axis, 0.2 + 2.0 * t), atol=1e-14)
    # Unnormalised inputs, and the same rotation twice.
    np.testing.assert_allclose(cr.slerp(np.multiply(q0, 3), np.multiply(q1, 0.5), 0.5),
                               cr.quaternion_about(axis, 1.2), atol=1e-14)
    np.testing.assert_allclose(cr.slerp(q0, q0, 0.4), q0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(cr.slerp(q0, q0 * (1 + 1e-13), 0.4)), 1.0)


def test_slerp_takes_the_short_way_between_antipodal_representations():
    identity = [0, 0, 0, 1]
    minus_quarter_z = -cr.quaternion_about([0, 0, 1], math.pi / 2)  # the same +90 deg rotation, w < 0
    half = cr.slerp(identity, minus_quarter_z, 0.5)
    np.testing.assert_allclose(cr.quaternion_matrix(half), rz(math.pi / 4), atol=1e-15)  # not -135 deg
    # 350 deg about x is -10 deg the short way: a quarter of the way is -2.5 deg.
    q = cr.slerp(identity, cr.quaternion_about([1, 0, 0], math.radians(350)), 0.25)
    np.testing.assert_allclose(cr.quaternion_matrix(q), rx(math.radians(-2.5)), atol=1e-14)


def test_interpolate_transform_as_tf2():
    a = ([1.0, 0.0, 0.0], [0, 0, 0, 1])
    b = ([3.0, -4.0, 2.0], cr.quaternion_about([0, 0, 1], math.pi / 2))
    tr, q = cr.interpolate_transform(10.0, a, 12.0, b, 10.5)
    np.testing.assert_allclose(tr, [1.5, -1.0, 0.5])
    np.testing.assert_allclose(cr.quaternion_matrix(q), rz(math.pi / 8), atol=1e-15)
    tr, q = cr.interpolate_transform(w.Time(sec=12), b, w.Time(sec=10), a, w.Time(sec=11, nanosec=500_000_000))
    np.testing.assert_allclose(tr, [2.5, -3.0, 1.5])
    np.testing.assert_allclose(cr.quaternion_matrix(q), rz(3 * math.pi / 8), atol=1e-15)
    for t, want in ((10, a), (12, b)):
        tr, q = cr.interpolate_transform(10, a, 12, b, t)
        np.testing.assert_allclose(tr, want[0])
        np.testing.assert_allclose(cr.quaternion_matrix(q), cr.quaternion_matrix(want[1]), atol=1e-15)
    tr, _q = cr.interpolate_transform(5, a, 5, b, 5)
    np.testing.assert_allclose(tr, a[0])
    with pytest.raises(ValueError):
        cr.interpolate_transform(10, a, 12, b, 12.000001)


def test_compose_and_apply_against_hand_written_matrices():
    a = ([1.0, 2.0, 3.0], cr.quaternion_about([0, 0, 1], math.pi / 2))  # world <- base
    b = ([1.0, 0.0, 0.0], cr.quaternion_about([1, 0, 0], math.pi / 2))  # base <- camera
    ma = np.array([[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]], dtype=float)
    mb = np.array([[1, 0, 0, 1], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)
    np.testing.assert_allclose(cr.matrix(a), ma, atol=1e-15)
    np.testing.assert_allclose(cr.matrix(b), mb, atol=1e-15)
    ab = cr.compose(a, b)
    np.testing.assert_allclose(cr.matrix(ab), ma @ mb, atol=1e-15)
    # The camera's (0, 0, 1) is base's (1, -1, 0), world's (2, 3, 3).
    np.testing.assert_allclose(cr.apply(b, [[0, 0, 1]]), [[1, -1, 0]], atol=1e-15)
    np.testing.assert_allclose(cr.apply(ab, [[0, 0, 1]]), [[2, 3, 3]], atol=1e-15)
    pts = random_points(50, 5, nan_every=7)
    np.testing.assert_allclose(cr.apply(ab, pts), cr.apply(a, cr.apply(b, pts)), atol=1e-13)
    assert np.isnan(cr.apply(ab, pts)[::7]).all()
    homog = np.column_stack([pts, np.ones(len(pts))]) @ (ma @ mb).T
    np.testing.assert_allclose(cr.apply(ab, pts), homog[:, :3], atol=1e-13)
    tr, q = cr.compose(ab, cr.inverse(ab))
    np.testing.assert_allclose(tr, 0, atol=1e-15)
    np.testing.assert_allclose(cr.quaternion_matrix(q), np.eye(3), atol=1e-15)
    np.testing.assert_allclose(cr.matrix(cr.inverse(a)), np.linalg.inv(ma), atol=1e-15)


# ---------------------------------------------------------------- how long a camera-sized cloud takes


def test_time_a_vga_xyz_rgb_cloud(capsys):
    h, wd = 480, 640
    rng = np.random.default_rng(6)
    pts = rng.uniform(-3, 3, (h * wd, 3))
    pts[rng.random(h * wd) < 0.1] = np.nan
    rgb = cr.pack_rgb(rng.integers(0, 256, h * wd), 30, 200)
    t0 = time.perf_counter()
    cloud = cr.pointcloud2(pts, header=HEADER, organized_shape=(h, wd), extra_fields=[("rgb", "f4", rgb)])
    t1 = time.perf_counter()
    payload = cloud.serialize(use_version_2=False)
    t2 = time.perf_counter()
    back = w.PointCloud2.deserialize(payload)
    t3 = time.perf_counter()
    xyz = cr.unpack_xyz(back)
    t4 = time.perf_counter()
    assert cloud.point_step == 16 and len(cloud.data) == h * wd * 16 and len(payload) > len(cloud.data)
    np.testing.assert_array_equal(xyz, pts.astype(np.float32))
    with capsys.disabled():
        print(f"\n640x480 xyz+rgb float32 ({len(cloud.data) / 1e6:.1f} MB): build {t1 - t0:.3f} s, "
              f"serialize {t2 - t1:.3f} s, deserialize {t3 - t2:.3f} s, unpack_xyz {t4 - t3:.3f} s")
