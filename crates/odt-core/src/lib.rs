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
//!
//! Units are metres and radians; poses are named by frames (`world_from_cylinder`).
//!
//! # Example: a wall from a mesh, and how far a cylinder is from it
//!
//! ```
//! use nalgebra::{Isometry3, Point3, Vector3};
//! use odt_core::distance::{DistanceQuery, Method, PlacedCylinder, Status};
//! use odt_core::map::{CadMode, CadModel, OccupancyMap, OccupancyParams};
//! use odt_core::mesh::TriangleMesh;
//!
//! // A 2 m x 2 m wall in the plane x = 1 (two triangles), voxelized at 5 cm.
//! let wall = TriangleMesh {
//!     vertices: vec![
//!         Point3::new(1.0, -1.0, 0.0),
//!         Point3::new(1.0, 1.0, 0.0),
//!         Point3::new(1.0, 1.0, 2.0),
//!         Point3::new(1.0, -1.0, 2.0),
//!     ],
//!     triangles: vec![[0, 1, 2], [0, 2, 3]],
//! };
//! let model = CadModel {
//!     name: "wall".into(),
//!     file: "wall.stl".into(),
//!     world_from_model: Isometry3::identity(),
//!     scale: Vector3::new(1.0, 1.0, 1.0),
//!     mode: CadMode::Voxelize,
//!     fill: false,
//! };
//! let mut map = OccupancyMap::new(0.05, OccupancyParams::default())?;
//! map.insert_cad_model(&model, &wall, true, &mut |_, _| {})?;
//!
//! // A cylinder of radius 0.1 m standing upright at the origin, its axis (local z) vertical.
//! let cylinder = PlacedCylinder {
//!     radius: 0.1,
//!     half_height: 0.5,
//!     world_from_cylinder: Isometry3::translation(0.0, 0.0, 1.0),
//! };
//! let query = DistanceQuery { margin: 2.0, method: Method::Search };
//! let report = query.run(&map, &[Some(cylinder)]);
//! let result = &report.cylinders[0];
//! assert_eq!(result.status, Status::Ok);
//! // The wall's voxels start at the cell boundary at or below x = 1: the certified distance
//! // from the cylinder's surface (x = 0.1) lies within one voxel of 0.9 m, never above it.
//! assert!(result.distance <= 0.9 + 1e-9 && result.distance >= 0.85 - 1e-9);
//! # Ok::<(), odt_core::map::MapError>(())
//! ```

#![deny(missing_docs)]

pub mod caught;
pub mod distance;
pub mod map;
pub mod mesh;
pub mod pcd;
mod random;
pub mod robot;
mod text_lines;
pub mod tracking;
pub mod whole_file;
