//! `odt-dev pairs-bench`: what robot and self pairs add to the map distances, in a cell of two
//! 8-cylinder arms on a peer scenario: the scenario's arm on its motion, and a copy of it beside
//! it (shifted along x) half a motion later. Writes every step's cylinders and the counted pairs
//! for FCL's distance of the same pairs.

use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use odt::config::Config;
use odt::distance::{CylinderPairs, DistanceQuery, Method, PairKind, PlacedCylinder, Status};
use odt::map::OccupancyMap;

use crate::distance_bench::trajectory;
use crate::scenario::Scenario;
use crate::stats::{median, percentile, write_json};

/// What `odt-dev pairs-bench` measures.
pub struct BenchRequest<'a> {
    pub scenario: &'a Path,
    /// Resolutions to measure; the scenario's when empty.
    pub resolutions: Vec<f64>,
    /// Repetitions of each step, interleaved.
    pub reps: usize,
    /// Trajectory steps between two consecutive configurations.
    pub steps: usize,
    /// Where to write the results (JSON).
    pub json: &'a Path,
    /// Where to write every step's cylinders and the pairs (text, for the FCL program).
    pub poses: &'a Path,
    /// How far the second arm stands from the first along x, m.
    pub offset: f64,
}

/// `cylinder` shifted by `offset` along x.
fn shifted(cylinder: &PlacedCylinder, offset: f64) -> PlacedCylinder {
    let mut moved = cylinder.clone();
    moved.world_from_cylinder.translation.vector.x += offset;
    moved
}

/// The counted pairs of two arms of `n` cylinders each, a chain each (cylinder i of an arm joined
/// to i + 1 by a moving joint): every pair of the two (ROBOT), and each arm's pairs but
/// neighbours (SELF).
fn counted_pairs(n: usize) -> Vec<(usize, usize, PairKind)> {
    let mut pairs = Vec::new();
    for i in 0..2 * n {
        for j in i + 1..2 * n {
            let same = (i < n) == (j < n);
            if !same {
                pairs.push((i, j, PairKind::Robot));
            } else if j - i > 1 {
                pairs.push((i, j, PairKind::Own));
            }
        }
    }
    pairs
}

fn ms_since(started: Instant) -> f64 {
    started.elapsed().as_secs_f64() * 1e3
}

/// `odt-dev pairs-bench`: per step, the map distances of both arms' cylinders alone, and with
/// every cylinder's nearest partner of each kind, interleaved; medians per step, then over the
/// steps.
pub fn bench(config: &Config, request: &BenchRequest) -> Result<()> {
    let scenario = Scenario::read(request.scenario)?;
    let resolutions = scenario.resolutions_or(&request.resolutions);
    let query = DistanceQuery {
        margin: scenario.margin,
        method: Method::Search,
    };
    let arm = trajectory(&scenario.configs, request.steps.max(1));
    let half = arm.len() / 2;
    let motion: Vec<Vec<Option<PlacedCylinder>>> = (0..arm.len())
        .map(|k| {
            let other = &arm[(k + half) % arm.len()];
            arm[k]
                .iter()
                .cloned()
                .chain(
                    other
                        .iter()
                        .map(|c| c.as_ref().map(|c| shifted(c, request.offset))),
                )
                .collect()
        })
        .collect();
    let n = arm.first().map_or(0, Vec::len);
    let counted = counted_pairs(n);
    let pairs = CylinderPairs::new(2 * n, counted.iter().copied());
    write_poses(request.poses, &motion, &counted)?;
    let cad = scenario.cad_points_f32();
    let mut out = std::io::stdout().lock();
    let mut results = Vec::new();
    for &resolution in &resolutions {
        let mut map = OccupancyMap::new(resolution, config.map.occupancy)?;
        map.insert_point_hits(&cad, false);
        let (mut t_map, mut t_both, mut t_pairs) = (Vec::new(), Vec::new(), Vec::new());
        let mut nearest = Vec::new();
        let mut within = 0;
        for cylinders in &motion {
            let (mut map_only, mut both, mut pairs_only) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..request.reps.max(1) {
                let started = Instant::now();
                std::hint::black_box(query.run(&map, cylinders));
                map_only.push(ms_since(started));
                let started = Instant::now();
                std::hint::black_box(query.run(&map, cylinders));
                std::hint::black_box(pairs.nearest(cylinders, query.margin));
                both.push(ms_since(started));
                let started = Instant::now();
                std::hint::black_box(pairs.nearest(cylinders, query.margin));
                pairs_only.push(ms_since(started));
            }
            t_map.push(median(&map_only));
            t_both.push(median(&both));
            t_pairs.push(median(&pairs_only));
            let step: Vec<serde_json::Value> = pairs
                .nearest(cylinders, query.margin)
                .iter()
                .map(|p| {
                    within += usize::from(p.status == Status::Ok);
                    json!({
                        "cylinder": p.cylinder,
                        "kind": p.kind.name(),
                        "status": p.status.name(),
                        "other": p.other,
                        "distance": if p.distance.is_finite() { json!(p.distance) } else { json!(null) },
                    })
                })
                .collect();
            nearest.push(step);
        }
        let (map_p50, both_p50) = (median(&t_map), median(&t_both));
        writeln!(
            out,
            "resolution {resolution} m, {} steps, {} cylinders, {} pairs ({} within the margin): \
            map alone p50 {map_p50:.4} ms, map + pairs p50 {both_p50:.4} ms ({:.2}x), pairs alone \
            p50 {:.4} ms",
            motion.len(),
            2 * n,
            counted.len(),
            within,
            both_p50 / map_p50,
            median(&t_pairs),
        )?;
        results.push(json!({
            "resolution": resolution,
            "steps": motion.len(),
            "cylinders": 2 * n,
            "pairs": counted.len(),
            "entries_within_margin": within,
            "t_map_ms": {"p50": map_p50, "p99": percentile(&t_map, 0.99)},
            "t_map_and_pairs_ms": {"p50": both_p50, "p99": percentile(&t_both, 0.99)},
            "t_pairs_ms": {"p50": median(&t_pairs), "p99": percentile(&t_pairs, 0.99)},
            "ratio_p50": both_p50 / map_p50,
            "ratio_p99": percentile(&t_both, 0.99) / percentile(&t_map, 0.99),
            "nearest": nearest,
        }));
    }
    write_json(
        request.json,
        &json!({"scenario": request.scenario.display().to_string(), "margin": query.margin,
                "reps": request.reps, "results": results}),
    )
}

/// Every step's cylinders (`c r h qw qx qy qz tx ty tz`, the scenario's format) and the pairs
/// (`p i j KIND`), for FCL's distance of the same pairs.
fn write_poses(
    path: &Path,
    motion: &[Vec<Option<PlacedCylinder>>],
    pairs: &[(usize, usize, PairKind)],
) -> Result<()> {
    let mut text = String::new();
    text.push_str(&format!("pairs {}\n", pairs.len()));
    for (i, j, kind) in pairs {
        text.push_str(&format!("p {i} {j} {}\n", kind.name()));
    }
    text.push_str(&format!("steps {}\n", motion.len()));
    for cylinders in motion {
        text.push_str(&format!("step {}\n", cylinders.len()));
        for c in cylinders.iter().flatten() {
            let q = c.world_from_cylinder.rotation.quaternion();
            let t = c.world_from_cylinder.translation.vector;
            text.push_str(&format!(
                "c {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}\n",
                c.radius, c.half_height, q.w, q.i, q.j, q.k, t.x, t.y, t.z
            ));
        }
    }
    std::fs::write(path, text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}
