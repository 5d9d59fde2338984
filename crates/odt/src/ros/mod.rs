//! The ROS 2 face of ODT: messages to core types on the way in, core results to messages on the
//! way out, and the node's loop on ros2-client (pure Rust on RustDDS, no ROS installation).
//! It holds no geometry and no policy: the robot, the map, the distances and the tracking come
//! from the core.

pub mod cdr;
pub mod cloud;
mod convert;
pub mod dds;
mod diagnostics;
mod log;
pub mod msg;
pub mod names;
mod node;
pub mod parameters;
pub mod player;
pub mod save;
pub mod security;
mod sensing;

pub use dds::DdsSettings;
pub use log::{LogSink, Logger};
pub use node::{run, JointSample, Node, NodeError, NodeSettings, Outputs};
