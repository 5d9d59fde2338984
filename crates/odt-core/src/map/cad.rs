//! CAD models into the map: exact surface voxelization (every cell the triangles touch, by the
//! separating-axis test), or surface sampling as CloudCompare samples a mesh (by point count or
//! density, seeded), and an optional solid fill of watertight models.

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Vector3};

use super::cores::{cores, on_all_cores};
use super::key::{Grid, Key};
use super::{MapError, OccupancyMap};
use crate::mesh::TriangleMesh;
use crate::random::SplitMix64;

/// How a model's surface becomes occupied cells.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CadMode {
    /// Every cell the surface touches (conservative: no sampling gap).
    Voxelize,
    /// About `points` random surface samples in all, spread by area.
    SampleCount {
        /// Samples wanted over the whole surface.
        points: u64,
        /// Seed of the random draws: the same seed and mesh give the same samples.
        seed: u64,
    },
    /// Random surface samples at `per_square_metre`.
    SampleDensity {
        /// Samples per m² of surface, after scaling; > 0.
        per_square_metre: f64,
        /// Seed of the random draws: the same seed and mesh give the same samples.
        seed: u64,
    },
}

/// One CAD model of the cell, as configured.
#[derive(Clone, Debug, PartialEq)]
pub struct CadModel {
    /// What reports and errors call the model.
    pub name: String,
    /// The mesh file (STL, OBJ, COLLADA or PLY).
    pub file: PathBuf,
    /// Pose of the model's frame in the world frame.
    pub world_from_model: Isometry3<f64>,
    /// Scale per axis applied in the model's frame before the pose (file units to metres).
    pub scale: Vector3<f64>,
    /// How the surface becomes occupied cells.
    pub mode: CadMode,
    /// Also occupy the inside of a watertight model.
    pub fill: bool,
}

/// What inserting a model did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CadReport {
    /// Triangles in the mesh.
    pub triangles: usize,
    /// Triangles of exactly zero area after scaling and placing; inserted all the same.
    pub degenerate_triangles: usize,
    /// m², after scaling.
    pub surface_area: f64,
    /// Surface samples drawn (sampling modes).
    pub samples: u64,
    /// Distinct cells of the surface.
    pub surface_cells: usize,
    /// Cells inside the solid added by the fill.
    pub filled_cells: usize,
    /// Edges not shared by exactly two triangles (0 for a watertight, manifold mesh).
    pub open_or_non_manifold_edges: usize,
    /// Problems that did not stop the insertion (an open mesh, a fill that found no inside), one
    /// message each.
    pub warnings: Vec<String>,
}

/// Tolerance of the triangle-cell overlap test, m: a triangle this close to a cell touches it,
/// which keeps the voxelization conservative under rounding.
const TOUCH_TOLERANCE: f64 = 1e-9;
/// Largest dense grid the solid fill may use, in cells: two bits each, up to 4 bytes each on the
/// flood's stack, and the inside cells themselves (about 1 GB at most in all).
const MAX_FILL_CELLS: u64 = 1 << 27;
/// Most surface samples one model may draw.
const MAX_SAMPLES: f64 = 2e8;

impl OccupancyMap {
    /// Inserts a model's triangles (in the model's frame and units) as occupied cells; with
    /// `mark_static` they become static (never cleared by rays while protected); either way they are
    /// configured structure. `progress(done, total)` is called as triangles are done.
    pub fn insert_cad_model(
        &mut self,
        model: &CadModel,
        mesh: &TriangleMesh,
        mark_static: bool,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<CadReport, MapError> {
        let error = |message: String| MapError::File {
            path: model.file.clone(),
            message,
        };
        if !model.scale.iter().all(|s| s.is_finite() && *s != 0.0) {
            return Err(MapError::Parameter(format!(
                "CAD model '{}': scale must be finite and non-zero, got {:?}",
                model.name,
                model.scale.as_slice()
            )));
        }
        if mesh.triangles.is_empty() {
            return Err(error("the mesh has no triangles".into()));
        }
        let world: Vec<Point3<f64>> = mesh
            .vertices
            .iter()
            .map(|v| model.world_from_model * Point3::from(v.coords.component_mul(&model.scale)))
            .collect();
        let mut triangles = Vec::with_capacity(mesh.triangles.len());
        for (index, t) in mesh.triangles.iter().enumerate() {
            let corner = |i: u32| {
                world.get(i as usize).copied().ok_or_else(|| {
                    error(format!(
                        "triangle {index} refers to vertex {i}, but the mesh has {}",
                        world.len()
                    ))
                })
            };
            triangles.push([corner(t[0])?, corner(t[1])?, corner(t[2])?]);
        }
        let mut report = CadReport {
            triangles: triangles.len(),
            ..Default::default()
        };
        report.surface_area = triangles_area(&triangles);
        report.degenerate_triangles = triangles
            .iter()
            .filter(|t| (t[1] - t[0]).cross(&(t[2] - t[0])) == Vector3::zeros())
            .count();
        if report.degenerate_triangles == triangles.len() {
            return Err(error(format!(
                "all {} triangles are degenerate (zero area)",
                triangles.len()
            )));
        }
        report.open_or_non_manifold_edges = open_edges(&mesh.vertices, &mesh.triangles);
        if report.open_or_non_manifold_edges > 0 {
            report.warnings.push(format!(
                "{}: {} edges are not shared by exactly two triangles (open or non-manifold mesh); \
                 voxelized as it is{}",
                model.file.display(),
                report.open_or_non_manifold_edges,
                if model.fill {
                    ", and the solid fill may find no inside"
                } else {
                    ""
                }
            ));
        }

        let need_shell = matches!(model.mode, CadMode::Voxelize) || model.fill;
        let shell = if need_shell {
            self.voxelize(&triangles, progress)?
        } else {
            Vec::new()
        };
        let mut sampled = match model.mode {
            CadMode::Voxelize => None,
            CadMode::SampleCount { points, seed } => {
                let density = points as f64 / report.surface_area;
                Some(self.sample(&triangles, density, seed, &mut report, progress)?)
            }
            CadMode::SampleDensity {
                per_square_metre,
                seed,
            } => {
                if !(per_square_metre.is_finite() && per_square_metre > 0.0) {
                    return Err(MapError::Parameter(format!(
                        "CAD model '{}': sample density must be positive, got {per_square_metre}",
                        model.name
                    )));
                }
                Some(self.sample(&triangles, per_square_metre, seed, &mut report, progress)?)
            }
        };
        report.surface_cells = match &mut sampled {
            None => shell.len(),
            // Sorted in place (the order of hits does not matter), not copied.
            Some(keys) => {
                keys.sort_unstable();
                keys.chunk_by(|a, b| a == b).count()
            }
        };
        let inside = if model.fill {
            solid_interior(&shell)
                .map_err(|m| MapError::Parameter(format!("CAD model '{}': {m}", model.name)))?
        } else {
            Vec::new()
        };
        report.filled_cells = inside.len();
        if model.fill && inside.is_empty() {
            report.warnings.push(format!(
                "{}: the solid fill found no inside (is the mesh closed?)",
                model.file.display()
            ));
        }
        let surface = sampled.unwrap_or(shell);
        self.insert_hits_from(
            surface.into_iter().chain(inside),
            super::Source::Structure {
                protected: mark_static,
            },
        );
        Ok(report)
    }

    /// Every cell a triangle touches (separating-axis test per candidate cell, candidates taken
    /// column by column along the triangle's dominant normal axis).
    fn voxelize(
        &self,
        triangles: &[[Point3<f64>; 3]],
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<Key>, MapError> {
        let grid = self.grid;
        let threads = cores();
        // Rounds of triangles on all cores, with progress reported between rounds.
        let round = 16_384 * threads;
        let mut cells = Vec::new();
        for (number, batch) in triangles.chunks(round).enumerate() {
            progress(number * round, triangles.len());
            let found = on_all_cores(batch, threads, |offset, chunk| {
                let mut keys = Vec::new();
                for (i, t) in chunk.iter().enumerate() {
                    voxelize_triangle(&grid, number * round + offset + i, t, &mut keys)?;
                }
                Ok::<_, MapError>(keys)
            });
            for keys in found {
                cells.extend(keys?);
            }
        }
        progress(triangles.len(), triangles.len());
        cells.sort_unstable_by_key(|k| k.morton());
        cells.dedup();
        Ok(cells)
    }

    /// CloudCompare's sampling: per triangle area x density points, the fraction drawn at
    /// random; uniform points on each triangle. Points are float32 as OctoMap stores them.
    fn sample(
        &self,
        triangles: &[[Point3<f64>; 3]],
        density: f64,
        seed: u64,
        report: &mut CadReport,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<Key>, MapError> {
        let total = density * triangles_area(triangles);
        if total.is_nan() || total > MAX_SAMPLES {
            return Err(MapError::Parameter(format!(
                "sampling would draw about {total:.3e} points, more than {MAX_SAMPLES:.0e}: lower \
                 sample_points or sample_density"
            )));
        }
        let mut random = SplitMix64(seed);
        let mut keys = Vec::new();
        for (index, t) in triangles.iter().enumerate() {
            if index % 4096 == 0 {
                progress(index, triangles.len());
            }
            let e1 = t[1] - t[0];
            let e2 = t[2] - t[0];
            let expected = e1.cross(&e2).norm() / 2.0 * density;
            let mut count = expected.floor() as u64;
            if random.unit() < expected - expected.floor() {
                count += 1;
            }
            for _ in 0..count {
                let (mut s, mut r) = (random.unit(), random.unit());
                if s + r > 1.0 {
                    s = 1.0 - s;
                    r = 1.0 - r;
                }
                let p = t[0] + e1 * s + e2 * r;
                let p = Point3::new(p.x as f32, p.y as f32, p.z as f32);
                if let Some(key) = self.grid.key_of(&p) {
                    keys.push(key);
                }
            }
            report.samples += count;
        }
        progress(triangles.len(), triangles.len());
        Ok(keys)
    }
}

fn triangles_area(triangles: &[[Point3<f64>; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| (t[1] - t[0]).cross(&(t[2] - t[0])).norm() / 2.0)
        .sum()
}

/// Every cell the triangle `index` touches, into `cells` (separating-axis test per candidate
/// cell, candidates taken column by column along the triangle's dominant normal axis).
fn voxelize_triangle(
    grid: &Grid,
    index: usize,
    t: &[Point3<f64>; 3],
    cells: &mut Vec<Key>,
) -> Result<(), MapError> {
    let resolution = grid.resolution();
    let lo = t[0].inf(&t[1]).inf(&t[2]);
    let hi = t[0].sup(&t[1]).sup(&t[2]);
    let key_range = |a: usize| -> Result<(u16, u16), MapError> {
        match (
            grid.axis_key(lo[a] - TOUCH_TOLERANCE),
            grid.axis_key(hi[a] + TOUCH_TOLERANCE),
        ) {
            (Some(l), Some(h)) => Ok((l, h)),
            _ => Err(MapError::Input(format!(
                "triangle {index} lies outside the map's extent (±{} m at resolution {resolution} m)",
                resolution * 32768.0
            ))),
        }
    };
    let ranges = [key_range(0)?, key_range(1)?, key_range(2)?];
    let normal = (t[1] - t[0]).cross(&(t[2] - t[0]));
    let w = normal.iamax();
    let (u, v) = ((w + 1) % 3, (w + 2) % 3);
    let d = normal.dot(&t[0].coords);
    let test = TriangleCubeTest::new(t, resolution / 2.0);
    for ku in ranges[u].0..=ranges[u].1 {
        for kv in ranges[v].0..=ranges[v].1 {
            let (mut w_lo, mut w_hi) = ranges[w];
            if normal[w] != 0.0 {
                // Where the triangle's plane crosses this column, from its four corners.
                let u0 = grid.axis_lower(ku);
                let v0 = grid.axis_lower(kv);
                let mut low = f64::INFINITY;
                let mut high = f64::NEG_INFINITY;
                for (cu, cv) in [
                    (u0, v0),
                    (u0 + resolution, v0),
                    (u0, v0 + resolution),
                    (u0 + resolution, v0 + resolution),
                ] {
                    let cw = (d - normal[u] * cu - normal[v] * cv) / normal[w];
                    low = low.min(cw);
                    high = high.max(cw);
                }
                let margin = TOUCH_TOLERANCE + resolution * 1e-9;
                if let Some(k) = grid.axis_key(low - margin) {
                    w_lo = w_lo.max(k);
                }
                if let Some(k) = grid.axis_key(high + margin) {
                    w_hi = w_hi.min(k);
                }
            }
            for kw in w_lo..=w_hi {
                let mut key = [0u16; 3];
                key[u] = ku;
                key[v] = kv;
                key[w] = kw;
                let key = Key(key);
                let center = Point3::new(
                    grid.axis_center(key.0[0]),
                    grid.axis_center(key.0[1]),
                    grid.axis_center(key.0[2]),
                );
                if test.touches(&center) {
                    cells.push(key);
                }
            }
        }
    }
    Ok(())
}

/// Akenine-Möller's triangle/cube overlap test (13 separating axes), touching counted as
/// overlap, prepared once per triangle and cube size: per cube, one dot product per axis.
struct TriangleCubeTest {
    /// Per axis: the axis, the triangle's extent along it, and the cube's half extent along it
    /// plus the tolerance.
    axes: Vec<(Vector3<f64>, f64, f64, f64)>,
}

impl TriangleCubeTest {
    fn new(t: &[Point3<f64>; 3], half: f64) -> Self {
        let edges = [t[1] - t[0], t[2] - t[1], t[0] - t[2]];
        let mut candidates = vec![
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            edges[0].cross(&edges[1]),
        ];
        for e in &edges {
            for unit in [Vector3::x(), Vector3::y(), Vector3::z()] {
                candidates.push(unit.cross(e));
            }
        }
        let axes = candidates
            .into_iter()
            .filter(|axis| *axis != Vector3::zeros())
            .map(|axis| {
                let p = [
                    axis.dot(&t[0].coords),
                    axis.dot(&t[1].coords),
                    axis.dot(&t[2].coords),
                ];
                let reach = half * axis.abs().sum() + TOUCH_TOLERANCE * axis.norm();
                (
                    axis,
                    p[0].min(p[1]).min(p[2]),
                    p[0].max(p[1]).max(p[2]),
                    reach,
                )
            })
            .collect();
        Self { axes }
    }

    fn touches(&self, center: &Point3<f64>) -> bool {
        self.axes.iter().all(|(axis, min, max, reach)| {
            let c = axis.dot(&center.coords);
            *min - c <= *reach && *max - c >= -*reach
        })
    }
}

#[cfg(test)]
fn triangle_touches_cube(t: &[Point3<f64>; 3], center: &Point3<f64>, half: f64) -> bool {
    TriangleCubeTest::new(t, half).touches(center)
}

/// Edges (between distinct vertex positions) not shared by exactly two triangles.
fn open_edges(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> usize {
    let mut ids: HashMap<[u64; 3], u32> = HashMap::new();
    let position_id = |i: u32, ids: &mut HashMap<[u64; 3], u32>| {
        let v = vertices[i as usize];
        let bits = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        let next = ids.len() as u32;
        *ids.entry(bits).or_insert(next)
    };
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for t in triangles {
        if t.iter().any(|&i| i as usize >= vertices.len()) {
            continue;
        }
        let p = [
            position_id(t[0], &mut ids),
            position_id(t[1], &mut ids),
            position_id(t[2], &mut ids),
        ];
        for (a, b) in [(p[0], p[1]), (p[1], p[2]), (p[2], p[0])] {
            if a != b {
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
    }
    edges.values().filter(|&&n| n != 2).count()
}

/// The cells enclosed by a closed shell of cells: a 6-connected flood from outside the shell's
/// bounding box; what it cannot reach, and is not shell, is inside.
fn solid_interior(shell: &[Key]) -> Result<Vec<Key>, String> {
    let Some(first) = shell.first() else {
        return Ok(Vec::new());
    };
    let mut lo = first.0.map(i64::from);
    let mut hi = lo;
    for k in shell {
        for a in 0..3 {
            lo[a] = lo[a].min(i64::from(k.0[a]));
            hi[a] = hi[a].max(i64::from(k.0[a]));
        }
    }
    // One cell of margin all round, so that the outside is connected.
    let lo = lo.map(|v| v - 1);
    let dims: [i64; 3] = std::array::from_fn(|a| hi[a] + 1 - lo[a] + 1);
    let total = dims.iter().map(|d| *d as u64).product::<u64>();
    if total > MAX_FILL_CELLS {
        return Err(format!(
            "the solid fill needs a grid of {total} cells, more than {MAX_FILL_CELLS}: use a coarser resolution"
        ));
    }
    let index = |p: [i64; 3]| ((p[2] * dims[1] + p[1]) * dims[0] + p[0]) as usize;
    let words = (total as usize).div_ceil(64);
    let get = |bits: &[u64], i: usize| bits[i >> 6] >> (i & 63) & 1 == 1;
    let set = |bits: &mut [u64], i: usize| bits[i >> 6] |= 1 << (i & 63);
    let mut blocked = vec![0u64; words];
    for k in shell {
        set(
            &mut blocked,
            index(std::array::from_fn(|a| i64::from(k.0[a]) - lo[a])),
        );
    }
    let mut outside = vec![0u64; words];
    // The stack holds cell numbers (4 bytes; the grid has fewer than 2^32 cells).
    let mut stack: Vec<u32> = vec![0];
    set(&mut outside, 0);
    while let Some(i) = stack.pop() {
        let i = i64::from(i);
        let p = [
            i % dims[0],
            (i / dims[0]) % dims[1],
            i / (dims[0] * dims[1]),
        ];
        for (axis, step) in [(0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1)] {
            let mut q = p;
            q[axis] += step;
            if q[axis] < 0 || q[axis] >= dims[axis] {
                continue;
            }
            let j = index(q);
            if !get(&outside, j) && !get(&blocked, j) {
                set(&mut outside, j);
                stack.push(j as u32);
            }
        }
    }
    let mut inside = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let i = index([x, y, z]);
                if !get(&outside, i) && !get(&blocked, i) {
                    inside.push(Key([
                        (x + lo[0]) as u16,
                        (y + lo[1]) as u16,
                        (z + lo[2]) as u16,
                    ]));
                }
            }
        }
    }
    Ok(inside)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_test_separates_and_touches() {
        let t = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        assert!(triangle_touches_cube(
            &t,
            &Point3::new(0.2, 0.2, 0.05),
            0.05
        ));
        // Touching the plane from above, at a face; just above it, apart.
        assert!(!triangle_touches_cube(
            &t,
            &Point3::new(0.2, 0.2, 0.050_001),
            0.05
        ));
        // Touching at an edge of the cube only (beyond the vertex at the origin, diagonally).
        assert!(triangle_touches_cube(
            &t,
            &Point3::new(-0.05, -0.05, 0.0),
            0.05
        ));
        assert!(!triangle_touches_cube(
            &t,
            &Point3::new(-0.050_001, -0.05, 0.0),
            0.05
        ));
        // At a corner: the cube's corner on the triangle's vertex.
        assert!(triangle_touches_cube(
            &t,
            &Point3::new(-0.05, -0.05, 0.05),
            0.05
        ));
        // Beyond the hypotenuse.
        assert!(!triangle_touches_cube(
            &t,
            &Point3::new(0.6, 0.6, 0.0),
            0.05
        ));
        assert!(triangle_touches_cube(
            &t,
            &Point3::new(0.54, 0.54, 0.0),
            0.05
        ));
    }
}
