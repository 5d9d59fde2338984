//! What a replay found: the safety verdict's spans and its worst margin, each cylinder's minimum
//! distance (when, against which voxel), the spans of samples at or below its constant warning and
//! stop thresholds, and the distances over time.

use serde_json::{json, Value};

use crate::config::{Level, SafetyConfig, Thresholds};
use nalgebra::Point3;

use crate::distance::{ClosestPair, CylinderDistance, Status};
use crate::robot::RobotModel;
use crate::tracking::{outranks, SafetyState, Verdict};

use super::Sample;

/// Consecutive samples of one cylinder at or below a threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    /// The threshold violated.
    pub level: Level,
    /// The first sample of the span, ns.
    pub start_ns: i64,
    /// The last sample of the span, ns.
    pub end_ns: i64,
    /// The samples in the span.
    pub samples: u64,
    /// The smallest distance in the span, m.
    pub min_distance: f64,
}

/// One cylinder over the whole recording.
#[derive(Clone, Debug)]
pub struct CylinderSummary {
    /// The cylinder's name, from the robot description.
    pub name: String,
    /// The link it is fixed to.
    pub link: String,
    /// Its constant warning and stop distances (none with speed and separation monitoring: its
    /// thresholds change with the speed).
    pub thresholds: Option<Thresholds>,
    /// The sample with the smallest distance (the first of equal ones), and when.
    pub min: Option<(i64, CylinderDistance)>,
    /// OUT_OF_RANGE: no occupied voxel within the margin.
    pub out_of_range_samples: u64,
    /// NO_POSE or NO_MAP: no distance, so nothing verified.
    pub samples_without_distance: u64,
    /// The spans at or below a threshold, by start (the warning first of two that start
    /// together).
    pub violations: Vec<Violation>,
    /// The spans still open, by level (in the order of `Level::ALL`).
    open: [Option<Violation>; Level::ALL.len()],
}

impl CylinderSummary {
    fn add(&mut self, time_ns: i64, result: &CylinderDistance) {
        let status = result.status;
        if status == Status::OutOfRange {
            self.out_of_range_samples += 1;
        } else if status != Status::Ok {
            self.samples_without_distance += 1;
        } else if self
            .min
            .as_ref()
            .is_none_or(|(_, m)| result.distance < m.distance)
        {
            self.min = Some((time_ns, *result));
        }
        let distance = (status == Status::Ok).then_some(result.distance);
        for (slot, level) in Level::ALL.into_iter().enumerate() {
            let violated = |d: &f64| self.thresholds.is_some_and(|t| t.violates(level, *d));
            match distance.filter(violated) {
                Some(d) => {
                    let span = self.open[slot].get_or_insert(Violation {
                        level,
                        start_ns: time_ns,
                        end_ns: time_ns,
                        samples: 0,
                        min_distance: d,
                    });
                    span.end_ns = time_ns;
                    span.samples += 1;
                    span.min_distance = span.min_distance.min(d);
                }
                None => self.close(slot),
            }
        }
    }

    fn close(&mut self, slot: usize) {
        if let Some(span) = self.open[slot].take() {
            self.violations.push(span);
        }
    }
}

/// Consecutive samples with one verdict state.
#[derive(Clone, Debug, PartialEq)]
pub struct VerdictSpan {
    /// The state.
    pub state: SafetyState,
    /// The first sample of the span, ns.
    pub start_ns: i64,
    /// The last sample of the span, ns.
    pub end_ns: i64,
    /// The samples in the span.
    pub samples: u64,
    /// The reasons of its first sample.
    pub reasons: Vec<String>,
}

/// The sample of the most severe verdict whose deciding cylinder came nearest to (or went furthest
/// past) its threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct WorstMargin {
    /// When, ns.
    pub time_ns: i64,
    /// The verdict then.
    pub verdict: Verdict,
    /// The deciding cylinder's name.
    pub cylinder: String,
    /// Its distance minus the threshold that decided, m; negative past it.
    pub margin: f64,
}

/// Everything a replay reports.
#[derive(Clone, Debug)]
pub struct Report {
    /// Per cylinder, in the robot description's order.
    pub cylinders: Vec<CylinderSummary>,
    /// The samples added.
    pub samples: u64,
    /// The time of the first sample, ns; `None` before any.
    pub first_ns: Option<i64>,
    /// The time of the last sample, ns; `None` before any.
    pub last_ns: Option<i64>,
    /// The margin in force: distances beyond it are out of range, m.
    pub max_distance: f64,
    /// Every sample's time (ns) and distances in description order (+inf out of range, NaN
    /// without a distance), for the plot.
    pub series: Vec<(i64, Vec<f64>)>,
    /// The verdict's spans, in time order.
    pub verdicts: Vec<VerdictSpan>,
    /// The worst margin of the verdicts, if any had a deciding cylinder.
    pub worst: Option<WorstMargin>,
}

impl Report {
    /// An empty report on the cylinders of `robot`, each with its thresholds from `safety`;
    /// `max_distance` is the margin (m), for the summary.
    pub fn new(robot: &RobotModel, safety: &SafetyConfig, max_distance: f64) -> Self {
        Self {
            cylinders: robot
                .cylinders()
                .iter()
                .map(|c| CylinderSummary {
                    name: c.name.clone(),
                    link: c.link.clone(),
                    thresholds: safety.ssm.is_none().then(|| safety.thresholds(&c.name)),
                    min: None,
                    out_of_range_samples: 0,
                    samples_without_distance: 0,
                    violations: Vec::new(),
                    open: [None, None],
                })
                .collect(),
            samples: 0,
            first_ns: None,
            last_ns: None,
            max_distance,
            series: Vec::new(),
            verdicts: Vec::new(),
            worst: None,
        }
    }

    fn add_verdict(&mut self, time_ns: i64, verdict: &Verdict) {
        match self.verdicts.last_mut() {
            Some(span) if span.state == verdict.state => {
                span.end_ns = time_ns;
                span.samples += 1;
            }
            _ => self.verdicts.push(VerdictSpan {
                state: verdict.state,
                start_ns: time_ns,
                end_ns: time_ns,
                samples: 1,
                reasons: verdict.reasons.clone(),
            }),
        }
        let margin = verdict.distance - verdict.threshold;
        let name = verdict
            .cylinder
            .and_then(|c| self.cylinders.get(c))
            .map(|c| c.name.clone());
        if let Some(cylinder) = name.filter(|_| margin.is_finite()) {
            // The worst state first (a stop over a warning), then the least margin in it.
            let worse = self
                .worst
                .as_ref()
                .is_none_or(|w| outranks((verdict.state, margin), (w.verdict.state, w.margin)));
            if worse {
                self.worst = Some(WorstMargin {
                    time_ns,
                    verdict: verdict.clone(),
                    cylinder,
                    margin,
                });
            }
        }
    }

    /// Takes one sample into every cylinder's summary and the series (samples in time order).
    pub fn add(&mut self, sample: &Sample) {
        self.samples += 1;
        self.first_ns.get_or_insert(sample.time_ns);
        self.last_ns = Some(sample.time_ns);
        for (summary, result) in self
            .cylinders
            .iter_mut()
            .zip(&sample.distances.report.cylinders)
        {
            summary.add(sample.time_ns, result);
        }
        if let Some(verdict) = &sample.distances.verdict {
            self.add_verdict(sample.time_ns, verdict);
        }
        self.series.push((
            sample.time_ns,
            sample
                .distances
                .report
                .cylinders
                .iter()
                .map(|c| c.distance)
                .collect(),
        ));
    }

    /// Closes the spans that last to the end of the recording.
    pub fn finish(&mut self) {
        for summary in &mut self.cylinders {
            for slot in 0..Level::ALL.len() {
                summary.close(slot);
            }
            summary
                .violations
                .sort_by_key(|v| (v.start_ns, v.level == Level::Stop));
        }
    }

    /// The verdict was WARNING or PROTECTIVE_STOP at some sample.
    pub fn violated(&self) -> bool {
        self.verdicts
            .iter()
            .any(|v| matches!(v.state, SafetyState::Warning | SafetyState::ProtectiveStop))
    }

    /// Samples whose verdict was UNKNOWN: nothing verified there.
    pub fn unknown_samples(&self) -> u64 {
        self.verdicts
            .iter()
            .filter(|v| v.state == SafetyState::Unknown)
            .map(|v| v.samples)
            .sum()
    }

    /// Samples without a distance, over all cylinders.
    pub fn unverified(&self) -> u64 {
        self.cylinders
            .iter()
            .map(|c| c.samples_without_distance)
            .sum()
    }

    /// The CSV header: `time` (s) and one column per cylinder, in description order.
    pub fn csv_header(&self) -> String {
        let mut line = String::from("time");
        for c in &self.cylinders {
            line.push(',');
            line.push_str(&c.name);
        }
        line
    }

    /// One CSV row: the time (s, ns precision) and each cylinder's distance (m; `inf` beyond
    /// the margin, `nan` without a distance).
    pub fn csv_row(sample: &Sample) -> String {
        let mut line = seconds_text(sample.time_ns);
        for c in &sample.distances.report.cylinders {
            line.push(',');
            line.push_str(&number_text(c.distance));
        }
        line
    }

    /// The summary as JSON; `context` holds what the report does not know (input, timings).
    pub fn to_json(&self, context: serde_json::Map<String, Value>) -> Value {
        let seconds = |ns: Option<i64>| ns.map_or(Value::Null, |t| json!(seconds_number(t)));
        let cylinders: Vec<Value> = self
            .cylinders
            .iter()
            .map(|c| {
                let (min_time, min) = match &c.min {
                    Some((t, m)) => (json!(seconds_number(*t)), Some(m)),
                    None => (Value::Null, None),
                };
                json!({
                    "name": c.name,
                    "link": c.link,
                    "warning_distance": c.thresholds.map(|t| t.warning),
                    "stop_distance": c.thresholds.map(|t| t.stop),
                    "min_distance": min.map_or(Value::Null, |m| json!(m.distance)),
                    "min_time": min_time,
                    "in_collision": min.is_some_and(|m| m.in_collision),
                    "voxel_center": min.map_or(Value::Null, |m| point(m, |p| p.voxel_center)),
                    "voxel_size": min.map_or(Value::Null, |m| json!(m.closest.map(|p| p.voxel_size))),
                    "cylinder_point": min.map_or(Value::Null, |m| point(m, |p| p.cylinder_point)),
                    "obstacle_point": min.map_or(Value::Null, |m| point(m, |p| p.obstacle_point)),
                    "out_of_range_samples": c.out_of_range_samples,
                    "samples_without_distance": c.samples_without_distance,
                    "violations": c.violations.iter().map(|v| json!({
                        "level": v.level.name(),
                        "start": seconds_number(v.start_ns),
                        "end": seconds_number(v.end_ns),
                        "samples": v.samples,
                        "min_distance": v.min_distance,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        let mut document = context;
        document.insert("samples".into(), json!(self.samples));
        document.insert("start".into(), seconds(self.first_ns));
        document.insert("end".into(), seconds(self.last_ns));
        document.insert("max_distance".into(), json!(self.max_distance));
        document.insert("violated".into(), json!(self.violated()));
        document.insert("unverified_samples".into(), json!(self.unverified()));
        document.insert("unknown_samples".into(), json!(self.unknown_samples()));
        let spans: Vec<Value> = self
            .verdicts
            .iter()
            .map(|v| {
                json!({
                    "state": v.state.name(),
                    "start": seconds_number(v.start_ns),
                    "end": seconds_number(v.end_ns),
                    "samples": v.samples,
                    "reasons": v.reasons,
                })
            })
            .collect();
        document.insert("verdicts".into(), Value::Array(spans));
        let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        document.insert(
            "worst_margin".into(),
            self.worst.as_ref().map_or(Value::Null, |w| {
                json!({
                    "time": seconds_number(w.time_ns),
                    "state": w.verdict.state.name(),
                    "cylinder": w.cylinder,
                    "obstacle": w.verdict.obstacle.map(|o| o.name()),
                    "distance": finite(w.verdict.distance),
                    "threshold": finite(w.verdict.threshold),
                    "margin": w.margin,
                })
            }),
        );
        document.insert("cylinders".into(), Value::Array(cylinders));
        Value::Object(document)
    }
}

/// A point of the closest pair as `[x, y, z]` (nulls without one, as the message's NaN).
fn point(result: &CylinderDistance, which: impl Fn(&ClosestPair) -> Point3<f64>) -> Value {
    result
        .closest
        .as_ref()
        .map_or(json!([null, null, null]), |pair| {
            let p = which(pair);
            json!([p.x, p.y, p.z])
        })
}

/// ns as seconds with every digit: `-1.5` s is `-1.500000000`.
pub(super) fn seconds_text(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "" };
    let abs = ns.unsigned_abs();
    format!("{sign}{}.{:09}", abs / 1_000_000_000, abs % 1_000_000_000)
}

/// ns as the f64 nearest to the CSV's text of them, so that a time in the summary finds its row
/// (`ns as f64 * 1e-9` rounds twice and may land one step off).
fn seconds_number(ns: i64) -> f64 {
    seconds_text(ns).parse().unwrap_or(ns as f64 * 1e-9)
}

/// A distance as CSV text: the shortest text that reads back to the same f64.
fn number_text(value: f64) -> String {
    if value.is_nan() {
        "nan".into()
    } else if value.is_infinite() {
        if value > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{value:?}")
    }
}
