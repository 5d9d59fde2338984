//! Forward kinematics plus cylinder poses per joint-state update, on the shipped 6-DOF and 7-DOF arms.
//! Run: `cargo bench --bench forward_kinematics`.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Isometry3;
use odt::robot::{derive_description, PackageMap, Placement, RobotModel, UrdfRobot};

fn shipped(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// A robot with cylinders derived from its URDF, and its independent joints' names.
fn robot(urdf: &str) -> (RobotModel, Vec<String>) {
    let urdf = UrdfRobot::read(&shipped(urdf)).expect("shipped URDF");
    let description = derive_description(&urdf, &PackageMap::default(), 0.0).expect("cylinders");
    let model = RobotModel::new(
        urdf,
        description,
        None,
        "world".into(),
        Isometry3::identity(),
    )
    .expect("model");
    let joints = model
        .tree()
        .independent_joints()
        .map(|j| j.name.clone())
        .collect();
    (model, joints)
}

fn bench(c: &mut Criterion) {
    for (label, urdf) in [
        ("6dof_kr210", "config/robots/kr210/kr210.urdf"),
        ("7dof_arm7", "config/robots/arm7/arm7.urdf"),
    ] {
        let (model, joints) = robot(urdf);
        let mut positions = model.unknown_positions();
        let mut placement = Placement::default();
        let mut step = 0u64;
        // Joint values change every update, as a JointState stream does; names are looked up each time.
        c.bench_function(
            &format!(
                "update_{label}_{}joints_{}cylinders",
                joints.len(),
                model.cylinders().len()
            ),
            |b| {
                b.iter(|| {
                    step += 1;
                    let phase = (step % 1000) as f64 * 1e-3;
                    let named = joints
                        .iter()
                        .enumerate()
                        .map(|(i, n)| (n.as_str(), phase + 0.1 * i as f64));
                    model
                        .set_positions(&mut positions, named)
                        .expect("valid joints");
                    model.place_into(&positions, &mut placement);
                    black_box(&placement);
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
