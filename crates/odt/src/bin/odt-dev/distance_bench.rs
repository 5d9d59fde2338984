//! `odt-dev bench`: the distance engine (search and the paper's bounding_box method) timed on a
//! peer scenario file, its map built from the CAD samples as the peer builds it.

use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};
use nalgebra::{Isometry3, Translation3};
use serde_json::{json, Value};

use odt::cli::distance::{number, point};
use odt::config::Config;
use odt::distance::{
    CylinderDistance, DistanceQuery, DistanceReport, Method, PlacedCylinder, Status,
};
use odt::map::OccupancyMap;

use crate::scenario::{Scenario, ScenarioConfig};
use crate::stats::{median, percentile, write_json};

/// What `odt-dev bench` measures.
pub struct BenchRequest<'a> {
    pub scenario: &'a Path,
    /// Resolutions to measure; the scenario's when empty.
    pub resolutions: Vec<f64>,
    /// The margin; the scenario's when `None`.
    pub margin: Option<f64>,
    pub reps: usize,
    /// Steps of the trajectory between two consecutive configurations.
    pub steps: usize,
    /// Search a snapshot of the map, as the node does once clouds come in.
    pub snapshot: bool,
    pub json: &'a Path,
}

/// Runs a query and returns it with its time, ms.
fn timed(
    query: &DistanceQuery,
    map: &OccupancyMap,
    cylinders: &[Option<PlacedCylinder>],
) -> (DistanceReport, f64) {
    let started = Instant::now();
    let report = query.run(map, cylinders);
    (report, started.elapsed().as_secs_f64() * 1e3)
}

/// Searches of one configuration run back to back for its warm time.
const WARM_QUERIES: usize = 200;

/// Two results agree when their distances (+inf out of range) are within this, m.
const AGREEMENT: f64 = 1e-9;

fn effective(result: &CylinderDistance) -> f64 {
    match result.status {
        Status::Ok => result.distance,
        _ => f64::INFINITY,
    }
}

/// Where the two methods differ on a cylinder whose nearest voxel the paper's box holds (where
/// they must agree); `Ok(misses)` counts the cylinders whose nearest voxel lies outside the box.
fn compare(
    query: &DistanceQuery,
    cylinders: &[Option<PlacedCylinder>],
    search: &DistanceReport,
    bounding_box: &DistanceReport,
) -> std::result::Result<usize, String> {
    let region = query.paper_box(cylinders);
    let mut misses = 0;
    for (i, (s, b)) in search
        .cylinders
        .iter()
        .zip(&bounding_box.cylinders)
        .enumerate()
    {
        let (ds, db) = (effective(s), effective(b));
        if ds == db || (ds - db).abs() <= AGREEMENT {
            continue;
        }
        let in_box = match (&region, &s.closest) {
            (Some(r), Some(c)) => r.contains(&c.voxel_center),
            _ => false,
        };
        if in_box || db < ds - AGREEMENT {
            return Err(format!(
                "cylinder {i}: search {ds} m, bounding_box {db} m (the box holds the search's \
                 voxel: {in_box})"
            ));
        }
        misses += 1;
    }
    Ok(misses)
}

fn cylinder_json(result: &CylinderDistance) -> Value {
    json!({
        "status": result.status.name(),
        "distance": number(result.distance),
        "voxel_center": point(result.closest.map(|c| c.voxel_center)),
        "voxel_size": number(result.closest.map_or(f64::NAN, |c| c.voxel_size)),
        "in_collision": result.in_collision,
    })
}

/// A smooth motion through the scenario's configurations and back to the first: every
/// cylinder's pose eased (cosine) from one configuration to the next, `steps` per segment.
pub fn trajectory(configs: &[ScenarioConfig], steps: usize) -> Vec<Vec<Option<PlacedCylinder>>> {
    let mut poses = Vec::new();
    for (k, from) in configs.iter().enumerate() {
        let to = &configs[(k + 1) % configs.len()];
        for step in 0..steps {
            let t = step as f64 / steps as f64;
            let eased = 0.5 - 0.5 * (std::f64::consts::PI * t).cos();
            let cylinders = from
                .cylinders
                .iter()
                .zip(&to.cylinders)
                .map(|(a, b)| {
                    let (pa, pb) = (&a.world_from_cylinder, &b.world_from_cylinder);
                    let translation = pa.translation.vector.lerp(&pb.translation.vector, eased);
                    let rotation = pa
                        .rotation
                        .try_slerp(&pb.rotation, eased, 1e-12)
                        .unwrap_or(pa.rotation);
                    Some(PlacedCylinder {
                        radius: a.radius,
                        half_height: a.half_height,
                        world_from_cylinder: Isometry3::from_parts(
                            Translation3::from(translation),
                            rotation,
                        ),
                    })
                })
                .collect();
            poses.push(cylinders);
        }
    }
    poses
}

/// `odt-dev bench`: both methods on every configuration of a peer scenario (the map built from the
/// CAD samples as the peer builds it), medians over the repetitions, and a trajectory.
pub fn bench(config: &Config, request: &BenchRequest) -> Result<()> {
    let scenario = Scenario::read(request.scenario)?;
    let resolutions = scenario.resolutions_or(&request.resolutions);
    let margin = request.margin.unwrap_or(scenario.margin);
    if !(margin.is_finite() && margin >= 0.0) {
        bail!("--margin must be a finite number of metres >= 0, got {margin}");
    }
    let reps = request.reps.max(1);
    let search = DistanceQuery {
        margin,
        method: Method::Search,
    };
    let bounding_box = DistanceQuery {
        method: Method::BoundingBox,
        ..search
    };
    let cad = scenario.cad_points_f32();
    let motion = trajectory(&scenario.configs, request.steps.max(1));
    let mut out = std::io::stdout().lock();
    let mut results = Vec::new();
    for &resolution in &resolutions {
        let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
        map.insert_point_hits(&cad, false);
        if request.snapshot {
            map = map.snapshot();
        }
        let occupied_leaves = map.stats().occupied_leaves;
        writeln!(
            out,
            "resolution {resolution} m, margin {margin} m: {occupied_leaves} occupied leaves"
        )?;
        writeln!(
            out,
            "  {:<16} {:>8} {:>9} {:>14} {:>14} {:>16} {:>8}",
            "config", "in box", "reached", "search ms", "warm ms", "bounding_box ms", "ratio"
        )?;
        let mut configs = Vec::new();
        for scenario_config in &scenario.configs {
            let cylinders: Vec<Option<PlacedCylinder>> = scenario_config
                .cylinders
                .iter()
                .cloned()
                .map(Some)
                .collect();
            let (mut t_search, mut t_box) = (Vec::new(), Vec::new());
            let mut last = None;
            for _ in 0..reps {
                let (s, ts) = timed(&search, &map, &cylinders);
                let (b, tb) = timed(&bounding_box, &map, &cylinders);
                t_search.push(ts);
                t_box.push(tb);
                last = Some((s, b));
            }
            let Some((s, b)) = last else { continue };
            let misses = compare(&search, &cylinders, &s, &b).map_err(|e| {
                anyhow::anyhow!(
                    "the methods disagree at {resolution} m on '{}': {e}",
                    scenario_config.name
                )
            })?;
            // Each cylinder alone (the others without a pose): its narrow-phase pairs, the nodes it
            // opened and its time.
            let alone: Vec<(usize, usize, f64)> = (0..cylinders.len())
                .map(|i| {
                    let one: Vec<Option<PlacedCylinder>> = cylinders
                        .iter()
                        .enumerate()
                        .map(|(j, c)| if i == j { c.clone() } else { None })
                        .collect();
                    let runs: Vec<(DistanceReport, f64)> =
                        (0..reps).map(|_| timed(&search, &map, &one)).collect();
                    let times: Vec<f64> = runs.iter().map(|(_, t)| *t).collect();
                    let report = &runs[0].0;
                    (report.voxels_in_region, report.nodes_opened, median(&times))
                })
                .collect();
            // The same configuration searched again and again with nothing in between, so that
            // the caches hold what the search reads (as in a node answering joint states of a
            // slow motion on one map), where `t_search_ms` has the paper's method run between
            // two searches and evict them.
            let warm: Vec<f64> = (0..WARM_QUERIES)
                .map(|_| timed(&search, &map, &cylinders).1)
                .collect();
            let (ms, mb, mw) = (median(&t_search), median(&t_box), median(&warm));
            writeln!(
                out,
                "  {:<16} {:>8} {:>9} {:>14.4} {:>14.4} {:>16.3} {:>7.0}x",
                scenario_config.name,
                b.voxels_in_region,
                s.voxels_in_region,
                ms,
                mw,
                mb,
                mb / ms
            )?;
            configs.push(json!({
                "name": scenario_config.name,
                "voxels_in_box": b.voxels_in_region,
                "voxels_reached": s.voxels_in_region,
                "nodes_opened": s.nodes_opened,
                "t_search_ms": ms,
                "t_search_warm_ms": mw,
                "t_bounding_box_ms": mb,
                "t_search_p99_ms": percentile(&t_search, 0.99),
                "t_bounding_box_p99_ms": percentile(&t_box, 0.99),
                "box_misses": misses,
                "cylinders": s.cylinders.iter().map(cylinder_json).collect::<Vec<_>>(),
                "pairs_per_cylinder": alone.iter().map(|a| a.0).collect::<Vec<_>>(),
                "nodes_opened_per_cylinder": alone.iter().map(|a| a.1).collect::<Vec<_>>(),
                "t_search_alone_ms": alone.iter().map(|a| a.2).collect::<Vec<_>>(),
            }));
        }
        let (mut t_search, mut t_box) = (Vec::new(), Vec::new());
        let mut misses = 0;
        // A robot's joint states come one after another: each method runs the whole motion in
        // turn, step after step, as a node would.
        let searched: Vec<DistanceReport> = motion
            .iter()
            .map(|cylinders| {
                let (report, t) = timed(&search, &map, cylinders);
                t_search.push(t);
                report
            })
            .collect();
        for (step, (cylinders, s)) in motion.iter().zip(&searched).enumerate() {
            let (b, t) = timed(&bounding_box, &map, cylinders);
            t_box.push(t);
            misses += compare(&search, cylinders, s, &b).map_err(|e| {
                anyhow::anyhow!(
                    "the methods disagree at {resolution} m on trajectory step {step}: {e}"
                )
            })?;
        }
        let trajectory = json!({
            "steps": motion.len(),
            "t_search_p50_ms": percentile(&t_search, 0.5),
            "t_search_p99_ms": percentile(&t_search, 0.99),
            "t_bounding_box_p50_ms": percentile(&t_box, 0.5),
            "t_bounding_box_p99_ms": percentile(&t_box, 0.99),
            "box_misses": misses,
        });
        writeln!(
            out,
            "  trajectory, {} steps: search p50 {:.4} ms p99 {:.4} ms; bounding_box p50 {:.3} ms p99 {:.3} ms",
            motion.len(),
            percentile(&t_search, 0.5),
            percentile(&t_search, 0.99),
            percentile(&t_box, 0.5),
            percentile(&t_box, 0.99),
        )?;
        results.push(json!({
            "res": resolution,
            "occupied_leaves": occupied_leaves,
            "configs": configs,
            "trajectory": trajectory,
        }));
    }
    let document = json!({
        "scenario": request.scenario.display().to_string(),
        "margin": margin,
        "reps": reps,
        "snapshot": request.snapshot,
        "resolutions": results,
    });
    write_json(request.json, &document)?;
    Ok(())
}
