//! `odt replay`: a recorded motion (a rosbag2 MCAP recording or a CSV joint trajectory) through
//! the node's logic, its distances as CSV, a summary of the safety verdicts and of each cylinder,
//! a plot. Exit status 0: the verdict was OK throughout; 2: it was WARNING or PROTECTIVE_STOP at
//! some sample; 1: an error, or samples not verified (no distance, or the verdict UNKNOWN).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{json, Map};

use crate::config::Config;
use crate::replay::{
    bag_topics, svg_plot, trajectory_events, BagReader, Event, ReplayError, Replayer, Report,
};
use crate::robot::JointTrajectory;
use crate::whole_file;

/// Where the motion comes from.
pub enum Recording {
    /// A rosbag2 recording in MCAP storage: its directory or one `.mcap` file.
    Bag {
        /// The directory (with `metadata.yaml`) or the `.mcap` file.
        path: PathBuf,
        /// The one robot's joint states' topic in it, in place of the configuration's.
        topic: Option<String>,
    },
    /// A CSV joint trajectory: a `time` column (s) and one column per joint (rad or m).
    Csv(PathBuf),
}

/// What `odt replay` reads and writes.
pub struct ReplayRequest<'a> {
    /// The motion.
    pub recording: Recording,
    /// The distances: a `time` column (s) and one column per cylinder (m).
    pub out_csv: &'a Path,
    /// The summary as JSON, if wanted.
    pub summary_json: Option<&'a Path>,
    /// The plot as SVG (the path must end in `.svg`), if wanted.
    pub plot: Option<&'a Path>,
}

/// The verdict was WARNING or PROTECTIVE_STOP at some sample: the replay itself went well (exit
/// status 2, not an error).
#[derive(Debug, thiserror::Error)]
#[error(
    "a safety threshold is violated: the verdict was WARNING or PROTECTIVE_STOP (see the summary)"
)]
pub struct ThresholdsViolated;

fn progress_bar(total: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "replay [{{bar:40}}] {{percent}}% of {{len}} {unit} ({{elapsed}}, eta {{eta}})"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

/// The recording's file name, without the directories (a plot may be shared).
fn file_name(recording: &Recording) -> String {
    let path = match recording {
        Recording::Bag { path, .. } | Recording::Csv(path) => path,
    };
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// A summary or plot file, whole or not at all.
fn write_whole(path: &Path, contents: &[u8]) -> Result<()> {
    whole_file::write(path, contents).with_context(|| format!("{}", path.display()))
}

/// `odt replay`: the recording through the node's logic; the CSV, summary and plot each written
/// whole or not at all. An error when samples have no distance (nothing verified there), else
/// [`ThresholdsViolated`] when a threshold is violated.
pub fn replay(config: &Config, request: &ReplayRequest) -> Result<()> {
    // Checked before the work: a wrong name must not cost a long replay.
    if let Some(path) = request.plot {
        if path.extension().and_then(|e| e.to_str()) != Some("svg") {
            bail!(
                "{}: the plot is written as SVG: give a .svg file",
                path.display()
            );
        }
    }
    let (source_name, events, bar): (
        String,
        Box<dyn Iterator<Item = Result<Event, ReplayError>>>,
        ProgressBar,
    ) = match &request.recording {
        Recording::Bag { path, topic } => {
            let topics = bag_topics(config, topic.as_deref())?;
            let bar = progress_bar(0, "bytes");
            let counter = bar.clone();
            let reader = BagReader::open(
                path,
                &topics,
                Box::new(move |file| Box::new(counter.wrap_read(std::io::BufReader::new(file)))),
            )?;
            bar.set_length(reader.total_bytes());
            (
                path.display().to_string(),
                Box::new(reader.map(|e| e.map_err(ReplayError::from))),
                bar,
            )
        }
        Recording::Csv(path) => {
            // The trajectory is checked against the robot before anything else is loaded.
            let robot = config.robots.model()?;
            let trajectory = JointTrajectory::read_csv(path, &robot)?;
            let bar = progress_bar(trajectory.samples.len() as u64, "samples");
            let counter = bar.clone();
            let events: Vec<Event> = trajectory_events(&trajectory).collect();
            (
                path.display().to_string(),
                Box::new(events.into_iter().map(move |e| {
                    counter.inc(1);
                    Ok(e)
                })),
                bar,
            )
        }
    };
    let mut replayer = Replayer::new(config, &source_name)?;
    let mut report = Report::new(replayer.robot(), &config.safety, config.distance.margin);
    let csv_error = |e: std::io::Error| anyhow::anyhow!("{}: {e}", request.out_csv.display());
    // Removed unless committed: an error leaves no CSV, and an older one as it was.
    let mut csv_file = whole_file::WholeFile::create(request.out_csv).map_err(csv_error)?;
    let mut csv = std::io::BufWriter::new(csv_file.file());
    writeln!(csv, "{}", report.csv_header()).map_err(csv_error)?;
    let mut samples = Vec::new();
    let mut span: Option<(i64, i64)> = None;
    let processing = Instant::now();
    let mut write_samples = |samples: &mut Vec<crate::replay::Sample>, report: &mut Report| {
        for sample in samples.drain(..) {
            report.add(&sample);
            writeln!(csv, "{}", Report::csv_row(&sample))?;
        }
        Ok::<(), std::io::Error>(())
    };
    let mut outcome = Ok(());
    for event in events {
        let event = match event {
            Ok(event) => event,
            Err(e) => {
                outcome = Err(e);
                break;
            }
        };
        let time = event.time_ns();
        span = Some(span.map_or((time, time), |(a, b)| (a.min(time), b.max(time))));
        if let Err(e) = replayer.apply(event, &mut samples) {
            outcome = Err(e);
            break;
        }
        write_samples(&mut samples, &mut report).map_err(csv_error)?;
    }
    bar.finish_and_clear();
    if let Err(e) = outcome {
        return Err(e.into());
    }
    replayer.finish(span.map_or(0, |s| s.1), &mut samples);
    write_samples(&mut samples, &mut report).map_err(csv_error)?;
    report.finish();
    let processing_seconds = processing.elapsed().as_secs_f64();
    csv.into_inner().map_err(|e| csv_error(e.into_error()))?;
    csv_file.commit().map_err(csv_error)?;
    let recorded_seconds = span.map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    let speed_factor = recorded_seconds / processing_seconds.max(1e-9);

    if let Some(path) = request.summary_json {
        let mut context = Map::new();
        context.insert("input".into(), json!(source_name));
        context.insert(
            "robot".into(),
            json!(format!(
                "{} {}",
                replayer.robot().brand,
                replayer.robot().model
            )),
        );
        context.insert("world_frame".into(), json!(replayer.robot().world_frame));
        context.insert("recorded_seconds".into(), json!(recorded_seconds));
        context.insert("processing_seconds".into(), json!(processing_seconds));
        context.insert("speed_factor".into(), json!(speed_factor));
        context.insert("map_revision".into(), json!(replayer.map_revision()));
        context.insert(
            "clouds_integrated".into(),
            json!(replayer.clouds.integrated),
        );
        context.insert(
            "degenerate_rays".into(),
            json!(replayer.clouds.degenerate_rays),
        );
        let remarks = |r: &crate::replay::Remarks| json!({"count": r.count, "first": r.first});
        context.insert("clouds_skipped".into(), remarks(&replayer.clouds.skipped));
        context.insert(
            "bad_transforms".into(),
            remarks(&replayer.clouds.bad_transforms),
        );
        context.insert(
            "joint_states_ignored".into(),
            json!(replayer.joint_states_ignored),
        );
        let text = serde_json::to_string_pretty(&report.to_json(context))?;
        write_whole(path, format!("{text}\n").as_bytes())?;
    }
    if let Some(path) = request.plot {
        let title = format!(
            "Distance to the map per cylinder: {}",
            file_name(&request.recording)
        );
        write_whole(path, svg_plot(&report, &title).as_bytes())?;
    }

    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{source_name}: {} samples over {recorded_seconds:.3} s, replayed in {processing_seconds:.3} s ({speed_factor:.0}x real time){}",
        report.samples,
        if replayer.clouds.integrated > 0 || replayer.clouds.skipped.count > 0 {
            format!(
                "; clouds: {} integrated, {} skipped, {} degenerate rays",
                replayer.clouds.integrated,
                replayer.clouds.skipped.count,
                replayer.clouds.degenerate_rays
            )
        } else {
            String::new()
        }
    )?;
    for c in &report.cylinders {
        let minimum = c.min.as_ref().map_or_else(
            || "no distance within the margin".to_string(),
            |(t, m)| format!("min {:.4} m at {:.3} s", m.distance, *t as f64 * 1e-9),
        );
        let violations = if c.violations.is_empty() {
            "ok".to_string()
        } else {
            c.violations
                .iter()
                .map(|v| {
                    let span = span_text(v.level.name(), v.start_ns, v.end_ns);
                    format!("{span} (min {:.4} m)", v.min_distance)
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let thresholds = c.thresholds.map_or_else(
            || "speed and separation monitoring".to_string(),
            |t| format!("warning {} m, stop {} m", t.warning, t.stop),
        );
        writeln!(
            out,
            "  {:<16} {minimum}; {thresholds}: {violations}",
            c.name
        )?;
    }
    let spans: Vec<String> = report
        .verdicts
        .iter()
        .map(|v| span_text(v.state.name(), v.start_ns, v.end_ns))
        .collect();
    writeln!(out, "  verdict: {}", spans.join(", "))?;
    if let Some(worst) = &report.worst {
        writeln!(
            out,
            "  worst margin: {:.4} m ({} at {:.3} s: {:.4} m to {} obstacles, threshold {:.4} m)",
            worst.margin,
            worst.cylinder,
            worst.time_ns as f64 * 1e-9,
            worst.verdict.distance,
            worst.verdict.obstacle.map_or("any", |o| o.name()),
            worst.verdict.threshold
        )?;
    }
    for remarks in [&replayer.clouds.skipped, &replayer.clouds.bad_transforms] {
        for remark in &remarks.first {
            eprintln!("odt: warning: {remark}");
        }
        if remarks.count > remarks.first.len() as u64 {
            eprintln!(
                "odt: warning: ... and {} more like these",
                remarks.count - remarks.first.len() as u64
            );
        }
    }
    let unverified: Vec<String> = report
        .cylinders
        .iter()
        .filter(|c| c.samples_without_distance > 0)
        .map(|c| format!("{} ({} samples)", c.name, c.samples_without_distance))
        .collect();
    if !unverified.is_empty() {
        bail!(
            "{source_name}: not verified: samples without a distance (no pose or no map) for {}",
            unverified.join(", ")
        );
    }
    if let Some(span) = report
        .verdicts
        .iter()
        .find(|v| v.state == crate::tracking::SafetyState::Unknown)
    {
        bail!(
            "{source_name}: not verified: {} samples with the verdict UNKNOWN, the first at {:.3} s: {}",
            report.unknown_samples(),
            span.start_ns as f64 * 1e-9,
            span.reasons.join("; ")
        );
    }
    if report.violated() {
        return Err(ThresholdsViolated.into());
    }
    Ok(())
}

/// A span of samples as the summary table writes it: `NAME START-END s`.
fn span_text(name: &str, start_ns: i64, end_ns: i64) -> String {
    format!(
        "{name} {:.3}-{:.3} s",
        start_ns as f64 * 1e-9,
        end_ns as f64 * 1e-9
    )
}
