//! `odt map build | insert | convert | info`: the occupancy map from the command line.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Point3;
use serde_json::json;

use crate::config::Config;
use crate::map::{Aabb, MapStats, OccupancyMap};
use crate::pcd::read_pcd;
use crate::robot::SelfFilter;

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
    /// An empty map, at `--resolution` or `map.resolution`.
    Empty,
    /// A map file (`.bt` or `.ot`).
    File(PathBuf),
    /// The params file's map: `map.file` and the CAD models.
    Config,
}

/// Where `odt map insert` starts from and what it inserts.
pub struct InsertRequest<'a> {
    /// The map it starts from.
    pub start: Start,
    /// The points as hits only, without ray clearing.
    pub hits_only: bool,
    /// Joint values at which the robot is filtered out of the cloud.
    pub self_filter: Option<Vec<(String, f64)>>,
    /// The resolution of a new, empty map, m; `None`: `map.resolution`.
    pub resolution: Option<f64>,
    /// The PCD file of the cloud, its points in the map's frame.
    pub pcd: &'a Path,
    /// The sensor's origin in the map's frame, m.
    pub origin: Point3<f32>,
    /// Rays longer than this are cleared up to it and give no hit, m; `None`: unlimited.
    pub max_range: Option<f64>,
    /// Where the map is written (`.bt` or `.ot`).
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
        let robot = config.robots.model()?;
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
        "odt: inserted {} points ({} not finite, {} beyond max range, {} outside the map, {} \
         degenerate rays) in {elapsed:.3} s: {} cells free, {} occupied, {} static cells kept; \
         wrote {}",
        report.points,
        report.non_finite,
        report.beyond_max_range,
        report.outside_map,
        report.degenerate_rays,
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

/// `odt map convert`: a map file rewritten in the format of `output`'s extension.
pub fn convert(config: &Config, input: &Path, output: &Path) -> Result<()> {
    OccupancyMap::read_file(input, config.map.occupancy)?.write_file(output)?;
    Ok(())
}
