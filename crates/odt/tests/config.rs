//! The params file: the shipped one is valid and loads the shipped robot; bad files and parameters are errors
//! that name the file and the parameter.

mod common;

use std::path::{Path, PathBuf};

use odt::config::{
    docs, schema, Config, ConfigError, ParamOrigin, ParamValue, Parameters, NODE_NAME,
};

fn load(text: &str, path: &Path) -> Result<Config, ConfigError> {
    let mut parameters = Parameters::default();
    parameters.read_str(text, path, NODE_NAME)?;
    Config::from_parameters(parameters)
}

fn error(text: &str) -> String {
    load(text, Path::new("/cell/params.yaml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn shipped_params_file_loads_the_shipped_robot() {
    let path = common::repo().join("config/params.yaml");
    let mut parameters = Parameters::default();
    parameters.read_file(&path, NODE_NAME).unwrap();
    let config = Config::from_parameters(parameters).unwrap();
    let robot = config.robots.model().unwrap();
    assert_eq!(robot.world_frame, "world");
    assert_eq!(robot.cylinders().len(), 7);
    assert_eq!(robot.tree().independent_joints().count(), 6);
    // The shipped cell: closed boxes, voxelized without warnings, static.
    assert_eq!(config.map.cad_models.len(), 1);
    let (map, reports) =
        odt::map::OccupancyMap::from_config(&config.map, &mut |_, _, _| {}).unwrap();
    assert_eq!(reports[0].triangles, 96);
    assert!(reports[0].warnings.is_empty(), "{:?}", reports[0].warnings);
    assert_eq!(reports[0].open_or_non_manifold_edges, 0);
    let stats = map.stats();
    assert!(stats.occupied_leaves > 1000);
    assert_eq!(stats.static_cells, reports[0].surface_cells);
}

#[test]
fn relative_paths_are_relative_to_the_params_file() {
    let config = load(
        "odt:\n  ros__parameters:\n    robot:\n      urdf: robots/r.urdf\n      description: /abs/r.xml\n      packages: [\"pkg=meshes\"]\n",
        Path::new("/cell/config/params.yaml"),
    )
    .unwrap();
    assert_eq!(
        config.robots.robots[0].robot.urdf.as_deref(),
        Some(Path::new("/cell/config/robots/r.urdf"))
    );
    assert_eq!(
        config.robots.robots[0].robot.description.as_deref(),
        Some(Path::new("/abs/r.xml"))
    );
    let packages: Vec<_> = config.robots.robots[0].robot.packages.iter().collect();
    assert_eq!(
        packages,
        [(&"pkg".to_string(), &PathBuf::from("/cell/config/meshes"))]
    );
}

#[test]
fn sections_for_this_node_apply_and_others_do_not() {
    let text = "other_node:\n  ros__parameters:\n    colour: red\n/**:\n  ros__parameters:\n    world_frame: cell\n/robot1/odt:\n  ros__parameters:\n    robot:\n      urdf: r.urdf\n";
    let config = load(text, Path::new("p.yaml")).unwrap();
    assert_eq!(config.robots.world_frame, "cell");
    assert!(
        error("other_node:\n  ros__parameters:\n    robot.urdf: x\n")
            .contains("no section for node 'odt'")
    );
}

#[test]
fn overrides_replace_file_values() {
    let mut parameters = Parameters::default();
    parameters
        .read_str(
            "odt:\n  ros__parameters:\n    robot:\n      urdf: r.urdf\n    world_frame: a\n",
            Path::new("p.yaml"),
            NODE_NAME,
        )
        .unwrap();
    parameters
        .set_from_assignment("world_frame:=b", ParamOrigin::Assignment)
        .unwrap();
    parameters
        .set_from_assignment(
            "world_from_root.translation:=[1, 2.5, -3]",
            ParamOrigin::RosArgs,
        )
        .unwrap();
    let config = Config::from_parameters(parameters).unwrap();
    assert_eq!(config.robots.world_frame, "b");
    assert_eq!(
        config.robots.robots[0]
            .robot
            .world_from_root
            .translation
            .vector
            .as_slice(),
        [1.0, 2.5, -3.0]
    );
}

#[test]
fn bad_parameters_are_named() {
    let file = "/cell/params.yaml";
    let with = |params: &str| {
        format!("odt:\n  ros__parameters:\n    robot:\n      urdf: r.urdf\n{params}")
    };
    let cases: &[(String, &[&str])] = &[
        (
            with("    robot_frame: x\n"),
            &["unknown parameter 'robot_frame'", file],
        ),
        (
            with("    world_frme: x\n"),
            &[
                "unknown parameter 'world_frme'",
                "did you mean 'world_frame'",
            ],
        ),
        (
            with("    world_frame: 3\n"),
            &["'world_frame'", "expected a string"],
        ),
        (
            with("    world_frame: \"\"\n"),
            &["'world_frame'", "must not be empty"],
        ),
        (
            with("    world_from_root:\n      translation: [1, 2]\n"),
            &["'world_from_root.translation'", "expected 3 finite numbers"],
        ),
        (
            with("    world_from_root:\n      rotation_rpy: [0, .nan, 0]\n"),
            &["'world_from_root.rotation_rpy'"],
        ),
        (
            with("    world_from_root:\n      translation: [1, x, 2]\n"),
            &["'world_from_root.translation'", "mixes"],
        ),
        (
            with("      mesh_padding: -0.1\n"),
            &["'robot.mesh_padding' (/cell/params.yaml:5)", "must be >= 0, got -0.1"],
        ),
        (
            with("      mesh_padding: thick\n"),
            &["'robot.mesh_padding'", "expected a double"],
        ),
        (
            with("      packages: [\"no_equals\"]\n"),
            &["'robot.packages'", "NAME=DIR"],
        ),
        (
            with("    map:\n      resolution: 0\n"),
            &["'map.resolution' (/cell/params.yaml:6)", "must be > 0, got 0"],
        ),
        (
            with("    map:\n      prob_hit: 1.5\n"),
            &["'map.prob_hit'"],
        ),
        (
            with("    map:\n      cad:\n        models: [a]\n"),
            &["'map.cad.a.file' (/cell/params.yaml:7)", "needs a mesh file"],
        ),
        (
            with("    map:\n      cad:\n        models: [a]\n        a:\n          file: x.stl\n          fil: true\n"),
            &[
                "unknown parameter 'map.cad.a.fil' (/cell/params.yaml:10)",
                "did you mean 'map.cad.a.file'",
            ],
        ),
        (
            with("    map:\n      cad:\n        models: [a]\n        a:\n          file: x.stl\n          mode: sample\n"),
            &["'map.cad.a.mode'", "exactly one of sample_points"],
        ),
        ("odt: [1, 2\n".into(), &[file, "not valid YAML"]),
        ("- a\n- b\n".into(), &[file, "expected a mapping"]),
        (
            "odt:\n  parameters:\n    x: 1\n".into(),
            &[file, "only `ros__parameters`"],
        ),
    ];
    for (text, expected) in cases {
        let message = error(text);
        for part in *expected {
            assert!(
                message.contains(part),
                "'{part}' not in: {message}\nfor:\n{text}"
            );
        }
    }
    let missing = Path::new("/nonexistent/params.yaml");
    let message = Parameters::default()
        .read_file(missing, NODE_NAME)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("/nonexistent/params.yaml") && message.contains("cannot read"),
        "{message}"
    );
    let message = Parameters::default()
        .set_from_assignment("world_frame=b", ParamOrigin::Assignment)
        .unwrap_err()
        .to_string();
    assert!(message.contains("NAME:=VALUE"), "{message}");
}

#[test]
fn a_map_only_configuration_loads_and_the_robot_then_asks_for_its_urdf() {
    let mut parameters = Parameters::default();
    parameters
        .read_str(
            "odt:\n  ros__parameters:\n    map:\n      resolution: 0.02\n      static_cad: false\n",
            Path::new("/cell/params.yaml"),
            NODE_NAME,
        )
        .unwrap();
    let config = Config::from_parameters(parameters).unwrap();
    assert_eq!(config.map.resolution, 0.02);
    assert!(!config.map.static_cad);
    assert!(config.map.cad_models.is_empty());
    let message = config
        .robots
        .model()
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(message.contains("'robot.urdf' is not set"), "{message}");
}

#[test]
fn the_shipped_file_and_the_configuration_page_are_generated_from_the_schema() {
    let root = common::repo();
    let shipped_path = root.join("config/params.yaml");
    let mut shipped = Parameters::default();
    shipped.read_file(&shipped_path, NODE_NAME).unwrap();
    let regenerate = "run `cargo run --bin odt-dev -- docs` and commit the result";
    let text = std::fs::read_to_string(&shipped_path).unwrap();
    assert!(
        text == docs::params_file(&shipped),
        "config/params.yaml is not what the schema makes of it: {regenerate}"
    );
    let page = std::fs::read_to_string(root.join("docs/configuration.md")).unwrap();
    assert!(
        docs::with_table(&page).as_ref() == Some(&page),
        "docs/configuration.md's table is not the schema's: {regenerate}"
    );
    // Every parameter of the schema is in the shipped file, a template's for each entry of its list,
    // and every template has an entry there.
    let entries = |list: &str| match shipped.get(list) {
        Some(ParamValue::StringArray(names)) => names.clone(),
        _ => Vec::new(),
    };
    let expanded = schema::expanded(entries);
    for (name, _) in &expanded {
        assert!(
            shipped.get(name).is_some(),
            "{name} is not in config/params.yaml"
        );
    }
    // The shipped file configures one robot by robot.*, which robots.* replaces: the robots'
    // templates are the two-arm cell's (config/cell/params.yaml, checked below).
    for param in schema::SCHEMA
        .iter()
        .filter(|p| !p.name().starts_with("robots.*."))
    {
        assert!(
            expanded.iter().any(|(_, p)| p.name() == param.name()),
            "{} has no entry in config/params.yaml",
            param.name()
        );
    }
    let cell_path = root.join("config/cell/params.yaml");
    let mut cell = Parameters::default();
    cell.read_file(&cell_path, NODE_NAME).unwrap();
    let robots = match cell.get("robots.names") {
        Some(ParamValue::StringArray(names)) => names.clone(),
        other => panic!("config/cell/params.yaml: robots.names is {other:?}"),
    };
    assert_eq!(robots, ["left", "right"]);
    for param in schema::SCHEMA
        .iter()
        .filter(|p| p.name().starts_with("robots.*."))
    {
        for robot in &robots {
            let name = param.name().replacen('*', robot, 1);
            assert!(
                cell.get(&name).is_some(),
                "{name} is not in config/cell/params.yaml"
            );
        }
    }
    let config = Config::from_parameters(cell).unwrap();
    let model = config.robots.model().unwrap();
    assert_eq!(model.parts().len(), 2);
    assert_eq!(model.cylinders()[7].name, "right/base");
}

#[test]
fn errors_name_where_the_value_came_from() {
    let file = "odt:\n  ros__parameters:\n    clouds:\n      crop_box: [0, 0, 0, 1, -1, 1]\n";
    let message = error(file);
    assert!(
        message.contains("'clouds.crop_box' (/cell/params.yaml:4)")
            && message.contains("above max"),
        "{message}"
    );
    let message = error(
        "odt:\n  ros__parameters:\n    map:\n      clamping_min: 0.9\n      clamping_max: 0.2\n",
    );
    assert!(
        message.contains("'map.clamping_min' (/cell/params.yaml:4)"),
        "{message}"
    );
    let from = |origin: ParamOrigin| {
        let mut parameters = Parameters::default();
        parameters
            .set_from_assignment("map.resolution:=-1.0", origin)
            .unwrap();
        Config::from_parameters(parameters)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(from(ParamOrigin::Assignment).contains("'map.resolution' (-p)"));
    assert!(from(ParamOrigin::RosArgs).contains("'map.resolution' (--ros-args -p)"));
    let mut parameters = Parameters::default();
    parameters.set(
        "robot.mesh_padding",
        ParamValue::Double(-1.0),
        ParamOrigin::Flag("--mesh-padding"),
    );
    let message = Config::from_parameters(parameters).unwrap_err().to_string();
    assert!(
        message.contains("'robot.mesh_padding' (--mesh-padding)"),
        "{message}"
    );
}

#[test]
fn sections_match_the_fully_qualified_node_name_as_rcl_does() {
    let text = "/robot2/odt:\n  ros__parameters:\n    world_frame: two\n\
                /*/odt:\n  ros__parameters:\n    robot:\n      urdf: r.urdf\n\
                odt:\n  ros__parameters:\n    world_frame: root\n";
    let frame = |node: &str| {
        let mut parameters = Parameters::default();
        parameters
            .read_str(text, Path::new("p.yaml"), node)
            .unwrap();
        let config = Config::from_parameters(parameters).unwrap();
        (
            config.robots.world_frame,
            config.robots.robots[0].robot.urdf.is_some(),
        )
    };
    // `/*/odt` is one namespace token deep; `odt` is the root namespace's; `/robot2/odt` only it.
    assert_eq!(frame("/robot1/odt"), ("world".to_string(), true));
    assert_eq!(frame("/robot2/odt"), ("two".to_string(), true));
    assert_eq!(frame("/odt"), ("root".to_string(), false));
    let deep = "/**/odt:\n  ros__parameters:\n    world_frame: any\n";
    let mut parameters = Parameters::default();
    parameters
        .read_str(deep, Path::new("p.yaml"), "/a/b/c/odt")
        .unwrap();
    assert_eq!(
        Config::from_parameters(parameters)
            .unwrap()
            .robots
            .world_frame,
        "any"
    );
}
