//! The distance engine against an independent reference carried here (no parry): alternating
//! projections between the cylinder and each cube, stopped by a support-function lower bound
//! (a certificate), over every occupied voxel of the map.

mod common;

use std::collections::HashMap;
use std::ffi::OsStr;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use odt::distance::{CylinderDistance, DistanceQuery, Method, PlacedCylinder, Status};
use odt::map::{Aabb, Key, MapNode, OccupancyMap, OccupancyParams, SearchRegion, Voxel};

/// The reference's certificate: its bounds on a pair's distance are this close.
const REFERENCE_GAP: f64 = 1e-12;

/// The distance between a cylinder and an axis-aligned cube, as certified bounds.
#[derive(Clone, Copy, Debug)]
struct Bounds {
    lower: f64,
    upper: f64,
}

struct Reference<'a> {
    cylinder: &'a PlacedCylinder,
}

impl Reference<'_> {
    fn local(&self, p: &Point3<f64>) -> Point3<f64> {
        self.cylinder.world_from_cylinder.inverse_transform_point(p)
    }

    fn world(&self, p: &Point3<f64>) -> Point3<f64> {
        self.cylinder.world_from_cylinder.transform_point(p)
    }

    /// The nearest point of the solid cylinder, both in world coordinates.
    fn project(&self, p: &Point3<f64>) -> Point3<f64> {
        let (r, h) = (self.cylinder.radius, self.cylinder.half_height);
        let l = self.local(p);
        let radial = (l.x * l.x + l.y * l.y).sqrt();
        let s = if radial > r { r / radial } else { 1.0 };
        self.world(&Point3::new(l.x * s, l.y * s, l.z.clamp(-h, h)))
    }

    /// The largest `n . x` over the cylinder, `n` a unit vector of the world frame.
    fn support(&self, n: &Vector3<f64>) -> f64 {
        let axis = self.cylinder.world_from_cylinder.rotation * Vector3::z();
        let c = self.cylinder.world_from_cylinder.translation.vector;
        let na = n.dot(&axis);
        // The radial part as a norm: sqrt(1 - na^2) cancels to 1e-8 near the axis.
        n.dot(&c)
            + self.cylinder.half_height * na.abs()
            + self.cylinder.radius * (n - axis * na).norm()
    }

    fn pair(&self, voxel: &Voxel) -> Bounds {
        let h = voxel.size / 2.0;
        let lo = voxel.center - Vector3::repeat(h);
        let hi = voxel.center + Vector3::repeat(h);
        let clamp = |p: &Point3<f64>| {
            p.coords
                .zip_zip_map(&lo.coords, &hi.coords, |v, a, b| v.clamp(a, b))
        };
        let mut q = voxel.center;
        let mut lower = 0.0f64;
        let mut upper = f64::INFINITY;
        for _ in 0..2_000_000 {
            let p = self.project(&q);
            q = Point3::from(clamp(&p));
            let d = (q - p).norm();
            upper = upper.min(d);
            if d <= REFERENCE_GAP {
                return Bounds { lower: 0.0, upper };
            }
            let n = (q - p) / d;
            let cube_min = n.dot(&voxel.center.coords) - h * n.abs().sum();
            lower = lower.max(cube_min - self.support(&n));
            if upper - lower <= REFERENCE_GAP {
                break;
            }
        }
        Bounds { lower, upper }
    }

    /// The certified minimum over all voxels, and the voxel attaining the upper bound.
    fn nearest(&self, voxels: &[Voxel]) -> Option<(Bounds, Voxel)> {
        // Cheap certified bound per voxel: the distance from its center to the cylinder minus its
        // half diagonal; voxels are examined in that order until it passes the best upper bound.
        let mut order: Vec<(f64, usize)> = voxels
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let c = v.center;
                (
                    (self.project(&c) - c).norm() - v.size * 3f64.sqrt() / 2.0,
                    i,
                )
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<(Bounds, Voxel)> = None;
        let mut lowest = f64::INFINITY;
        for (cheap, i) in order {
            if best.is_some_and(|(b, _)| cheap > b.upper) {
                break;
            }
            let bounds = self.pair(&voxels[i]);
            lowest = lowest.min(bounds.lower);
            if best.is_none_or(|(b, _)| bounds.upper < b.upper) {
                best = Some((bounds, voxels[i]));
            }
        }
        best.map(|(b, v)| {
            (
                Bounds {
                    lower: lowest.min(b.lower),
                    upper: b.upper,
                },
                v,
            )
        })
    }
}

fn occupied_voxels(map: &OccupancyMap) -> Vec<Voxel> {
    let mut voxels = Vec::new();
    map.for_each_occupied(None, |v| voxels.push(v));
    voxels
}

/// Checks one cylinder's result against the reference; `what` names the case.
fn check(
    what: &str,
    map: &OccupancyMap,
    voxels: &[Voxel],
    cylinder: &PlacedCylinder,
    max_distance: f64,
    result: &CylinderDistance,
) {
    let reference = Reference { cylinder };
    let nearest = reference.nearest(voxels);
    let Some((bounds, _)) = nearest else {
        assert_eq!(result.status, Status::OutOfRange, "{what}: empty map");
        assert_eq!(result.distance, f64::INFINITY, "{what}");
        return;
    };
    assert!(
        bounds.upper - bounds.lower <= 1e-9,
        "{what}: the reference did not settle: {bounds:?}"
    );
    if bounds.lower > max_distance + 1e-9 {
        assert_eq!(result.status, Status::OutOfRange, "{what}: {bounds:?}");
        assert_eq!(result.distance, f64::INFINITY, "{what}");
        assert!(result.closest.is_none() && !result.in_collision, "{what}");
        return;
    }
    if bounds.upper < max_distance - 1e-9 || bounds.upper == 0.0 {
        assert_eq!(result.status, Status::Ok, "{what}: {bounds:?}");
    }
    if result.status != Status::Ok {
        return;
    }
    // Never above the true distance by more than 1e-9 m (rounding), at most 1e-9 m below it.
    let d = result.distance;
    assert!(
        d <= bounds.upper + 1e-9 && d >= bounds.lower - 1e-9,
        "{what}: reported {d}, reference {bounds:?}"
    );
    assert!(d >= 0.0, "{what}");
    if bounds.lower > 1e-9 {
        assert!(!result.in_collision, "{what}: apart by {}", bounds.lower);
    }
    if bounds.upper == 0.0 {
        assert!(
            result.in_collision && d == 0.0,
            "{what}: overlapping, got {d}"
        );
    }
    if result.in_collision {
        assert_eq!(d, 0.0, "{what}");
    }
    // The witnesses: a point of the cylinder, a point of the reported voxel, which is an
    // occupied voxel of the map at the reported distance.
    let closest = result.closest.expect("an OK result has closest points");
    let local = cylinder
        .world_from_cylinder
        .inverse_transform_point(&closest.cylinder_point);
    assert!(
        local.z.abs() <= cylinder.half_height + 1e-9
            && (local.x * local.x + local.y * local.y).sqrt() <= cylinder.radius + 1e-9,
        "{what}: cylinder point {local} is off the cylinder"
    );
    let half = closest.voxel_size / 2.0;
    assert!(
        (closest.obstacle_point - closest.voxel_center).amax() <= half + 1e-9,
        "{what}: obstacle point off its voxel"
    );
    let voxel = voxels
        .iter()
        .find(|v| v.center == closest.voxel_center && v.size == closest.voxel_size)
        .unwrap_or_else(|| panic!("{what}: {:?} is not an occupied voxel", closest));
    assert!(map.is_occupied(voxel.log_odds));
    let gap = (closest.obstacle_point - closest.cylinder_point).norm();
    assert!(
        gap >= d - 1e-9 && gap <= d + 1e-9,
        "{what}: witnesses {gap} apart, reported {d} (in collision: one common point)"
    );
    let own = reference.pair(voxel);
    assert!(
        d >= own.lower - 1e-9 && d <= own.upper + 1e-9,
        "{what}: the reported voxel is at {own:?}, reported {d}"
    );
}

/// Runs both methods and checks them against the reference and against each other.
fn check_all(what: &str, map: &OccupancyMap, cylinders: &[PlacedCylinder], max_distance: f64) {
    let voxels = occupied_voxels(map);
    let placed: Vec<Option<PlacedCylinder>> = cylinders.iter().cloned().map(Some).collect();
    let search = DistanceQuery {
        margin: max_distance,
        method: Method::Search,
    };
    let paper = DistanceQuery {
        margin: max_distance,
        method: Method::BoundingBox,
    };
    let found = search.run(map, &placed);
    let boxed = paper.run(map, &placed);
    let region = paper.paper_box(&placed);
    for (i, cylinder) in cylinders.iter().enumerate() {
        let what = format!("{what}, cylinder {i}, d = {max_distance}");
        check(
            &what,
            map,
            &voxels,
            cylinder,
            max_distance,
            &found.cylinders[i],
        );
        // The paper's method: exact where its box holds the nearest voxel, never below search.
        let (s, b) = (&found.cylinders[i], &boxed.cylinders[i]);
        let effective = |r: &CylinderDistance| match r.status {
            Status::Ok => r.distance,
            _ => f64::INFINITY,
        };
        let in_box = match (&region, &s.closest) {
            (Some(r), Some(c)) => r.contains(&c.voxel_center),
            _ => false,
        };
        let (ds, db) = (effective(s), effective(b));
        if in_box {
            assert!(
                ds == db || (ds - db).abs() <= 1e-9,
                "{what}: search {ds}, bounding_box {db}"
            );
        }
        assert!(
            db >= ds - 1e-9,
            "{what}: bounding_box {db} below search {ds}"
        );
    }
}

/// SplitMix64: reproducible random cases.
struct Random(u64);

impl Random {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.unit()
    }

    /// Log-uniform in [low, high].
    fn scale(&mut self, low: f64, high: f64) -> f64 {
        (low.ln() + (high.ln() - low.ln()) * self.unit()).exp()
    }

    fn rotation(&mut self) -> UnitQuaternion<f64> {
        let axis = Vector3::new(
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
        );
        UnitQuaternion::from_scaled_axis(axis.normalize() * self.range(0.0, std::f64::consts::PI))
    }
}

fn map_at(resolution: f64) -> OccupancyMap {
    OccupancyMap::new(resolution, OccupancyParams::default()).expect("valid resolution")
}

fn key_of(map: &OccupancyMap, x: f64, y: f64, z: f64) -> Key {
    map.grid()
        .key_of_f64(&Point3::new(x, y, z))
        .expect("inside the tree")
}

/// A random structure: scattered cells, slabs, and solid blocks that prune into larger leaves.
fn random_map(random: &mut Random, resolution: f64) -> OccupancyMap {
    let mut map = map_at(resolution);
    let mut keys = Vec::new();
    let extent = 40.0 * resolution;
    for _ in 0..300 {
        let (x, y, z) = (
            random.range(-extent, extent),
            random.range(-extent, extent),
            random.range(-extent, extent),
        );
        keys.push(key_of(&map, x, y, z));
    }
    // A slab (a wall one cell thick) and blocks of 2^3 and 4^3 cells aligned to their size.
    for i in 0..30 {
        for j in 0..30 {
            let base = key_of(
                &map,
                -15.0 * resolution,
                -15.0 * resolution,
                10.0 * resolution,
            );
            keys.push(Key([base.0[0] + i, base.0[1] + j, base.0[2]]));
        }
    }
    for (size, count) in [(2u16, 6), (4u16, 3), (8u16, 1)] {
        for _ in 0..count {
            let corner = key_of(
                &map,
                random.range(-extent, extent),
                random.range(-extent, extent),
                random.range(-extent, extent),
            );
            let aligned = corner.0.map(|k| k - k % size);
            for dx in 0..size {
                for dy in 0..size {
                    for dz in 0..size {
                        keys.push(Key([aligned[0] + dx, aligned[1] + dy, aligned[2] + dz]));
                    }
                }
            }
        }
    }
    keys.sort_by_key(|k| k.0);
    keys.dedup();
    map.insert_hits(keys, false);
    map
}

fn random_cylinder(random: &mut Random, map: &OccupancyMap, voxels: &[Voxel]) -> PlacedCylinder {
    let resolution = map.resolution();
    let radius = random.scale(1e-3, 2.0);
    let half_height = random.scale(1e-3, 3.0);
    let center = match random.next() % 3 {
        // Centerd on an occupied voxel: inside the structure.
        0 => {
            voxels[(random.next() % voxels.len() as u64) as usize]
                .center
                .coords
        }
        _ => {
            let extent = 60.0 * resolution;
            Vector3::new(
                random.range(-extent, extent),
                random.range(-extent, extent),
                random.range(-extent, extent),
            )
        }
    };
    PlacedCylinder {
        radius,
        half_height,
        world_from_cylinder: Isometry3::from_parts(Translation3::from(center), random.rotation()),
    }
}

#[test]
fn random_cylinders_and_maps_match_the_reference_for_every_margin() {
    let mut random = Random(20261213);
    for (case, resolution) in [0.05, 0.02, 0.1, 0.013].into_iter().enumerate() {
        let map = random_map(&mut random, resolution);
        let voxels = occupied_voxels(&map);
        assert!(
            voxels.iter().any(|v| v.depth < 16),
            "the map must hold pruned leaves"
        );
        let cylinders: Vec<PlacedCylinder> = (0..12)
            .map(|_| random_cylinder(&mut random, &map, &voxels))
            .collect();
        for max_distance in [0.0, 0.03, 0.3, 1.0, 100.0] {
            check_all(
                &format!("random map {case} at {resolution} m"),
                &map,
                &cylinders,
                max_distance,
            );
        }
    }
}

#[test]
fn tiny_and_huge_cylinders_near_big_pruned_leaves() {
    let mut map = map_at(0.05);
    // A solid block of 16^3 cells: pruned into one leaf 0.8 m wide.
    let base = key_of(&map, 0.0, 0.0, 0.0);
    let mut keys = Vec::new();
    for dx in 0..16 {
        for dy in 0..16 {
            for dz in 0..16 {
                keys.push(Key([base.0[0] + dx, base.0[1] + dy, base.0[2] + dz]));
            }
        }
    }
    map.insert_hits(keys, false);
    let voxels = occupied_voxels(&map);
    assert_eq!(voxels.len(), 1, "one pruned leaf");
    assert!((voxels[0].size - 0.8).abs() < 1e-12);
    let mut random = Random(7);
    let cylinders: Vec<PlacedCylinder> = (0..40)
        .map(|i| {
            let (radius, half_height) = if i % 2 == 0 {
                (random.scale(1e-4, 1e-2), random.scale(1e-4, 1e-2))
            } else {
                (random.scale(1.0, 5.0), random.scale(1.0, 5.0))
            };
            let center = Vector3::new(
                random.range(-3.0, 4.0),
                random.range(-3.0, 4.0),
                random.range(-3.0, 4.0),
            );
            PlacedCylinder {
                radius,
                half_height,
                world_from_cylinder: Isometry3::from_parts(
                    Translation3::from(center),
                    random.rotation(),
                ),
            }
        })
        .collect();
    for max_distance in [0.0, 0.5, 10.0] {
        check_all("one big leaf", &map, &cylinders, max_distance);
    }
}

/// A floor one cell thick, 4 x 4 m at 0.02 m (40,000 voxels, the top at z = 0.02), across the
/// tree's center, and caps above it: every voxel under a cap lies at the same distance, hundreds
/// of them, as under a robot's base standing over a slab.
#[test]
fn caps_parallel_to_a_wide_floor() {
    let mut map = map_at(0.02);
    let corner = key_of(&map, -2.0 + 0.01, -2.0 + 0.01, 0.01);
    let keys: Vec<Key> = (0..200)
        .flat_map(|dx| (0..200).map(move |dy| (dx, dy)))
        .map(|(dx, dy)| Key([corner.0[0] + dx, corner.0[1] + dy, corner.0[2]]))
        .collect();
    map.insert_hits(keys, false);
    let floor_top = 0.02;
    let mut random = Random(11);
    let mut cylinders = Vec::new();
    for gap in [0.15, 0.02, 0.3, 0.499] {
        for tilt in [0.0, 1e-9, 1e-3] {
            let (radius, half_height) = (random.range(0.05, 0.3), random.range(0.05, 0.5));
            let axis = Vector3::new(tilt, 0.0, 1.0).normalize();
            // The cap's lowest point `gap` above the floor.
            let lowest = half_height * axis.z + radius * tilt.abs() / (1.0 + tilt * tilt).sqrt();
            let center = Vector3::new(
                random.range(-1.0, 1.0),
                random.range(-1.0, 1.0),
                floor_top + gap + lowest,
            );
            cylinders.push(PlacedCylinder {
                radius,
                half_height,
                world_from_cylinder: pose(center, axis),
            });
        }
    }
    check_all("caps over a floor", &map, &cylinders, 0.5);
    // The voxels under a cap tie with the nearest one found: the search runs the narrow phase
    // on a few of them, not on every one of the hundreds, and it opens few nodes, since it
    // bounds each by what it holds two levels down rather than by its cube (which reaches up
    // towards the cap: 61-480 nodes so, 28-150 with the children's cubes, 19-54 two levels
    // down). Each cylinder alone, to count its own.
    let search = DistanceQuery {
        margin: 0.5,
        method: Method::Search,
    };
    for (i, cylinder) in cylinders.iter().enumerate() {
        let report = search.run(&map, &[Some(cylinder.clone())]);
        let under = std::f64::consts::PI * cylinder.radius.powi(2) / (0.02 * 0.02);
        assert!(
            report.voxels_in_region <= 6 && report.nodes_opened <= 80,
            "cylinder {i}: {} narrow-phase pairs and {} nodes opened, about {under:.0} voxels \
             under the cap",
            report.voxels_in_region,
            report.nodes_opened
        );
    }
}

/// How far a leaf's cube may stand out of a box above it, m: a voxel's cube is computed from its
/// center and edge, the search's boxes from the cells' borders, so they may disagree in the last
/// unit of their coordinates (up to some 4e-15 m here), far below what the search's certificate
/// allows (1e-9 m).
const BOX_ROUNDING: f64 = 1e-12;

/// Walks the tree below `node` as a search may, every node read, and collects the occupied
/// leaves it meets; each leaf's cube must lie in the box of every node above it, as it was
/// offered and as it was read.
fn walk_below(
    map: &OccupancyMap,
    region: &SearchRegion,
    node: MapNode,
    boxes: &mut Vec<Aabb>,
    met: &mut Vec<Key>,
) {
    boxes.push(node.occupied);
    if let Some(read) = map.read_children(&node, region) {
        if read.is_leaf {
            let voxel = map.voxel(&read);
            let cube = Aabb::cube(voxel.center, voxel.size);
            for b in boxes.iter() {
                assert!(
                    (0..3).all(|a| b.min[a] - BOX_ROUNDING <= cube.min[a]
                        && cube.max[a] <= b.max[a] + BOX_ROUNDING),
                    "the leaf {cube:?} lies outside the box {b:?} of a node above it"
                );
            }
            met.push(voxel.min_key);
        } else {
            boxes.push(read.occupied);
            map.occupied_children(&read, |child| walk_below(map, region, child, boxes, met));
            boxes.pop();
        }
    }
    boxes.pop();
}

#[test]
fn the_search_meets_every_occupied_leaf_of_its_region_inside_the_boxes_above_it() {
    let mut random = Random(23);
    let mut walks = 0;
    for resolution in [0.02, 0.1] {
        let map = random_map(&mut random, resolution);
        let extent = 45.0 * resolution;
        for _ in 0..40 {
            // Boxes cutting through the scattered cells, the slab and the blocks, as a
            // cylinder's reach does.
            let mut corner = || {
                Point3::new(
                    random.range(-extent, extent),
                    random.range(-extent, extent),
                    random.range(-extent, extent),
                )
            };
            let (a, b) = (corner(), corner());
            let reach = Aabb {
                min: a.inf(&b),
                max: a.sup(&b),
            };
            let mut expected = Vec::new();
            map.for_each_occupied(Some(&reach), |v| expected.push(v.min_key));
            let mut met = Vec::new();
            let region = map.search_region(&reach).expect("inside the tree");
            if let Some(start) = map.occupied_start(&region) {
                walk_below(&map, &region, start, &mut Vec::new(), &mut met);
            }
            expected.sort_by_key(|k| k.0);
            met.sort_by_key(|k| k.0);
            assert_eq!(met, expected, "at {resolution} m in {reach:?}");
            walks += usize::from(!expected.is_empty());
        }
    }
    assert!(walks > 40, "only {walks} boxes held occupied leaves");
}

/// A map with one voxel: the cube [0, 0.1]^3.
fn single_voxel() -> OccupancyMap {
    let mut map = map_at(0.1);
    map.insert_hits([key_of(&map, 0.05, 0.05, 0.05)], false);
    map
}

fn pose(center: Vector3<f64>, axis: Vector3<f64>) -> Isometry3<f64> {
    let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    Isometry3::from_parts(Translation3::from(center), rotation)
}

fn single(cylinder: &PlacedCylinder, max_distance: f64) -> CylinderDistance {
    single_on(&single_voxel(), cylinder, max_distance)
}

#[test]
fn closed_form_cases() {
    let (r, h, g) = (0.03, 0.2, 0.0123);
    let cases = [
        // Side parallel to the top face, axis along x above the cube's middle.
        (
            "side to face",
            PlacedCylinder {
                radius: r,
                half_height: h,
                world_from_cylinder: pose(Vector3::new(0.05, 0.05, 0.1 + g + r), Vector3::x()),
            },
            g,
        ),
        // End cap square on to the corner (0.1, 0.1, 0.1), axis along the diagonal.
        (
            "cap to corner",
            PlacedCylinder {
                radius: r,
                half_height: h,
                world_from_cylinder: pose(
                    Vector3::repeat(0.1) + Vector3::repeat(1.0).normalize() * (g + h),
                    Vector3::repeat(1.0),
                ),
            },
            g,
        ),
        // Bottom rim to the cube's edge x = 0.1, z = 0.1: vertical axis offset by dx beyond the
        // edge, the cap dz above the top face.
        (
            "rim to edge",
            PlacedCylinder {
                radius: r,
                half_height: h,
                world_from_cylinder: pose(
                    Vector3::new(0.1 + r + 0.004, 0.05, 0.1 + 0.007 + h),
                    Vector3::z(),
                ),
            },
            (0.004f64 * 0.004 + 0.007 * 0.007).sqrt(),
        ),
        // Side to a vertical edge, the axis parallel to it on the diagonal.
        (
            "side to edge",
            PlacedCylinder {
                radius: r,
                half_height: 0.02,
                world_from_cylinder: pose(
                    Vector3::new(
                        0.1 + (r + g) / 2f64.sqrt(),
                        0.1 + (r + g) / 2f64.sqrt(),
                        0.05,
                    ),
                    Vector3::z(),
                ),
            },
            g,
        ),
        // The side touching the cube's corner alone (projections converge slowly there: the
        // witnesses must still be one common point).
        (
            "side on corner",
            PlacedCylinder {
                radius: 0.3f64.hypot(0.4),
                half_height: 0.2,
                world_from_cylinder: pose(Vector3::new(-0.3, -0.4, 0.03), Vector3::z()),
            },
            0.0,
        ),
        // The end cap lying on the top face: touching.
        (
            "cap on face",
            PlacedCylinder {
                radius: r,
                half_height: h,
                world_from_cylinder: pose(Vector3::new(0.05, 0.05, 0.1 + h), Vector3::z()),
            },
            0.0,
        ),
    ];
    for (what, cylinder, expected) in cases {
        let result = single(&cylinder, 1.0);
        assert_eq!(result.status, Status::Ok, "{what}");
        assert!(
            (result.distance - expected).abs() <= 1e-9 && result.distance <= expected + 1e-9,
            "{what}: {} instead of {expected}",
            result.distance
        );
        assert_eq!(result.in_collision, expected == 0.0, "{what}");
        let closest = result.closest.expect("closest points");
        assert_eq!(
            closest.voxel_center,
            Point3::new(0.05, 0.05, 0.05),
            "{what}"
        );
        assert!((closest.voxel_size - 0.1).abs() < 1e-15, "{what}");
        check_all(what, &single_voxel(), std::slice::from_ref(&cylinder), 1.0);
        // Just beyond the margin: out of range; at it: in range.
        if expected > 0.0 {
            assert_eq!(
                single(&cylinder, expected * 0.999).status,
                Status::OutOfRange,
                "{what}"
            );
            assert_eq!(
                single(&cylinder, expected * 1.001).status,
                Status::Ok,
                "{what}"
            );
        }
    }
}

#[test]
fn overlapping_and_enclosed_cylinders_are_in_collision() {
    let map = random_map(&mut Random(99), 0.05);
    let voxels = occupied_voxels(&map);
    let cylinders: Vec<PlacedCylinder> = voxels
        .iter()
        .step_by(97)
        .enumerate()
        .map(|(i, v)| PlacedCylinder {
            // Inside a voxel, and through one.
            radius: if i % 2 == 0 { 0.004 } else { 0.3 },
            half_height: if i % 2 == 0 { 0.004 } else { 0.5 },
            world_from_cylinder: Isometry3::from_parts(
                Translation3::from(v.center.coords),
                UnitQuaternion::from_euler_angles(0.3 * i as f64, 0.7, 0.1),
            ),
        })
        .collect();
    let placed: Vec<Option<PlacedCylinder>> = cylinders.iter().cloned().map(Some).collect();
    for method in [Method::Search, Method::BoundingBox] {
        let report = DistanceQuery {
            margin: 0.0,
            method,
        }
        .run(&map, &placed);
        for (i, r) in report.cylinders.iter().enumerate() {
            assert!(
                r.in_collision && r.distance == 0.0 && r.status == Status::Ok,
                "{method:?} {i}: {r:?}"
            );
        }
    }
    check_all("enclosed", &map, &cylinders, 0.0);
}

#[test]
fn empty_maps_unplaced_cylinders_and_free_space() {
    let cylinder = PlacedCylinder {
        radius: 0.1,
        half_height: 0.5,
        world_from_cylinder: Isometry3::identity(),
    };
    let empty = map_at(0.05);
    for method in [Method::Search, Method::BoundingBox] {
        let query = DistanceQuery {
            margin: 1e3,
            method,
        };
        let report = query.run(&empty, &[Some(cylinder.clone()), None]);
        assert_eq!(report.cylinders[0].status, Status::OutOfRange);
        assert_eq!(report.cylinders[0].distance, f64::INFINITY);
        assert_eq!(report.cylinders[1].status, Status::NoPose);
        assert!(report.cylinders[1].distance.is_nan());
        assert!(report.closest().is_none());
    }
    // Free cells (a depth ray through the cylinder) are not obstacles; the ray's end is.
    let mut map = map_at(0.05);
    map.insert_point_cloud(
        &[Point3::new(2.0f32, 0.01, 0.02)],
        Point3::new(-2.0f32, 0.01, 0.02),
        None,
    )
    .expect("a valid cloud");
    let mut free = 0;
    map.for_each_leaf(None, |v| free += usize::from(!map.is_occupied(v.log_odds)));
    assert!(free > 10, "the ray clears cells through the cylinder");
    check_all("free space", &map, std::slice::from_ref(&cylinder), 10.0);
    let report = DistanceQuery {
        margin: 10.0,
        method: Method::Search,
    }
    .run(&map, &[Some(cylinder)]);
    let closest = report.cylinders[0].closest.expect("the hit is in range");
    assert!((closest.voxel_center - Point3::new(2.025, 0.025, 0.025)).norm() < 1e-12);
}

#[test]
fn a_tree_read_from_a_file_is_searched_like_the_one_written() {
    let mut random = Random(5);
    let map = random_map(&mut random, 0.05);
    let voxels = occupied_voxels(&map);
    let dir = tempfile::tempdir().expect("a temporary directory");
    let cylinders: Vec<Option<PlacedCylinder>> = (0..10)
        .map(|_| Some(random_cylinder(&mut random, &map, &voxels)))
        .collect();
    let query = DistanceQuery {
        margin: 1.0,
        method: Method::Search,
    };
    let expected = query.run(&map, &cylinders);
    for name in ["map.bt", "map.ot"] {
        let path = dir.path().join(name);
        map.write_file(&path).expect("written");
        let read = OccupancyMap::read_file(&path, OccupancyParams::default()).expect("read");
        let got = query.run(&read, &cylinders);
        let by_status: HashMap<usize, (Status, f64)> = got
            .cylinders
            .iter()
            .enumerate()
            .map(|(i, c)| (i, (c.status, c.distance)))
            .collect();
        assert!(
            expected.cylinders.iter().any(|c| c.status == Status::Ok),
            "some cylinder must be in range"
        );
        for (i, c) in expected.cylinders.iter().enumerate() {
            let (status, distance) = by_status[&i];
            assert_eq!(status, c.status, "{name} {i}");
            if status == Status::Ok {
                assert!((distance - c.distance).abs() <= 1e-12, "{name} {i}");
            }
        }
    }
}

/// `odt query --json` on the shipped configuration: the fields of `odt_msgs/DistanceArray`, each
/// cylinder's distance checked against the reference on the map and poses the library makes of
/// the same params file.
#[test]
fn query_prints_the_distance_array_of_the_shipped_cell() {
    use odt::config::{Config, Parameters, NODE_NAME};
    use serde_json::Value;

    let root = common::repo();
    let params = root.join("config/params.yaml");
    let joints = [
        ("joint_1", 0.1),
        ("joint_2", 0.05),
        ("joint_3", 0.6),
        ("joint_4", 0.2),
        ("joint_5", 0.8),
    ];
    let given: Vec<String> = joints.iter().map(|(j, v)| format!("{j}={v}")).collect();
    let run = |extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["query".as_ref(), "--params-file".as_ref()];
        args.push(params.as_os_str());
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        args.push("--json".as_ref());
        serde_json::from_slice::<Value>(&common::run_ok(common::ODT, &args).stdout).expect("JSON")
    };
    // joint_6 is not given: the flange (moved by it) has no pose.
    let json = run(&["--joints", &given.join(",")]);

    let mut parameters = Parameters::default();
    parameters.read_file(&params, NODE_NAME).expect("params");
    let config = Config::from_parameters(parameters).expect("config");
    let robot = config.robots.model().expect("robot");
    let (map, _) = OccupancyMap::from_config(&config.map, &mut |_, _, _| {}).expect("map");
    let voxels = occupied_voxels(&map);
    let mut positions = robot.unknown_positions();
    robot
        .set_positions(&mut positions, joints.iter().copied())
        .expect("joints");
    let placed = PlacedCylinder::place_all(robot.cylinders(), &robot.place(&positions));
    let max_distance = config.distance.margin;

    assert_eq!(json["header"]["frame_id"], "world");
    assert_eq!(json["max_distance"], max_distance);
    assert_eq!(json["map_revision"], 1);
    assert!(json["latency"].as_f64().is_some_and(|l| l >= 0.0));
    let entries = json["cylinders"].as_array().expect("cylinders");
    assert_eq!(entries.len(), robot.cylinders().len());
    let as_point = |v: &Value| -> Option<Point3<f64>> {
        let a = v.as_array()?;
        Some(Point3::new(a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?))
    };
    let mut ok = Vec::new();
    for ((entry, cylinder), placed) in entries.iter().zip(robot.cylinders()).zip(&placed) {
        assert_eq!(entry["cylinder"], cylinder.name.as_str());
        assert_eq!(entry["link"], cylinder.link.as_str());
        let status = entry["status"].as_u64().expect("status");
        let Some(placed) = placed else {
            assert_eq!(status, Status::NoPose as u64, "{}", cylinder.name);
            assert!(entry["distance"].is_null() && entry["voxel_size"].is_null());
            assert!(as_point(&entry["cylinder_point"]).is_none());
            continue;
        };
        let result = CylinderDistance {
            status: match status {
                0 => Status::Ok,
                1 => Status::OutOfRange,
                other => panic!("{}: status {other}", cylinder.name),
            },
            distance: entry["distance"].as_f64().unwrap_or(f64::INFINITY),
            in_collision: entry["in_collision"].as_bool().expect("in_collision"),
            closest: as_point(&entry["cylinder_point"]).map(|cylinder_point| {
                odt::distance::ClosestPair {
                    cylinder_point,
                    obstacle_point: as_point(&entry["obstacle_point"]).expect("obstacle point"),
                    voxel_center: as_point(&entry["voxel_center"]).expect("voxel center"),
                    voxel_size: entry["voxel_size"].as_f64().expect("voxel size"),
                }
            }),
        };
        check(&cylinder.name, &map, &voxels, placed, max_distance, &result);
        if result.status == Status::Ok {
            ok.push((result.distance, cylinder.name.clone()));
        }
    }
    assert!(
        ok.len() >= 2,
        "the configuration brings cylinders near the cell"
    );
    assert!(
        ok.len() < placed.iter().flatten().count(),
        "and leaves some out of range"
    );
    let (min, closest) = ok
        .iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .cloned()
        .expect("an OK cylinder");
    assert_eq!(json["min_distance"].as_f64(), Some(min));
    assert_eq!(json["closest_cylinder"], closest.as_str());
    assert!(json["voxels_in_region"].as_u64().is_some_and(|n| n > 0));

    // The paper's method gives the same distances here (its box holds every nearest voxel).
    let paper = run(&[
        "--joints",
        &given.join(","),
        "-p",
        "distance.method:=bounding_box",
    ]);
    for (a, b) in entries
        .iter()
        .zip(paper["cylinders"].as_array().expect("cylinders"))
    {
        assert_eq!(a["status"], b["status"]);
        if let (Some(x), Some(y)) = (a["distance"].as_f64(), b["distance"].as_f64()) {
            assert!((x - y).abs() <= 1e-9, "{} vs {}", a, b);
        }
    }
}

/// `odt-dev bench` on a small scenario written here: the JSON shape benchmarks rely on, and each
/// cylinder's result against the reference on the map built as the peer builds it.
#[test]
fn bench_reports_both_methods_on_a_scenario() {
    use serde_json::Value;
    use std::fmt::Write as _;

    let dir = tempfile::tempdir().expect("a temporary directory");
    let scenario = dir.path().join("wall.scn");
    // A wall x in [0, 1], z in [0, 1] at y = 0.3, sampled every 1 cm; two configurations.
    let mut cad = Vec::new();
    for i in 0..=100 {
        for k in 0..=100 {
            cad.push(Point3::new(
                0.00314 + i as f64 * 0.01,
                0.30159,
                0.00265 + k as f64 * 0.01,
            ));
        }
    }
    let configs = [
        (
            "near",
            [(0.05, 0.3, [0.5, 0.1, 0.5]), (0.03, 0.1, [0.2, 0.0, 0.9])],
        ),
        (
            "far",
            [(0.05, 0.3, [0.5, -0.5, 0.5]), (0.03, 0.1, [0.2, -1.5, 0.9])],
        ),
    ];
    let mut text = String::from("odt_scenario 1\nname wall\nresolutions 0.05 0.02\nmargin 0.5\n");
    text.push_str("spacing 0.01\nbeams 0\nconfigs 2\n");
    for (name, cylinders) in &configs {
        writeln!(text, "config {name} {}", cylinders.len()).expect("text");
        for (r, h, [x, y, z]) in cylinders {
            // Tilted by 30 degrees about x: w x y z.
            let (w, qx) = ((15f64).to_radians().cos(), (15f64).to_radians().sin());
            writeln!(
                text,
                "c {r:.6} {h:.6} {w:.9} {qx:.9} 0 0 {x:.6} {y:.6} {z:.6}"
            )
            .expect("text");
        }
    }
    writeln!(text, "cad_points {}", cad.len()).expect("text");
    for p in &cad {
        writeln!(text, "{:.5} {:.5} {:.5}", p.x, p.y, p.z).expect("text");
    }
    text.push_str("end\n");
    std::fs::write(&scenario, text).expect("written");
    let out = dir.path().join("bench.json");
    let mut args: Vec<&std::ffi::OsStr> = [
        "bench",
        "--resolution",
        "0.05",
        "--reps",
        "2",
        "--steps",
        "3",
        "--scenario",
    ]
    .iter()
    .map(std::ffi::OsStr::new)
    .collect();
    args.extend([
        scenario.as_os_str(),
        std::ffi::OsStr::new("--json"),
        out.as_os_str(),
    ]);
    common::run_ok(common::ODT_DEV, &args);
    let json: Value =
        serde_json::from_slice(&std::fs::read(&out).expect("the JSON file")).expect("JSON");
    let resolutions = json["resolutions"].as_array().expect("resolutions");
    assert_eq!(resolutions.len(), 1);
    let at = &resolutions[0];
    assert_eq!(at["res"], 0.05);

    let points: Vec<Point3<f32>> = cad
        .iter()
        .map(|p| Point3::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let mut map = map_at(0.05);
    map.insert_point_hits(&points, false);
    let voxels = occupied_voxels(&map);
    assert_eq!(at["occupied_leaves"].as_u64(), Some(voxels.len() as u64));
    let reported = at["configs"].as_array().expect("configs");
    assert_eq!(reported.len(), 2);
    for ((name, cylinders), entry) in configs.iter().zip(reported) {
        assert_eq!(entry["name"], *name);
        for key in ["t_search_ms", "t_search_warm_ms", "t_bounding_box_ms"] {
            assert!(entry[key].as_f64().is_some_and(|t| t > 0.0), "{key}");
        }
        assert!(entry["voxels_in_box"].as_u64().is_some());
        let results = entry["cylinders"].as_array().expect("cylinders");
        assert_eq!(results.len(), cylinders.len());
        for ((r, h, [x, y, z]), result) in cylinders.iter().zip(results) {
            let half = 15f64.to_radians();
            let cylinder = PlacedCylinder {
                radius: *r,
                half_height: *h,
                world_from_cylinder: Isometry3::from_parts(
                    Translation3::new(*x, *y, *z),
                    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        half.cos(),
                        half.sin(),
                        0.0,
                        0.0,
                    )),
                ),
            };
            let bounds = Reference {
                cylinder: &cylinder,
            }
            .nearest(&voxels)
            .expect("voxels")
            .0;
            match result["status"].as_str() {
                Some("OK") => {
                    let d = result["distance"].as_f64().expect("distance");
                    assert!(
                        d <= bounds.upper + 1e-9 && d >= bounds.lower - 1e-6,
                        "{name}"
                    );
                    assert_eq!(result["voxel_size"], 0.05);
                    assert_eq!(result["voxel_center"].as_array().map(Vec::len), Some(3));
                }
                Some("OUT_OF_RANGE") => {
                    assert!(bounds.lower > 0.5, "{name}: {bounds:?}");
                    assert!(result["distance"].is_null());
                }
                other => panic!("{name}: status {other:?}"),
            }
        }
    }
    let trajectory = &at["trajectory"];
    assert_eq!(trajectory["steps"], 6);
    for key in [
        "t_search_p50_ms",
        "t_search_p99_ms",
        "t_bounding_box_p50_ms",
        "t_bounding_box_p99_ms",
    ] {
        assert!(trajectory[key].as_f64().is_some_and(|t| t > 0.0), "{key}");
    }
}

#[test]
fn bad_distance_parameters_are_named() {
    let root = common::repo();
    for (assignment, expected) in [
        (
            "distance.method:=nearest",
            "'nearest' is not one of search, bounding_box",
        ),
        ("distance.max_distance:=-1.0", "distance.max_distance"),
        (
            "distance.max_distnce:=1.0",
            "did you mean 'distance.max_distance'",
        ),
    ] {
        let params_file = root.join("config/params.yaml");
        let args = [
            OsStr::new("query"),
            OsStr::new("--joints"),
            OsStr::new("joint_1=0"),
            OsStr::new("-p"),
            OsStr::new(assignment),
            OsStr::new("--params-file"),
            params_file.as_os_str(),
        ];
        let output = common::run(common::ODT, &args);
        let stderr = common::stderr(&output);
        assert_eq!(output.status.code(), Some(1), "{assignment}: {stderr}");
        assert!(stderr.contains(expected), "{assignment}: {stderr}");
    }
}

/// A `.ot` file saved after lazy updates can hold an inner node below its children; read back,
/// such a node is raised to them, so the search still finds every occupied leaf below it.
/// An `.ot` file of one occupied cell whose root's log-odds is replaced by `root`; the file and
/// the byte where that value starts.
fn ot_file_with_root(dir: &std::path::Path, name: &str, root: f32) -> (std::path::PathBuf, usize) {
    let mut map = map_at(0.05);
    map.insert_hits([key_of(&map, 1.0, 0.0, 0.0)], false);
    let path = dir.join(name);
    map.write_file(&path).expect("written");
    let mut bytes = std::fs::read(&path).expect("read");
    // The tree data follows the header's "data" line; the root's float log-odds comes first.
    let at = bytes
        .windows(5)
        .position(|w| w == b"data\n")
        .expect("a data line")
        + 5;
    bytes[at..at + 4].copy_from_slice(&root.to_le_bytes());
    std::fs::write(&path, &bytes).expect("written");
    (path, at)
}

#[test]
fn a_stale_inner_value_in_an_ot_file_hides_no_voxel() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (path, _) = ot_file_with_root(dir.path(), "stale.ot", -2.0);
    let read = OccupancyMap::read_file(&path, OccupancyParams::default()).expect("read");
    let cylinder = PlacedCylinder {
        radius: 0.1,
        half_height: 0.1,
        world_from_cylinder: Isometry3::identity(),
    };
    let result = DistanceQuery {
        margin: 2.0,
        method: Method::Search,
    }
    .run(&read, &[Some(cylinder.clone())])
    .cylinders[0];
    assert_eq!(result.status, Status::Ok);
    check(
        "stale root",
        &read,
        &occupied_voxels(&read),
        &cylinder,
        2.0,
        &result,
    );
}

/// A voxel at exactly the margin is in range: below a region edge on a cell boundary, and at a
/// margin equal to the distance.
#[test]
fn a_voxel_at_exactly_the_margin_is_in_range() {
    let mut map = map_at(0.05);
    // The cell z in [-0.05, 0): its top face is the plane z = 0.
    map.insert_hits([key_of(&map, 0.01, 0.01, -0.01)], false);
    for (z, margin) in [(0.5, 0.0), (0.75, 0.25)] {
        let cylinder = PlacedCylinder {
            radius: 0.1,
            half_height: 0.5,
            world_from_cylinder: Isometry3::translation(0.0, 0.0, z),
        };
        let query = |method| {
            DistanceQuery { margin, method }
                .run(&map, &[Some(cylinder.clone())])
                .cylinders[0]
        };
        let result = query(Method::Search);
        assert_eq!(result.status, Status::Ok, "at margin {margin}");
        assert!((result.distance - margin).abs() <= 1e-12, "{result:?}");
        assert_eq!(result.in_collision, margin == 0.0);
        // The paper's method keeps only voxels whose centers lie in its box: it misses this one.
        assert_eq!(query(Method::BoundingBox).status, Status::OutOfRange);
    }
}

#[test]
fn non_finite_log_odds_in_an_ot_file_are_an_error() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (path, at) = ot_file_with_root(dir.path(), "nan.ot", f32::NAN);
    let error = OccupancyMap::read_file(&path, OccupancyParams::default())
        .expect_err("a NaN log-odds is corrupt data")
        .to_string();
    assert!(
        error.contains("nan.ot") && error.contains(&format!("byte {at}")),
        "{error}"
    );
}

/// The shipped arm with its flange touching the cell's structure at a voxel's corner (found by the
/// node's wire tests): projections alone stop 1e-6 m short there, the witnesses must still meet.
#[test]
fn the_shipped_flange_touching_a_corner_has_one_common_witness() {
    use odt::config::{Config, Parameters, NODE_NAME};

    let root = common::repo();
    let mut parameters = Parameters::default();
    parameters
        .read_file(&root.join("config/params.yaml"), NODE_NAME)
        .expect("params");
    let config = Config::from_parameters(parameters).expect("config");
    let robot = config.robots.model().expect("robot");
    let (map, _) = OccupancyMap::from_config(&config.map, &mut |_, _, _| {}).expect("map");
    let mut positions = robot.unknown_positions();
    let joints = [-0.4, 0.05, 0.6, 0.2, 0.8, 0.0];
    let named: Vec<(String, f64)> = joints
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("joint_{}", i + 1), *v))
        .collect();
    robot
        .set_positions(&mut positions, named.iter().map(|(n, v)| (n.as_str(), *v)))
        .expect("joints");
    let placed: Vec<PlacedCylinder> =
        PlacedCylinder::place_all(robot.cylinders(), &robot.place(&positions))
            .into_iter()
            .map(|c| c.expect("every joint is given"))
            .collect();
    let flange = placed.last().expect("the flange").clone();
    let result = single_on(&map, &flange, config.distance.margin);
    assert!(
        result.in_collision,
        "the flange touches the structure: {result:?}"
    );
    check_all(
        "shipped flange on a corner",
        &map,
        &placed,
        config.distance.margin,
    );
}

fn single_on(map: &OccupancyMap, cylinder: &PlacedCylinder, max_distance: f64) -> CylinderDistance {
    let query = DistanceQuery {
        margin: max_distance,
        method: Method::Search,
    };
    query.run(map, &[Some(cylinder.clone())]).cylinders[0]
}

#[test]
fn distances_by_class_split_the_nearest_between_structure_and_sensed_cells() {
    let mut random = Random(20261218);
    let structure = random_map(&mut random, 0.05);
    let sensed = random_map(&mut random, 0.05);
    // One map holding both: each cell from the map it came from.
    let mut map = map_at(0.05);
    let keys = |m: &OccupancyMap| {
        let mut keys = Vec::new();
        m.for_each_occupied(None, |v| {
            let side = 1u16 << (16 - v.depth);
            for i in 0..u32::from(side).pow(3) {
                let i = i as u16;
                keys.push(Key([
                    v.min_key.0[0] + i % side,
                    v.min_key.0[1] + i / side % side,
                    v.min_key.0[2] + i / side / side,
                ]));
            }
        });
        keys
    };
    map.insert_hits(keys(&structure), true);
    map.insert_hits(keys(&sensed), false);
    let voxels = occupied_voxels(&map);
    let cylinders: Vec<Option<PlacedCylinder>> = (0..12)
        .map(|_| Some(random_cylinder(&mut random, &map, &voxels)))
        .chain([None])
        .collect();
    for method in [Method::Search, Method::BoundingBox] {
        let query = DistanceQuery {
            margin: 0.3,
            method,
        };
        let all = query.run(&map, &cylinders);
        let (nearest, classes) = query.run_by_class(&map, &cylinders);
        let (by_structure, by_sensed) = (classes.structure.unwrap(), classes.sensed.unwrap());
        for (i, whole) in all.cylinders.iter().enumerate() {
            let (a, b) = (&by_structure.cylinders[i], &by_sensed.cylinders[i]);
            assert_eq!(nearest.cylinders[i].status, whole.status, "{method:?} {i}");
            if whole.status == Status::NoPose {
                assert_eq!((a.status, b.status), (Status::NoPose, Status::NoPose));
                continue;
            }
            // Every voxel is of one class at least: the nearer class is the nearest voxel.
            assert_eq!(a.distance.min(b.distance), whole.distance, "{method:?} {i}");
            assert_eq!(
                nearest.cylinders[i].distance.to_bits(),
                whole.distance.to_bits()
            );
        }
        assert!(by_structure
            .cylinders
            .iter()
            .zip(&by_sensed.cylinders)
            .any(|(a, b)| a.distance != b.distance));
    }
}
