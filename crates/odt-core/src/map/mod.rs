//! What the world is: an occupancy octree with OctoMap's semantics (keys, log-odds, clamping,
//! pruning, max depth 16), built from CAD models and depth clouds, read and written as OctoMap's
//! `.bt` and `.ot` files.

mod cad;
mod cells;
mod cores;
mod cow;
mod files;
mod filter;
mod insert;
mod key;
mod occupancy;
mod octree;
mod ray;

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use thiserror::Error;

pub use cad::{CadMode, CadModel, CadReport};
pub use files::MapFormat;
pub use filter::CloudFilter;
pub use insert::InsertionReport;
pub use key::{Grid, Key, TREE_DEPTH};
pub use occupancy::{log_odds, OccupancyModel, OccupancyParams};

use cells::{BrickMap, HitCounts};
use octree::{BrickUpdate, Children, KeyBox, NodeRef, Octree};

/// A map that cannot be made, read or written; names the file or the parameter.
#[derive(Debug, Error)]
pub enum MapError {
    /// A parameter is out of range: the resolution, an occupancy probability, a CAD model's
    /// scale or sample density, or a sampling or solid fill too large to do.
    #[error("map parameter: {0}")]
    Parameter(String),
    /// A file cannot be read or written, or its contents are unusable: an unknown extension, a
    /// malformed OctoMap file, another resolution than the configured one, a bad CAD mesh.
    #[error("{path}: {message}")]
    File {
        /// The map or mesh file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Data handed to the map cannot be inserted: a sensor origin outside the map's extent or not
    /// finite, a negative max range, a CAD triangle outside the extent.
    #[error("{0}")]
    Input(String),
}

/// What the map is made of, from the params file (`map.*`).
#[derive(Clone, Debug, PartialEq)]
pub struct MapConfig {
    /// Edge of a cell, m.
    pub resolution: f64,
    /// The occupancy model's probabilities (`map.prob_hit` and the others).
    pub occupancy: OccupancyParams,
    /// CAD cells are static: sensor rays never clear them.
    pub static_cad: bool,
    /// An OctoMap file (`.bt`, `.ot`) to start from.
    pub file: Option<PathBuf>,
    /// The CAD models inserted after the file, in this order.
    pub cad_models: Vec<CadModel>,
    /// Points within this distance of the robot's cylinders are the robot, not obstacles, m.
    pub self_filter_padding: f64,
}

/// An axis-aligned box in the world frame, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// The lowest corner: the smallest x, y and z.
    pub min: Point3<f64>,
    /// The highest corner: the largest x, y and z.
    pub max: Point3<f64>,
}

impl Aabb {
    /// Grows `bounds` (none yet: empty) to hold `other` too.
    pub(crate) fn include(bounds: &mut Option<Aabb>, other: Aabb) {
        match bounds {
            Some(b) => {
                b.min = b.min.inf(&other.min);
                b.max = b.max.sup(&other.max);
            }
            None => *bounds = Some(other),
        }
    }

    /// The cube of edge `size` centered on `center`.
    pub fn cube(center: Point3<f64>, size: f64) -> Aabb {
        let half = Vector3::repeat(size / 2.0);
        Aabb {
            min: center - half,
            max: center + half,
        }
    }

    /// The box both boxes hold; `None` when they do not meet (faces that touch do).
    pub fn intersection(&self, other: &Aabb) -> Option<Aabb> {
        let min = self.min.sup(&other.min);
        let max = self.max.inf(&other.max);
        (min.x <= max.x && min.y <= max.y && min.z <= max.z).then_some(Aabb { min, max })
    }

    /// Whether `point` lies in the box, its faces included.
    pub fn contains(&self, point: &Point3<f64>) -> bool {
        (0..3).all(|a| self.min[a] <= point[a] && point[a] <= self.max[a])
    }
}

/// A leaf of the map: a cube of `size` metres centered on `center`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Voxel {
    /// The cube's center, world frame, m.
    pub center: Point3<f64>,
    /// Edge of the cube, m.
    pub size: f64,
    /// 16 for a single cell, less for pruned leaves (twice as large per level).
    pub depth: u8,
    /// The leaf's occupancy, in log-odds.
    pub log_odds: f32,
    /// The lowest full-depth cell inside the voxel.
    pub min_key: Key,
}

impl Voxel {
    /// The cube as a box, world frame.
    pub fn bounds(&self) -> Aabb {
        Aabb::cube(self.center, self.size)
    }
}

/// Calls `visit` with the index of each set bit of `bits`, lowest first.
fn for_each_bit(mut bits: u8, mut visit: impl FnMut(u32)) {
    while bits != 0 {
        visit(bits.trailing_zeros());
        bits &= bits - 1;
    }
}

/// The part of the tree a search may look at (the cells a box overlaps).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchRegion(KeyBox);

/// A cube of the map that may hold occupied leaves, for searches that walk the tree from the
/// root: an occupied leaf, or an inner node whose value says a leaf below may be occupied.
/// Every inner node's value is at least the maximum of its children's (OctoMap's rule, kept by
/// every update and restored when a file is read), so no occupied leaf hides below a node that
/// is not offered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapNode {
    node: NodeRef,
    /// An occupied leaf: a voxel (`OccupancyMap::voxel`).
    pub is_leaf: bool,
    /// A box holding every occupied leaf below the node that lies in the search's region: a
    /// leaf's cube; an inner node's cube within its parent's box until its children are read
    /// (`read_children`), then what it holds two levels down. A search bounds a node by this
    /// box rather than by its cube: where the occupied cells fill only part of a node (a floor
    /// slab one cell thick at the bottom of every node above it), the cube reaches towards the
    /// robot and its bound is loose.
    pub occupied: Aabb,
    /// An inner node's children that the search is offered; `None` until they are read.
    children: Option<Children>,
}

impl MapNode {
    /// The node's depth in the tree (0: the root).
    pub fn depth(&self) -> u8 {
        self.node.depth
    }

    /// An inner node whose children are not read yet: its box is its cube within its parent's.
    fn is_unread(&self) -> bool {
        !self.is_leaf && self.children.is_none()
    }
}

/// The layer of [`OccupancyMap`]'s static cells that sensor rays never clear while protected.
const PROTECTED: usize = 0;
/// The layer of [`OccupancyMap`]'s static cells that are configured structure.
const STRUCTURE: usize = 1;

/// Where new occupied cells come from.
#[derive(Clone, Copy)]
pub(crate) enum Source {
    /// A sensor.
    Sensed,
    /// Configured structure (a CAD model, a file), `protected` from ray clearing or not.
    Structure { protected: bool },
}

impl Source {
    /// Hits inserted `mark_static` are protected structure, others sensed.
    fn hits(mark_static: bool) -> Self {
        if mark_static {
            Source::Structure { protected: true }
        } else {
            Source::Sensed
        }
    }
}

/// Where the cells of an occupied leaf came from (a pruned leaf may hold both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoxelSources {
    /// Some cell is configured structure: a CAD model's or the map file's.
    pub structure: bool,
    /// Some cell is not: a sensor put it in.
    pub sensed: bool,
}

/// Counts and sizes of a map (what `odt map info` prints).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapStats {
    /// Edge of a cell, m.
    pub resolution: f64,
    /// Nodes of the tree, inner ones included (OctoMap's `size()`).
    pub nodes: usize,
    /// Known leaves, free and occupied (OctoMap's `getNumLeafNodes()`).
    pub leaves: usize,
    /// Leaves at or above the occupancy threshold.
    pub occupied_leaves: usize,
    /// Full-depth cells marked static (from CAD models).
    pub static_cells: usize,
    /// Bounds of the occupied leaves; `None` when nothing is occupied.
    pub occupied_bounds: Option<Aabb>,
    /// Bounds of all known leaves.
    pub known_bounds: Option<Aabb>,
    /// Bytes of live tree nodes and static cell sets.
    pub bytes_used: usize,
    /// Bytes allocated, spare capacity included.
    pub bytes_allocated: usize,
}

/// What a snapshot of a map does not share with an earlier one: the memory a snapshot costs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Unshared {
    /// Tree node slots whose contents changed in between, new ones included.
    pub nodes_changed: usize,
    /// Bytes of node storage and static cells held apart from the earlier snapshot's.
    pub bytes: usize,
    /// Bytes the changed nodes themselves take.
    pub bytes_of_changed_nodes: usize,
}

/// The occupancy map. A [snapshot](Self::snapshot) shares the tree's nodes with the snapshots
/// before it where they did not change, and the static cells with the map until they change.
#[derive(Clone, Debug)]
pub struct OccupancyMap {
    grid: Grid,
    model: OccupancyModel,
    tree: Octree,
    /// Static cells by layer: [`PROTECTED`] ones sensor rays never clear while
    /// `protect_static` holds (CAD with `map.static_cad`); [`STRUCTURE`] ones are configured
    /// structure (CAD models, `map.file`), not a sensor's, until a ray contradicts them.
    static_cells: Arc<BrickMap<2>>,
    protect_static: bool,
    /// Sensors have put occupied cells in, or a ray has unmarked structure (a map without needs
    /// no search for sensed obstacles, and none of its occupied cells is sensed).
    sensed: bool,
    /// Threads an insertion may use (the node leaves cores to the distances).
    insert_threads: usize,
}

impl OccupancyMap {
    /// An empty map: unknown everywhere.
    pub fn new(resolution: f64, params: OccupancyParams) -> Result<Self, MapError> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(MapError::Parameter(format!(
                "resolution must be a positive number of metres, got {resolution}"
            )));
        }
        Ok(Self {
            grid: Grid::new(resolution),
            model: OccupancyModel::new(params)?,
            tree: Octree::new(),
            static_cells: Arc::default(),
            protect_static: true,
            sensed: false,
            insert_threads: cores::cores(),
        })
    }

    /// The map a configuration describes: its file if any, then each CAD model in turn.
    /// `progress(model, done, total)` reports the triangles of the model being inserted.
    pub fn from_config(
        config: &MapConfig,
        progress: &mut dyn FnMut(&str, usize, usize),
    ) -> Result<(Self, Vec<CadReport>), MapError> {
        let mut map = match &config.file {
            Some(path) => {
                let mut map = Self::read_file(path, config.occupancy)?;
                if map.resolution() != config.resolution {
                    return Err(MapError::File {
                        path: path.clone(),
                        message: format!(
                            "the file's resolution is {} m but map.resolution is {} m",
                            map.resolution(),
                            config.resolution
                        ),
                    });
                }
                map.mark_occupied_as_structure();
                map
            }
            None => Self::new(config.resolution, config.occupancy)?,
        };
        map.set_protect_static(config.static_cad);
        let mut reports = Vec::new();
        for model in &config.cad_models {
            let mesh = crate::mesh::read_mesh(&model.file).map_err(|e| MapError::File {
                path: e.path,
                message: e.message,
            })?;
            let report =
                map.insert_cad_model(model, &mesh, config.static_cad, &mut |done, total| {
                    progress(&model.name, done, total)
                })?;
            reports.push(report);
        }
        Ok((map, reports))
    }

    /// The coordinate/key conversions at the map's resolution.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Edge of a cell, m.
    pub fn resolution(&self) -> f64 {
        self.grid.resolution()
    }

    /// The occupancy model: the parameters, in log-odds.
    pub fn model(&self) -> &OccupancyModel {
        &self.model
    }

    /// The centers of the occupied leaves (a pruned leaf: one center), world frame.
    pub fn occupied_centers(&self) -> Vec<Point3<f64>> {
        let mut centers = Vec::new();
        self.for_each_occupied(None, |v| centers.push(v.center));
        centers
    }

    /// Whether any cell is known (occupied or free); O(1).
    pub fn has_known_cells(&self) -> bool {
        // O(1): the node's loop asks it of every new map (counting nodes took 15 ms at 0.02 m).
        !self.tree.is_empty()
    }

    /// At most `threads` (>= 1) threads for each insertion; all cores by default.
    pub fn set_insert_threads(&mut self, threads: usize) {
        self.insert_threads = threads.max(1);
    }

    /// With `protect` (the default), sensor rays never clear static cells; without, they may.
    pub fn set_protect_static(&mut self, protect: bool) {
        self.protect_static = protect;
    }

    /// Whether a value in log-odds is at or above the map's occupancy threshold.
    pub fn is_occupied(&self, log_odds: f32) -> bool {
        self.model.is_occupied(log_odds)
    }

    /// One hit per point (float32, as OctoMap stores points), without ray clearing: OctoMap's
    /// `updateNode(point, true)` for each; points outside the tree or not finite are skipped.
    /// With `mark_static`, the cells become static (protected structure); without, they are
    /// sensed. Keys are computed on all cores.
    pub fn insert_point_hits(&mut self, points: &[Point3<f32>], mark_static: bool) {
        let grid = self.grid;
        let threads = cores::threads_for(points.len()).min(self.insert_threads);
        let parts = cores::on_all_cores(points, threads, |_, part| {
            let mut counts = HitCounts::default();
            for key in part.iter().filter_map(|p| grid.key_of(p)) {
                counts.add(key);
            }
            counts
        });
        let mut counts = HitCounts::default();
        for part in parts {
            counts.merge(part);
        }
        self.apply_hit_counts(counts, Source::hits(mark_static));
    }

    /// One hit per key (a key given n times gets n hits), as `insert_point_hits`.
    pub fn insert_hits(&mut self, keys: impl IntoIterator<Item = Key>, mark_static: bool) {
        self.insert_hits_from(keys, Source::hits(mark_static));
    }

    /// One hit per key, the cells marked as coming from `source`.
    fn insert_hits_from(&mut self, keys: impl IntoIterator<Item = Key>, source: Source) {
        let mut counts = HitCounts::default();
        for key in keys {
            counts.add(key);
        }
        self.apply_hit_counts(counts, source);
    }

    /// Applies counted hits (exact up to 2^32 - 1 hits on one cell, beyond any sample count a
    /// CAD model may draw).
    fn apply_hit_counts(&mut self, counts: HitCounts, source: Source) {
        let bricks = counts.sorted();
        let updates: Vec<BrickUpdate> = bricks
            .iter()
            .map(|(code, counts)| {
                let mut hit = [0u64; 8];
                for (cell, &n) in counts.iter().enumerate() {
                    hit[cell >> 6] |= u64::from(n > 0) << (cell & 63);
                }
                BrickUpdate {
                    code: *code,
                    miss: [0; 8],
                    hit,
                    hit_counts: Some(counts),
                }
            })
            .collect();
        let layers: &[usize] = match source {
            Source::Sensed => {
                self.sensed |= !updates.is_empty();
                &[]
            }
            Source::Structure { protected: true } => &[PROTECTED, STRUCTURE],
            Source::Structure { protected: false } => &[STRUCTURE],
        };
        if !layers.is_empty() {
            let static_cells = Arc::make_mut(&mut self.static_cells);
            for update in &updates {
                for (word, &bits) in update.hit.iter().enumerate() {
                    let mut bits = bits;
                    while bits != 0 {
                        let cell = (word * 64) as u64 + u64::from(bits.trailing_zeros());
                        bits &= bits - 1;
                        let key = Key::from_morton(update.code << 9 | cell);
                        for &layer in layers {
                            static_cells.insert(layer, key);
                        }
                    }
                }
            }
        }
        self.tree.apply_bricks(&self.model, &updates);
    }

    /// Cells marked static (protected from ray clearing).
    pub fn is_static(&self, key: Key) -> bool {
        self.static_cells.contains(PROTECTED, key)
    }

    /// Marks every occupied cell as configured structure (a map file's).
    fn mark_occupied_as_structure(&mut self) {
        let mut cells = Vec::new();
        self.for_each_occupied(None, |v| {
            cells.extend(Key::cube(v.min_key, 1 << (TREE_DEPTH - v.depth), 1));
        });
        let static_cells = Arc::make_mut(&mut self.static_cells);
        for key in cells {
            static_cells.insert(STRUCTURE, key);
        }
    }

    /// Where the cells of an occupied leaf came from: configured structure, sensors, or (a
    /// pruned leaf) both.
    pub fn voxel_sources(&self, voxel: &Voxel) -> VoxelSources {
        if !self.has_structure() {
            return VoxelSources {
                structure: false,
                sensed: true,
            };
        }
        let side = 1u32 << (TREE_DEPTH - voxel.depth);
        let (marked, cells) = self
            .static_cells
            .count_in_cube(STRUCTURE, voxel.min_key, side);
        VoxelSources {
            structure: marked > 0,
            sensed: marked < cells,
        }
    }

    /// Some cells are configured structure (CAD models, the map file).
    pub fn has_structure(&self) -> bool {
        !self.static_cells.is_empty()
    }

    /// Sensors have put occupied cells into the map, or contradicted structure, since it was made
    /// or reset. Without, every occupied cell is structure.
    pub fn has_sensed(&self) -> bool {
        self.sensed
    }

    /// Calls `visit` for every known leaf overlapping `region` (all when `None`).
    pub fn for_each_leaf(&self, region: Option<&Aabb>, mut visit: impl FnMut(Voxel)) {
        let keys = match region {
            Some(r) => match self.key_box(r) {
                Some(k) => Some(k),
                None => return,
            },
            None => None,
        };
        self.tree.for_each_leaf(keys.as_ref(), |leaf| {
            visit(Voxel {
                center: self.grid.node_center(leaf.min_key, leaf.depth),
                size: self.grid.node_size(leaf.depth),
                depth: leaf.depth,
                log_odds: leaf.log_odds,
                min_key: leaf.min_key,
            })
        });
    }

    /// Calls `visit` for every occupied leaf overlapping `region` (all when `None`), visiting
    /// only the subtrees that overlap it.
    pub fn for_each_occupied(&self, region: Option<&Aabb>, mut visit: impl FnMut(Voxel)) {
        let model = self.model;
        self.for_each_leaf(region, |v| {
            if model.is_occupied(v.log_odds) {
                visit(v)
            }
        });
    }

    /// Where a search may look: the cells a box overlaps. `None` when the box misses the tree.
    pub fn search_region(&self, region: &Aabb) -> Option<SearchRegion> {
        self.key_box(region).map(SearchRegion)
    }

    /// A search's first node within `region`: the deepest node below which lie all the leaves
    /// that overlap the region and may be occupied. `None` when no such leaf exists.
    pub fn occupied_start(&self, region: &SearchRegion) -> Option<MapNode> {
        let root = self.tree.root_node()?;
        let (value, is_leaf) = self.tree.node(&root);
        if !self.model.is_occupied(value) || !region.0.overlaps(root.min_key, Octree::cells(&root))
        {
            return None;
        }
        self.search_node(root, is_leaf, region)
    }

    /// Calls `visit` with each child of `node` (read: `read_children`) within the region it
    /// was read in that is an occupied leaf or may hold one, its box its cube within the
    /// node's. Inner children come unread: a search reads only those it takes up, most of the
    /// others being left behind by the bound that box already gives.
    pub fn occupied_children(&self, node: &MapNode, mut visit: impl FnMut(MapNode)) {
        let Some(children) = &node.children else {
            return;
        };
        for_each_bit(children.within, |i| {
            let child = children.node(&node.node, i);
            // What the child holds lies in its cube and in its parent's box.
            if let Some(occupied) = self
                .cube(child.min_key, child.depth)
                .intersection(&node.occupied)
            {
                visit(MapNode {
                    node: child,
                    is_leaf: children.leaves & (1 << i) != 0,
                    occupied,
                    children: None,
                });
            }
        });
    }

    /// The node with its children read and its box shrunk to what it holds in `region`, two
    /// levels down: the cubes of its leaf children and of its inner children's children. An
    /// inner node with a single child offered is passed over for that child (a node holding the
    /// region's edge or the tree's center is often one of a chain of such). `None` for an inner
    /// node below which nothing is offered: it holds nothing to find. A leaf, or a node read
    /// already, comes back as it is.
    pub fn read_children(&self, node: &MapNode, region: &SearchRegion) -> Option<MapNode> {
        if !node.is_unread() {
            return Some(*node);
        }
        let mut read = self.search_node(node.node, false, region)?;
        read.occupied = read.occupied.intersection(&node.occupied)?;
        Some(read)
    }

    /// `read_children` of a node met by a search.
    fn search_node(
        &self,
        mut node: NodeRef,
        mut is_leaf: bool,
        region: &SearchRegion,
    ) -> Option<MapNode> {
        let is_occupied = |v| self.model.is_occupied(v);
        let (occupied, children) = loop {
            if is_leaf {
                break (self.cube(node.min_key, node.depth), None);
            }
            let mut children = self.tree.children_within(&node, is_occupied, &region.0);
            if children.within.count_ones() == 1 {
                let i = children.within.trailing_zeros();
                (node, is_leaf) = (children.node(&node, i), children.leaves != 0);
                continue;
            }
            // Two levels down: a box of children's cubes stands a child's edge above a slab
            // one cell thick, and every node over it would be opened for that.
            let mut occupied: Option<Aabb> = None;
            let mut empty = 0u8;
            for_each_bit(children.within, |i| {
                let child = children.node(&node, i);
                let part = if children.leaves & (1 << i) != 0 {
                    self.cube(child.min_key, child.depth)
                } else {
                    let below = self.tree.children_within(&child, is_occupied, &region.0);
                    if below.within == 0 {
                        empty |= 1 << i;
                        return;
                    }
                    let (lo, hi) = below.key_range(&child);
                    self.nodes_box(lo, hi, child.depth + 1)
                };
                Aabb::include(&mut occupied, part);
            });
            // An inner child with nothing offered below holds nothing to find either.
            children.within &= !empty;
            break (occupied?, Some(children));
        };
        Some(MapNode {
            node,
            is_leaf,
            occupied,
            children,
        })
    }

    /// The box of the nodes at `depth` whose lowest cells run from `lo` to `hi`, world frame:
    /// the cells' borders, one product each. (A voxel's cube, from its center and edge, may
    /// differ from it in the last unit of a coordinate.)
    fn nodes_box(&self, lo: Key, hi: Key, depth: u8) -> Aabb {
        let cells = 1u32 << (TREE_DEPTH - depth);
        let border = |key: u16, offset: u32| self.grid.axis_border(u32::from(key) + offset);
        Aabb {
            min: Point3::new(border(lo.0[0], 0), border(lo.0[1], 0), border(lo.0[2], 0)),
            max: Point3::new(
                border(hi.0[0], cells),
                border(hi.0[1], cells),
                border(hi.0[2], cells),
            ),
        }
    }

    /// The cube of the node at `depth` whose lowest cell is `min_key`.
    fn cube(&self, min_key: Key, depth: u8) -> Aabb {
        self.nodes_box(min_key, min_key, depth)
    }

    /// The voxel of an occupied leaf met by a search.
    pub fn voxel(&self, node: &MapNode) -> Voxel {
        let (log_odds, _) = self.tree.node(&node.node);
        Voxel {
            center: self.grid.node_center(node.node.min_key, node.node.depth),
            size: self.grid.node_size(node.node.depth),
            depth: node.node.depth,
            log_odds,
            min_key: node.node.min_key,
        }
    }

    /// The keys of the cells a box overlaps, clipped to the tree; `None` when it misses the tree.
    fn key_box(&self, region: &Aabb) -> Option<KeyBox> {
        // A bound beyond the tree clips to its edge; a box wholly beyond it misses.
        let clip = |c: f64, low: bool| -> Option<u16> {
            match self.grid.axis_key(c) {
                Some(k) => Some(k),
                None if c.is_nan() => None,
                None if c < 0.0 => low.then_some(0),
                None => (!low).then_some(u16::MAX),
            }
        };
        let mut lo = [0u16; 3];
        let mut hi = [0u16; 3];
        for a in 0..3 {
            lo[a] = clip(region.min[a], true)?;
            hi[a] = clip(region.max[a], false)?;
            if lo[a] > hi[a] {
                return None;
            }
        }
        Some(KeyBox {
            lo: Key(lo),
            hi: Key(hi),
        })
    }

    /// The keys of the cells whose centers lie in a box, clipped to the tree.
    fn center_key_box(&self, region: &Aabb) -> Option<KeyBox> {
        let res = self.grid.resolution();
        let mut lo = [0u16; 3];
        let mut hi = [0u16; 3];
        for a in 0..3 {
            // center(k) = (k - 32768 + 0.5) res, estimated by division, then settled against the
            // centers as axis_center computes them (the division can be an ulp off).
            let estimate = |c: f64| (c / res - 0.5).floor() + 32768.0;
            let (min, max) = (region.min[a], region.max[a]);
            if min.is_nan() || max.is_nan() || min > max {
                return None;
            }
            let center = |k: f64| self.grid.axis_center(k.clamp(0.0, 65535.0) as u16);
            let mut first = estimate(min).clamp(-1.0, 65536.0);
            while first <= 65535.0 && (first < 0.0 || center(first) < min) {
                first += 1.0;
            }
            while first > 0.0 && center(first - 1.0) >= min {
                first -= 1.0;
            }
            let mut last = estimate(max).clamp(-1.0, 65536.0);
            while last >= 0.0 && (last > 65535.0 || center(last) > max) {
                last -= 1.0;
            }
            while last < 65535.0 && center(last + 1.0) <= max {
                last += 1.0;
            }
            if first > last || last < 0.0 || first > 65535.0 {
                return None;
            }
            lo[a] = first as u16;
            hi[a] = last as u16;
        }
        Some(KeyBox {
            lo: Key(lo),
            hi: Key(hi),
        })
    }

    /// Makes every cell whose center lies in `region` unknown, static marks included (a cell
    /// that only touches the box stays).
    pub fn clear_box(&mut self, region: &Aabb) {
        let Some(keys) = self.center_key_box(region) else {
            return;
        };
        self.tree.clear_region(&keys);
        let inside = |k: Key| (0..3).all(|a| keys.lo.0[a] <= k.0[a] && k.0[a] <= keys.hi.0[a]);
        if !self.static_cells.is_empty() {
            Arc::make_mut(&mut self.static_cells).retain_cells(|k| !inside(k));
        }
    }

    /// The map as it is now, for readers while this one goes on being updated: the tree's nodes
    /// written since the last snapshot are published anew, in chunks of 512 nodes, the others
    /// shared with it. Updating a snapshot makes it a map of its own (a copy, once).
    pub fn snapshot(&mut self) -> OccupancyMap {
        OccupancyMap {
            tree: self.tree.publish(),
            static_cells: self.static_cells.clone(),
            ..*self
        }
    }

    /// Keeps the node storage of `old`, a snapshot of this map that is no longer read, that
    /// nothing else holds: the next snapshots are published into it instead of allocating. A
    /// snapshot still held elsewhere (a save in flight) is only released.
    pub fn reclaim(&mut self, old: Arc<OccupancyMap>) {
        if let Ok(old) = Arc::try_unwrap(old) {
            self.tree.reclaim(old.tree);
        }
    }

    /// What this snapshot does not share with `earlier`, an earlier snapshot of the same map.
    pub fn unshared_with(&self, earlier: &OccupancyMap) -> Unshared {
        let static_bytes = if Arc::ptr_eq(&self.static_cells, &earlier.static_cells) {
            0
        } else {
            self.static_cells.bytes_used()
        };
        let nodes_changed = self.tree.nodes_changed_since(&earlier.tree);
        Unshared {
            nodes_changed,
            bytes: self.tree.bytes_not_shared_with(&earlier.tree) + static_bytes,
            bytes_of_changed_nodes: nodes_changed * octree::NODE_BYTES,
        }
    }

    /// Forgets everything: unknown everywhere, no static cells.
    pub fn reset(&mut self) {
        self.tree.clear();
        self.static_cells = Arc::default();
        self.sensed = false;
    }

    /// Counts and sizes of the map, by a walk over every leaf.
    pub fn stats(&self) -> MapStats {
        let mut leaves = 0;
        let mut occupied_leaves = 0;
        let mut occupied_bounds: Option<Aabb> = None;
        let mut known_bounds: Option<Aabb> = None;
        self.for_each_leaf(None, |v| {
            leaves += 1;
            Aabb::include(&mut known_bounds, v.bounds());
            if self.model.is_occupied(v.log_odds) {
                occupied_leaves += 1;
                Aabb::include(&mut occupied_bounds, v.bounds());
            }
        });
        MapStats {
            resolution: self.resolution(),
            nodes: self.tree.node_count(),
            leaves,
            occupied_leaves,
            static_cells: self.static_cells.count(PROTECTED),
            occupied_bounds,
            known_bounds,
            bytes_used: self.tree.bytes_used() + self.static_cells.bytes_used(),
            bytes_allocated: self.tree.bytes_allocated() + self.static_cells.bytes_allocated(),
        }
    }
}
