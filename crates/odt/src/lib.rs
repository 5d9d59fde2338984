//! ODT, the online distance tracker, as a ROS 2 node and a command line: the ROS 2 node (`ros`),
//! the replay of recorded motions (`replay`) and the configuration (`config`), all driving the
//! ROS-free core [`odt_core`], re-exported here under its module names.

#![deny(missing_docs)]

pub use odt_core::{caught, distance, map, mesh, pcd, robot, tracking, whole_file};

pub mod cli;
pub mod config;
pub mod replay;
pub mod ros;
