//! The map's tree against a cell-by-cell reference: batched updates, pruning, box queries, box
//! clearing and files. (Agreement with the real OctoMap is tested in tests/python/test_map.py.)

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Point3, Vector3};
use odt::map::{Aabb, Key, MapFormat, OccupancyMap, OccupancyParams, Voxel, TREE_DEPTH};

/// A tiny deterministic generator for the test's inputs.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// Every full-depth cell of every known leaf, with the leaf's value.
fn cells_of(map: &OccupancyMap) -> BTreeMap<Key, f32> {
    let mut cells = BTreeMap::new();
    map.for_each_leaf(None, |v: Voxel| {
        let n = 1u16 << (TREE_DEPTH - v.depth);
        for dx in 0..n {
            for dy in 0..n {
                for dz in 0..n {
                    let k = v.min_key.0;
                    cells.insert(Key([k[0] + dx, k[1] + dy, k[2] + dz]), v.log_odds);
                }
            }
        }
    });
    cells
}

/// No eight sibling leaves of equal value are left unpruned.
fn assert_pruned(map: &OccupancyMap) {
    let mut siblings: HashMap<([u16; 3], u8), Vec<f32>> = HashMap::new();
    map.for_each_leaf(None, |v| {
        let shift = TREE_DEPTH - v.depth + 1;
        let parent = v.min_key.0.map(|k| (k >> shift) << shift);
        siblings
            .entry((parent, v.depth))
            .or_default()
            .push(v.log_odds);
    });
    for ((parent, depth), values) in siblings {
        assert!(
            !(values.len() == 8 && values.iter().all(|v| *v == values[0])),
            "eight equal leaves at depth {depth} under {parent:?} are not pruned"
        );
    }
}

fn random_keys(rng: &mut Lcg, count: usize, base: u16, span: u64) -> Vec<Key> {
    (0..count)
        .map(|_| {
            Key([
                base + rng.below(span) as u16,
                base + rng.below(span) as u16,
                base + rng.below(span) as u16,
            ])
        })
        .collect()
}

#[test]
fn batched_hits_equal_one_update_per_hit_cell_by_cell() {
    let mut map = OccupancyMap::new(0.1, OccupancyParams::default()).unwrap();
    let model = *map.model();
    let mut reference: BTreeMap<Key, f32> = BTreeMap::new();
    let mut rng = Lcg(11);
    for batch in 0..30 {
        // Dense batches in a small region fill whole blocks (and prune them); sparse ones
        // elsewhere split pruned blocks again.
        let keys = if batch % 3 == 0 {
            random_keys(&mut rng, 4000, 32760, 16)
        } else {
            random_keys(&mut rng, 300, 32700 + (batch as u16) * 5, 40)
        };
        // OctoMap's updateNode, one hit at a time: a new cell takes the hit whole, an existing
        // one is skipped at the upper clamp.
        for key in &keys {
            let value = match reference.get(key) {
                None => model.add(0.0, model.hit),
                Some(v) => model.update(*v, model.hit),
            };
            reference.insert(*key, value);
        }
        map.insert_hits(keys, false);
        assert_eq!(cells_of(&map), reference, "after batch {batch}");
        assert_pruned(&map);
    }
    let stats = map.stats();
    assert_eq!(stats.occupied_leaves, {
        let mut n = 0;
        map.for_each_occupied(None, |_| n += 1);
        n
    });
    // Pruning merged blocks: fewer leaves than cells.
    assert!(stats.leaves < reference.len());
}

#[test]
fn clearing_a_box_makes_exactly_its_cells_unknown() {
    let mut map = OccupancyMap::new(0.05, OccupancyParams::default()).unwrap();
    let mut rng = Lcg(5);
    map.insert_hits(random_keys(&mut rng, 20_000, 32750, 40), true);
    let before = cells_of(&map);
    let region = Aabb {
        min: Point3::new(-0.33, -0.21, -0.5),
        max: Point3::new(0.12, 0.4, 0.07),
    };
    let grid = *map.grid();
    let inside = |k: &Key| {
        (0..3).all(|a| {
            let c = grid.axis_center(k.0[a]);
            region.min[a] <= c && c <= region.max[a]
        })
    };
    map.clear_box(&region);
    let expected: BTreeMap<Key, f32> = before
        .iter()
        .filter(|(k, _)| !inside(k))
        .map(|(k, v)| (*k, *v))
        .collect();
    assert!(expected.len() < before.len() && !expected.is_empty());
    assert_eq!(cells_of(&map), expected);
    assert_pruned(&map);
    // Static marks go with the cells.
    assert!(before
        .keys()
        .filter(|k| inside(k))
        .all(|k| !map.is_static(*k)));
    assert!(expected.keys().all(|k| map.is_static(*k)));
    // A box on one cell's faces clears that cell and none of its neighbours.
    let key = *expected.keys().next().unwrap();
    let lower = Point3::new(
        grid.axis_lower(key.0[0]),
        grid.axis_lower(key.0[1]),
        grid.axis_lower(key.0[2]),
    );
    let before = cells_of(&map);
    map.clear_box(&Aabb {
        min: lower,
        max: lower + Vector3::repeat(0.05),
    });
    let after = cells_of(&map);
    assert_eq!(before.len() - after.len(), 1);
    assert!(!after.contains_key(&key));
    map.reset();
    assert_eq!(map.stats().leaves, 0);
}

#[test]
fn box_queries_visit_every_occupied_leaf_that_overlaps_and_no_other() {
    let mut map = OccupancyMap::new(0.02, OccupancyParams::default()).unwrap();
    let mut rng = Lcg(9);
    map.insert_hits(random_keys(&mut rng, 30_000, 32740, 64), false);
    let mut all = Vec::new();
    map.for_each_occupied(None, |v| all.push(v));
    for _ in 0..50 {
        let c = Point3::new(
            (rng.below(2000) as f64 - 1000.0) / 1000.0,
            (rng.below(2000) as f64 - 1000.0) / 1000.0,
            (rng.below(2000) as f64 - 1000.0) / 1000.0,
        );
        let half = Vector3::new(
            rng.below(300) as f64 / 1000.0,
            rng.below(300) as f64 / 1000.0,
            rng.below(300) as f64 / 1000.0,
        );
        let region = Aabb {
            min: c - half,
            max: c + half,
        };
        let mut found = Vec::new();
        map.for_each_occupied(Some(&region), |v| found.push(v.min_key));
        // A leaf overlaps the box when the cells it spans meet the box's cells.
        let grid = *map.grid();
        let lo = grid.key_of_f64(&region.min).unwrap();
        let hi = grid.key_of_f64(&region.max).unwrap();
        let expected: Vec<Key> = all
            .iter()
            .filter(|v| {
                let n = 1u32 << (TREE_DEPTH - v.depth);
                (0..3).all(|a| {
                    let first = u32::from(v.min_key.0[a]);
                    first + n > u32::from(lo.0[a]) && first <= u32::from(hi.0[a])
                })
            })
            .map(|v| v.min_key)
            .collect();
        assert_eq!(found, expected);
    }
}

#[test]
fn files_round_trip_and_damaged_files_are_errors_not_panics() {
    let mut map = OccupancyMap::new(0.05, OccupancyParams::default()).unwrap();
    let mut rng = Lcg(3);
    map.insert_hits(random_keys(&mut rng, 2_000, 32760, 20), false);
    let params = OccupancyParams::default();
    for format in [MapFormat::Full, MapFormat::Binary] {
        let bytes = map.to_bytes(format);
        let back = OccupancyMap::from_bytes(&bytes, format, params).unwrap();
        assert_eq!(back.to_bytes(format), bytes);
        if format == MapFormat::Full {
            assert_eq!(cells_of(&back), cells_of(&map));
        }
        let data = bytes.windows(5).position(|w| w == b"data\n").unwrap() + 5;
        for cut in data..bytes.len() {
            assert!(OccupancyMap::from_bytes(&bytes[..cut], format, params).is_err());
        }
        for i in 0..2000 {
            let mut damaged = bytes.clone();
            let at = data + (rng.below((bytes.len() - data) as u64) as usize);
            damaged[at] ^= 1 << (i % 8);
            // Any outcome but a panic: a flipped bit may still be a valid tree.
            let _ = OccupancyMap::from_bytes(&damaged, format, params);
        }
    }
    // A .bt file keeps occupancy only: its leaves come back at the clamping values.
    let back =
        OccupancyMap::from_bytes(&map.to_bytes(MapFormat::Binary), MapFormat::Binary, params)
            .unwrap();
    let model = *map.model();
    for (key, value) in cells_of(&back) {
        let original = cells_of(&map)[&key];
        assert_eq!(model.is_occupied(value), model.is_occupied(original));
        assert!(value == model.clamp_max || value == model.clamp_min);
    }
}

#[test]
fn stats_agree_with_the_leaves() {
    let mut map = OccupancyMap::new(0.1, OccupancyParams::default()).unwrap();
    let mut rng = Lcg(21);
    map.insert_hits(random_keys(&mut rng, 5_000, 32700, 100), false);
    let stats = map.stats();
    let mut lo = Point3::new(f64::MAX, f64::MAX, f64::MAX);
    let mut hi = Point3::new(f64::MIN, f64::MIN, f64::MIN);
    let mut leaves = 0;
    map.for_each_leaf(None, |v| {
        leaves += 1;
        lo = lo.inf(&v.bounds().min);
        hi = hi.sup(&v.bounds().max);
    });
    assert_eq!(stats.leaves, leaves);
    let bounds = stats.known_bounds.unwrap();
    assert!((bounds.min - lo).norm() < 1e-12 && (bounds.max - hi).norm() < 1e-12);
    // Below OctoMap's 16 bytes per node plus 64 per inner node.
    assert!(stats.bytes_used < 16 * stats.nodes + 64 * (stats.nodes - stats.leaves));
}

#[test]
fn a_box_through_cell_centers_clears_exactly_those_cells() {
    // Boxes whose faces pass exactly through cell centers, where dividing by the resolution
    // rounds either way: the cells centered on the faces are inside.
    let mut map = OccupancyMap::new(0.05, OccupancyParams::default()).unwrap();
    let keys: Vec<Key> = (0..200u16)
        .map(|i| Key([32668 + i, 32768, 32768]))
        .collect();
    map.insert_hits(keys.clone(), false);
    let grid = *map.grid();
    for (i, key) in keys.iter().enumerate() {
        let c = Point3::new(
            grid.axis_center(key.0[0]),
            grid.axis_center(key.0[1]),
            grid.axis_center(key.0[2]),
        );
        let before = cells_of(&map).len();
        map.clear_box(&Aabb { min: c, max: c });
        let after = cells_of(&map);
        assert_eq!(before - after.len(), 1, "cell {i}");
        assert!(!after.contains_key(key));
    }
}

#[test]
fn a_ray_without_direction_is_skipped_and_counted_its_hit_kept() {
    // The input that made `odt map insert` walk forever: one point 1e-30 m from the origin,
    // across the corner of four cells. Its squared length underflows in float, so OctoMap's walk
    // never ends (octomap-python's insertPointCloud crashes on it).
    let mut map = OccupancyMap::new(0.1, OccupancyParams::default()).expect("a valid resolution");
    let end = Point3::new(-1e-30f32, -1e-30, 0.0);
    let report = map
        .insert_point_cloud(
            &[end, Point3::new(0.55, 0.05, 0.05)],
            Point3::origin(),
            None,
        )
        .expect("a valid cloud");
    assert_eq!(report.degenerate_rays, 1);
    let cells = cells_of(&map);
    let hit = map.grid().key_of(&end).expect("inside the tree");
    assert!(
        map.is_occupied(cells[&hit]),
        "the point's own cell is a hit"
    );
    // The other ray is walked as ever: the origin's cell and the four after it are free.
    let free: Vec<Key> = cells
        .iter()
        .filter(|&(_, &value)| !map.is_occupied(value))
        .map(|(&key, _)| key)
        .collect();
    assert_eq!(free.len(), 5, "{free:?}");
}

#[test]
fn an_occupied_leaf_is_structure_or_sensed_as_its_cells_are_and_a_pruned_mix_is_both() {
    let mut map = OccupancyMap::new(0.05, OccupancyParams::default()).unwrap();
    // Whole aligned blocks of 8^3 cells (pruned into one leaf each: one hit per cell): of
    // structure, of a sensor's, and half of each; and single cells of both around them.
    let block =
        |x: u16| (0..512u16).map(move |i| Key([x + i % 8, 32768 + i / 8 % 8, 32768 + i / 64]));
    let mut structure: Vec<Key> = block(32768).collect();
    let mut sensed: Vec<Key> = block(32776).collect();
    let (low, high): (Vec<Key>, Vec<Key>) = block(32784).partition(|k| k.0[2] < 32772);
    structure.extend(low);
    sensed.extend(high);
    let mut rng = Lcg(11);
    structure.extend(random_keys(&mut rng, 300, 32800, 30));
    sensed.extend(random_keys(&mut rng, 300, 32800, 30));
    map.insert_hits(structure.iter().copied(), true);
    map.insert_hits(sensed.iter().copied(), false);
    let marked: std::collections::HashSet<Key> = structure.into_iter().collect();
    let mut leaves = Vec::new();
    map.for_each_occupied(None, |v| leaves.push(v));
    let mut both = 0;
    for v in &leaves {
        let side = 1u32 << (TREE_DEPTH - v.depth);
        let cells: Vec<Key> = (0..side.pow(3))
            .map(|i| {
                let at = |axis: usize, k: u32| v.min_key.0[axis] + k as u16;
                Key([
                    at(0, i % side),
                    at(1, i / side % side),
                    at(2, i / side / side),
                ])
            })
            .collect();
        let expected = odt::map::VoxelSources {
            structure: cells.iter().any(|k| marked.contains(k)),
            sensed: cells.iter().any(|k| !marked.contains(k)),
        };
        assert_eq!(map.voxel_sources(v), expected, "{v:?}");
        both += usize::from(expected.structure && expected.sensed);
    }
    assert!(leaves.iter().filter(|v| v.depth == TREE_DEPTH - 3).count() >= 3);
    assert!(both >= 1, "the half-and-half block is one leaf of both");
    assert!(map.has_structure() && map.has_sensed());
}

/// Per occupied leaf (its lowest cell and depth): where its cells came from (structure, sensed).
fn sources_of(map: &OccupancyMap) -> Vec<((Key, u8), bool, bool)> {
    let mut sources = Vec::new();
    map.for_each_occupied(None, |v| {
        let s = map.voxel_sources(&v);
        sources.push(((v.min_key, v.depth), s.structure, s.sensed));
    });
    sources
}

#[test]
fn snapshots_keep_their_cells_while_the_map_goes_on_and_the_map_ends_as_if_never_copied() {
    // Clouds from moving origins into one map with structure that rays may clear, a snapshot
    // after each, handed back two clouds later as the node's threads do (one of them still held
    // by a save), and a box cleared on the way; the same into a map never copied is the
    // reference.
    let params = OccupancyParams::default();
    let mut map = OccupancyMap::new(0.05, params).unwrap();
    let mut reference = OccupancyMap::new(0.05, params).unwrap();
    for (target, seed) in [(&mut map, 8), (&mut reference, 8)] {
        target.insert_hits(random_keys(&mut Lcg(seed), 3_000, 32750, 40), true);
        target.set_protect_static(false);
    }
    let mut rng = Lcg(9);
    let unit = |rng: &mut Lcg| rng.below(1 << 20) as f32 / (1 << 20) as f32;
    let mut held: std::collections::VecDeque<(std::sync::Arc<OccupancyMap>, _)> =
        std::collections::VecDeque::new();
    let mut saving = None;
    for cloud in 0..12 {
        let origin = Point3::new(unit(&mut rng) - 0.5, unit(&mut rng) - 0.5, unit(&mut rng));
        let points: Vec<Point3<f32>> = (0..4_000)
            .map(|_| {
                let p = Point3::new(unit(&mut rng), unit(&mut rng), unit(&mut rng));
                Point3::new(4.0 * p.x - 2.0, 4.0 * p.y - 2.0, 2.0 * p.z - 0.5)
            })
            .collect();
        for target in [&mut map, &mut reference] {
            target
                .insert_point_cloud(&points, origin, Some(2.5))
                .unwrap();
            if cloud == 6 {
                target.clear_box(&Aabb {
                    min: Point3::new(-0.3, -0.3, -0.3),
                    max: Point3::new(0.4, 0.2, 0.5),
                });
            }
        }
        let snapshot = std::sync::Arc::new(map.snapshot());
        if let Some((last, _)) = held.back() {
            // What the cloud wrote, in whole chunks.
            let unshared = snapshot.unshared_with(last);
            assert!(
                unshared.bytes >= unshared.bytes_of_changed_nodes,
                "{unshared:?}"
            );
            assert!(unshared.nodes_changed > 0);
        }
        let bytes = snapshot.to_bytes(MapFormat::Full);
        assert!(
            bytes == map.to_bytes(MapFormat::Full),
            "the snapshot is the map as it is"
        );
        let again = map.snapshot();
        assert_eq!(
            again.unshared_with(&snapshot).bytes,
            0,
            "nothing changed since"
        );
        let seen = (cells_of(&snapshot), sources_of(&snapshot), bytes);
        if cloud == 3 {
            saving = Some((snapshot.clone(), seen.clone()));
        }
        held.push_back((snapshot, seen));
        if held.len() > 2 {
            let (old, seen) = held.pop_front().unwrap();
            let now = (
                cells_of(&old),
                sources_of(&old),
                old.to_bytes(MapFormat::Full),
            );
            assert!(now == seen, "the snapshot of cloud {} changed", cloud - 2);
            map.reclaim(old);
        }
        assert!(map.to_bytes(MapFormat::Full) == reference.to_bytes(MapFormat::Full));
        assert_eq!(cells_of(&map), cells_of(&reference));
        assert_eq!(sources_of(&map), sources_of(&reference));
        if cloud == 5 {
            // Rays unmarked structure that is still occupied (before the box is cleared), so
            // the static cells were written while shared.
            let (_, (_, at_3, _)) = saving.as_ref().unwrap();
            let structure: std::collections::HashSet<(Key, u8)> =
                at_3.iter().filter(|s| s.1).map(|s| s.0).collect();
            assert!(sources_of(&map)
                .iter()
                .any(|(leaf, is_structure, _)| structure.contains(leaf) && !is_structure));
        }
    }
    let (saved, seen) = saving.unwrap();
    let now = (
        cells_of(&saved),
        sources_of(&saved),
        saved.to_bytes(MapFormat::Full),
    );
    assert!(now == seen, "the snapshot a save held changed");
    assert_pruned(&map);
}
