//! `odt-dev map-bench`: the CAD map build and the depth-cloud insertion timed on a peer scenario
//! file, as the OctoMap peer times them.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use nalgebra::Point3;
use serde_json::json;

use odt::config::Config;
use odt::map::{CadMode, CadModel, MapStats, OccupancyMap};
use odt::mesh::TriangleMesh;

use crate::scenario::{Beam, Scenario};
use crate::stats::{median, write_json};

/// What `odt-dev map-bench` measures.
pub struct BenchRequest<'a> {
    pub scenario: &'a Path,
    /// Resolutions to measure; the scenario's when empty.
    pub resolutions: Vec<f64>,
    pub reps: usize,
    pub json: Option<&'a Path>,
}

/// OctoMap's `memoryUsage()` of a tree of this shape (16-byte nodes, a 64-byte child pointer
/// array per inner node), without the constant size of the tree object.
fn octomap_memory(stats: &MapStats) -> usize {
    16 * stats.nodes + 64 * (stats.nodes - stats.leaves)
}

/// `odt-dev map-bench`: the map's costs on a peer scenario, measured as the OctoMap peer measures
/// them: the CAD map from the surface samples (one hit per sample), and one insertion of the
/// depth cloud with ray clearing, each on a fresh map, medians over the repetitions.
pub fn bench(config: &Config, request: &BenchRequest) -> Result<()> {
    let scenario = Scenario::read(request.scenario)?;
    let resolutions = scenario.resolutions_or(&request.resolutions);
    let reps = request.reps.max(1);
    let to_f32 = |p: &Point3<f64>| Point3::new(p.x as f32, p.y as f32, p.z as f32);
    let cad = scenario.cad_points_f32();
    let beams = beams_mesh(&scenario.beams);
    let mut results = Vec::new();
    for &resolution in &resolutions {
        let mut build_times = Vec::new();
        let mut built = None;
        for _ in 0..reps {
            let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
            let started = Instant::now();
            map.insert_point_hits(&cad, false);
            build_times.push(started.elapsed().as_secs_f64());
            built = Some(map);
        }
        let build_stats = built.as_ref().map(OccupancyMap::stats);
        let mut result = json!({
            "res": resolution,
            "build": {
                "cad_points": cad.len(),
                "median_s": median(&build_times),
                "runs_s": build_times,
                "nodes": build_stats.map(|s| s.nodes),
                "leaves": build_stats.map(|s| s.leaves),
                "occupied_leaves": build_stats.map(|s| s.occupied_leaves),
                "bytes": build_stats.map(|s| s.bytes_used),
                "octomap_memory_bytes": build_stats.as_ref().map(octomap_memory),
            },
        });
        // ODT's default CAD mode on the exact geometry (the beams as boxes): no OctoMap
        // counterpart, measured for what it costs.
        let model = CadModel {
            name: "beams".into(),
            file: request.scenario.to_path_buf(),
            world_from_model: nalgebra::Isometry3::identity(),
            scale: nalgebra::Vector3::repeat(1.0),
            mode: CadMode::Voxelize,
            fill: false,
        };
        let mut voxelize_times = Vec::new();
        let mut voxelized = None;
        for _ in 0..reps {
            let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
            let started = Instant::now();
            map.insert_cad_model(&model, &beams, false, &mut |_, _| {})?;
            voxelize_times.push(started.elapsed().as_secs_f64());
            voxelized = Some(map);
        }
        // Samples of the surface whose cells the exact voxelization does not hold (the samples
        // are rounded to 10 µm in the file, so a few may fall just outside).
        let outside = voxelized.as_ref().map(|v| {
            let mut cells = std::collections::HashSet::new();
            v.for_each_occupied(None, |voxel| {
                let n = 1u16 << (odt::map::TREE_DEPTH - voxel.depth);
                for dx in 0..n {
                    for dy in 0..n {
                        for dz in 0..n {
                            let k = voxel.min_key.0;
                            cells.insert([k[0] + dx, k[1] + dy, k[2] + dz]);
                        }
                    }
                }
            });
            cad.iter()
                .filter_map(|p| v.grid().key_of(p))
                .filter(|k| !cells.contains(&k.0))
                .count()
        });
        let voxelized_stats = voxelized.as_ref().map(OccupancyMap::stats);
        result["voxelize"] = json!({
            "triangles": beams.triangles.len(),
            "median_s": median(&voxelize_times),
            "runs_s": voxelize_times,
            "occupied_leaves": voxelized_stats.map(|s| s.occupied_leaves),
            "samples_outside": outside,
        });
        if let Some(sensor) = &scenario.sensor {
            let points: Vec<Point3<f32>> = sensor.points.iter().map(to_f32).collect();
            let origin = to_f32(&sensor.origin);
            let mut times = Vec::new();
            let mut stats = None;
            let mut report = None;
            for _ in 0..reps {
                let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
                let started = Instant::now();
                report = Some(map.insert_point_cloud(&points, origin, Some(sensor.max_range))?);
                times.push(started.elapsed().as_secs_f64());
                stats = Some(map.stats());
            }
            let m = median(&times);
            result["insert"] = json!({
                "points": points.len(),
                "max_range": sensor.max_range,
                "median_s": m,
                "runs_s": times,
                "points_per_s": points.len() as f64 / m,
                // The distinct cells the rays touched: those updated as free, and as occupied.
                "free_cells": report.map(|r| r.free_cells),
                "occupied_cells": report.map(|r| r.occupied_cells),
                "nodes": stats.map(|s| s.nodes),
                "occupied_leaves": stats.map(|s| s.occupied_leaves),
                "bytes": stats.map(|s| s.bytes_used),
                "octomap_memory_bytes": stats.as_ref().map(octomap_memory),
            });
        }
        println!("{}", serde_json::to_string(&result)?);
        results.push(result);
    }
    if let Some(path) = request.json {
        let document = json!({
            "scenario": request.scenario.display().to_string(),
            "reps": reps,
            "threads": std::thread::available_parallelism().map_or(1, |n| n.get()),
            "resolutions": results,
        });
        write_json(path, &document)?;
    }
    Ok(())
}

/// The scenario's beams (oriented boxes) as a triangle mesh, 12 triangles per box.
fn beams_mesh(beams: &[Beam]) -> TriangleMesh {
    let mut mesh = TriangleMesh {
        vertices: Vec::with_capacity(beams.len() * 8),
        triangles: Vec::with_capacity(beams.len() * 12),
    };
    // Corner i has the sign of bit 0, 1, 2 of i on x, y, z; faces wound outwards.
    const FACES: [[u32; 4]; 6] = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for beam in beams {
        let base = mesh.vertices.len() as u32;
        for i in 0..8 {
            let sign = |bit: u32| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
            let h = beam.half_extents;
            let local = Point3::new(sign(0) * h.x, sign(1) * h.y, sign(2) * h.z);
            mesh.vertices.push(beam.world_from_box * local);
        }
        for [a, b, c, d] in FACES {
            mesh.triangles.push([base + a, base + b, base + c]);
            mesh.triangles.push([base + a, base + c, base + d]);
        }
    }
    mesh
}
