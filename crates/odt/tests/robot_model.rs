//! The robot model on hand-made inputs: closed-form kinematics, unknown joints, limits, mimics, and every
//! bad input the robot side must reject with a message naming the file, element and field.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};
use odt::robot::{
    derive_description, JointValueError, JointWarning, PackageMap, RobotConfig, RobotDescription,
    RobotError, RobotModel, UrdfRobot,
};

/// A planar chain with one joint of every kind, whose tip pose is easy to write by hand:
/// base -(revolute z at 1 m)- arm -(prismatic x at 0.5 m)- slider -(fixed, yaw 90°)- plate
/// -(continuous y)- wheel, and a finger that mimics the slider with multiplier 2, offset 0.1.
const CHAIN: &str = r#"<robot name="chain">
  <link name="base"/>
  <link name="arm"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
    <geometry><cylinder radius="0.05" length="0.5"/></geometry></collision></link>
  <link name="slider"><collision><geometry><box size="0.3 0.1 0.2"/></geometry></collision></link>
  <link name="plate"/>
  <link name="wheel"><collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="finger"/>
  <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="0" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="arm"/><child link="slider"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.3" effort="0" velocity="1"/></joint>
  <joint name="mount" type="fixed"><parent link="slider"/><child link="plate"/>
    <origin xyz="0 0 0.2" rpy="0 0 1.5707963267948966"/></joint>
  <joint name="spin" type="continuous"><parent link="plate"/><child link="wheel"/><axis xyz="0 2 0"/></joint>
  <joint name="follow" type="prismatic"><parent link="arm"/><child link="finger"/>
    <origin xyz="0 0.1 0"/><axis xyz="0 1 0"/><limit lower="0" upper="1" effort="0" velocity="1"/>
    <mimic joint="slide" multiplier="2" offset="0.1"/></joint>
</robot>"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn chain_model(world_from_root: Isometry3<f64>) -> RobotModel {
    let urdf = UrdfRobot::parse(CHAIN, Path::new("chain.urdf")).unwrap();
    let description = derive_description(&urdf, &PackageMap::default(), 0.0).unwrap();
    RobotModel::new(urdf, description, None, "world".into(), world_from_root).unwrap()
}

fn assert_close(a: &Vector3<f64>, b: &Vector3<f64>) {
    assert!((a - b).norm() < 1e-12, "{a:?} != {b:?}");
}

#[test]
fn closed_form_chain() {
    let robot = chain_model(Isometry3::translation(10.0, 0.0, 0.0));
    let mut q = robot.unknown_positions();
    let warnings = robot
        .set_positions(&mut q, [("spin", 0.7), ("slide", 0.2), ("turn", FRAC_PI_2)])
        .unwrap();
    assert!(warnings.is_empty());
    let placement = robot.place(&q);
    let tree = robot.tree();
    let pose = |link: &str| placement.world_from_link[tree.link_index(link).unwrap()].unwrap();
    // The arm turned 90° about z: its x points along world y.
    assert_close(
        &pose("arm").translation.vector,
        &Vector3::new(10.0, 0.0, 1.0),
    );
    assert_close(
        &pose("slider").translation.vector,
        &Vector3::new(10.0, 0.7, 1.0),
    );
    assert_close(
        &pose("plate").translation.vector,
        &Vector3::new(10.0, 0.7, 1.2),
    );
    // The plate's yaw of 90° on top of the arm's: its x points along world -x.
    assert_close(
        &(pose("plate").rotation * Vector3::x()),
        &Vector3::new(-1.0, 0.0, 0.0),
    );
    // The wheel spins 0.7 rad about the plate's y (given as a non-unit axis): y stays, z turns by 0.7 rad.
    let plate_y = pose("plate").rotation * Vector3::y();
    assert_close(&(pose("wheel").rotation * Vector3::y()), &plate_y);
    let plate_z = pose("plate").rotation * Vector3::z();
    let wheel_z = pose("wheel").rotation * Vector3::z();
    assert!((plate_z.dot(&wheel_z) - 0.7_f64.cos()).abs() < 1e-12);
    // The finger mimics the slider: 2 * 0.2 + 0.1 = 0.5 m along the arm's y, from 0.1 m.
    assert_close(
        &pose("finger").translation.vector,
        &Vector3::new(10.0 - 0.6, 0.0, 1.0),
    );
    // Cylinders: the arm's enclosing cylinder lies along the arm, centered 0.25 m out.
    let arm_cylinder = robot
        .cylinders()
        .iter()
        .position(|c| c.link == "arm")
        .unwrap();
    let arm_pose = placement.world_from_cylinder[arm_cylinder].unwrap();
    assert_close(&arm_pose.translation.vector, &Vector3::new(10.0, 0.25, 1.0));
    assert!((arm_pose.rotation * Vector3::z()).y.abs() > 1.0 - 1e-12);
}

#[test]
fn unknown_joints_leave_only_their_subtree_without_pose() {
    let robot = chain_model(Isometry3::identity());
    let mut q = robot.unknown_positions();
    robot.set_positions(&mut q, [("turn", 0.3)]).unwrap();
    let placement = robot.place(&q);
    let tree = robot.tree();
    let has_pose = |link: &str| placement.world_from_link[tree.link_index(link).unwrap()].is_some();
    assert!(has_pose("base") && has_pose("arm"));
    assert!(!has_pose("slider") && !has_pose("plate") && !has_pose("wheel") && !has_pose("finger"));
    let wheel = robot
        .cylinders()
        .iter()
        .position(|c| c.link == "wheel")
        .unwrap();
    assert!(placement.world_from_cylinder[wheel].is_none());
    let needed: Vec<&str> = robot.joints_moving_cylinder(wheel).collect();
    assert_eq!(needed, ["turn", "slide", "spin"]);
}

#[test]
fn joint_values_outside_limits_are_taken_and_reported() {
    let robot = chain_model(Isometry3::identity());
    let mut q = robot.unknown_positions();
    let warnings = robot.set_positions(&mut q, [("turn", 2.5)]).unwrap();
    assert!(
        matches!(&warnings[..], [JointWarning::OutsideLimits { joint, value, .. }] if joint == "turn" && *value == 2.5)
    );
    assert_eq!(q.get(robot.tree(), "turn"), Some(2.5));
    let warnings = robot.set_positions(&mut q, [("follow", 0.3)]).unwrap();
    assert!(
        matches!(&warnings[..], [JointWarning::MimicIgnored { joint, leader }] if joint == "follow" && leader == "slide")
    );
}

#[test]
fn mimic_chains_compose_and_cycles_are_rejected() {
    let chain = |second_leader: &str| {
        format!(
            r#"<robot name="m"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <joint name="lead" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/>
        <limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
      <joint name="first" type="prismatic"><parent link="a"/><child link="c"/><axis xyz="0 1 0"/>
        <limit lower="-9" upper="9" effort="0" velocity="1"/><mimic joint="{second_leader}" multiplier="-3" offset="0.5"/></joint>
      <joint name="second" type="prismatic"><parent link="a"/><child link="d"/><axis xyz="0 0 1"/>
        <limit lower="-9" upper="9" effort="0" velocity="1"/><mimic joint="first" multiplier="2" offset="-0.25"/></joint>
    </robot>"#
        )
    };
    let urdf = UrdfRobot::parse(&chain("lead"), Path::new("m.urdf")).unwrap();
    let tree = urdf.tree.clone();
    let description = RobotDescription::parse(
        r#"<robot root_frame="a"><cylinder id="0" name="x" half_height="1" radius="1"><frame name="d"/></cylinder></robot>"#,
        Path::new("m.xml"),
    )
    .unwrap();
    let robot = RobotModel::new(
        urdf,
        description,
        None,
        "world".into(),
        Isometry3::identity(),
    )
    .unwrap();
    let mut q = robot.unknown_positions();
    robot.set_positions(&mut q, [("lead", 0.2)]).unwrap();
    let placement = robot.place(&q);
    // first = -3 * 0.2 + 0.5 = -0.1; second = 2 * first - 0.25 = -0.45.
    let pose = |link: &str| placement.world_from_link[tree.link_index(link).unwrap()].unwrap();
    assert_close(&pose("c").translation.vector, &Vector3::new(0.0, -0.1, 0.0));
    assert_close(
        &pose("d").translation.vector,
        &Vector3::new(0.0, 0.0, -0.45),
    );
    let message = urdf_error(&chain("second"));
    assert!(message.contains("mimic joints form a cycle"), "{message}");
}

#[test]
fn a_rejected_batch_changes_nothing() {
    let robot = chain_model(Isometry3::identity());
    let mut q = robot.unknown_positions();
    robot.set_positions(&mut q, [("turn", 0.1)]).unwrap();
    assert!(robot
        .set_positions(&mut q, [("turn", 0.5), ("slide", f64::NAN)])
        .is_err());
    assert_eq!(q.get(robot.tree(), "turn"), Some(0.1));
}

#[test]
fn fixed_joints_may_have_a_zero_axis_and_meshes_a_mirroring_scale() {
    let urdf = r#"<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="fixed"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint></robot>"#;
    assert!(UrdfRobot::parse(urdf, Path::new("r.urdf")).is_ok());
    let mirrored = r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="m.stl" scale="-1 1 1"/>
      </geometry></collision></link></robot>"#;
    assert!(UrdfRobot::parse(mirrored, Path::new("r.urdf")).is_ok());
    let flat = mirrored.replace("-1 1 1", "0 1 1");
    assert!(urdf_error(&flat).contains("mesh scale x 0 must be a finite non-zero number"));
    assert!(urdf_error("<robot name=\"r\"/>").contains("the robot has no <link>"));
}

#[test]
fn bad_joint_values_are_rejected() {
    let robot = chain_model(Isometry3::identity());
    let mut q = robot.unknown_positions();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let error = robot.set_positions(&mut q, [("turn", bad)]).unwrap_err();
        assert!(matches!(error, JointValueError::NotFinite { ref joint, .. } if joint == "turn"));
        assert!(error.to_string().contains("turn"));
    }
    assert_eq!(
        q.get(robot.tree(), "turn"),
        None,
        "a rejected value is not kept"
    );
    assert_eq!(
        robot.set_positions(&mut q, [("elbow", 0.0)]).unwrap_err(),
        JointValueError::UnknownJoint("elbow".into())
    );
    assert_eq!(
        robot.set_positions(&mut q, [("mount", 0.0)]).unwrap_err(),
        JointValueError::Fixed("mount".into())
    );
}

fn urdf_error(text: &str) -> String {
    UrdfRobot::parse(text, Path::new("bad.urdf"))
        .unwrap_err()
        .to_string()
}

/// The error of a URDF the fuzzer found (`crates/odt-fuzz/regressions/urdf/NAME`).
fn urdf_regression_error(name: &str) -> String {
    let path = common::repo()
        .join("crates/odt-fuzz/regressions/urdf")
        .join(name);
    urdf_error(&std::fs::read_to_string(path).unwrap())
}

#[test]
fn malformed_trees_are_rejected() {
    let loop_urdf = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
      <joint name="j3" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#;
    let message = urdf_error(loop_urdf);
    assert!(
        message.contains("bad.urdf") && message.contains("link 'b'") && message.contains("loop"),
        "{message}"
    );

    let ring = r#"<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#;
    assert!(urdf_error(ring).contains("no root"));

    let two_roots = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint></robot>"#;
    let message = urdf_error(two_roots);
    assert!(
        message.contains("2 roots") && message.contains("a, b"),
        "{message}"
    );

    let dangling = r#"<robot name="r"><link name="a"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="ghost"/></joint></robot>"#;
    assert!(urdf_error(dangling).contains("joint 'j1': child link 'ghost' does not exist"));

    let floating = r#"<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j1" type="floating"><parent link="a"/><child link="b"/></joint></robot>"#;
    assert!(urdf_error(floating).contains("joint 'j1': joint type Floating is not supported"));

    let bad_mimic = r#"<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><mimic joint="nobody"/></joint></robot>"#;
    assert!(
        urdf_error(bad_mimic).contains("joint 'j1' mimics joint 'nobody', which does not exist")
    );

    let zero_axis = r#"<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint></robot>"#;
    assert!(urdf_error(zero_axis).contains("joint 'j1': axis"));

    let bad_radius = r#"<robot name="r"><link name="a"><collision><geometry><cylinder radius="-1" length="1"/>
      </geometry></collision></link></robot>"#;
    assert!(urdf_error(bad_radius).contains("link 'a' collision 0: cylinder radius -1"));

    let message = urdf_error("<robot name=\"r\"><link name=\"a\">");
    assert!(
        message.contains("bad.urdf") && message.contains("not a valid URDF"),
        "{message}"
    );
    // urdf-rs's XML reader panics on a namespace it has no prefix for (found by the `urdf` target).
    let message = urdf_regression_error("xmlns-prefix-xmlns.urdf");
    assert!(
        message.contains("bad.urdf") && message.contains("the reader failed on it"),
        "{message}"
    );
    // urdf-rs takes time quadratic in the nesting (20,000 deep: 1.6 s; 100,000 deep: two minutes
    // under the fuzzer's instrumentation). Refused before it reads it.
    let message = urdf_regression_error("nested-9000-deep.urdf");
    assert!(
        message.contains("bad.urdf") && message.contains("nested more than 64 deep"),
        "{message}"
    );
    let shallow = format!(
        "<robot name=\"r\"><link name=\"a\"/>{}{}</robot>",
        "<gazebo>".repeat(60),
        "</gazebo>".repeat(60)
    );
    assert!(UrdfRobot::parse(&shallow, Path::new("ok.urdf")).is_ok());
}

fn description_error(text: &str) -> String {
    RobotDescription::parse(text, Path::new("robot.xml"))
        .unwrap_err()
        .to_string()
}

const EXAMPLE: &str = r#"<robot brand="KUKA" model="KR 210 L150" root_frame="base_link">
  <cylinder id="2" name="upper_arm" half_height="0.62" radius="0.21">
    <frame id="2" name="link_2"/>              <!-- the link name binds; the id is informative -->
    <translation x="0.0" y="0.0" z="0.55"/>
    <rotation roll="0" pitch="1.5708" yaw="0"/>
  </cylinder>
  <cylinder id="3" name="forearm" half_height="0.5" radius="0.15">
    <frame name="link_3"/>
    <quaternion x="0" y="0.7071068" z="0" w="0.7071068"/>
  </cylinder>
</robot>"#;

#[test]
fn the_issue_example_reads_as_written() {
    let description = RobotDescription::parse(EXAMPLE, Path::new("robot.xml")).unwrap();
    assert_eq!(
        (description.brand.as_str(), description.model.as_str()),
        ("KUKA", "KR 210 L150")
    );
    assert_eq!(description.root_frame, "base_link");
    let [upper, fore] = &description.cylinders[..] else {
        panic!("two cylinders")
    };
    assert_eq!(
        (upper.id, upper.name.as_str(), upper.link.as_str()),
        (2, "upper_arm", "link_2")
    );
    assert_eq!((upper.half_height, upper.radius), (0.62, 0.21));
    // p_link = R p_cylinder + t: the cylinder's axis (local z) is rotated by pitch 1.5708 onto link x.
    let pitch: f64 = "1.5708".parse().unwrap();
    let tip = upper.link_from_cylinder * Point3::new(0.0, 0.0, 1.0);
    assert!((tip - Point3::new(pitch.sin(), 0.0, 0.55 + pitch.cos())).norm() < 1e-12);
    // The quaternion form of (nearly) the same rotation.
    let angle = upper
        .link_from_cylinder
        .rotation
        .angle_to(&fore.link_from_cylinder.rotation);
    assert!(angle < 1e-4, "{angle}");
}

#[test]
fn description_round_trips() {
    let urdf = UrdfRobot::parse(CHAIN, Path::new("chain.urdf")).unwrap();
    let derived = derive_description(&urdf, &PackageMap::default(), 0.0).unwrap();
    let again = RobotDescription::parse(&derived.to_xml(), Path::new("again.xml")).unwrap();
    assert_eq!(derived.cylinders.len(), again.cylinders.len());
    for (a, b) in derived.cylinders.iter().zip(&again.cylinders) {
        assert_eq!(
            (a.id, &a.name, &a.link, a.radius, a.half_height),
            (b.id, &b.name, &b.link, b.radius, b.half_height)
        );
        assert_eq!(
            a.link_from_cylinder.translation,
            b.link_from_cylinder.translation
        );
        let (qa, qb) = (
            a.link_from_cylinder.rotation.coords,
            b.link_from_cylinder.rotation.coords,
        );
        assert!((qa - qb).amax() <= 2.0 * f64::EPSILON, "{qa:?} vs {qb:?}");
    }
}

#[test]
fn bad_descriptions_name_line_element_and_field() {
    let cases: &[(&str, &[&str])] = &[
        (
            "<robot root_frame=\"b\">\n  <cylinder id=\"1\" name=\"c\" half_height=\"0.1\" radius=\"0\">\n<frame name=\"l\"/></cylinder></robot>",
            &["robot.xml", "line 2", "<cylinder>", "'radius' = 0"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"-0.1\" radius=\"1\"><frame name=\"l\"/></cylinder></robot>",
            &["line 1", "'half_height' = -0.1"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"abc\" radius=\"1\"><frame name=\"l\"/></cylinder></robot>",
            &["'half_height' = 'abc' is not a finite number"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/>\n\n<rotation roll=\"0\"/><quaternion x=\"0\" y=\"0\" z=\"0\" w=\"1\"/></cylinder></robot>",
            &["line 3", "<quaternion>", "either <rotation> or <quaternion>"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/><quaternion x=\"0\" y=\"0\" z=\"0\" w=\"2\"/></cylinder></robot>",
            &["<quaternion>", "length 2"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\"/></robot>",
            &["cylinder 'c' has no <frame>"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\" raduis=\"2\"><frame name=\"l\"/></cylinder></robot>",
            &["unknown attribute 'raduis'"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/></cylinder>\n<cylinder id=\"2\" name=\"c\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/></cylinder></robot>",
            &["line 2", "a second cylinder is named 'c'"],
        ),
        (
            "<robot root_frame=\"b\"><cylinder id=\"x\" name=\"c\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/></cylinder></robot>",
            &["'id' = 'x'"],
        ),
        ("<robot root_frame=\"b\"></robot>", &["has no <cylinder>"]),
        ("<robot brand=\"x\"><cylinder/></robot>", &["missing attribute 'root_frame'"]),
        (
            "<robot root_frame=\"b\">\n<cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\">\n<frame name=\"l\">\n</cylinder></robot>",
            &["robot.xml", "line 3", "<frame>", "must be empty"],
        ),
        (
            "<robot root_frame=\"b\">\n<cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\">\n<frame name=\"l\"/>\n</cylindr></robot>",
            &["robot.xml", "line 4", "malformed XML"],
        ),
        ("", &["no <robot> element"]),
        (
            "<robot root_frame=\"b\">\n\n<cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/></cylinder>\n</robot>\n<robot/>",
            &["line 5", "content after </robot>"],
        ),
        (
            "<robot root_frame=\"b\">\n<cylinder id=\"1\" name=\"c\" half_height=\"1\" radius=\"1\">\n\nstray<frame name=\"l\"/></cylinder></robot>",
            &["line 4", "unexpected text inside <cylinder>"],
        ),
        (
            "<robot root_frame=\"b\">\n\n<cylinder id=\"1\" name=\"c\" name=\"d\" half_height=\"1\" radius=\"1\"><frame name=\"l\"/></cylinder></robot>",
            &["line 3", "malformed XML"],
        ),
    ];
    for (text, expected) in cases {
        let message = description_error(text);
        for part in *expected {
            assert!(message.contains(part), "'{part}' not in: {message}");
        }
    }
}

#[test]
fn cylinders_must_name_links_of_the_urdf_and_its_root() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = write(dir.path(), "chain.urdf", CHAIN);
    let config = |description: &Path| RobotConfig {
        urdf: Some(urdf.clone()),
        description: Some(description.to_path_buf()),
        packages: PackageMap::default(),
        mesh_padding: 0.0,
        world_frame: "world".into(),
        world_from_root: Isometry3::identity(),
    };
    let unknown_link = write(
        dir.path(),
        "a.xml",
        r#"<robot root_frame="base"><cylinder id="1" name="c" half_height="1" radius="1"><frame name="elbow"/></cylinder></robot>"#,
    );
    let message = RobotModel::load(&config(&unknown_link))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("a.xml")
            && message.contains("'c'")
            && message.contains("'elbow'")
            && message.contains("chain.urdf"),
        "{message}"
    );
    let wrong_root = write(
        dir.path(),
        "b.xml",
        r#"<robot root_frame="arm"><cylinder id="1" name="c" half_height="1" radius="1"><frame name="arm"/></cylinder></robot>"#,
    );
    let message = RobotModel::load(&config(&wrong_root))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("root_frame 'arm'") && message.contains("'base'"),
        "{message}"
    );
    let missing = dir.path().join("missing.xml");
    let error = RobotModel::load(&config(&missing)).unwrap_err();
    assert!(matches!(error, RobotError::Io { ref path, .. } if path == &missing));
}

#[test]
fn bad_meshes_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let urdf_with_mesh = |file: &str| {
        format!(
            r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="{file}"/></geometry></collision></link></robot>"#
        )
    };
    let derive = |file: &str| {
        let path = write(dir.path(), "r.urdf", &urdf_with_mesh(file));
        let urdf = UrdfRobot::read(&path).unwrap();
        let mut packages = PackageMap::default();
        packages.insert("pkg", dir.path());
        derive_description(&urdf, &packages, 0.0)
            .unwrap_err()
            .to_string()
    };
    write(dir.path(), "empty.stl", "");
    write(dir.path(), "shape.ply", "ply\n");
    write(dir.path(), "shape.3ds", "");
    write(
        dir.path(),
        "nan.stl",
        "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex nan 1 0\nendloop\nendfacet\nendsolid s\n",
    );
    let message = derive("empty.stl");
    assert!(
        message.contains("empty.stl") && message.contains("link 'a'"),
        "{message}"
    );
    let message = derive("shape.ply");
    assert!(message.contains("shape.ply"), "{message}");
    assert!(derive("shape.3ds").contains("unsupported mesh format '.3ds'"));
    let message = derive("nan.stl");
    assert!(
        message.contains("nan.stl")
            && (message.contains("not finite") || message.contains("not a valid")),
        "{message}"
    );
    let message = derive("package://pkg/none.stl");
    assert!(
        message.contains("package://pkg/none.stl") && message.contains("not a file"),
        "{message}"
    );
    assert!(derive("package://other/x.stl").contains("package 'other' is not in the package map"));
    assert!(derive("http://example/x.stl").contains("only package://"));
}

#[test]
fn derived_mesh_cylinder_holds_every_vertex() {
    let dir = tempfile::tempdir().unwrap();
    // A tilted, off-center tetrahedron-ish point set as an ASCII STL.
    let vertices = [
        [0.3, -0.2, 1.1],
        [0.9, 0.4, 1.3],
        [0.5, 0.1, 2.4],
        [0.2, 0.6, 1.9],
        [1.1, -0.1, 2.0],
        [0.6, 0.2, 0.8],
    ];
    let mut stl = String::from("solid s\n");
    for t in [[0, 1, 2], [0, 2, 3], [1, 4, 2], [3, 2, 5], [5, 4, 0]] {
        stl.push_str("facet normal 0 0 1\nouter loop\n");
        for i in t {
            let v = vertices[i];
            stl.push_str(&format!("vertex {} {} {}\n", v[0], v[1], v[2]));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    stl.push_str("endsolid s\n");
    write(dir.path(), "part.stl", &stl);
    let urdf = write(
        dir.path(),
        "r.urdf",
        r#"<robot name="r"><link name="a"><collision><origin xyz="1 2 3" rpy="0.3 0.2 0.1"/>
           <geometry><mesh filename="part.stl" scale="2 1 0.5"/></geometry></collision></link></robot>"#,
    );
    let urdf = UrdfRobot::read(&urdf).unwrap();
    let description = derive_description(&urdf, &PackageMap::default(), 0.0).unwrap();
    let cylinder = &description.cylinders[0];
    let link_from_geometry = urdf.collisions[0].link_from_geometry;
    let mut boundary_angles = Vec::new();
    let (mut z_min, mut z_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vertices {
        let in_link = link_from_geometry * Point3::new(2.0 * v[0], v[1], 0.5 * v[2]);
        let local = cylinder
            .link_from_cylinder
            .inverse_transform_point(&in_link);
        assert!(cylinder.contains_local(&local, 0.0), "{v:?} outside");
        if local.x.hypot(local.y) > cylinder.radius - 1e-6 {
            boundary_angles.push(local.y.atan2(local.x));
        }
        (z_min, z_max) = (z_min.min(local.z), z_max.max(local.z));
    }
    // Smallest circle: the points on it leave no gap of more than half a turn around the center (the
    // tolerance covers the float32 rounding of the mesh file).
    assert!(largest_angular_gap(boundary_angles) <= std::f64::consts::PI + 1e-6);
    // Smallest height, centered: the points reach both ends.
    assert!(z_min < -cylinder.half_height + 1e-6 && z_max > cylinder.half_height - 1e-6);
}

/// The largest angle between consecutive directions around a circle, rad.
fn largest_angular_gap(mut angles: Vec<f64>) -> f64 {
    angles.sort_by(f64::total_cmp);
    let Some((&first, &last)) = angles.first().zip(angles.last()) else {
        return std::f64::consts::TAU;
    };
    angles
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(first + std::f64::consts::TAU - last, f64::max)
}

#[test]
fn the_self_filter_drops_points_on_the_grown_cylinders_and_keeps_the_rest() {
    let robot = shipped_robot();
    let mut positions = robot.unknown_positions();
    robot
        .set_positions(
            &mut positions,
            [
                ("joint_1", 0.3),
                ("joint_2", -0.6),
                ("joint_3", 0.9),
                ("joint_4", -1.1),
                ("joint_5", 0.5),
                ("joint_6", 2.0),
            ],
        )
        .unwrap();
    let placement = robot.place(&positions);
    let padding = 0.03;
    let filter = odt::robot::SelfFilter::new(&robot, &placement, padding);
    assert_eq!(filter.unplaced, 0);
    let mut inside = Vec::new();
    let mut outside = Vec::new();
    for (cylinder, pose) in robot.cylinders().iter().zip(&placement.world_from_cylinder) {
        let pose = pose.unwrap();
        for k in 0..24 {
            let angle = f64::from(k) * 0.7;
            let (c, s) = (angle.cos(), angle.sin());
            let z = cylinder.half_height * (f64::from(k % 5) / 2.0 - 1.0);
            // Within the padding: dropped.
            let r = cylinder.radius + 0.9 * padding;
            inside.push(pose * Point3::new(r * c, r * s, z));
            inside.push(pose * Point3::new(0.0, 0.0, cylinder.half_height + 0.9 * padding));
            // Just beyond it, sideways or past an end: kept unless another cylinder holds it.
            let r = cylinder.radius + 1.1 * padding;
            outside.push(pose * Point3::new(r * c, r * s, z));
            outside.push(pose * Point3::new(0.0, 0.0, -cylinder.half_height - 1.1 * padding));
        }
    }
    assert!(inside.iter().all(|p| filter.contains(p)));
    // The reference: a point is on the robot if some cylinder, grown, holds it.
    let on_robot = |p: &Point3<f64>| {
        robot
            .cylinders()
            .iter()
            .zip(&placement.world_from_cylinder)
            .any(|(c, pose)| {
                let local = pose.unwrap().inverse_transform_point(p);
                local.z.abs() <= c.half_height + padding
                    && local.x.hypot(local.y) <= c.radius + padding
            })
    };
    for p in &outside {
        assert_eq!(filter.contains(p), on_robot(p), "{p:?}");
    }
    let kept: Vec<_> = outside.iter().filter(|p| !filter.contains(p)).collect();
    assert!(
        kept.len() > outside.len() / 3,
        "{} of {}",
        kept.len(),
        outside.len()
    );
    let mut cloud: Vec<Point3<f32>> = inside
        .iter()
        .chain(kept.iter().copied())
        .map(|p| Point3::new(p.x as f32, p.y as f32, p.z as f32))
        .chain([
            Point3::new(f32::NAN, 0.0, 0.0),
            Point3::new(20.0, 20.0, 20.0),
        ])
        .collect();
    let dropped = filter.retain_outside(&mut cloud);
    assert!(
        dropped >= inside.len() - 4,
        "float32 rounding at the padding's edge"
    );
    assert!(cloud.iter().any(|p| p.x.is_nan()) && cloud.iter().any(|p| p.x == 20.0));
    // Without joint values, only cylinders on the root filter: the sensor maps the rest of the
    // robot (the safe side).
    let unknown = robot.place(&robot.unknown_positions());
    let unplaced = odt::robot::SelfFilter::new(&robot, &unknown, padding);
    let without_pose = unknown
        .world_from_cylinder
        .iter()
        .filter(|p| p.is_none())
        .count();
    assert_eq!(unplaced.unplaced, without_pose);
    assert_eq!(without_pose, robot.cylinders().len() - 1);
}

/// The shipped robot of `config/params.yaml`.
fn shipped_robot() -> RobotModel {
    let path = common::repo().join("config/params.yaml");
    let mut parameters = odt::config::Parameters::default();
    parameters.read_file(&path, odt::config::NODE_NAME).unwrap();
    odt::config::Config::from_parameters(parameters)
        .unwrap()
        .robots
        .model()
        .unwrap()
}

#[test]
fn a_cylinder_larger_than_any_robot_part_is_refused() {
    // Found by fuzzing: a description's radius of 6.2e15 m made parry's GJK fail an assertion
    // against the voxels. The URDF's own primitives pass through the same check.
    for (radius, length) in [("6222222222220220", "0.5"), ("0.05", "1e7")] {
        let urdf = CHAIN.replace(
            r#"<cylinder radius="0.05" length="0.5"/>"#,
            &format!(r#"<cylinder radius="{radius}" length="{length}"/>"#),
        );
        let urdf = UrdfRobot::parse(&urdf, Path::new("chain.urdf")).unwrap();
        let description = derive_description(&urdf, &PackageMap::default(), 0.0).unwrap();
        let error = RobotModel::new(
            urdf,
            description,
            None,
            "world".into(),
            Isometry3::identity(),
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("must each be at most 1000 m"), "{error}");
    }
}
