//! `odt-dev snapshot-bench`: what handing each new map to the distances costs, cloud after
//! cloud, as the node's two threads do it: the sensing thread integrates a cloud and copies the
//! map, the distances' thread makes the copy current and gives the one it replaces back, and the
//! sensing thread frees that one before the next cloud.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use nalgebra::{Point3, Vector3};
use serde_json::json;

use odt::config::Config;
use odt::map::OccupancyMap;
use odt::tracking::{Now, Tracker};

use crate::scenario::Scenario;
use crate::stats::{median, percentile, write_json};

/// What `odt-dev snapshot-bench` measures.
pub struct SnapshotRequest<'a> {
    pub scenario: &'a Path,
    /// Resolutions to measure; the scenario's when empty.
    pub resolutions: Vec<f64>,
    /// Clouds integrated one after another into one map.
    pub clouds: usize,
    /// The sensor's max range, m; the scenario's when `None`.
    pub max_range: Option<f64>,
    pub json: Option<&'a Path>,
}

/// The cloud's shift for its `index`-th integration: a camera that moves by up to 1.5 cells per
/// axis between clouds, so that every cloud changes cells (the same cloud again would soon
/// change none, its cells at the clamps). Deterministic (golden-ratio steps).
fn shift(index: usize, resolution: f64) -> Vector3<f64> {
    let step = |axis: f64| {
        let phase = (index as f64 * (0.618_033_988_75 + 0.1 * axis)).fract();
        (phase - 0.5) * 3.0 * resolution
    };
    Vector3::new(step(0.0), step(1.0), step(2.0))
}

/// `odt-dev snapshot-bench`: per resolution, the scenario's CAD samples as the map, then
/// `clouds` shifted copies of its depth cloud.
pub fn bench(config: &Config, request: &SnapshotRequest) -> Result<()> {
    let scenario = Scenario::read(request.scenario)?;
    let sensor = scenario
        .sensor
        .as_ref()
        .with_context(|| format!("{}: the scenario has no sensor", request.scenario.display()))?;
    let robot = config.robots.model()?;
    let to_f32 = |p: &Point3<f64>| Point3::new(p.x as f32, p.y as f32, p.z as f32);
    let cad = scenario.cad_points_f32();
    let max_range = request.max_range.unwrap_or(sensor.max_range);
    let mut results = Vec::new();
    for resolution in scenario.resolutions_or(&request.resolutions) {
        let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
        map.insert_point_hits(&cad, false);
        let mut tracker = Tracker::new(
            robot.clone(),
            map.snapshot(),
            &config.map,
            config.distance,
            config.node.joint_state_timeout,
            Now::at(0),
        );
        let mut given_back: Vec<Arc<OccupancyMap>> = Vec::new();
        let (mut integrate_s, mut snapshot_s, mut swap_s, mut reclaim_s) =
            (vec![], vec![], vec![], vec![]);
        let (mut unshared, mut changed, mut map_bytes) = (vec![], vec![], vec![]);
        for index in 0..request.clouds {
            // The sensing thread: the maps given back are reclaimed before the cloud.
            let started = Instant::now();
            for old in given_back.drain(..) {
                map.reclaim(old);
            }
            reclaim_s.push(started.elapsed().as_secs_f64());
            let offset = shift(index, resolution);
            let points: Vec<Point3<f32>> = sensor
                .points
                .iter()
                .map(|p| to_f32(&(p + offset)))
                .collect();
            let started = Instant::now();
            map.insert_point_cloud(&points, to_f32(&(sensor.origin + offset)), Some(max_range))?;
            integrate_s.push(started.elapsed().as_secs_f64());
            let started = Instant::now();
            let snapshot = Arc::new(map.snapshot());
            snapshot_s.push(started.elapsed().as_secs_f64());
            // What the new map holds apart from the one the distances read meanwhile.
            let change = snapshot.unshared_with(&tracker.map().map);
            unshared.push(change.bytes as f64);
            changed.push(change.bytes_of_changed_nodes as f64);
            map_bytes.push(snapshot.stats().bytes_used as f64);
            // The distances' thread: the new map current, the old one given back.
            let started = Instant::now();
            let (replaced, answer) = tracker.map_changed(snapshot, Now::at(index as i64 + 1));
            given_back.push(replaced);
            swap_s.push(started.elapsed().as_secs_f64());
            debug_assert!(
                answer.is_none(),
                "no joint state was used: nothing to answer"
            );
        }
        let micros = |s: &[f64]| {
            let us: Vec<f64> = s.iter().map(|v| v * 1e6).collect();
            json!({"median_us": median(&us), "p99_us": percentile(&us, 0.99), "max_us": us.iter().cloned().fold(0.0, f64::max)})
        };
        let ratios: Vec<f64> = unshared
            .iter()
            .zip(&changed)
            .map(|(u, c)| u / c.max(1.0))
            .collect();
        let result = json!({
            "res": resolution,
            "clouds": request.clouds,
            "max_range": max_range,
            "integrate": micros(&integrate_s),
            "snapshot_sensing_thread": micros(&snapshot_s),
            "swap_distances_thread": micros(&swap_s),
            "reclaim_sensing_thread": micros(&reclaim_s),
            "map_bytes_median": median(&map_bytes),
            "unshared_bytes_median": median(&unshared),
            "changed_node_bytes_median": median(&changed),
            "unshared_per_changed_median": median(&ratios),
            "unshared_per_changed_max": ratios.iter().cloned().fold(0.0, f64::max),
        });
        println!("{}", serde_json::to_string(&result)?);
        results.push(result);
    }
    if let Some(path) = request.json {
        let document = json!({
            "scenario": request.scenario.display().to_string(),
            "resolutions": results,
        });
        write_json(path, &document)?;
    }
    Ok(())
}
