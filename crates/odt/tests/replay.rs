//! The replay's building blocks on the shipped configuration: CSV trajectories (what they accept,
//! how they interpolate, the errors that name the line and column), violation spans against
//! thresholds, and the safety parameters' checks. The distances themselves are checked against
//! the Python reference in tests/python/test_replay.py.

mod common;

use odt::config::{Config, ParamOrigin, Parameters, Thresholds};
use odt::distance::Status;
use odt::replay::{Event, Replayer, Report, Sample};
use odt::robot::{JointTrajectory, RobotModel};
use odt::ros::msg::{Header, JointState, Time};
use odt::tracking::{Distances, SafetyState, Verdict};

fn shipped_parameters() -> Parameters {
    let path = common::repo().join("config/params.yaml");
    let mut parameters = Parameters::default();
    parameters.read_file(&path, odt::config::NODE_NAME).unwrap();
    parameters
}

fn shipped_config() -> Config {
    Config::from_parameters(shipped_parameters()).unwrap()
}

fn parse(text: &str) -> Result<JointTrajectory, String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.csv");
    std::fs::write(&path, text).unwrap();
    let robot = shipped_config().robots.model().unwrap();
    JointTrajectory::read_csv(&path, &robot).map_err(|e| e.to_string())
}

const HEADER: &str = "time,joint_1,joint_2,joint_3,joint_4,joint_5,joint_6";

#[test]
fn a_trajectory_is_interpolated_linearly_and_held_outside_its_span() {
    let t = parse(&format!(
        "# comment\n{HEADER}\n1.0,0,0,0,0,0,0\n3.0,2,-2,0.5,0,0,1\n"
    ))
    .unwrap();
    assert_eq!(t.span(), (1.0, 3.0));
    assert_eq!(t.at(2.0), vec![1.0, -1.0, 0.25, 0.0, 0.0, 0.5]);
    assert_eq!(t.at(0.0), vec![0.0; 6]);
    assert_eq!(t.at(9.0), vec![2.0, -2.0, 0.5, 0.0, 0.0, 1.0]);
    // Columns in any order.
    let t = parse("joint_6,joint_5,joint_4,joint_3,joint_2,joint_1,time\n1,2,3,4,5,6,0\n").unwrap();
    assert_eq!(t.joints[0], "joint_6");
    assert_eq!(t.samples, vec![(0.0, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])]);
}

#[test]
fn bad_trajectories_name_the_line_and_the_column() {
    let cases = [
        (
            format!("{HEADER}\n0,0,0,0,0,0,x\n"),
            "line 2: column 'joint_6': 'x' is not a number",
        ),
        (
            format!("{HEADER}\n0,0,0,0,0,0\n"),
            "line 2: 6 values for 7 columns",
        ),
        (
            format!("{HEADER}\n1,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n"),
            "line 3: time 0.5 s is before",
        ),
        (
            format!("{HEADER},joint_9\n"),
            "column 'joint_9' is not a joint of the robot",
        ),
        (
            format!("{HEADER},joint_1\n"),
            "column 'joint_1' is given twice",
        ),
        (
            "time,joint_1\n0,0\n".to_string(),
            "no column for joint(s) joint_2, joint_3",
        ),
        ("joint_1\n".to_string(), "no 'time' column"),
        (format!("{HEADER}\n"), "no samples after the header"),
        (format!("{HEADER}\n0,0,0,0,0,0,inf\n"), "is not finite"),
    ];
    for (text, expected) in cases {
        let error = parse(&text).unwrap_err();
        assert!(error.contains(expected), "{error} (expected: {expected})");
        assert!(error.contains("t.csv"), "{error}");
    }
}

fn sample(time_ns: i64, distances: &[f64], template: &Distances) -> Sample {
    let mut result = template.clone();
    for (c, &d) in result.report.cylinders.iter_mut().zip(distances) {
        c.distance = d;
        c.status = if d.is_infinite() {
            Status::OutOfRange
        } else {
            Status::Ok
        };
        c.in_collision = d == 0.0;
    }
    Sample {
        time_ns,
        distances: result,
    }
}

/// The replayed robot of `config`, and its distances with every joint at 0: a real distance
/// array of the shipped robot as a template of samples.
fn zero_pose_template(config: &Config) -> (RobotModel, Distances) {
    let mut replayer = Replayer::new(config, "test").unwrap();
    let mut samples = Vec::new();
    let state = JointState {
        header: Header {
            stamp: Time::from_nanos(1),
            frame_id: String::new(),
        },
        name: (1..=6).map(|i| format!("joint_{i}")).collect(),
        position: vec![0.0; 6],
        velocity: vec![],
        effort: vec![],
    };
    replayer
        .apply(
            Event::Joints {
                time_ns: 0,
                topic: Some(0),
                state,
            },
            &mut samples,
        )
        .unwrap();
    (replayer.robot().clone(), samples[0].distances.clone())
}

#[test]
fn violation_spans_are_the_runs_at_or_below_each_threshold() {
    let mut config = shipped_config();
    config.safety.default = Thresholds {
        warning: 0.2,
        stop: 0.1,
    };
    config.safety.cylinders.clear();
    let (robot, template) = zero_pose_template(&config);
    let mut report = Report::new(&robot, &config.safety, config.distance.margin);
    let n = robot.cylinders().len();
    let series = [0.3, 0.2, 0.15, 0.1, 0.3, f64::INFINITY, 0.05, 0.0];
    for (i, &d) in series.iter().enumerate() {
        let mut distances = vec![f64::INFINITY; n];
        distances[0] = d;
        report.add(&sample(i as i64 * 1_000_000_000, &distances, &template));
    }
    report.finish();
    let spans: Vec<(&str, i64, i64, u64, f64)> = report.cylinders[0]
        .violations
        .iter()
        .map(|v| {
            (
                v.level.name(),
                v.start_ns / 1_000_000_000,
                v.end_ns / 1_000_000_000,
                v.samples,
                v.min_distance,
            )
        })
        .collect();
    assert_eq!(
        spans,
        vec![
            ("warning", 1, 3, 3, 0.1),
            ("stop", 3, 3, 1, 0.1),
            ("warning", 6, 7, 2, 0.0),
            ("stop", 6, 7, 2, 0.0),
        ]
    );
    assert!(report.cylinders[1..]
        .iter()
        .all(|c| c.violations.is_empty()));
    let (time, min) = report.cylinders[0].min.unwrap();
    assert_eq!((time, min.distance), (7_000_000_000, 0.0));
    assert_eq!(report.cylinders[0].out_of_range_samples, 1);
    // Times before the epoch keep every digit too.
    let before = Report::csv_row(&sample(-1_500_000_000, &vec![0.25; n], &template));
    assert!(before.starts_with("-1.500000000,0.25,"), "{before}");
}

fn config_error(assignments: &[&str]) -> String {
    let mut parameters = shipped_parameters();
    for a in assignments {
        parameters
            .set_from_assignment(a, ParamOrigin::Assignment)
            .unwrap();
    }
    Config::from_parameters(parameters)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default()
}

#[test]
fn thresholds_are_checked_against_each_other_the_margin_and_the_cylinders() {
    assert!(config_error(&["safety.stop_distance:=0.3"]).contains("'safety.stop_distance'"));
    assert!(
        config_error(&["safety.warning_distance:=0.6"]).contains("beyond distance.max_distance")
    );
    assert!(
        config_error(&["safety.cylinders.flange.warning_distance:=-1.0"])
            .contains("must be >= 0, got -1")
    );
    // A cylinder that is not the robot's: refused when the robot is known.
    let mut parameters = shipped_parameters();
    parameters
        .set_from_assignment(
            "safety.cylinders.names:=[flange, flang]",
            ParamOrigin::RosArgs,
        )
        .unwrap();
    let config = Config::from_parameters(parameters).unwrap();
    let error = Replayer::new(&config, "test")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        error.contains("'flang' is not a cylinder of the robot")
            && error.contains("'safety.cylinders.names' (--ros-args -p)"),
        "{error}"
    );
    let shipped = shipped_config();
    assert_eq!(
        shipped.safety.thresholds("flange"),
        Thresholds {
            warning: 0.1,
            stop: 0.02
        }
    );
    assert_eq!(shipped.safety.thresholds("wrist"), shipped.safety.default);
}

#[test]
fn the_verdicts_become_spans_and_the_worst_margin_is_that_of_the_worst_verdict() {
    let config = shipped_config();
    let (robot, template) = zero_pose_template(&config);
    let mut report = Report::new(&robot, &config.safety, config.distance.margin);
    let n = robot.cylinders().len();
    let verdicts = [
        (SafetyState::Ok, 0.4, 0.2),
        (SafetyState::Warning, 0.15, 0.2),
        (SafetyState::Warning, 0.12, 0.2),
        (SafetyState::ProtectiveStop, 0.04, 0.05),
        (SafetyState::Unknown, f64::NAN, f64::NAN),
        (SafetyState::Ok, 0.3, 0.2),
    ];
    for (i, &(state, distance, threshold)) in verdicts.iter().enumerate() {
        let mut s = sample(i as i64 * 1_000_000_000, &vec![distance; n], &template);
        s.distances.verdict = Some(Verdict {
            state,
            cylinder: Some(1),
            distance,
            threshold,
            ..Verdict::unknown(0)
        });
        report.add(&s);
    }
    report.finish();
    let spans: Vec<(SafetyState, i64, i64, u64)> = report
        .verdicts
        .iter()
        .map(|v| {
            (
                v.state,
                v.start_ns / 1_000_000_000,
                v.end_ns / 1_000_000_000,
                v.samples,
            )
        })
        .collect();
    assert_eq!(
        spans,
        vec![
            (SafetyState::Ok, 0, 0, 1),
            (SafetyState::Warning, 1, 2, 2),
            (SafetyState::ProtectiveStop, 3, 3, 1),
            (SafetyState::Unknown, 4, 4, 1),
            (SafetyState::Ok, 5, 5, 1),
        ]
    );
    assert!(report.violated());
    assert_eq!(report.unknown_samples(), 1);
    let worst = report.worst.unwrap();
    // The stop is worse than a warning further past its own threshold.
    assert_eq!(worst.time_ns, 3_000_000_000);
    assert_eq!(worst.cylinder, robot.cylinders()[1].name);
    assert!((worst.margin - (0.04 - 0.05)).abs() < 1e-12);
}
