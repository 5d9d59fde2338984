//! `odt map build | insert | info`: the occupancy map from the command line.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Point3;
use serde_json::json;

use odt::config::Config;
use odt::map::{Aabb, CadMode, CadModel, MapStats, OccupancyMap};
use odt::mesh::TriangleMesh;
use odt::pcd::read_pcd;
use odt::robot::{RobotModel, SelfFilter};

use super::median;

/// A progress bar on stderr for the triangles of each CAD model; hidden when stderr is not a
/// terminal.
fn triangle_progress() -> impl FnMut(&str, usize, usize) {
    let mut bar: Option<(String, ProgressBar)> = None;
    move |model: &str, done: usize, total: usize| {
        if bar.as_ref().is_none_or(|(name, _)| name != model) {
            if let Some((_, old)) = bar.take() {
                old.finish();
            }
            let new = ProgressBar::new(total as u64);
            new.set_style(
                ProgressStyle::with_template(
                    "{msg} [{bar:40}] {pos}/{len} triangles ({elapsed}, eta {eta})",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            new.set_message(model.to_string());
            bar = Some((model.to_string(), new));
        }
        if let Some((_, b)) = &bar {
            b.set_position(done as u64);
            if done == total {
                b.finish();
            }
        }
    }
}

/// `odt map build`: the map of the params file's CAD models (and `map.file`).
pub fn build(config: &Config, out: &Path) -> Result<()> {
    let started = Instant::now();
    let (map, reports) = OccupancyMap::from_config(&config.map, &mut triangle_progress())?;
    let elapsed = started.elapsed().as_secs_f64();
    for (model, report) in config.map.cad_models.iter().zip(&reports) {
        for warning in &report.warnings {
            eprintln!("odt: warning: {warning}");
        }
        eprintln!(
            "odt: {}: {} triangles, {:.3} m², {} surface cells{}{}",
            model.name,
            report.triangles,
            report.surface_area,
            report.surface_cells,
            if report.samples > 0 {
                format!(" from {} samples", report.samples)
            } else {
                String::new()
            },
            if model.fill {
                format!(", {} filled inside", report.filled_cells)
            } else {
                String::new()
            },
        );
    }
    map.write_file(out)?;
    let stats = map.stats();
    eprintln!(
        "odt: wrote {} ({} occupied leaves at {} m) in {elapsed:.3} s",
        out.display(),
        stats.occupied_leaves,
        stats.resolution
    );
    Ok(())
}

/// The map `odt map insert` starts from.
pub enum Start {
    Empty,
    File(PathBuf),
    /// The params file's map: `map.file` and the CAD models.
    Config,
}

/// Where `odt map insert` starts from and what it inserts.
pub struct InsertRequest<'a> {
    pub start: Start,
    pub hits_only: bool,
    /// Joint values at which the robot is filtered out of the cloud.
    pub self_filter: Option<Vec<(String, f64)>>,
    pub resolution: Option<f64>,
    pub pcd: &'a Path,
    pub origin: Point3<f32>,
    pub max_range: Option<f64>,
    pub out: &'a Path,
}

/// `odt map insert`: one depth cloud from a PCD file into a map.
pub fn insert(config: &Config, request: &InsertRequest) -> Result<()> {
    if request.resolution.is_some() && !matches!(request.start, Start::Empty) {
        bail!("--resolution applies to a new, empty map only");
    }
    let mut map = match &request.start {
        Start::File(path) => OccupancyMap::read_file(path, config.map.occupancy)?,
        Start::Config => OccupancyMap::from_config(&config.map, &mut triangle_progress())?.0,
        Start::Empty => OccupancyMap::new(
            request.resolution.unwrap_or(config.map.resolution),
            config.map.occupancy,
        )?,
    };
    map.set_protect_static(config.map.static_cad);
    let mut cloud = read_pcd(request.pcd)?;
    if let Some(joints) = &request.self_filter {
        let robot = RobotModel::load(&config.robot)?;
        let mut positions = robot.unknown_positions();
        let warnings = robot
            .set_positions(&mut positions, joints.iter().map(|(n, v)| (n.as_str(), *v)))
            .context("--self-filter")?;
        for warning in warnings {
            eprintln!("odt: warning: {warning}");
        }
        let filter = SelfFilter::new(
            &robot,
            &robot.place(&positions),
            config.map.self_filter_padding,
        );
        if filter.unplaced > 0 {
            eprintln!(
                "odt: warning: {} cylinders have no pose (joints not given) and filter nothing",
                filter.unplaced
            );
        }
        let dropped = filter.retain_outside(&mut cloud.points);
        eprintln!("odt: self filter dropped {dropped} points on the robot");
    }
    let started = Instant::now();
    if request.hits_only {
        map.insert_point_hits(&cloud.points, false);
        map.write_file(request.out)?;
        eprintln!(
            "odt: inserted {} points as hits in {:.3} s; wrote {}",
            cloud.points.len(),
            started.elapsed().as_secs_f64(),
            request.out.display()
        );
        return Ok(());
    }
    let report = map
        .insert_point_cloud(&cloud.points, request.origin, request.max_range)
        .with_context(|| format!("inserting {}", request.pcd.display()))?;
    let elapsed = started.elapsed().as_secs_f64();
    map.write_file(request.out)?;
    eprintln!(
        "odt: inserted {} points ({} not finite, {} beyond max range, {} outside the map) in \
         {elapsed:.3} s: {} cells free, {} occupied, {} static cells kept; wrote {}",
        report.points,
        report.non_finite,
        report.beyond_max_range,
        report.outside_map,
        report.free_cells,
        report.occupied_cells,
        report.static_cells_kept,
        request.out.display()
    );
    Ok(())
}

fn bounds_json(bounds: &Option<Aabb>) -> serde_json::Value {
    match bounds {
        Some(b) => json!({"min": [b.min.x, b.min.y, b.min.z], "max": [b.max.x, b.max.y, b.max.z]}),
        None => serde_json::Value::Null,
    }
}

fn bounds_text(bounds: &Option<Aabb>) -> String {
    match bounds {
        Some(b) => format!(
            "[{:.4}, {:.4}] x [{:.4}, {:.4}] x [{:.4}, {:.4}] m",
            b.min.x, b.max.x, b.min.y, b.max.y, b.min.z, b.max.z
        ),
        None => "none".into(),
    }
}

/// `odt map info`: what a map file holds.
pub fn info(config: &Config, file: &Path, as_json: bool) -> Result<()> {
    let map = OccupancyMap::read_file(file, config.map.occupancy)?;
    let MapStats {
        resolution,
        nodes,
        leaves,
        occupied_leaves,
        occupied_bounds,
        known_bounds,
        bytes_used,
        bytes_allocated,
        ..
    } = map.stats();
    let mut out = std::io::stdout().lock();
    if as_json {
        let document = json!({
            "file": file.display().to_string(),
            "resolution": resolution,
            "nodes": nodes,
            "leaves": leaves,
            "occupied_leaves": occupied_leaves,
            "free_leaves": leaves - occupied_leaves,
            "occupied_bounds": bounds_json(&occupied_bounds),
            "known_bounds": bounds_json(&known_bounds),
            "bytes": bytes_used,
            "bytes_allocated": bytes_allocated,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&document)?)?;
        return Ok(());
    }
    writeln!(out, "{}", file.display())?;
    writeln!(out, "  resolution       {resolution} m")?;
    writeln!(out, "  nodes            {nodes}")?;
    writeln!(
        out,
        "  leaves           {leaves} ({occupied_leaves} occupied, {} free)",
        leaves - occupied_leaves
    )?;
    writeln!(out, "  occupied bounds  {}", bounds_text(&occupied_bounds))?;
    writeln!(out, "  known bounds     {}", bounds_text(&known_bounds))?;
    writeln!(
        out,
        "  memory           {:.3} MB of live nodes ({:.3} MB allocated)",
        bytes_used as f64 / 1e6,
        bytes_allocated as f64 / 1e6
    )?;
    Ok(())
}

/// What `odt map bench` measures.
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

/// `odt map bench`: the map's costs on a peer scenario, measured as the OctoMap peer measures
/// them: the CAD map from the surface samples (one hit per sample), and one insertion of the
/// depth cloud with ray clearing, each on a fresh map, medians over the repetitions.
pub fn bench(config: &Config, request: &BenchRequest) -> Result<()> {
    let scenario = odt::scenario::Scenario::read(request.scenario)?;
    let resolutions = if request.resolutions.is_empty() {
        scenario.resolutions.clone()
    } else {
        request.resolutions.clone()
    };
    let reps = request.reps.max(1);
    let to_f32 = |p: &Point3<f64>| Point3::new(p.x as f32, p.y as f32, p.z as f32);
    let cad: Vec<Point3<f32>> = scenario.cad_points.iter().map(to_f32).collect();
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
            for _ in 0..reps {
                let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
                let started = Instant::now();
                map.insert_point_cloud(&points, origin, Some(sensor.max_range))?;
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
        std::fs::write(path, serde_json::to_string_pretty(&document)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// The scenario's beams (oriented boxes) as a triangle mesh, 12 triangles per box.
fn beams_mesh(beams: &[odt::scenario::Beam]) -> TriangleMesh {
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
