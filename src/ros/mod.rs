//! The ROS 2 face of ODT: messages to core types on the way in, core results to messages on the
//! way out, and the node's loop on ros2-client (pure Rust on RustDDS, no ROS installation).
//! It holds no geometry: the robot, the map and the distances come from the core.

pub mod cdr;
pub mod cloud;
pub mod msg;
pub mod names;
mod node;
pub mod player;
pub mod sensing;
pub mod tf;
mod timed;
pub mod tracker;

pub use node::{run, DdsSettings, NodeError, NodeSettings};
