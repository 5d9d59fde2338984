//! The self filter: a depth sensor sees the robot too, and the robot must not become an obstacle
//! next to itself. Points inside its cylinders, grown by a padding, are dropped before insertion.

use nalgebra::{Isometry3, Point3};

use super::{Cylinder, Placement, RobotModel};

/// The robot's cylinders at one placement, grown by a padding, as a point test.
#[derive(Clone, Debug)]
pub struct SelfFilter {
    /// Per placed cylinder: the world-to-cylinder transform and the cylinder.
    cylinders: Vec<(Isometry3<f64>, Cylinder)>,
    padding: f64,
    /// Cylinders without a pose (a joint they hang on was never given): they filter nothing, so
    /// the sensor may map that part of the robot, which errs on the safe side.
    pub unplaced: usize,
}

impl SelfFilter {
    /// `padding` m is added to every radius and to both ends of every cylinder.
    pub fn new(robot: &RobotModel, placement: &Placement, padding: f64) -> Self {
        let mut cylinders = Vec::new();
        let mut unplaced = 0;
        for (cylinder, pose) in robot.cylinders().iter().zip(&placement.world_from_cylinder) {
            match pose {
                Some(world_from_cylinder) => {
                    cylinders.push((world_from_cylinder.inverse(), cylinder.clone()))
                }
                None => unplaced += 1,
            }
        }
        Self {
            cylinders,
            padding,
            unplaced,
        }
    }

    /// Whether a world point lies on the robot (inside a grown cylinder).
    pub fn contains(&self, point: &Point3<f64>) -> bool {
        self.cylinders.iter().any(|(cylinder_from_world, c)| {
            c.contains_local(&(cylinder_from_world * point), self.padding)
        })
    }

    /// Drops the points on the robot; returns how many were dropped. Non-finite points are kept
    /// (the insertion skips them and counts them).
    pub fn retain_outside(&self, points: &mut Vec<Point3<f32>>) -> usize {
        let before = points.len();
        points.retain(|p| {
            !self.contains(&Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)))
        });
        before - points.len()
    }
}
