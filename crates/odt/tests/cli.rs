//! The `odt robot` command line on the shipped configuration: the JSON shape scripts rely on, and errors that
//! exit 1 with a message instead of a panic.

mod common;

use std::path::PathBuf;
use std::process::Output;

use serde_json::Value;

use common::stderr;

fn odt(args: &[&str]) -> Output {
    common::run(common::ODT, args)
}

const JOINTS: &str = "joint_1=0.3,joint_2=-0.5,joint_3=0.4,joint_4=0.1,joint_5=0.5,joint_6=-0.2";

/// `odt robot poses --json` on the shipped params file.
fn shipped_poses(joints: &str) -> Output {
    odt(&[
        "robot",
        "poses",
        "--params-file",
        "config/params.yaml",
        "--joints",
        joints,
        "--json",
    ])
}

#[test]
fn poses_json_has_the_documented_shape() {
    let output = shipped_poses(JOINTS);
    assert!(output.status.success(), "{}", stderr(&output));
    let json: Value = serde_json::from_slice(&output.stdout).unwrap();
    let links = json["links"].as_object().unwrap();
    assert_eq!(links.len(), 8);
    for pose in links.values() {
        assert_eq!(pose["translation"].as_array().unwrap().len(), 3);
        assert_eq!(pose["rotation_xyzw"].as_array().unwrap().len(), 4);
    }
    for cylinder in json["cylinders"].as_array().unwrap() {
        assert_eq!(cylinder["translation"].as_array().unwrap().len(), 3);
        assert_eq!(cylinder["rotation_xyzw"].as_array().unwrap().len(), 4);
    }
    let names: Vec<&str> = json["cylinders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "base",
            "turret",
            "upper_arm",
            "elbow",
            "forearm",
            "wrist",
            "flange"
        ]
    );
    let upper_arm = &json["cylinders"][2];
    assert_eq!(upper_arm["link"], "link_2");
    assert_eq!(upper_arm["radius"], 0.21);
    assert_eq!(upper_arm["half_height"], 0.70);
}

#[test]
fn joints_not_given_are_reported_and_null() {
    let output = shipped_poses("joint_1=0.1");
    assert!(output.status.success());
    let json: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert!(json["links"]["link_1"].is_object());
    assert!(json["links"]["link_2"].is_null());
    assert!(json["cylinders"][1]["translation"].is_array());
    assert!(json["cylinders"][2]["translation"].is_null());
    assert!(json["cylinders"][2]["rotation_xyzw"].is_null());
    assert!(
        stderr(&output).contains("cylinder 'upper_arm' has no pose: joints never given: joint_2")
    );
}

#[test]
fn limit_violations_warn_but_compute() {
    let output = shipped_poses("joint_2=1.5");
    assert!(output.status.success());
    assert!(stderr(&output).contains("joint 'joint_2': value 1.5 is outside its limits"));
}

#[test]
fn bad_command_lines_exit_1_with_a_message() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--joints", "joint_1=nan"],
            "joint 'joint_1': position NaN is not a finite number",
        ),
        (
            &["--joints", "joint_1=inf"],
            "position inf is not a finite number",
        ),
        (
            &["--joints", "joint_1=abc"],
            "joint 'joint_1': 'abc' is not a number",
        ),
        (&["--joints", "joint_1"], "'joint_1' is not NAME=VALUE"),
        (
            &["--joints", "elbow=0"],
            "joint 'elbow' is not in the robot",
        ),
        (
            &["--joints", "joint_1=0", "-p", "world_frme:=x"],
            "unknown parameter 'world_frme'",
        ),
        (
            &["--joints", "joint_1=0", "--urdf", "missing.urdf"],
            "missing.urdf: cannot read",
        ),
        (
            &["--joints", "joint_1=0", "--description", "missing.xml"],
            "missing.xml: cannot read",
        ),
        (
            &["--joints", "joint_1=0", "--package", "nodir"],
            "--package 'nodir' is not of the form NAME=DIR",
        ),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["robot", "poses", "--params-file", "config/params.yaml"];
        args.extend_from_slice(extra);
        let output = odt(&args);
        assert_eq!(
            output.status.code(),
            Some(1),
            "{args:?}: {}",
            stderr(&output)
        );
        assert!(
            stderr(&output).contains(expected),
            "{args:?}: '{expected}' not in {}",
            stderr(&output)
        );
        assert!(!stderr(&output).contains("panicked"));
    }
}

#[test]
fn derived_cylinders_are_written_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let out: PathBuf = dir.path().join("derived.xml");
    let out_text = out.to_string_lossy().into_owned();
    let output = odt(&[
        "robot",
        "cylinders",
        "--urdf",
        "config/robots/kr210/kr210.urdf",
        "--out",
        &out_text,
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let output = odt(&[
        "robot",
        "poses",
        "--urdf",
        "config/robots/kr210/kr210.urdf",
        "--description",
        &out_text,
        "--joints",
        JOINTS,
        "--json",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let derived: Value = serde_json::from_slice(&output.stdout).unwrap();
    let shipped: Value = serde_json::from_slice(&shipped_poses(JOINTS).stdout).unwrap();
    // The shipped description was chosen as the URDF's collision cylinders: the derived ones coincide.
    let (derived, shipped) = (
        derived["cylinders"].as_array().unwrap(),
        shipped["cylinders"].as_array().unwrap(),
    );
    assert_eq!(derived.len(), shipped.len());
    for (d, s) in derived.iter().zip(shipped) {
        assert_eq!(d["link"], s["link"]);
        for key in ["radius", "half_height"] {
            assert!(
                (d[key].as_f64().unwrap() - s[key].as_f64().unwrap()).abs() < 1e-12,
                "{key}: {d} vs {s}"
            );
        }
        for i in 0..3 {
            let (a, b) = (
                d["translation"][i].as_f64().unwrap(),
                s["translation"][i].as_f64().unwrap(),
            );
            assert!((a - b).abs() < 1e-12, "{d} vs {s}");
        }
        // Same rotation: |<q_d, q_s>| = 1 (q and -q are the same rotation).
        let dot: f64 = (0..4)
            .map(|i| {
                d["rotation_xyzw"][i].as_f64().unwrap() * s["rotation_xyzw"][i].as_f64().unwrap()
            })
            .sum();
        assert!((dot.abs() - 1.0).abs() < 1e-12, "{d} vs {s}");
    }
}

#[test]
fn a_damaged_recording_is_an_error_naming_it_not_a_panic() {
    // Found by fuzzing: a record length mcap's reader sized its buffer by (a capacity overflow, or
    // an allocation of any size), a schema field's length reserved whole, a chunk's remaining
    // length subtracted below zero (a panic with overflow checks).
    let dir = "crates/odt-fuzz/regressions/mcap_bag";
    let mut recordings: Vec<String> = std::fs::read_dir(common::repo().join(dir))
        .unwrap()
        .map(|e| format!("{dir}/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    recordings.sort();
    assert_eq!(recordings.len(), 3, "{recordings:?}");
    let out = tempfile::tempdir().unwrap();
    let csv = out.path().join("distances.csv");
    for recording in &recordings {
        let output = odt(&[
            "replay",
            "--params-file",
            "config/params.yaml",
            "--bag",
            recording,
            "--out-csv",
            csv.to_str().unwrap(),
        ]);
        let message = stderr(&output);
        assert_eq!(output.status.code(), Some(1), "{recording}: {message}");
        assert!(message.contains(recording.as_str()), "{message}");
        assert!(!message.contains("panicked"), "{message}");
    }
}
