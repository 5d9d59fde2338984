//! Fuzz targets for every decoder of data ODT did not write: the messages as they arrive from
//! DDS, the service requests, the command line and the params file, the robot files, the meshes,
//! the point clouds, the OctoMap files, the recordings and trajectories, and the map's ray walk.
//!
//! Each target is a function of the fuzzer's bytes in [`targets`]; a fuzz binary
//! (`fuzz_targets/NAME.rs`) and the replay of the committed corpora and regressions
//! (`tests/replay.rs`) both run it through [`fuzz`], which holds it to the allocation bound. What
//! a target finds is a panic, an abort, a hang (more CPU time than [`limits`] allows, or
//! libFuzzer's `-timeout` of wall time), resident memory beyond `-rss_limit_mb`, or one allocation
//! beyond [`limits::allowed`].

#![deny(missing_docs)]

pub mod fixtures;
pub mod limits;
pub mod targets;

/// A fuzz target: the fuzzer's bytes in, nothing out (what it finds ends the process).
pub type Target = fn(&[u8]);

/// Every target by name, as the fuzz binaries and the corpus directories name them.
pub const TARGETS: &[(&str, Target)] = &[
    ("joint_state", targets::joint_state),
    ("point_cloud", targets::point_cloud),
    ("point_cloud_fields", targets::point_cloud_fields),
    ("tf_message", targets::tf_message),
    ("service_requests", targets::service_requests),
    ("parameter_requests", targets::parameter_requests),
    ("ros_args", targets::ros_args),
    ("params_yaml", targets::params_yaml),
    ("robot_description", targets::robot_description),
    ("urdf", targets::urdf),
    ("pcd", targets::pcd),
    ("pcd_header", targets::pcd_header),
    ("ply", targets::ply),
    ("stl", targets::stl),
    ("obj", targets::obj),
    ("collada", targets::collada),
    ("octomap", targets::octomap),
    ("octomap_header", targets::octomap_header),
    ("mcap_bag", targets::mcap_bag),
    ("trajectory_csv", targets::trajectory_csv),
    ("ray_walk", targets::ray_walk),
];

/// Runs `target` on one input under the limits of [`limits`]. The fixtures (the shipped
/// configuration, robot and a small map) are made before they apply.
pub fn fuzz(data: &[u8], target: Target) {
    limits::install();
    fixtures::prepare();
    let _bound = limits::Bound::for_input(data.len());
    target(data);
}

#[global_allocator]
static ALLOCATOR: limits::BoundedAllocator = limits::BoundedAllocator;
