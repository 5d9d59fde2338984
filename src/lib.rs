//! ODT, the online distance tracker: how far each cylinder of a robot is from the occupied voxels
//! of an occupancy map. The core (`robot`, and later `map` and `distance`) knows nothing of ROS;
//! the node, the command line and the benchmarks all call it.

pub mod config;
pub mod distance;
pub mod map;
pub mod mesh;
pub mod pcd;
mod random;
pub mod replay;
pub mod robot;
pub mod ros;
pub mod scenario;
mod text_lines;
pub mod whole_file;
