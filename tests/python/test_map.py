"""ODT's occupancy map against the real OctoMap library and independent geometry, on real data:
the PCL stereo scan, example-robot-data's STL meshes and hpp-environments' structures."""
import json
import pathlib

import numpy as np
import octomap
import pytest
import trimesh

from geometry import rpy_to_matrix
from octomap_reference import (leaves, occupied_cells, octomap_insert, point_triangle_distance,
                               read_scan, read_tree, write_ascii_pcd)
from odt_cli import run_odt


def same_bytes(a, b):
    return pathlib.Path(a).read_bytes() == pathlib.Path(b).read_bytes()


# -- depth clouds: insertPointCloud -------------------------------------------------------------

@pytest.mark.parametrize("resolution", [0.01, 0.02, 0.05])
def test_stereo_scan_insertion_equals_octomap_cell_for_cell(odt_bin, pcl_scan, tmp_path, resolution):
    points = read_scan(pcl_scan)
    assert points.shape == (640 * 480, 3) and np.isnan(points).any(), "the organized scan with holes"
    reference = octomap_insert(resolution, points, (0.0, 0.0, 0.0))
    reference.write(str(tmp_path / "ref.ot").encode())
    reference.writeBinary(str(tmp_path / "ref.bt").encode())
    for ext in ("ot", "bt"):
        run_odt(odt_bin, "map", "insert", "--resolution", resolution, "--pcd", pcl_scan,
                "--origin", "0,0,0", "--out", tmp_path / f"odt.{ext}")
    ours = read_tree(tmp_path / "odt.ot")
    theirs = read_tree(tmp_path / "ref.ot")
    # The same cells, free and occupied, with the same log-odds, and the same tree.
    assert leaves(ours) == leaves(theirs)
    assert ours.size() == theirs.size() and ours.getNumLeafNodes() == theirs.getNumLeafNodes()
    assert sum(1 for it in ours.begin_leafs() if ours.isNodeOccupied(it)) > 100
    # Byte for byte, both formats.
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")
    assert same_bytes(tmp_path / "odt.bt", tmp_path / "ref.bt")


def test_max_range_and_an_offset_origin_equal_octomap(odt_bin, pcl_scan, tmp_path):
    points = read_scan(pcl_scan)
    origin = (0.031, -0.047, -0.12)
    reference = octomap_insert(0.02, points, origin, max_range=0.9)
    reference.write(str(tmp_path / "ref.ot").encode())
    result = run_odt(odt_bin, "map", "insert", "--resolution", 0.02, "--pcd", pcl_scan,
                     "--origin", ",".join(map(str, origin)), "--max-range", 0.9,
                     "--out", tmp_path / "odt.ot")
    beyond = np.linalg.norm(points[np.isfinite(points).all(axis=1)] - np.array(origin), axis=1) > 0.9
    assert beyond.sum() > 1000, "the range cut must matter in this test"
    assert f"{beyond.sum()} beyond max range" in result.stderr
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")


def test_rays_far_beyond_the_scan_and_outside_the_tree_equal_octomap(odt_bin, pcl_scan, tmp_path):
    # Far points make the rays' box too large for a dense grid of cells (the hashed cells take
    # them all); points beyond the tree's extent cast nothing, in OctoMap as here. Twice, so
    # that the second cloud updates the cells of the first.
    points = read_scan(pcl_scan)
    finite = points[np.isfinite(points).all(axis=1)]
    random = np.random.default_rng(19)
    directions = random.normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    far = directions[:200] * random.uniform(40.0, 80.0, size=(200, 1))
    # 400 m along some axis: the tree reaches 327.68 m at 0.01 m.
    outside = directions[200:] / np.abs(directions[200:]).max(axis=1, keepdims=True) * 400.0
    cloud = np.concatenate([finite, far, outside]).astype(np.float32)
    write_ascii_pcd(tmp_path / "cloud.pcd", cloud)
    tree = octomap.OcTree(0.01)
    for _ in range(2):
        tree.insertPointCloud(cloud.astype(np.float64), np.zeros(3), maxrange=-1.0, lazy_eval=False,
                              discretize=False)
    tree.write(str(tmp_path / "ref.ot").encode())
    result = run_odt(odt_bin, "map", "insert", "--resolution", 0.01, "--pcd", tmp_path / "cloud.pcd",
                     "--out", tmp_path / "once.ot")
    assert "100 outside the map" in result.stderr, result.stderr
    run_odt(odt_bin, "map", "insert", "--map", tmp_path / "once.ot", "--pcd", tmp_path / "cloud.pcd",
            "--out", tmp_path / "odt.ot")
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")


def test_a_bt_map_from_octomap_is_read_and_updated_as_octomap_does(odt_bin, pcl_scan, tmp_path):
    points = read_scan(pcl_scan)
    first = octomap_insert(0.02, points[: len(points) // 2], (0.0, 0.0, 0.0))
    first.writeBinary(str(tmp_path / "first.bt").encode())
    # ODT reads OctoMap's file: the same counts and bounds as OctoMap reports.
    info = json.loads(run_odt(odt_bin, "map", "info", "--json", tmp_path / "first.bt").stdout)
    loaded = read_tree(tmp_path / "first.bt")
    assert info["leaves"] == loaded.getNumLeafNodes()
    assert info["nodes"] == loaded.size()
    assert info["occupied_leaves"] == sum(1 for it in loaded.begin_leafs() if loaded.isNodeOccupied(it))
    assert np.allclose(info["known_bounds"]["min"], loaded.getMetricMin(), atol=1e-6)
    assert np.allclose(info["known_bounds"]["max"], loaded.getMetricMax(), atol=1e-6)
    # ... and continues from it as OctoMap does (a .bt gives clamped values to its leaves).
    second_half = points[len(points) // 2:]
    write_ascii_pcd(tmp_path / "second.pcd", second_half)
    loaded.insertPointCloud(second_half[np.isfinite(second_half).all(axis=1)].astype(np.float32).astype(np.float64),
                            np.zeros(3), maxrange=-1.0, lazy_eval=False, discretize=False)
    loaded.write(str(tmp_path / "ref.ot").encode())
    run_odt(odt_bin, "map", "insert", "--map", tmp_path / "first.bt", "--pcd", tmp_path / "second.pcd",
            "--out", tmp_path / "odt.ot")
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")


def test_ot_and_bt_files_convert_both_ways_as_octomap_writes_them(odt_bin, pcl_scan, tmp_path):
    tree = octomap_insert(0.05, read_scan(pcl_scan), (0.0, 0.0, 0.0))
    tree.write(str(tmp_path / "ref.ot").encode())
    run_odt(odt_bin, "map", "convert", tmp_path / "ref.ot", tmp_path / "back.ot")
    assert same_bytes(tmp_path / "ref.ot", tmp_path / "back.ot")
    run_odt(odt_bin, "map", "convert", tmp_path / "ref.ot", tmp_path / "odt.bt")
    tree.writeBinary(str(tmp_path / "ref.bt").encode())  # OctoMap's writeBinary prunes its tree
    assert same_bytes(tmp_path / "odt.bt", tmp_path / "ref.bt")


def test_a_bt_file_converts_to_ot_as_octomap_reads_it(odt_bin, pcl_scan, tmp_path):
    # OctoMap reads a .bt with clamped leaves, inner nodes at the maximum of their children and
    # the root left at the upper clamp; its .ot of that tree is the reference.
    tree = octomap_insert(0.02, read_scan(pcl_scan), (0.0, 0.0, 0.0))
    tree.writeBinary(str(tmp_path / "map.bt").encode())
    read_tree(tmp_path / "map.bt").write(str(tmp_path / "ref.ot").encode())
    run_odt(odt_bin, "map", "convert", tmp_path / "map.bt", tmp_path / "odt.ot")
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")


@pytest.mark.parametrize("resolution,params", [
    (0.0123456789, {"prob_hit": 0.9, "prob_miss": 0.2, "clamping_min": 0.05, "clamping_max": 0.99}),
    (0.02, {"clamping_min": 0.6, "clamping_max": 0.97}),
    (0.02, {"clamping_min": 0.1, "clamping_max": 0.45}),
    (0.03, {"prob_hit": 0.55, "prob_miss": 0.45, "occupancy_threshold": 0.52}),
])
def test_other_sensor_models_and_resolutions_equal_octomap(odt_bin, pcl_scan, tmp_path, resolution, params):
    points = read_scan(pcl_scan)
    tree = octomap.OcTree(resolution)
    setters = {"prob_hit": tree.setProbHit, "prob_miss": tree.setProbMiss,
               "clamping_min": tree.setClampingThresMin, "clamping_max": tree.setClampingThresMax,
               "occupancy_threshold": tree.setOccupancyThres}
    for name, value in params.items():
        setters[name](value)
    finite = points[np.isfinite(points).all(axis=1)]
    # Twice, so that clamps and skipped updates matter.
    for _ in range(2):
        tree.insertPointCloud(finite, np.zeros(3), maxrange=-1.0, lazy_eval=False, discretize=False)
    tree.write(str(tmp_path / "ref.ot").encode())
    tree.writeBinary(str(tmp_path / "ref.bt").encode())
    overrides = [arg for name, value in params.items() for arg in ("-p", f"map.{name}:={value}")]
    run_odt(odt_bin, "map", "insert", *overrides, "--resolution", resolution, "--pcd", pcl_scan,
            "--out", tmp_path / "once.ot")
    run_odt(odt_bin, "map", "insert", *overrides, "--map", tmp_path / "once.ot", "--pcd", pcl_scan,
            "--out", tmp_path / "odt.ot")
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")
    run_odt(odt_bin, "map", "convert", *overrides, tmp_path / "odt.ot", tmp_path / "odt.bt")
    assert same_bytes(tmp_path / "odt.bt", tmp_path / "ref.bt")


def test_an_unpruned_tree_from_another_tool_is_updated_as_octomap_updates_it(odt_bin, pcl_scan, tmp_path):
    # Lazy updates leave saturated, unpruned blocks; OctoMap skips updates at the clamp without
    # touching the tree, so they stay unpruned where nothing changes.
    points = read_scan(pcl_scan)
    finite = points[np.isfinite(points).all(axis=1)]
    tree = octomap.OcTree(0.02)
    for _ in range(6):
        for p in finite[::7]:
            tree.updateNode(p, True, True)
    tree.updateInnerOccupancy()
    tree.write(str(tmp_path / "lazy.ot").encode())
    eager = octomap.OcTree(0.02)
    for _ in range(6):
        for p in finite[::7]:
            eager.updateNode(p, True, False)
    assert eager.size() < tree.size(), "the input tree must hold unpruned nodes"
    tree.insertPointCloud(finite, np.zeros(3), maxrange=-1.0, lazy_eval=False, discretize=False)
    tree.write(str(tmp_path / "ref.ot").encode())
    run_odt(odt_bin, "map", "insert", "--map", tmp_path / "lazy.ot", "--pcd", pcl_scan,
            "--out", tmp_path / "odt.ot")
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")


def test_hits_only_insertion_equals_octomap_update_node(odt_bin, pcl_scan, tmp_path):
    points = read_scan(pcl_scan)
    finite = points[np.isfinite(points).all(axis=1)]
    tree = octomap.OcTree(0.01)
    for p in finite:
        tree.updateNode(p, True, False)
    tree.write(str(tmp_path / "ref.ot").encode())
    run_odt(odt_bin, "map", "insert", "--hits-only", "--resolution", 0.01, "--pcd", pcl_scan,
            "--out", tmp_path / "odt.ot")
    assert same_bytes(tmp_path / "odt.ot", tmp_path / "ref.ot")
    # Many cells have several points, so counts matter and some reach the clamp.
    values = set(leaves(read_tree(tmp_path / "odt.ot")).values())
    assert len(values) >= 4


# -- CAD models ---------------------------------------------------------------------------------

def write_params(path, resolution, models, extra=""):
    lines = ["odt:", "  ros__parameters:", "    map:", f"      resolution: {resolution}", extra,
             "      cad:", f"        models: [{', '.join(models)}]"]
    for name, m in models.items():
        lines.append(f"        {name}:")
        for key, value in m.items():
            if isinstance(value, bool):
                value = "true" if value else "false"
            elif isinstance(value, str):
                value = f'"{value}"'
            lines.append(f"          {key}: {value}")
    path.write_text("\n".join(line for line in lines if line) + "\n")
    return path


def world_triangles(mesh_path, scale, translation, rpy):
    mesh = trimesh.load(str(mesh_path), force="mesh", process=False)
    vertices = np.asarray(mesh.vertices, dtype=np.float64) * np.asarray(scale)
    vertices = vertices @ rpy_to_matrix(*rpy).T + np.asarray(translation)
    return vertices[np.asarray(mesh.faces)], mesh


MESHES = [
    ("hpp", "multicontact/bauzil_stairs.stl", 0.02, [1, 1, 1]),
    ("hpp", "buggy/scene.stl", 0.05, [1, 1, 1]),
    ("hpp", "multicontact/car_simple.stl", 0.02, [1, 1, 1]),
    ("hpp", "multicontact/car.dae", 0.02, [1, 1, 1]),
    ("hpp", "buggy/buggyBB.dae", 0.01, [1, 1, 1]),
    ("erd", "robots/ur_description/meshes/ur5/collision/forearm.stl", 0.01, [1, 1, 1]),
    ("erd", "robots/ur_description/meshes/ur5/collision/shoulder.stl", 0.005, [1.5, 1.5, 1.5]),
]


@pytest.mark.parametrize("source,relative,resolution,scale", MESHES)
def test_voxelization_covers_the_surface_and_nothing_far_from_it(
        odt_bin, hpp_meshes, robot_data, tmp_path, source, relative, resolution, scale):
    mesh_path = (hpp_meshes if source == "hpp" else robot_data) / relative
    translation, rpy = [0.4, -0.3, 0.05], [0.3, -0.2, 0.7]
    params = write_params(tmp_path / "params.yaml", resolution, {"part": {
        "file": str(mesh_path), "translation": translation, "rotation_rpy": rpy, "scale": scale}})
    run_odt(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / "cad.ot")
    cells = {tuple(c) for c in occupied_cells(read_tree(tmp_path / "cad.ot"))}
    triangles, mesh = world_triangles(mesh_path, scale, translation, rpy)
    # Conservative: every surface point's cell is occupied (dense samples, vertices, edge midpoints).
    samples, _ = trimesh.sample.sample_surface(
        trimesh.Trimesh(triangles.reshape(-1, 3), np.arange(len(triangles) * 3).reshape(-1, 3),
                        process=False), 200_000, seed=3)
    surface = np.concatenate([samples, triangles.reshape(-1, 3), triangles.mean(axis=1),
                              (triangles[:, 0] + triangles[:, 1]) / 2])
    keys = np.floor(surface * (1.0 / resolution)).astype(np.int64)
    missing = [tuple(k) for k in keys if tuple(k) not in cells]
    assert not missing, f"{len(missing)} surface points in unoccupied cells, e.g. {missing[:3]}"
    # Tight: every occupied cell touches the surface, so its center is within half a diagonal
    # (checked on a random sample of the cells: the brute-force distance is quadratic).
    cell_array = np.array(sorted(cells), dtype=np.float64)
    picked = np.random.default_rng(5).permutation(len(cell_array))[:4000]
    centers = (cell_array[picked] + 0.5) * resolution
    distance = point_triangle_distance(centers, triangles)
    assert distance.max() <= np.sqrt(3) / 2 * resolution + 1e-9, distance.max()


def test_solid_fill_occupies_the_inside_of_a_closed_mesh(odt_bin, hpp_meshes, tmp_path):
    mesh_path = hpp_meshes / "multicontact/box.stl"
    mesh = trimesh.load(str(mesh_path), force="mesh")
    assert mesh.is_watertight
    scale = (0.6 / mesh.extents).tolist()  # a 0.6 m cube
    translation, rpy = [0.2, 0.1, 0.3], [0.4, 0.1, -0.5]
    for fill in (False, True):
        params = write_params(tmp_path / f"params_{fill}.yaml", 0.02, {"block": {
            "file": str(mesh_path), "translation": translation, "rotation_rpy": rpy,
            "scale": scale, "fill": fill}})
        run_odt(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / f"fill_{fill}.ot")
    hollow = {tuple(c) for c in occupied_cells(read_tree(tmp_path / "fill_False.ot"))}
    solid = {tuple(c) for c in occupied_cells(read_tree(tmp_path / "fill_True.ot"))}
    # Independent inside test: cell centers taken back into the box's frame.
    lo, hi = mesh.bounds[0] * scale, mesh.bounds[1] * scale
    rotation = rpy_to_matrix(*rpy)
    grid = np.array(sorted(solid | hollow), dtype=np.float64)
    lo_key = grid.min(axis=0) - 2
    hi_key = grid.max(axis=0) + 2
    axes = [np.arange(lo_key[a], hi_key[a] + 1) for a in range(3)]
    all_cells = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    local = ((all_cells + 0.5) * 0.02 - translation) @ rotation
    inside = np.all((local > lo) & (local < hi), axis=1)
    inside_cells = {tuple(c) for c in all_cells[inside].astype(np.int64)}
    assert len(inside_cells) > 20_000
    assert inside_cells <= solid, "every cell centered inside the solid is occupied"
    assert len(inside_cells - hollow) > 10_000, "without the fill, the inside stays unknown"
    assert hollow <= solid and solid - hollow <= inside_cells | hollow


def test_sampling_is_seeded_and_reproduces_the_requested_count(odt_bin, hpp_meshes, tmp_path):
    mesh_path = hpp_meshes / "multicontact/bauzil_stairs.stl"

    def build(seed, name):
        params = write_params(tmp_path / f"{name}.yaml", 0.02, {"stairs": {
            "file": str(mesh_path), "mode": "sample", "sample_points": 50_000, "seed": seed}})
        result = run_odt(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / f"{name}.ot")
        return result.stderr, (tmp_path / f"{name}.ot").read_bytes()

    text_a, map_a = build(7, "a")
    _, map_b = build(7, "b")
    _, map_c = build(8, "c")
    assert map_a == map_b and map_a != map_c
    samples = int(text_a.split(" from ")[1].split(" samples")[0])
    triangles = len(trimesh.load(str(mesh_path), force="mesh", process=False).faces)
    assert abs(samples - 50_000) <= 5 * np.sqrt(triangles) + 1
    # Sampled cells are surface cells: within half a diagonal of the triangles.
    triangles_world, _ = world_triangles(mesh_path, [1, 1, 1], [0, 0, 0], [0, 0, 0])
    centers = (occupied_cells(read_tree(tmp_path / "a.ot")) + 0.5) * 0.02
    centers = centers[np.random.default_rng(5).permutation(len(centers))[:4000]]
    assert point_triangle_distance(centers, triangles_world).max() <= np.sqrt(3) / 2 * 0.02 + 1e-6


def test_static_cad_cells_survive_sensor_rays_unless_disabled(odt_bin, hpp_meshes, pcl_scan, tmp_path):
    # A plate between the camera and the table: the scan's rays pass through it.
    mesh_path = hpp_meshes / "multicontact/box.stl"
    extents = trimesh.load(str(mesh_path), force="mesh").extents
    params = write_params(tmp_path / "params.yaml", 0.02, {"plate": {
        "file": str(mesh_path), "translation": [0.0, 0.0, 0.45],
        "scale": (np.array([0.3, 0.2, 0.004]) / extents).tolist()}})
    run_odt(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / "cad.ot")
    cad = {tuple(c) for c in occupied_cells(read_tree(tmp_path / "cad.ot"))}
    assert len(cad) > 100
    run_odt(odt_bin, "map", "insert", "--build", "--params-file", params, "--pcd", pcl_scan,
            "--out", tmp_path / "static.ot")
    run_odt(odt_bin, "map", "insert", "--build", "--params-file", params, "-p", "map.static_cad:=false",
            "--pcd", pcl_scan, "--out", tmp_path / "dynamic.ot")
    static = {tuple(c) for c in occupied_cells(read_tree(tmp_path / "static.ot"))}
    assert cad <= static, "static cells are never cleared"
    # One cloud is one miss per cell: the plate's cells lose occupancy where rays cross them.
    before = leaves(read_tree(tmp_path / "cad.ot"))
    after_static = leaves(read_tree(tmp_path / "static.ot"))
    after_dynamic = leaves(read_tree(tmp_path / "dynamic.ot"))
    plate = [k for k, v in before.items() if v > 0]
    lowered_static = [k for k in plate if after_static[k] < before[k]]
    lowered_dynamic = [k for k in plate if after_dynamic[k] < before[k]]
    assert not lowered_static
    assert len(lowered_dynamic) > 0.5 * len(plate), (len(lowered_dynamic), len(plate))
    # Without static cells, the result is OctoMap's: the CAD map, then insertPointCloud.
    reference = read_tree(tmp_path / "cad.ot")
    points = read_scan(pcl_scan)
    reference.insertPointCloud(points[np.isfinite(points).all(axis=1)], np.zeros(3), maxrange=-1.0,
                               lazy_eval=False, discretize=False)
    reference.write(str(tmp_path / "ref.ot").encode())
    assert same_bytes(tmp_path / "dynamic.ot", tmp_path / "ref.ot")


# -- self filter --------------------------------------------------------------------------------

def test_the_self_filter_keeps_the_robot_out_of_the_map(odt_bin, tmp_path):
    shipped = pathlib.Path(__file__).resolve().parents[2] / "config" / "params.yaml"
    joints = "joint_1=0.4,joint_2=-0.5,joint_3=0.8,joint_4=0.2,joint_5=-0.7,joint_6=1.0"
    poses = json.loads(run_odt(odt_bin, "robot", "poses", "--params-file", shipped, "--joints", joints,
                               "--json").stdout)
    rng = np.random.default_rng(4)
    on_robot = []
    for c in poses["cylinders"]:
        x, y, z, w = c["rotation_xyzw"]
        rotation = trimesh.transformations.quaternion_matrix([w, x, y, z])[:3, :3]
        # Points inside each cylinder, its own numbers: radius and half height from the JSON.
        r = c["radius"] * np.sqrt(rng.random(300))
        a = rng.random(300) * 2 * np.pi
        h = (rng.random(300) * 2 - 1) * c["half_height"]
        local = np.stack([r * np.cos(a), r * np.sin(a), h], axis=1)
        on_robot.append(local @ rotation.T + np.asarray(c["translation"]))
    on_robot = np.concatenate(on_robot)
    elsewhere = np.array([[x, y, 2.9] for x in np.linspace(-2, 2, 20) for y in np.linspace(-2, 2, 20)])
    write_ascii_pcd(tmp_path / "cloud.pcd", np.concatenate([on_robot, elsewhere]))
    # The shipped robot without the shipped cell: only the cloud is in this map.
    robots = shipped.parent / "robots" / "kr210"
    params = tmp_path / "robot_only.yaml"
    params.write_text(f"odt:\n  ros__parameters:\n    robot:\n      urdf: {robots / 'kr210.urdf'}\n"
                      f"      description: {robots / 'kr210.xml'}\n")
    result = run_odt(odt_bin, "map", "insert", "--hits-only", "--params-file", params, "--self-filter", joints,
                     "--pcd", tmp_path / "cloud.pcd", "--out", tmp_path / "filtered.ot")
    assert f"dropped {len(on_robot)} points" in result.stderr, result.stderr
    cells = {tuple(c) for c in occupied_cells(read_tree(tmp_path / "filtered.ot"))}
    expected = {tuple(k) for k in np.floor(elsewhere.astype(np.float32).astype(np.float64) / 0.05).astype(np.int64)}
    assert cells == expected


# -- bad input ----------------------------------------------------------------------------------

def failing(odt_bin, *args):
    result = run_odt(odt_bin, *args, check=False)
    assert result.returncode == 1, result.stderr
    assert "panicked" not in result.stderr
    return result.stderr


def test_corrupt_map_files_are_clear_errors(odt_bin, pcl_scan, tmp_path):
    tree = octomap_insert(0.05, read_scan(pcl_scan), (0.0, 0.0, 0.0))
    tree.write(str(tmp_path / "good.ot").encode())
    tree.writeBinary(str(tmp_path / "good.bt").encode())
    for ext in ("ot", "bt"):
        data = (tmp_path / f"good.{ext}").read_bytes()
        header_end = data.index(b"data\n") + 5
        for cut in (header_end + 1, header_end + (len(data) - header_end) // 2, len(data) - 1):
            (tmp_path / f"cut.{ext}").write_bytes(data[:cut])
            message = failing(odt_bin, "map", "info", tmp_path / f"cut.{ext}")
            assert f"cut.{ext}" in message and ("truncated" in message or "nodes" in message), message
        (tmp_path / f"color.{ext}").write_bytes(data.replace(b"id OcTree", b"id ColorOcTree"))
        assert "tree type 'ColorOcTree'" in failing(odt_bin, "map", "info", tmp_path / f"color.{ext}")
        (tmp_path / f"res.{ext}").write_bytes(data.replace(b"res 0.05", b"res -1"))
        assert "res" in failing(odt_bin, "map", "info", tmp_path / f"res.{ext}")
        (tmp_path / f"junk.{ext}").write_bytes(data + b"junk")
        assert "unexpected bytes" in failing(odt_bin, "map", "info", tmp_path / f"junk.{ext}")
    (tmp_path / "swapped.bt").write_bytes((tmp_path / "good.ot").read_bytes())
    assert "does not match" in failing(odt_bin, "map", "info", tmp_path / "swapped.bt")
    assert ".bt (OctoMap binary) or .ot" in failing(odt_bin, "map", "info", tmp_path / "good.txt")


def test_bad_point_clouds_and_meshes_are_clear_errors(odt_bin, hpp_meshes, tmp_path):
    short = tmp_path / "short.pcd"
    short.write_bytes(b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 1\n"
                      b"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 10\nDATA binary\n" + b"\0" * 50)
    message = failing(odt_bin, "map", "insert", "--pcd", short, "--out", tmp_path / "x.bt")
    assert "short.pcd" in message and "120" in message
    bad_meshes = {
        "empty.stl": b"solid empty\nendsolid empty\n",
        "nan.obj": b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n",
        "flat.obj": b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        "scene.3ds": b"\0\0\0\0",
    }
    for name, content in bad_meshes.items():
        (tmp_path / name).write_bytes(content)
        params = write_params(tmp_path / "params.yaml", 0.05, {"m": {"file": str(tmp_path / name)}})
        message = failing(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / "x.bt")
        assert name in message, message
    # An open mesh (one triangle) is voxelized, with a warning.
    (tmp_path / "open.obj").write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    params = write_params(tmp_path / "params.yaml", 0.05, {"m": {"file": str(tmp_path / "open.obj")}})
    result = run_odt(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / "open.bt")
    assert "warning" in result.stderr and "open or non-manifold" in result.stderr
    params = write_params(tmp_path / "params.yaml", 0.05, {"m": {"file": str(tmp_path / "open.obj"),
                                                                 "mode": "sampled"}})
    assert "map.cad.m.mode" in failing(odt_bin, "map", "build", "--params-file", params, "--out", tmp_path / "x.bt")
