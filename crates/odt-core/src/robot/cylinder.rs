//! A solid cylinder fixed to a robot link.

use nalgebra::{Isometry3, Point3, Vector3};

/// A solid cylinder fixed to a link: its axis is the local z axis of its frame, centered at the
/// frame's origin, spanning z in [-half_height, +half_height] m, of `radius` m.
#[derive(Clone, Debug, PartialEq)]
pub struct Cylinder {
    /// Informative identifier from the description.
    pub id: u32,
    /// Unique name; what the outputs call the cylinder.
    pub name: String,
    /// The link the cylinder is fixed to.
    pub link: String,
    /// Radius, m.
    pub radius: f64,
    /// Half the length along the axis, m.
    pub half_height: f64,
    /// The cylinder frame in the link frame: p_link = link_from_cylinder * p_cylinder.
    pub link_from_cylinder: Isometry3<f64>,
}

impl Cylinder {
    /// Whether a point given in the cylinder frame lies inside the solid, `tolerance` m outside
    /// included.
    pub fn contains_local(&self, point: &Point3<f64>, tolerance: f64) -> bool {
        point.z.abs() <= self.half_height + tolerance
            && Vector3::new(point.x, point.y, 0.0).norm() <= self.radius + tolerance
    }
}
