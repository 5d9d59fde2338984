//! Depth clouds into the map with the semantics of OctoMap's `insertPointCloud(cloud, origin,
//! maxrange, lazy_eval = false, discretize = false)`: ray casting on all cores into bit sets,
//! then one sorted batch update of the tree.

use std::sync::Arc;

use nalgebra::Point3;

use super::cells::BrickMap;
use super::cores::{on_all_cores, threads_for};
use super::key::Key;
use super::octree::BrickUpdate;
use super::ray::{
    norm, sub, truncate, walk_all, CellLabels, CellMarks, PackedKeys, RayStart, RayWalk,
};
use super::{MapError, OccupancyMap};

const FREE: usize = 0;
const HIT: usize = 1;
/// What one insertion did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InsertionReport {
    /// Points given, skipped ones included.
    pub points: usize,
    /// NaN or infinite points, skipped.
    pub non_finite: usize,
    /// Points beyond the max range: cleared up to it, no hit.
    pub beyond_max_range: usize,
    /// Points outside the tree's extent (no key), skipped.
    pub outside_map: usize,
    /// Rays that end in another cell than the origin's but have no direction in single precision
    /// (a point within about 1e-19 m of the origin, across a cell border): OctoMap's walk never
    /// ends on them, so their free cells are skipped; their hit counts.
    pub degenerate_rays: usize,
    /// Cells updated as free (a miss).
    pub free_cells: usize,
    /// Cells updated as occupied (a hit).
    pub occupied_cells: usize,
    /// Static cells that rays passed through and left occupied.
    pub static_cells_kept: usize,
}

impl OccupancyMap {
    /// Integrates one depth cloud seen from `origin` (all in the map's frame); `max_range` in m,
    /// `None` for unlimited. Each cell is updated once: a hit if a point ends in it, else a miss if
    /// a ray passes through it (static cells excepted while they are protected).
    pub fn insert_point_cloud(
        &mut self,
        points: &[Point3<f32>],
        origin: Point3<f32>,
        max_range: Option<f64>,
    ) -> Result<InsertionReport, MapError> {
        if self.grid.key_of(&origin).is_none() {
            return Err(MapError::Input(format!(
                "sensor origin ({}, {}, {}) is not finite or outside the map's extent",
                origin.x, origin.y, origin.z
            )));
        }
        if let Some(range) = max_range {
            if range.is_nan() || range < 0.0 {
                return Err(MapError::Input(format!(
                    "max range must be a non-negative number of metres, got {range}"
                )));
            }
        }
        let grid = self.grid;
        let region = ray_region(&grid, points, &origin, max_range);
        let threads = threads_for(points.len()).min(self.insert_threads);
        let parts = on_all_cores(points, threads, |_, part| {
            cast_rays(&grid, part, &origin, max_range, &region)
        });
        let mut report = InsertionReport::default();
        let mut cells = BrickMap::<2>::new();
        let mut dense: Option<RayGrid> = None;
        for part in parts {
            report.points += part.report.points;
            report.non_finite += part.report.non_finite;
            report.beyond_max_range += part.report.beyond_max_range;
            report.outside_map += part.report.outside_map;
            report.degenerate_rays += part.report.degenerate_rays;
            cells.union_with(&part.overflow);
            match (&mut dense, part.grid) {
                (Some(mine), Some(theirs)) => mine.union_with(&theirs),
                (None, theirs) => dense = theirs,
                (Some(_), None) => {}
            }
        }
        if let Some(grid) = dense {
            grid.add_to(&mut cells);
        }
        // A hit wins over a miss; protected static cells take no miss.
        cells.subtract::<2>(FREE, None, HIT);
        if self.protect_static && !self.static_cells.is_empty() {
            report.static_cells_kept =
                cells.subtract(FREE, Some((&*self.static_cells, super::PROTECTED)), 0);
        }
        // Structure a ray passed through is no longer known to be structure: should it be
        // occupied still or again, a sensor says so: the map then holds cells of a sensor's.
        // (Only then written to: a write copies the static cells a snapshot shares.)
        if self
            .static_cells
            .shares_cells(super::STRUCTURE, &cells, FREE)
        {
            Arc::make_mut(&mut self.static_cells).subtract(
                super::STRUCTURE,
                Some((&cells, FREE)),
                0,
            );
            self.sensed = true;
        }
        report.free_cells = cells.count(FREE);
        report.occupied_cells = cells.count(HIT);
        self.sensed |= report.occupied_cells > 0;
        let bricks: Vec<BrickUpdate> = cells
            .sorted_bricks()
            .into_iter()
            .map(|(code, masks)| BrickUpdate {
                code,
                miss: masks[FREE],
                hit: masks[HIT],
                hit_counts: None,
            })
            .collect();
        self.tree.apply_bricks(&self.model, &bricks);
        Ok(report)
    }
}

/// One thread's share of the cells: in the dense grid where the rays stay in it, else hashed.
struct Cast {
    grid: Option<RayGrid>,
    overflow: BrickMap<2>,
    report: InsertionReport,
}

/// OctoMap's `computeUpdate` for a part of the cloud, into free and hit bit sets.
fn cast_rays(
    grid: &super::Grid,
    points: &[Point3<f32>],
    origin: &Point3<f32>,
    max_range: Option<f64>,
    region: &RayRegion,
) -> Cast {
    let mut report = InsertionReport {
        points: points.len(),
        ..Default::default()
    };
    let mut ends = Vec::with_capacity(points.len());
    let mut hits = Vec::new();
    for point in points {
        if !is_finite(point) {
            report.non_finite += 1;
            continue;
        }
        let (end, beyond) = ray_end(point, origin, max_range);
        if beyond {
            report.beyond_max_range += 1;
        } else {
            match grid.key_of(point) {
                Some(key) => hits.push(key),
                None => report.outside_map += 1,
            }
        }
        ends.push(end);
    }
    let mut overflow = BrickMap::<2>::new();
    let mut dense = RayGrid::new(region);
    // The rays the dense grid cannot hold, walked again by packed keys into the hashed cells.
    let mut elsewhere: Vec<Point3<f32>> = Vec::new();
    if let Some(cells) = &mut dense {
        let frame = cells.frame;
        let mut origin_cell = None;
        let walks = walks_to(
            grid,
            origin,
            &ends,
            &frame,
            &mut origin_cell,
            &mut elsewhere,
            &mut report.degenerate_rays,
        );
        let mut free = cells.marks(FREE);
        walk_all(walks, &mut free);
        let mut escaped = free.escaped;
        if let Some(first) = origin_cell {
            escaped |= !cells.mark(FREE, first);
        }
        if escaped {
            // A walk left the grid (its margin should prevent it): all rays go the hashed way.
            dense = None;
            elsewhere = ends.clone();
            report.degenerate_rays = 0;
        }
    } else {
        elsewhere = ends;
    }
    let mut origin_cell = None;
    let mut unlabelled = Vec::new(); // stays empty: packed keys label every cell
    let walks = walks_to(
        grid,
        origin,
        &elsewhere,
        &PackedKeys,
        &mut origin_cell,
        &mut unlabelled,
        &mut report.degenerate_rays,
    );
    walk_all(
        walks,
        &mut HashedMarks {
            cells: &mut overflow,
            layer: FREE,
        },
    );
    if let Some(first) = origin_cell {
        overflow.insert_packed(FREE, first);
    }
    for key in hits {
        let in_grid = dense.as_mut().is_some_and(|g| g.mark_key(HIT, key));
        if !in_grid {
            overflow.insert(HIT, key);
        }
    }
    Cast {
        grid: dense,
        overflow,
        report,
    }
}

fn is_finite(p: &Point3<f32>) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

/// Where the ray from `origin` to a finite `point` ends: at the point, or where it crosses
/// `max_range` (then true), as OctoMap's `computeUpdate` cuts it.
fn ray_end(
    point: &Point3<f32>,
    origin: &Point3<f32>,
    max_range: Option<f64>,
) -> (Point3<f32>, bool) {
    match max_range {
        Some(range) if norm(sub(point, origin)) > range => (truncate(origin, point, range), true),
        _ => (*point, false),
    }
}

/// The walks of the rays from `origin` to `ends`, their cells labelled by `labels`. Every walk
/// starts in the origin's cell: its label goes to `origin_cell` once a walk starts. Ends that
/// `labels` cannot label go to `unlabelled`; degenerate rays are counted in `degenerate`.
fn walks_to<'a>(
    grid: &'a super::Grid,
    origin: &'a Point3<f32>,
    ends: &'a [Point3<f32>],
    labels: &'a impl CellLabels,
    origin_cell: &'a mut Option<u64>,
    unlabelled: &'a mut Vec<Point3<f32>>,
    degenerate: &'a mut usize,
) -> impl Iterator<Item = RayWalk> + 'a {
    ends.iter()
        .filter_map(move |end| match RayWalk::start(grid, origin, end, labels) {
            RayStart::Walk(first, walk) => {
                *origin_cell = Some(first);
                Some(walk)
            }
            RayStart::Unlabelled => {
                unlabelled.push(*end);
                None
            }
            RayStart::Degenerate => {
                *degenerate += 1;
                None
            }
            RayStart::Outside | RayStart::SameCell => None,
        })
}

/// Largest dense ray grid, in cells (a byte per 8 cells and layer).
const MAX_GRID_CELLS: u64 = 1 << 29;
/// A grid more than this many times larger than the cells the rays can mark is too sparse to pay
/// for its zeroing and its scan: a few long rays across a large box (one far point beside a
/// near cloud) go the hashed way instead.
const SPARSE_FILL: u64 = 64;
/// Grids up to this many cells (32 KiB a layer) are taken however sparse.
const MIN_SPARSE_GRID_CELLS: u64 = 1 << 18;

/// Where a dense grid lies and how it numbers its cells: x fastest, so that a walk's step is one
/// addition to the cell number.
#[derive(Clone, Copy, Debug)]
struct GridFrame {
    /// Lowest key, a multiple of 8 per axis (the grid's bricks are the map's bricks).
    lo: [u16; 3],
    /// Cells per axis, multiples of 8.
    dims: [u64; 3],
}

impl CellLabels for GridFrame {
    fn label(&self, key: Key) -> Option<u64> {
        let mut cell = 0;
        for axis in (0..3).rev() {
            let offset = u64::from(key.0[axis].checked_sub(self.lo[axis])?);
            if offset >= self.dims[axis] {
                return None;
            }
            cell = cell * self.dims[axis] + offset;
        }
        Some(cell)
    }

    fn stride(&self, axis: usize) -> u64 {
        self.dims[..axis].iter().product()
    }
}

/// A dense bit grid over the box the rays can reach: marking a cell is one bit operation, where
/// hashing bricks costs more than the walk itself. Cell `c` is bit `c % 64` of word `c / 64`, so
/// that byte `c / 8` of the words (little-endian) holds the row of 8 cells from `c & !7`. Each
/// layer has a spare word after its cells' for the walks' `no_cell`.
struct RayGrid {
    frame: GridFrame,
    layers: [Vec<u64>; 2],
}

/// The walks' cells into a layer of a dense grid.
struct GridMarks<'a> {
    /// The layer's words, the spare one included.
    words: &'a mut [u64],
    /// Whether a cell lay beyond the grid's storage and its spare word. A last check only: it
    /// sees no walk that leaves through a side of the box (its cells fall in a neighbouring row),
    /// nor one whose cell falls in the spare word; what keeps the walks inside is the box's
    /// slack (a walk ends within a cell of its end's cell).
    escaped: bool,
}

impl CellMarks for GridMarks<'_> {
    fn no_cell(&self) -> u64 {
        64 * (self.words.len() as u64 - 1)
    }

    #[inline]
    fn mark(&mut self, cells: &[u64]) {
        // The words in a local: a store through them then cannot change where they are.
        let words = &mut *self.words;
        for &cell in cells {
            match words.get_mut((cell >> 6) as usize) {
                Some(word) => *word |= 1 << (cell & 63),
                None => self.escaped = true,
            }
        }
    }
}

/// The walks' cells, labelled by packed keys, into a layer of hashed bricks.
struct HashedMarks<'a> {
    cells: &'a mut BrickMap<2>,
    layer: usize,
}

impl CellMarks for HashedMarks<'_> {
    fn no_cell(&self) -> u64 {
        // Packed keys use 48 bits.
        u64::MAX
    }

    fn mark(&mut self, cells: &[u64]) {
        let no_cell = self.no_cell();
        for &cell in cells.iter().filter(|c| **c != no_cell) {
            self.cells.insert_packed(self.layer, cell);
        }
    }
}

impl RayGrid {
    /// A grid over `region`, if it is small enough and the rays would fill enough of it.
    fn new(region: &RayRegion) -> Option<Self> {
        let lo = region.lo.0.map(|k| k & !7);
        let hi = region.hi.0;
        let dims: [u64; 3] =
            std::array::from_fn(|a| (u64::from(hi[a] | 7) + 1).saturating_sub(u64::from(lo[a])));
        let cells = dims.iter().product::<u64>();
        let sparse = cells > MIN_SPARSE_GRID_CELLS && cells / SPARSE_FILL > region.max_cells;
        (cells <= MAX_GRID_CELLS && !sparse).then(|| {
            // Rows of 8 cells along x: the cells are a whole number of words.
            let words = cells.div_ceil(64) as usize;
            Self {
                frame: GridFrame { lo, dims },
                layers: [vec![0; words + 1], vec![0; words + 1]],
            }
        })
    }

    /// Where walks mark their cells in `layer`.
    fn marks(&mut self, layer: usize) -> GridMarks<'_> {
        GridMarks {
            words: &mut self.layers[layer],
            escaped: false,
        }
    }

    /// Marks a cell; false if it lies beyond the grid's storage (as `GridMarks` tells).
    fn mark(&mut self, layer: usize, cell: u64) -> bool {
        let mut marks = self.marks(layer);
        marks.mark(&[cell]);
        !marks.escaped
    }

    fn mark_key(&mut self, layer: usize, key: Key) -> bool {
        match self.frame.label(key) {
            Some(cell) => self.mark(layer, cell),
            None => false,
        }
    }

    fn union_with(&mut self, other: &RayGrid) {
        for (mine, theirs) in self.layers.iter_mut().zip(&other.layers) {
            for (a, b) in mine.iter_mut().zip(theirs) {
                *a |= b;
            }
        }
    }

    /// Adds every marked cell to `cells`, brick by brick.
    fn add_to(&self, cells: &mut BrickMap<2>) {
        let [dx, dy, dz] = self.frame.dims;
        let bytes_per_row = (dx / 8) as usize;
        for bz in 0..dz / 8 {
            for by in 0..dy / 8 {
                for bx in 0..bytes_per_row {
                    let mut masks = [[0u64; 8]; 2];
                    let mut any = false;
                    for (layer, bits) in self.layers.iter().enumerate() {
                        for z in 0..8 {
                            let plane = (bz * 8 + z) as usize * dy as usize;
                            let mut word = 0u64;
                            for y in 0..8 {
                                let row = plane + (by * 8 + y) as usize;
                                let byte = row * bytes_per_row + bx;
                                let row_bits = (bits[byte / 8] >> (8 * (byte % 8))) as u8;
                                word |= u64::from(row_bits) << (8 * y);
                            }
                            masks[layer][z as usize] = word;
                            any |= word != 0;
                        }
                    }
                    if any {
                        let lo = self.frame.lo.map(|k| u64::from(k >> 3));
                        let id = (lo[0] + bx as u64) | (lo[1] + by) << 16 | (lo[2] + bz) << 32;
                        cells.or_masks(id, &masks);
                    }
                }
            }
        }
    }
}

/// Where a cloud's rays run: the keys of the box around the origin and every end whose ray is
/// walked, and at most how many cells the walks mark.
struct RayRegion {
    lo: Key,
    hi: Key,
    /// The walks' step bounds summed: the cells between each ray's ends along each axis, plus
    /// three.
    max_cells: u64,
}

/// The region of the rays from `origin` to `points`: the origin and the end of every ray (cut at
/// `max_range`) inside the tree (the rays that end outside it cast nothing), with two cells of
/// slack.
fn ray_region(
    grid: &super::Grid,
    points: &[Point3<f32>],
    origin: &Point3<f32>,
    max_range: Option<f64>,
) -> RayRegion {
    let resolution = grid.resolution();
    let mut lo = *origin;
    let mut hi = *origin;
    let mut max_cells = 0u64;
    for point in points.iter().filter(|p| is_finite(p)) {
        let (end, _) = ray_end(point, origin, max_range);
        if grid.key_of(&end).is_none() {
            continue;
        }
        lo = lo.inf(&end);
        hi = hi.sup(&end);
        let span: f64 = (0..3).map(|a| f64::from((end[a] - origin[a]).abs())).sum();
        max_cells = max_cells.saturating_add(((span / resolution) as u64).saturating_add(6));
    }
    let key = |c: f64| {
        // Clipped to the tree.
        let k = (c / resolution).floor() + 32768.0;
        k.clamp(0.0, 65535.0) as u16
    };
    let mut low = [0u16; 3];
    let mut high = [0u16; 3];
    for a in 0..3 {
        // Two cells of slack: a walk may step one cell past its end's box before it stops.
        low[a] = key(f64::from(lo[a]) - 2.0 * resolution);
        high[a] = key(f64::from(hi[a]) + 2.0 * resolution);
    }
    RayRegion {
        lo: Key(low),
        hi: Key(high),
        max_cells,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Grid;

    #[test]
    fn the_ray_region_leaves_out_ends_outside_the_tree() {
        // Found by fuzzing: one end at x = -83,195 m (outside the tree at 0.1 m, so never walked)
        // stretched the dense grid over half the tree's width, zeroed and scanned for six rays.
        let grid = Grid::new(0.1);
        let origin = Point3::new(0.0f32, 0.0, 0.0);
        let ends = [
            Point3::new(1.0f32, 0.5, 0.2),
            Point3::new(-83_194.7, 0.0, 0.0),
        ];
        let region = ray_region(&grid, &ends, &origin, None);
        let near = grid.key_of(&ends[0]).expect("inside the tree");
        assert!(
            region.lo.0[0] >= 32768 - 2 && region.hi.0[0] <= near.0[0] + 2,
            "{:?}",
            region.lo
        );
        assert!(region.max_cells < 40, "{}", region.max_cells);
        // Beyond the max range the end is cut to it, so it counts however far it is.
        let region = ray_region(&grid, &ends, &origin, Some(5.0));
        assert!(region.lo.0[0] <= 32768 - 50, "{:?}", region.lo);
        assert!(region.max_cells < 100, "{}", region.max_cells);
        // Unless the cut end is itself outside the tree. Found by fuzzing: a max range of 1e25 m
        // and one end beyond it gave a region to the tree's border and a saturated cell count,
        // so a dense grid of half a billion cells was zeroed and scanned for eight rays.
        let far = [ends[0], Point3::new(0.0f32, 9.8e26, 0.0)];
        let region = ray_region(&grid, &far, &origin, Some(1e25));
        assert!(region.hi.0[1] <= near.0[1] + 2, "{:?}", region.hi);
        assert!(region.max_cells < 40, "{}", region.max_cells);
    }

    #[test]
    fn grid_marks_mark_cells_and_note_those_past_the_storage() {
        // Two words of cells and the spare one.
        let mut words = vec![0u64; 3];
        let mut marks = GridMarks {
            words: &mut words,
            escaped: false,
        };
        let no_cell = marks.no_cell();
        marks.mark(&[0, 77, no_cell, 127]);
        assert!(!marks.escaped);
        assert_eq!(&marks.words[..2], &[1, 1 << 13 | 1 << 63]);
        marks.mark(&[3 * 64 + 5]);
        assert!(marks.escaped);
        let mut marks = GridMarks {
            words: &mut words,
            escaped: false,
        };
        marks.mark(&[u64::MAX - 3]);
        assert!(marks.escaped);
    }

    #[test]
    fn a_sparse_ray_region_gets_no_dense_grid() {
        let region = |max_cells| RayRegion {
            lo: Key([32768 - 1000, 32768, 32768]),
            hi: Key([32768 + 1000, 32768 + 100, 32768 + 100]),
            max_cells,
        };
        // 2,000 x 100 x 100 cells: worth a grid for a camera's rays, not for a few.
        assert!(RayGrid::new(&region(2_000_000)).is_some());
        assert!(RayGrid::new(&region(3_000)).is_none());
    }
}
