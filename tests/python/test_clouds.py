"""Live depth clouds in the node, at the wire level (a Cyclone DDS client as the rclpy script): the real PCL
stereo scan published as PointCloud2 with TF, the node's map (saved through ~/save_map) against the real OctoMap
library's for the same points and origin, cell for cell; obstacles that appear and are seen through; the self
filter; bad clouds. Tests wait for the map_revision that includes their cloud, never for a fixed time."""
import itertools
import math
import threading
import time

import numpy as np
import pytest

import cloud_reference as cr
import ros_wire as w
from distance_checks import check_distances
from distance_reference import cylinder_world_poses, occupied_voxels_from_bt
from node_harness import (SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_URDF, TIMEOUT, Client, OdtNode,
                          diagnostics_values)
from octomap_reference import octomap_insert, read_scan

CLOUD_TOPIC = "/camera/points"
# Rotation by 180 degrees about z, and binary-fraction translations: every transformed coordinate is exact in
# float64, so the node and this test give OctoMap the same float32 points.
HALF_TURN_Z = (0.0, 0.0, 1.0, 0.0)
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def write_params(path, resolution=0.05, world_from_root=(0.0, 0.0, 0.0), wait=2.0, extra=""):
    x, y, z = world_from_root
    path.write_text(
        "/**:\n  ros__parameters:\n"
        f"    robot:\n      urdf: {SHIPPED_URDF}\n      description: {SHIPPED_DESCRIPTION}\n"
        f"    world_from_root:\n      translation: [{x}, {y}, {z}]\n"
        f"    map:\n      resolution: {resolution}\n"
        f"    clouds:\n      topics: [{CLOUD_TOPIC}]\n      reliable: true\n      wait: {wait}\n{extra}")
    return path


class Sensor:
    """The test's sensor: a cloud publisher, TF publishers and the node's distances and diagnostics; and the
    robot's joint states, published at 50 Hz as a robot's driver does (a cloud is inserted only with the
    joint positions of its stamp)."""

    def __init__(self, dds, positions=(0.0,) * 6):
        self.dds = dds
        self.client = Client(dds)
        self.clouds = w.writer(dds, w.topic_name(CLOUD_TOPIC), w.PointCloud2, depth=2)
        self.tf_static = w.writer(dds, w.topic_name("/tf_static"), w.TFMessage, depth=100, transient_local=True)
        self.tf = w.writer(dds, w.topic_name("/tf"), w.TFMessage, depth=100)
        self.diagnostics = w.reader(dds, w.topic_name("/diagnostics"), w.DiagnosticArray, depth=1000)
        self.client.wait_for_node()
        for entity in (self.clouds, self.tf_static, self.tf, self.diagnostics):
            w.wait_matched(entity)
        self.revision = 1
        self.positions = list(positions)
        self._stop = threading.Event()
        self._driver = threading.Thread(target=self._drive, daemon=True)
        self._driver.start()

    def _drive(self):
        while not self._stop.is_set():
            self.client.send(SHIPPED_JOINTS, self.positions, stamp=now_stamp())
            time.sleep(0.02)

    def close(self):
        self._stop.set()
        self._driver.join()

    def publish(self, points, stamp, frame="camera", **layout):
        """Publishes a cloud and returns the first DistanceArray computed on the map that holds it."""
        cloud = cr.pointcloud2(points, header=w.Header(stamp=stamp, frame_id=frame), **layout)
        self.clouds.write(cloud)
        self.revision += 1
        want = self.revision
        got = w.take_until(self.client.distance_reader, lambda s: any(m.map_revision >= want for m in s),
                           timeout=TIMEOUT)
        return next(m for m in got if m.map_revision >= want)

    def counters(self, predicate):
        reports = w.take_until(self.diagnostics, lambda s: any(predicate(diagnostics_values(d.status[0]))
                                                               for d in s), timeout=TIMEOUT)
        return next(diagnostics_values(d.status[0]) for d in reports if predicate(diagnostics_values(d.status[0])))


def now_stamp(offset=0.0):
    return cr.ros_time(time.time() + offset)


# Each test on a DDS domain of its own: what an earlier test latched on /tf_static (transient local) in
# this process must not reach the next test's node.
DOMAINS = itertools.count(20)


@pytest.fixture
def sensor(odt_bin, tmp_path):
    """Starts the node on a fresh domain with a params file (`sensor(params)`) and returns its Sensor."""
    started = []

    def start(params):
        domain = next(DOMAINS)
        n = OdtNode(odt_bin, tmp_path / f"node{len(started)}.log", params_file=params,
                    env={"ROS_DOMAIN_ID": str(domain)})
        s = Sensor(w.Dds(domain_id=domain))
        s.node_output = n.output
        started.append((n, s))
        return s

    yield start
    for n, s in started:
        s.close()
        if n.running():
            assert n.stop() == 0, n.output()


def save(dds, path):
    reply = w.ServiceClient(dds, "/odt/save_map", w.SaveMap_Request, w.SaveMap_Response).call(str(path))
    assert reply.success, reply.message
    return path


def occupied_set(path):
    centers, edges = occupied_voxels_from_bt(path)
    return {(round(c[0], 6), round(c[1], 6), round(c[2], 6), round(e, 6)) for c, e in zip(centers, edges)}


def scan_cloud(pcl_scan):
    """The PCL stereo scan as a 640x480 organized cloud: float32 x, y, z and PCL's packed rgb."""
    points = read_scan(pcl_scan)
    rgb = cr.pack_rgb(np.full(len(points), 200), np.full(len(points), 100), np.full(len(points), 50))
    return points, dict(organized_shape=(480, 640), extra_fields=[("rgb", "f4", rgb)])


@pytest.mark.parametrize("chain", ["identity", "tf_chain"])
def test_a_depth_scan_gives_octomaps_cells(sensor, tmp_path, pcl_scan, chain):
    """The real 640x480 scan (NaN holes, xyz+rgb, about 5 MB, reliable) with an identity transform, then through
    a static and an interpolated dynamic transform: the node's map equals OctoMap's insertPointCloud of the same
    world points from the same origin, cell for cell (the robot stands far away: nothing is filtered)."""
    sensor = sensor(write_params(tmp_path / "p.yaml", world_from_root=(50.0, 0.0, 0.0)))
    dds = sensor.dds
    points, layout = scan_cloud(pcl_scan)
    stamp = now_stamp()
    ns = cr.stamp_ns(stamp)
    # The dynamic samples half a second either side, to the nanosecond: the stamp is exactly halfway.
    before, after = (w.Time(sec=(ns + d) // 10**9, nanosec=(ns + d) % 10**9) for d in (-5 * 10**8, 5 * 10**8))
    if chain == "identity":
        sensor.tf_static.write(cr.tf_message([("world", "camera", stamp, (0.0, 0.0, 0.0), IDENTITY)]))
        world_points, origin = points, np.zeros(3)
    else:
        # world -> base (static, half turn about z) -> camera (dynamic, halfway between two samples).
        sensor.tf_static.write(cr.tf_message([("world", "base", stamp, (2.0, 0.5, 0.25), HALF_TURN_Z)]))
        sensor.tf.write(cr.tf_message([("base", "camera", before, (0.0, 0.0, 0.5), IDENTITY)]))
        sensor.tf.write(cr.tf_message([("base", "camera", after, (0.0, 0.0, 1.0), IDENTITY)]))
        camera = cr.interpolate_transform(before, ((0.0, 0.0, 0.5), IDENTITY), after,
                                          ((0.0, 0.0, 1.0), IDENTITY), stamp)
        world_from_camera = cr.compose(((2.0, 0.5, 0.25), HALF_TURN_Z), camera)
        world_points = cr.apply(world_from_camera, points)
        origin = np.asarray(world_from_camera[0], dtype=np.float64)
    sensor.publish(points, stamp, **layout)
    mine = save(dds, tmp_path / "node.ot")
    theirs = tmp_path / "octomap.ot"
    tree = octomap_insert(0.05, world_points.astype(np.float32).astype(np.float64), origin)
    tree.write(str(theirs).encode())
    assert mine.read_bytes() == theirs.read_bytes()
    values = sensor.counters(lambda v: v.get("clouds_integrated") == "1")
    assert values["clouds_dropped"] == "0" and values["clouds_without_transform"] == "0"


@pytest.mark.parametrize("layout", [
    dict(dtype="f8", big_endian=True, field_order=("z", "x", "y"), row_padding=7),
    dict(dtype="f4", offsets=(8, 0, 16), point_step=28, extra_fields=[("ring", "u2", 3, 24)]),
], ids=["float64_big_endian_padded_rows", "float32_shuffled_offsets"])
def test_any_cloud_layout_gives_the_same_map(sensor, tmp_path, pcl_scan, layout):
    """The scan's points in other layouts: float64 big endian with fields out of order and padded rows;
    float32 at shuffled offsets with a wider point step and an extra field. The map is OctoMap's each time."""
    sensor = sensor(write_params(tmp_path / "p.yaml", world_from_root=(50.0, 0.0, 0.0)))
    points = read_scan(pcl_scan).astype(np.float32).astype(np.float64)
    stamp = now_stamp()
    sensor.tf_static.write(cr.tf_message([("world", "camera", stamp, (0.0, 0.0, 0.0), IDENTITY)]))
    sensor.publish(points, stamp, organized_shape=(480, 640), **layout)
    mine = save(sensor.dds, tmp_path / "node.ot")
    theirs = tmp_path / "octomap.ot"
    octomap_insert(0.05, points, np.zeros(3)).write(str(theirs).encode())
    assert mine.read_bytes() == theirs.read_bytes()


def test_a_new_map_is_published_and_answered_with_the_last_joint_state(sensor, tmp_path):
    """occupied_voxels carries the occupied cells' centers (those of the saved map), and the distances are
    computed again on the new map with the joint state already answered: the first DistanceArray of the new
    revision carries the stamp of one answered on the old map."""
    sensor = sensor(write_params(tmp_path / "p.yaml"))
    voxels = w.reader(sensor.dds, w.topic_name("/occupied_voxels"), w.PointCloud2)
    w.wait_matched(voxels)
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), (0.0, 0.0, 0.0), IDENTITY)]))
    reader = sensor.client.distance_reader
    old = w.take_until(reader, lambda got: len(got) > 0)
    cloud = cr.pointcloud2(wall(1.0, -0.3, 0.3, 0.2, 0.8), header=w.Header(stamp=now_stamp(), frame_id="camera"))
    sensor.clouds.write(cloud)
    got = old + w.take_until(reader, lambda got: any(m.map_revision == 2 for m in got))
    first_new = next(m for m in got if m.map_revision == 2)
    assert any(m.map_revision == 1 and m.header.stamp == first_new.header.stamp for m in got)
    centers = cr.unpack_xyz(w.take_until(voxels, lambda got: any(c.width > 0 for c in got))[-1])
    saved, _edges = occupied_voxels_from_bt(save(sensor.dds, tmp_path / "map.bt"))
    key = lambda a: sorted(map(tuple, np.round(a, 4)))  # noqa: E731
    assert key(centers) == key(saved)


def wall(x, y0, y1, z0, z1, step=0.01):
    """Points of a wall at x, in the world frame."""
    ys, zs = np.meshgrid(np.arange(y0, y1, step), np.arange(z0, z1, step))
    return np.stack([np.full(ys.size, x), ys.ravel(), zs.ravel()], axis=1)


def test_an_obstacle_appears_then_is_seen_through(sensor, tmp_path):
    """A wall appears in front of the arm (its distances drop, as the reference says over the saved map), then
    the sensor sees through where it was (rays to a farther wall clear it: the distances rise again)."""
    sensor = sensor(write_params(tmp_path / "p.yaml", extra="      max_range: 10.0\n"))
    dds = sensor.dds
    sensor_at = np.array([3.0, 0.0, 1.0])
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), tuple(sensor_at), IDENTITY)]))
    positions = dict(zip(SHIPPED_JOINTS, [0.0] * 6))
    before = w.take_until(sensor.client.distance_reader, lambda s: len(s) > 0)[-1]
    assert all(c.status == w.CylinderDistance.NO_MAP for c in before.cylinders)
    near = wall(1.0, -0.6, 0.6, 0.0, 1.6) - sensor_at
    message = sensor.publish(near, now_stamp())
    check_distances(message, positions, occupied_voxels_from_bt(save(dds, tmp_path / "near.bt")), 0.5)
    close = [c for c in message.cylinders if c.status == w.CylinderDistance.OK]
    assert close, "the wall is within the margin of some cylinder"
    # A far wall, seen through all of where the near one was: three clouds clear its cells (a miss each).
    far = wall(-1.5, -1.5, 1.5, -1.4, 2.5) - sensor_at
    for _ in range(3):
        message = sensor.publish(far, now_stamp())
    voxels = occupied_voxels_from_bt(save(dds, tmp_path / "far.bt"))
    assert not np.any(np.abs(voxels[0][:, 0] - 1.0) < 0.1), "the near wall is cleared"
    check_distances(message, positions, voxels, 0.5)
    for was, now in zip(before.cylinders, message.cylinders):
        assert now.status != w.CylinderDistance.NO_MAP


def test_the_robot_in_view_is_not_mapped(sensor, tmp_path):
    """A cloud that holds points on the arm's own turret and on a box beside it: the turret's points are
    filtered (its distance does not collapse to 0), the box's are mapped."""
    sensor = sensor(write_params(tmp_path / "p.yaml"))
    dds = sensor.dds
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), (0.0, 0.0, 0.0), IDENTITY)]))
    positions = dict(zip(SHIPPED_JOINTS, [0.0] * 6))
    turret = next(c for c in cylinder_world_poses(SHIPPED_URDF, SHIPPED_DESCRIPTION, positions)
                  if c["name"] == "turret")
    pose, r, h = turret["world_from_cylinder"], turret["radius"], turret["half_height"]
    angles, heights = np.meshgrid(np.linspace(0, 2 * np.pi, 90), np.linspace(-h, h, 20))
    on_turret = np.stack([r * np.cos(angles.ravel()), r * np.sin(angles.ravel()), heights.ravel()], axis=1)
    on_turret = on_turret @ pose[:3, :3].T + pose[:3, 3]
    box = wall(1.5, -0.3, 0.3, 0.0, 0.6)
    message = sensor.publish(np.vstack([on_turret, box]), now_stamp())
    voxels = occupied_voxels_from_bt(save(dds, tmp_path / "map.bt"))
    assert len(voxels[0]) > 0
    local = (voxels[0] - pose[:3, 3]) @ pose[:3, :3]
    inside = (np.abs(local[:, 2]) <= h + 0.1) & (np.hypot(local[:, 0], local[:, 1]) <= r + 0.05)
    assert not np.any(inside), "no cell of the turret is mapped"
    got = next(c for c in message.cylinders if c.cylinder == "turret")
    assert got.status != w.CylinderDistance.OK or got.distance > 0.3
    check_distances(message, positions, voxels, 0.5)


def test_bad_clouds_are_dropped_and_counted_and_distances_go_on(sensor, tmp_path):
    sensor = sensor(write_params(tmp_path / "p.yaml", wait=0.2))
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), (0.0, 0.0, 0.0), IDENTITY)]))
    good = wall(1.5, -0.3, 0.3, 0.0, 0.6)

    def cloud(points=good, stamp=None, frame="camera", **layout):
        return cr.pointcloud2(points, header=w.Header(stamp=stamp or now_stamp(), frame_id=frame), **layout)

    short = cloud()
    short.data = bytes(short.data[:-12])
    small_step = cloud()
    small_step.point_step = 8
    no_z = cloud()
    no_z.fields = [f for f in no_z.fields if f.name != "z"]
    int_x = cloud(dtype="i2")
    empty = cloud()
    empty.width = 0
    huge = cloud()
    huge.width, huge.height = 100_000, 100_000
    bad = [short, small_step, no_z, int_x, empty, huge, cloud(stamp=now_stamp(-3600.0)),
           cloud(stamp=now_stamp(3600.0))]
    for c in bad:
        sensor.clouds.write(c)
    sensor.clouds.write(cloud(frame="nowhere"))
    values = sensor.counters(lambda v: int(v.get("clouds_dropped", 0)) + int(v.get("clouds_skipped", 0))
                             >= len(bad) and v.get("clouds_without_transform") == "1")
    assert int(values["clouds_dropped"]) + int(values["clouds_skipped"]) == len(bad)
    assert values["clouds_integrated"] == "0"
    # The node goes on: a good cloud is integrated (the first new map), joint states answered all along.
    sensor.revision = 1
    message = sensor.publish(good, now_stamp())
    assert message.map_revision == 2
    assert w.take_until(sensor.client.distance_reader, lambda got: len(got) > 0)


def test_a_100_mb_cloud_is_received_whole_and_dropped_beyond_max_points_and_distances_go_on(sensor, tmp_path):
    """100 MB on the wire (6.25 million points of 16 bytes, more than the shipped clouds.max_points of 5 million):
    reassembled by DDS, dropped and counted by the node, which answers joint states all along."""
    sensor = sensor(write_params(tmp_path / "p.yaml", wait=0.2))
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), (0.0, 0.0, 0.0), IDENTITY)]))
    points = 6_250_000
    big = cr.pointcloud2(np.zeros((1, 3)), header=w.Header(stamp=now_stamp(), frame_id="camera"))
    big.width, big.point_step = points, 16
    big.row_step = points * 16
    big.data = bytes(points * 16)
    assert len(big.data) == 100_000_000
    sensor.clouds.write(big)
    values = sensor.counters(lambda v: v.get("clouds_dropped") == "1")
    assert values["clouds_integrated"] == "0" and values["clouds_received"] == "1"
    # Joint states were answered while it arrived and after.
    before = int(values["distances_published"])
    values = sensor.counters(lambda v: int(v["distances_published"]) > before + 10)
    assert values["joint_states_dropped"] == "0"
    assert sensor.publish(wall(1.5, -0.3, 0.3, 0.0, 0.6), now_stamp()).map_revision == 2


def test_a_cloud_without_its_transform_waits_then_is_skipped(sensor, tmp_path):
    sensor = sensor(write_params(tmp_path / "p.yaml"))
    stamp = now_stamp()
    sensor.clouds.write(cr.pointcloud2(wall(1.5, -0.3, 0.3, 0.0, 0.6),
                                       header=w.Header(stamp=stamp, frame_id="camera")))
    values = sensor.counters(lambda v: v.get("clouds_without_transform") == "1")
    assert values["clouds_integrated"] == "0"
    # Its transform, late but within clouds.wait of the next cloud: that one is integrated.
    second = now_stamp()
    sensor.clouds.write(cr.pointcloud2(wall(1.5, -0.3, 0.3, 0.0, 0.6),
                                       header=w.Header(stamp=second, frame_id="camera")))
    sensor.tf_static.write(cr.tf_message([("world", "camera", second, (0.0, 0.0, 0.0), IDENTITY)]))
    values = sensor.counters(lambda v: v.get("clouds_integrated") == "1")
    assert math.isfinite(float(values["last_cloud_integration_s"]))


def test_when_clouds_stop_the_map_ages_and_past_max_map_age_a_warning_says_so(sensor, tmp_path):
    sensor = sensor(write_params(tmp_path / "p.yaml", extra="      max_map_age: 1.0\n"))
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), (0.0, 0.0, 0.0), IDENTITY)]))
    stale = "no cloud integrated for longer than clouds.max_map_age (1 s)"

    def status_where(predicate):
        reports = w.take_until(sensor.diagnostics, lambda s: any(predicate(d.status[0]) for d in s), timeout=TIMEOUT)
        return next(d.status[0] for d in reports if predicate(d.status[0]))

    sensor.publish(wall(1.5, -0.3, 0.3, 0.0, 0.6), now_stamp())
    fresh = status_where(lambda st: diagnostics_values(st)["clouds_integrated"] == "1")
    # The clouds stop: the map ages report by report, and past clouds.max_map_age the status is a WARN.
    old = status_where(lambda st: stale in st.message)
    assert old.level == w.DiagnosticStatus.WARN
    assert float(diagnostics_values(old)["map_age_s"]) > 1.0 > float(diagnostics_values(fresh)["map_age_s"])
    # The distances go on meanwhile: a cylinder's distance does not wait for clouds.
    assert diagnostics_values(old)["distances_in_last_period"] != "0"
    # A cloud again: the map is fresh, the warning gone.
    sensor.publish(wall(1.4, -0.3, 0.3, 0.0, 0.6), now_stamp())
    again = status_where(lambda st: diagnostics_values(st)["clouds_integrated"] == "2")
    assert stale not in again.message and float(diagnostics_values(again)["map_age_s"]) < 1.0


def test_a_transform_that_jumps_is_used_as_given_and_warned_about(sensor, tmp_path):
    """The sensor's transform jumps 2 m between two clouds (a bad calibration pushed, a robot-mounted camera's
    chain broken): the map follows the transform as given, and the jump, past clouds.max_transform_jump, is
    warned about and counted."""
    sensor = sensor(write_params(tmp_path / "p.yaml", extra="      max_transform_jump: 0.5\n"))
    box = wall(0.0, -0.2, 0.2, 0.0, 0.4)  # in the camera's frame: a patch 1 m in front along x, below
    for k, x in enumerate([2.0, 2.3, 4.3]):
        stamp = now_stamp()
        sensor.tf.write(cr.tf_message([("world", "camera", stamp, (x, 0.0, 1.0), HALF_TURN_Z)]))
        sensor.publish(box + np.array([1.0, 0.0, -1.0]), stamp)
        voxels, _ = occupied_voxels_from_bt(save(sensor.dds, tmp_path / f"map{k}.bt"))
        # The patch lands where this cloud's transform puts it (1 m in front of the camera, turned about z).
        assert np.any(np.abs(voxels[:, 0] - (x - 1.0)) < 0.05), (x, sorted(set(np.round(voxels[:, 0], 2))))
    values = sensor.counters(lambda v: v.get("clouds_integrated") == "3")
    # 0.3 m is within the bound; 2 m is not.
    assert values["transform_jumps"] == "1"
    # The warning is the node's own line, naming the topic and the frame.
    log = sensor.node_output()
    assert f"{CLOUD_TOPIC}: the sensor ('camera') moved 2.000 m between two clouds" in log, log


def voxel_grid(points, leaf):
    """PCL's VoxelGrid: one point per leaf (floor(p / leaf)), the centroid of its points."""
    finite = points[np.isfinite(points).all(axis=1)]
    keys = np.floor(finite / leaf).astype(np.int64)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    sums = np.zeros((len(unique), 3))
    np.add.at(sums, inverse.ravel(), finite)
    counts = np.bincount(inverse.ravel(), minlength=len(unique))
    return sums / counts[:, None]


def test_crop_box_and_downsampling_as_configured(sensor, tmp_path, pcl_scan):
    """clouds.crop_box and clouds.downsample: the node's map equals OctoMap's of the scan cropped and reduced to
    leaf centroids here."""
    box = (-0.4, -0.3, 0.5, 0.3, 0.4, 1.6)
    sensor = sensor(write_params(tmp_path / "p.yaml", world_from_root=(50.0, 0.0, 0.0),
                                 extra=f"      crop_box: [{', '.join(map(str, box))}]\n      downsample: 0.03\n"))
    points = read_scan(pcl_scan).astype(np.float32).astype(np.float64)
    stamp = now_stamp()
    sensor.tf_static.write(cr.tf_message([("world", "camera", stamp, (0.0, 0.0, 0.0), IDENTITY)]))
    sensor.publish(points, stamp, organized_shape=(480, 640))
    mine = save(sensor.dds, tmp_path / "node.ot")
    inside = np.all((points >= box[:3]) & (points <= box[3:]), axis=1)
    kept = voxel_grid(points[inside], 0.03)
    assert 100 < len(kept) < inside.sum()
    theirs = tmp_path / "octomap.ot"
    octomap_insert(0.05, kept.astype(np.float32).astype(np.float64), np.zeros(3)).write(str(theirs).encode())
    assert mine.read_bytes() == theirs.read_bytes()


def test_static_cad_cells_are_not_cleared_by_rays(sensor, tmp_path):
    """With map.static_cad (the default), rays from inside the shipped cell to points beyond its walls pass
    through the walls' CAD cells and leave every one of them occupied."""
    cell = SHIPPED_URDF.parents[2] / "scenes" / "cell.obj"
    params = write_params(tmp_path / "p.yaml")
    params.write_text(params.read_text().replace(
        "    map:\n", f"    map:\n      cad:\n        models: [cell]\n        cell:\n          file: {cell}\n"))
    sensor = sensor(params)
    before = occupied_set(save(sensor.dds, tmp_path / "before.bt"))
    assert len(before) > 1000
    sensor_at = (0.0, 0.0, 1.5)
    sensor.tf_static.write(cr.tf_message([("world", "camera", now_stamp(), sensor_at, IDENTITY)]))
    # Points on a sphere of 4 m around the sensor: outside the cell, every ray crosses a wall.
    theta, phi = np.meshgrid(np.linspace(0.1, np.pi - 0.1, 60), np.linspace(0, 2 * np.pi, 120))
    directions = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    # Three clouds: three misses would clear a cell that is not static.
    for _ in range(3):
        sensor.publish(4.0 * directions.reshape(-1, 3), now_stamp())
    after = occupied_set(save(sensor.dds, tmp_path / "after.bt"))
    assert before <= after and len(after) > len(before)
