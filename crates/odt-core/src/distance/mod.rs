//! How far apart the robot and the world are: for every cylinder at its pose, the minimum
//! distance to the occupied voxels of the map (each a cube of its own size) within a margin,
//! with the closest points.
//!
//! Two methods give one answer. `BoundingBox` is the seed paper's Algorithm 1: the occupied
//! voxels whose centers lie in the cylinders' bounding box grown by the margin, the narrow phase
//! against each. `Search` walks the octree nearest first and never runs the narrow phase on a
//! node that cannot beat the best distance found so far. Every distance is certified: never
//! above the true distance, and at most 1e-10 m below it (1e-9 m for the rare pair that
//! projections and the cube's features settle slowly; see `narrow`).

mod bounding_box;
mod faces;
mod narrow;
mod pairs;
mod search;

use nalgebra::{Isometry3, Point3};

use crate::map::{Aabb, OccupancyMap, Voxel, VoxelSources};
use crate::robot::{Cylinder, Placement};

use narrow::NarrowCylinder;

pub use pairs::{cylinder_gap, CylinderGap, CylinderPairs, PairDistance, PairKind};

/// A solid cylinder at its world pose: axis along its local z, spanning [-half_height,
/// half_height], m; radius > 0 and half_height >= 0 (the robot description and the scenario
/// reader check this).
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedCylinder {
    /// Radius, m.
    pub radius: f64,
    /// Half the length along the axis, m.
    pub half_height: f64,
    /// The cylinder frame in the world frame: origin at the cylinder's center, z along its axis.
    pub world_from_cylinder: Isometry3<f64>,
}

impl PlacedCylinder {
    /// The robot's cylinders where a placement puts them; `None` for those without a pose.
    pub fn place_all(cylinders: &[Cylinder], placement: &Placement) -> Vec<Option<Self>> {
        cylinders
            .iter()
            .zip(&placement.world_from_cylinder)
            .map(|(cylinder, pose)| {
                pose.map(|world_from_cylinder| Self {
                    radius: cylinder.radius,
                    half_height: cylinder.half_height,
                    world_from_cylinder,
                })
            })
            .collect()
    }
}

/// How the voxels are found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// Nearest first over the octree, exact over the whole map (the default).
    #[default]
    Search,
    /// The seed paper's method: only the voxels whose centers lie in the cylinders' bounding box
    /// grown by the margin.
    BoundingBox,
}

impl Method {
    /// The method's name in the `distance.method` parameter: `search` or `bounding_box`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Search => "search",
            Method::BoundingBox => "bounding_box",
        }
    }

    /// The method whose [`Self::name`] is `name`; `None` for any other string.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "search" => Some(Method::Search),
            "bounding_box" => Some(Method::BoundingBox),
            _ => None,
        }
    }
}

/// What a distance query asks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistanceQuery {
    /// The margin d: obstacles farther than this are out of range, m, >= 0.
    pub margin: f64,
    /// How the voxels are found.
    pub method: Method,
}

/// The state of one cylinder's result (the values of `odt_msgs/CylinderDistance.status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// An occupied voxel within the margin: the distance and the closest pair are given.
    Ok = 0,
    /// No occupied voxel within the margin.
    OutOfRange = 1,
    /// A joint the cylinder depends on has never been received.
    NoPose = 2,
    /// There is no map yet.
    NoMap = 3,
}

impl Status {
    /// The constant's name in `odt_msgs/CylinderDistance`, such as `OUT_OF_RANGE`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "OK",
            Status::OutOfRange => "OUT_OF_RANGE",
            Status::NoPose => "NO_POSE",
            Status::NoMap => "NO_MAP",
        }
    }
}

/// The nearest voxel of a cylinder and the closest points, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPair {
    /// The point of the cylinder closest to the voxel.
    pub cylinder_point: Point3<f64>,
    /// The point of the voxel's cube closest to the cylinder.
    pub obstacle_point: Point3<f64>,
    /// Center of the nearest voxel.
    pub voxel_center: Point3<f64>,
    /// Edge of the voxel, m.
    pub voxel_size: f64,
}

/// One cylinder's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderDistance {
    /// Whether an occupied voxel was found within the margin, and if not, why not.
    pub status: Status,
    /// m; +inf when out of range, NaN without a pose or a map, 0 in collision.
    pub distance: f64,
    /// The cylinder touches or overlaps its nearest voxel.
    pub in_collision: bool,
    /// Present exactly when the status is OK.
    pub closest: Option<ClosestPair>,
}

impl CylinderDistance {
    fn without(status: Status) -> Self {
        let distance = match status {
            Status::OutOfRange => f64::INFINITY,
            _ => f64::NAN,
        };
        Self {
            status,
            distance,
            in_collision: false,
            closest: None,
        }
    }
}

/// The results of one query, in the order of the cylinders asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceReport {
    /// One result per cylinder asked for.
    pub cylinders: Vec<CylinderDistance>,
    /// Occupied voxels the narrow phase considered: those in the box for `BoundingBox`, those
    /// the search reached for `Search`.
    pub voxels_in_region: usize,
    /// Inner octree nodes the search opened to bound their children (0 for `BoundingBox`).
    pub nodes_opened: usize,
}

impl DistanceReport {
    /// The report when there is no map: NO_POSE for the cylinders without a pose (the missing
    /// joint comes first), NO_MAP for the others.
    pub fn no_map(cylinders: &[Option<PlacedCylinder>]) -> Self {
        Self {
            cylinders: cylinders
                .iter()
                .map(|c| match c {
                    None => CylinderDistance::without(Status::NoPose),
                    Some(_) => CylinderDistance::without(Status::NoMap),
                })
                .collect(),
            voxels_in_region: 0,
            nodes_opened: 0,
        }
    }

    /// The smallest distance over the cylinders whose status is OK and its cylinder's index.
    pub fn closest(&self) -> Option<(usize, f64)> {
        self.cylinders
            .iter()
            .enumerate()
            .filter(|(_, c)| c.status == Status::Ok)
            .map(|(i, c)| (i, c.distance))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// The distances to each class of obstacle, for the speed and separation monitoring.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassReports {
    /// To the static voxels: CAD models and the map file (configured structure); none when the
    /// map has no static cell.
    pub structure: Option<DistanceReport>,
    /// To the sensed voxels: what depth clouds put in; none when the map has no sensed cell.
    pub sensed: Option<DistanceReport>,
}

/// Per cylinder the nearer of two reports' results.
fn nearer(a: &DistanceReport, b: &DistanceReport) -> DistanceReport {
    DistanceReport {
        cylinders: a
            .cylinders
            .iter()
            .zip(&b.cylinders)
            .map(|(a, b)| match (a.status, b.status) {
                (Status::Ok, Status::Ok) if b.distance < a.distance => *b,
                (Status::Ok, _) => *a,
                (_, Status::Ok) => *b,
                _ => *a,
            })
            .collect(),
        voxels_in_region: a.voxels_in_region + b.voxels_in_region,
        nodes_opened: a.nodes_opened + b.nodes_opened,
    }
}

/// The best pair a method found for one cylinder.
#[derive(Clone, Copy, Debug)]
struct Nearest {
    pair: narrow::SettledPair,
    voxel: Voxel,
}

impl DistanceQuery {
    /// The distances of every cylinder (`None`: no pose) to the occupied voxels of `map`.
    pub fn run(&self, map: &OccupancyMap, cylinders: &[Option<PlacedCylinder>]) -> DistanceReport {
        let prepared = Self::prepare(cylinders);
        self.run_on(map, cylinders, &prepared, |_| true)
    }

    /// The distances of every cylinder to the nearest static voxel (configured structure) and,
    /// apart, to the nearest sensed one (a pruned voxel holding both counts as both), and the
    /// nearer of each pair: what [`Self::run`] gives.
    pub fn run_by_class(
        &self,
        map: &OccupancyMap,
        cylinders: &[Option<PlacedCylinder>],
    ) -> (DistanceReport, ClassReports) {
        let prepared = Self::prepare(cylinders);
        // One class alone needs no voxel classified.
        let mixed = map.has_structure() && map.has_sensed();
        let class = |present: bool, of_class: fn(VoxelSources) -> bool| {
            present.then(|| {
                if mixed {
                    self.run_on(map, cylinders, &prepared, |v| {
                        of_class(map.voxel_sources(v))
                    })
                } else {
                    self.run_on(map, cylinders, &prepared, |_| true)
                }
            })
        };
        let classes = ClassReports {
            structure: class(map.has_structure(), |s| s.structure),
            sensed: class(map.has_sensed(), |s| s.sensed),
        };
        let nearest = match (&classes.structure, &classes.sensed) {
            (Some(a), Some(b)) => nearer(a, b),
            (Some(one), None) | (None, Some(one)) => one.clone(),
            (None, None) => self.run_on(map, cylinders, &prepared, |_| true),
        };
        (nearest, classes)
    }

    fn prepare(cylinders: &[Option<PlacedCylinder>]) -> Vec<Option<NarrowCylinder>> {
        cylinders
            .iter()
            .map(|c| c.as_ref().map(NarrowCylinder::new))
            .collect()
    }

    /// The distances to the occupied voxels `accept` takes.
    fn run_on(
        &self,
        map: &OccupancyMap,
        cylinders: &[Option<PlacedCylinder>],
        prepared: &[Option<NarrowCylinder>],
        accept: impl Fn(&Voxel) -> bool,
    ) -> DistanceReport {
        let (nearest, voxels_in_region, nodes_opened) = match self.method {
            Method::Search => search::nearest(map, prepared, self.margin, accept),
            Method::BoundingBox => {
                let (nearest, voxels) =
                    bounding_box::nearest(map, cylinders, prepared, self.margin, accept);
                (nearest, voxels, 0)
            }
        };
        let results = cylinders
            .iter()
            .zip(nearest)
            .map(|(cylinder, nearest)| match (cylinder, nearest) {
                (None, _) => CylinderDistance::without(Status::NoPose),
                (Some(_), Some(n)) if n.pair.distance <= self.margin => CylinderDistance {
                    status: Status::Ok,
                    distance: n.pair.distance,
                    in_collision: n.pair.in_collision,
                    closest: Some(ClosestPair {
                        cylinder_point: n.pair.cylinder_point,
                        obstacle_point: n.pair.obstacle_point,
                        voxel_center: n.voxel.center,
                        voxel_size: n.voxel.size,
                    }),
                },
                (Some(_), _) => CylinderDistance::without(Status::OutOfRange),
            })
            .collect();
        DistanceReport {
            cylinders: results,
            voxels_in_region,
            nodes_opened,
        }
    }

    /// The paper's box for these cylinders: the exact bounds of all placed cylinders, grown by
    /// the margin on every side; `None` when no cylinder is placed.
    pub fn paper_box(&self, cylinders: &[Option<PlacedCylinder>]) -> Option<Aabb> {
        bounding_box::paper_box(cylinders, self.margin)
    }
}
