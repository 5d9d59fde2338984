//! The seed paper's Algorithm 1: the axis-aligned box of all cylinders grown by the margin, the
//! occupied voxels whose centers lie in it, the narrow phase of every cylinder against each.

use nalgebra::Vector3;

use crate::map::{Aabb, OccupancyMap, Voxel};

use super::narrow::{cylinder_bounds, Bound, NarrowCylinder};
use super::{Nearest, PlacedCylinder};

pub(super) fn paper_box(cylinders: &[Option<PlacedCylinder>], margin: f64) -> Option<Aabb> {
    let mut bounds: Option<Aabb> = None;
    for (min, max) in cylinders.iter().flatten().map(cylinder_bounds) {
        Aabb::include(&mut bounds, Aabb { min, max });
    }
    let grow = Vector3::repeat(margin);
    bounds.map(|b| Aabb {
        min: b.min - grow,
        max: b.max + grow,
    })
}

pub(super) fn nearest(
    map: &OccupancyMap,
    cylinders: &[Option<PlacedCylinder>],
    prepared: &[Option<NarrowCylinder>],
    margin: f64,
    accept: impl Fn(&Voxel) -> bool,
) -> (Vec<Option<Nearest>>, usize) {
    let mut in_box = Vec::new();
    if let Some(region) = paper_box(cylinders, margin) {
        map.for_each_occupied(Some(&region), |voxel| {
            if region.contains(&voxel.center) && accept(&voxel) {
                in_box.push(voxel);
            }
        });
    }
    let nearest = prepared
        .iter()
        .map(|cylinder| {
            let cylinder = cylinder.as_ref()?;
            let mut best: Option<Nearest> = None;
            for voxel in &in_box {
                // The paper runs the narrow phase to the end on every voxel; only a pair that
                // can beat the best so far is certified.
                let bound = match &best {
                    None => Bound {
                        limit: f64::INFINITY,
                        inclusive: true,
                    },
                    Some(b) => Bound {
                        limit: b.pair.distance,
                        inclusive: false,
                    },
                };
                if let Some(pair) = cylinder.pair(&voxel.center, voxel.size, f64::INFINITY, bound) {
                    best = Some(Nearest {
                        pair,
                        voxel: *voxel,
                    });
                }
            }
            best
        })
        .collect();
    (nearest, in_box.len())
}
