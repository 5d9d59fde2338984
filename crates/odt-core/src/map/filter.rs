//! What happens to a depth cloud before it reaches the map, as octomap_server does it: a crop box
//! in the world frame and a voxel-grid downsampling (one point per leaf: the centroid of its
//! points, as PCL's VoxelGrid gives).

use std::collections::HashMap;

use nalgebra::{Point3, Vector3};

use super::Aabb;

/// The filters of a cloud in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CloudFilter {
    /// Only points in this box (faces included) are kept; `None`: all.
    pub crop: Option<Aabb>,
    /// Edge of the downsampling leaf, m; 0: no downsampling.
    pub leaf: f64,
}

impl CloudFilter {
    /// The points that pass, downsampled. Non-finite points do not pass a crop box or a leaf
    /// (they would be skipped by the insertion anyway).
    pub fn apply(&self, mut points: Vec<Point3<f64>>) -> Vec<Point3<f64>> {
        if let Some(crop) = &self.crop {
            points.retain(|p| crop.contains(p));
        }
        if self.leaf <= 0.0 {
            return points;
        }
        let mut leaves: HashMap<[i64; 3], (Vector3<f64>, u32)> = HashMap::new();
        for p in points.iter().filter(|p| p.iter().all(|c| c.is_finite())) {
            let key = [0, 1, 2].map(|a| (p[a] / self.leaf).floor() as i64);
            let entry = leaves.entry(key).or_insert((Vector3::zeros(), 0));
            entry.0 += p.coords;
            entry.1 += 1;
        }
        let mut centroids: Vec<([i64; 3], Point3<f64>)> = leaves
            .into_iter()
            .map(|(key, (sum, n))| (key, Point3::from(sum / f64::from(n))))
            .collect();
        // The same cloud gives the same points in the same order.
        centroids.sort_unstable_by_key(|(key, _)| *key);
        centroids.into_iter().map(|(_, p)| p).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_then_one_centroid_per_leaf() {
        let points = vec![
            Point3::new(0.01, 0.01, 0.0),
            Point3::new(0.03, 0.05, 0.0),
            Point3::new(0.12, 0.0, 0.0),
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::new(5.0, 0.0, 0.0),
        ];
        let filter = CloudFilter {
            crop: Some(Aabb {
                min: Point3::new(-1.0, -1.0, -1.0),
                max: Point3::new(1.0, 1.0, 1.0),
            }),
            leaf: 0.1,
        };
        let got = filter.apply(points.clone());
        assert_eq!(got.len(), 2);
        assert!((got[0] - Point3::new(0.02, 0.03, 0.0)).norm() < 1e-15);
        assert_eq!(got[1], Point3::new(0.12, 0.0, 0.0));
        let none = CloudFilter {
            crop: None,
            leaf: 0.0,
        };
        assert_eq!(none.apply(points.clone()).len(), points.len());
    }
}
