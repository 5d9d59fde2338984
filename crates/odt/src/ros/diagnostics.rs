//! The node's health on /diagnostics, from the tracker's counts and the clouds'.

use crate::tracking::{CloudStats, Now, Tracker};

use super::msg::{DiagnosticStatus, KeyValue};

/// What one report is made of.
#[derive(Clone, Copy)]
pub struct Report<'a> {
    pub tracker: &'a Tracker,
    /// No joint state for longer than this is a WARN, s.
    pub joint_state_timeout: f64,
    /// The node's latencies since the last report, s.
    pub latencies: &'a [f64],
    pub clouds: Option<CloudStats>,
    /// With clouds: a map older than this is a WARN, s.
    pub max_map_age: Option<f64>,
    /// Joint states dropped up to the last report.
    pub dropped_before: u64,
    /// Times the node rebuilt its DDS.
    pub dds_rebuilds: u64,
    /// Times the node rebuilt its DDS up to the last report.
    pub dds_rebuilds_before: u64,
    /// Steady time the node started, ns.
    pub started_ns: i64,
    pub node: &'a str,
    pub hardware_id: &'a str,
}

/// The node's health for /diagnostics: ERROR when no distance can be computed, WARN when joint
/// states are late or dropped or some cylinders have no pose, OK otherwise.
pub fn status(report: &Report, now: Now) -> DiagnosticStatus {
    let Report {
        tracker,
        joint_state_timeout: timeout,
        latencies,
        clouds,
        max_map_age,
        dropped_before,
        dds_rebuilds,
        dds_rebuilds_before,
        started_ns,
        node,
        hardware_id,
    } = *report;
    let counters = *tracker.counters();
    let joint_age = tracker.last_joint_state_ns().map(|t| now.seconds_since(t));
    let map = tracker.map();
    let without_pose = tracker.cylinders_without_pose();
    let cylinders = tracker.robot().cylinders().len();
    let mut problems: Vec<(u8, String)> = Vec::new();
    if !map.known {
        problems.push((
            DiagnosticStatus::ERROR,
            "no map: every distance is NO_MAP".into(),
        ));
    }
    match joint_age {
        None if now.seconds_since(started_ns) > timeout => {
            problems.push((DiagnosticStatus::WARN, "no joint state received yet".into()))
        }
        Some(age) if age > timeout => problems.push((
            DiagnosticStatus::WARN,
            format!("no joint state for {age:.2} s (timeout {timeout} s)"),
        )),
        _ => {}
    }
    if joint_age.is_some() && without_pose == cylinders && cylinders > 0 {
        problems.push((
            DiagnosticStatus::ERROR,
            "no cylinder has a pose: the joint states name none of their joints".into(),
        ));
    } else if joint_age.is_some() && without_pose > 0 {
        problems.push((
            DiagnosticStatus::WARN,
            format!("{without_pose} of {cylinders} cylinders have no pose (NO_POSE)"),
        ));
    }
    if counters.joint_states_dropped > dropped_before {
        problems.push((
            DiagnosticStatus::WARN,
            format!(
                "{} joint states dropped in the last period",
                counters.joint_states_dropped - dropped_before
            ),
        ));
    }
    let map_age = now.seconds_since(map.updated_ns);
    if let Some(warning) = max_map_age.and_then(|max| stale_map(map_age, max)) {
        problems.push((DiagnosticStatus::WARN, warning));
    }
    if dds_rebuilds > dds_rebuilds_before {
        problems.push((
            DiagnosticStatus::WARN,
            format!(
                "DDS rebuilt after its threads ended ({} in the last period, {dds_rebuilds} in all)",
                dds_rebuilds - dds_rebuilds_before
            ),
        ));
    }
    let level = problems
        .iter()
        .map(|(l, _)| *l)
        .max()
        .unwrap_or(DiagnosticStatus::OK);
    let message = if problems.is_empty() {
        "tracking".to_string()
    } else {
        problems
            .iter()
            .map(|(_, m)| m.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    };
    let seconds = |v: Option<f64>| v.map_or("never".to_string(), |s| format!("{s:.6}"));
    let max_latency = latencies
        .iter()
        .copied()
        .fold(None, |m: Option<f64>, l| Some(m.map_or(l, |m| m.max(l))));
    let values = [
        ("joint_state_age_s", seconds(joint_age)),
        ("map_age_s", seconds(Some(map_age))),
        ("map_revision", map.revision.to_string()),
        (
            "joint_states_received",
            counters.joint_states_received.to_string(),
        ),
        (
            "joint_states_dropped",
            counters.joint_states_dropped.to_string(),
        ),
        (
            "joint_states_older",
            counters.joint_states_older.to_string(),
        ),
        (
            "joint_states_skipped",
            counters.joint_states_skipped.to_string(),
        ),
        ("joint_states_lost", counters.joint_states_lost.to_string()),
        (
            "joint_states_with_unknown_names",
            counters.joint_states_with_unknown_names.to_string(),
        ),
        (
            "distances_published",
            counters.distances_published.to_string(),
        ),
        (
            "distances_not_sent",
            counters.distances_not_sent.to_string(),
        ),
        ("distances_in_last_period", latencies.len().to_string()),
        ("max_latency_in_last_period_s", seconds(max_latency)),
        ("cylinders_without_pose", without_pose.to_string()),
        ("dds_rebuilds", dds_rebuilds.to_string()),
        (
            "last_cloud_to_distance_s",
            seconds(tracker.last_cloud_to_distance()),
        ),
    ]
    .into_iter()
    .chain(clouds.into_iter().flat_map(|c| {
        [
            ("clouds_received", c.received.to_string()),
            ("clouds_integrated", c.integrated.to_string()),
            ("clouds_skipped", c.skipped.to_string()),
            ("clouds_dropped", c.dropped.to_string()),
            ("clouds_without_transform", c.without_transform.to_string()),
            (
                "clouds_without_joint_state",
                c.without_joint_state.to_string(),
            ),
            (
                "last_cloud_integration_s",
                format!("{:.6}", c.last_integration),
            ),
            ("last_cloud_points", c.last_points.to_string()),
            ("bad_transforms", c.bad_transforms.to_string()),
            ("degenerate_rays", c.degenerate_rays.to_string()),
            ("transform_jumps", c.transform_jumps.to_string()),
        ]
    }))
    .map(|(key, value)| KeyValue {
        key: key.into(),
        value,
    })
    .collect();
    DiagnosticStatus {
        level,
        name: format!("{node}: distance tracker"),
        message,
        hardware_id: hardware_id.into(),
        values,
    }
}

/// Why a map `age` s old is stale with clouds configured (older than `max_map_age`), if it is.
pub fn stale_map(age: f64, max_map_age: f64) -> Option<String> {
    (age > max_map_age).then(|| {
        format!(
            "the map is {age:.1} s old: no cloud integrated for longer than clouds.max_map_age \
            ({max_map_age} s)"
        )
    })
}
