//! The core of ODT, the online distance tracker: how far each cylinder of a robot is from the
//! occupied voxels of an occupancy map, and the tracking logic that keeps those distances current
//! as joint positions and depth clouds arrive. It knows nothing of ROS, DDS, bags or the command
//! line: the node, the replay, the command line and the benchmarks all drive it.
//!
//! - [`robot`]: the kinematic tree and the cylinders fixed to its links, from the paper's XML
//!   description or a URDF; forward kinematics.
//! - [`map`]: the occupancy octree, with OctoMap's semantics, built from CAD models and files and
//!   updated from depth clouds with ray clearing.
//! - [`distance`]: per cylinder, the certified minimum distance to the occupied voxels within a
//!   margin, with the closest points.
//! - [`tracking`]: the application's logic: joint positions in, a distance report out; the
//!   map-update policy (wait for a cloud's transform and joint positions, conflate, integrate).

pub mod distance;
pub mod map;
pub mod mesh;
pub mod pcd;
mod random;
pub mod robot;
mod text_lines;
pub mod tracking;
pub mod whole_file;
