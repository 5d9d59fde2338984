//! Distances between cylinders: of one robot to the others' (robot pairs) and to its own that
//! may collide with it (self pairs), certified as the distances to voxels are.
//!
//! A pair's distance is the narrow phase's (`NarrowCylinder::gap_to`): alternating projections
//! between the solids, the two points bounding it from above and the direction between them from
//! below through both solids' supports, and where faces meet at a small angle the closest pair of
//! the support sets. The reported distance is the lower bound, so never above the true one.

use nalgebra::Point3;

use super::narrow::NarrowCylinder;
use super::{PlacedCylinder, Status};
pub use crate::robot::PairKind;

/// The distance between two cylinders and the closest points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderGap {
    /// Certified: never above the true distance, 1e-10 m below it at most once settled; 0 in
    /// collision, m.
    pub distance: f64,
    /// The point of the first cylinder nearest to the second.
    pub point: Point3<f64>,
    /// The point of the second cylinder nearest to the first.
    pub other_point: Point3<f64>,
    /// The solids touch or overlap.
    pub in_collision: bool,
    /// The bounds met within 1e-10 m.
    pub settled: bool,
}

/// The certified distance between two placed cylinders.
pub fn cylinder_gap(a: &PlacedCylinder, b: &PlacedCylinder) -> CylinderGap {
    CylinderGap::between(&NarrowCylinder::new(a), &NarrowCylinder::new(b))
}

impl CylinderGap {
    fn between(a: &NarrowCylinder, b: &NarrowCylinder) -> Self {
        let (pair, settled) = a.gap_to(b);
        Self {
            distance: pair.distance,
            point: pair.cylinder_point,
            other_point: pair.obstacle_point,
            in_collision: pair.in_collision,
            settled,
        }
    }
}

/// One cylinder's nearest partner of one kind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairDistance {
    /// The cylinder, by index in the cylinders asked for.
    pub cylinder: usize,
    /// Robot or self.
    pub kind: PairKind,
    /// OK (a partner within the margin), OUT_OF_RANGE or NO_POSE (the cylinder or one of its
    /// partners of this kind has no pose: the nearest is not known).
    pub status: Status,
    /// The nearest partner, by index; present exactly when OK.
    pub other: Option<usize>,
    /// m; +inf when out of range, NaN without a pose, 0 in collision.
    pub distance: f64,
    /// The two touch or overlap.
    pub in_collision: bool,
    /// The closest point of the cylinder and of its partner, world frame; present when OK.
    pub points: Option<(Point3<f64>, Point3<f64>)>,
}

/// The pairs of cylinders whose distances count, and for each cylinder the kinds it has
/// partners of.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CylinderPairs {
    /// Each pair once, the lower index first.
    pairs: Vec<(usize, usize, PairKind)>,
    /// Per cylinder and kind: whether the cylinder has a partner of that kind.
    kinds: Vec<[bool; 2]>,
}

impl CylinderPairs {
    /// `pairs` among `cylinders` cylinders (indices below it; each pair once, either order).
    pub fn new(
        cylinders: usize,
        pairs: impl IntoIterator<Item = (usize, usize, PairKind)>,
    ) -> Self {
        let mut kinds = vec![[false; 2]; cylinders];
        let mut pairs: Vec<_> = pairs
            .into_iter()
            .map(|(i, j, kind)| (i.min(j), i.max(j), kind))
            .collect();
        pairs.sort_unstable_by_key(|&(i, j, kind)| (i, j, kind as u8));
        pairs.dedup();
        for &(i, j, kind) in &pairs {
            kinds[i][kind as usize] = true;
            kinds[j][kind as usize] = true;
        }
        Self { pairs, kinds }
    }

    /// Every cylinder's nearest partner of each kind it has partners of, within `margin` m: in
    /// cylinder order, robot before self. `cylinders` in the order the pairs index.
    pub fn nearest(&self, cylinders: &[Option<PlacedCylinder>], margin: f64) -> Vec<PairDistance> {
        if self.pairs.is_empty() {
            return Vec::new();
        }
        let solids: Vec<Option<NarrowCylinder>> = cylinders
            .iter()
            .map(|c| c.as_ref().map(NarrowCylinder::new))
            .collect();
        // Per cylinder and kind: a partner without a pose, and the best pair so far.
        let mut unknown = vec![[false; 2]; self.kinds.len()];
        let mut best: Vec<[Option<PairDistance>; 2]> = vec![[None; 2]; self.kinds.len()];
        // The pairs nearest first by the capsules about the axes (a lower bound), so that most
        // pairs are passed over once both of their cylinders have a nearer partner.
        let mut order: Vec<(f64, usize, usize, PairKind)> = Vec::with_capacity(self.pairs.len());
        for &(i, j, kind) in &self.pairs {
            match (&solids[i], &solids[j]) {
                (Some(a), Some(b)) => {
                    let (bound, _, _) = a.capsule_gap(b);
                    if bound <= margin {
                        order.push((bound, i, j, kind));
                    }
                }
                _ => {
                    unknown[i][kind as usize] = true;
                    unknown[j][kind as usize] = true;
                }
            }
        }
        order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        let beats = |best: &Option<PairDistance>, d: f64| best.is_none_or(|b| d < b.distance);
        for (bound, i, j, kind) in order {
            let k = kind as usize;
            if !beats(&best[i][k], bound) && !beats(&best[j][k], bound) {
                continue;
            }
            let (Some(a), Some(b)) = (&solids[i], &solids[j]) else {
                continue;
            };
            let gap = CylinderGap::between(a, b);
            if gap.distance > margin {
                continue;
            }
            let found = |cylinder, other, points| PairDistance {
                cylinder,
                kind,
                status: Status::Ok,
                other: Some(other),
                distance: gap.distance,
                in_collision: gap.in_collision,
                points: Some(points),
            };
            if beats(&best[i][k], gap.distance) {
                best[i][k] = Some(found(i, j, (gap.point, gap.other_point)));
            }
            if beats(&best[j][k], gap.distance) {
                best[j][k] = Some(found(j, i, (gap.other_point, gap.point)));
            }
        }
        let mut out = Vec::new();
        for (cylinder, kinds) in self.kinds.iter().enumerate() {
            for kind in [PairKind::Robot, PairKind::Own] {
                let k = kind as usize;
                if !kinds[k] {
                    continue;
                }
                let entry = if solids[cylinder].is_none() || unknown[cylinder][k] {
                    PairDistance::without(cylinder, kind, Status::NoPose)
                } else {
                    best[cylinder][k].unwrap_or_else(|| {
                        PairDistance::without(cylinder, kind, Status::OutOfRange)
                    })
                };
                out.push(entry);
            }
        }
        out
    }
}

impl PairDistance {
    fn without(cylinder: usize, kind: PairKind, status: Status) -> Self {
        Self {
            cylinder,
            kind,
            status,
            other: None,
            distance: if status == Status::OutOfRange {
                f64::INFINITY
            } else {
                f64::NAN
            },
            in_collision: false,
            points: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    use super::*;
    use crate::random::SplitMix64;

    fn cylinder(
        center: [f64; 3],
        axis: Vector3<f64>,
        radius: f64,
        half_height: f64,
    ) -> PlacedCylinder {
        let rotation =
            UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            });
        PlacedCylinder {
            radius,
            half_height,
            world_from_cylinder: Isometry3::from_parts(
                Translation3::new(center[0], center[1], center[2]),
                rotation,
            ),
        }
    }

    fn inside(c: &PlacedCylinder, p: &Point3<f64>, tolerance: f64) -> bool {
        let local = c.world_from_cylinder.inverse_transform_point(p);
        local.z.abs() <= c.half_height + tolerance
            && local.xy().coords.norm() <= c.radius + tolerance
    }

    fn check(a: &PlacedCylinder, b: &PlacedCylinder, expected: f64) -> CylinderGap {
        let g = cylinder_gap(a, b);
        assert!(g.settled, "{g:?}");
        assert!(
            g.distance <= expected + 1e-12 && g.distance >= expected - 1e-10,
            "{} against {expected}",
            g.distance
        );
        assert!(
            inside(a, &g.point, 1e-12) && inside(b, &g.other_point, 1e-12),
            "{g:?}"
        );
        assert!(
            ((g.other_point - g.point).norm() - g.distance).abs() <= 1e-10,
            "{g:?}"
        );
        g
    }

    #[test]
    fn parallel_crossing_end_to_end_touching_and_overlapping_pairs() {
        let z = Vector3::z();
        // Parallel, side by side: the axes' distance less both radii.
        check(
            &cylinder([0.0; 3], z, 0.1, 0.5),
            &cylinder([0.5, 0.0, 0.2], z, 0.2, 0.3),
            0.2,
        );
        // Crossing at right angles, one above the other.
        check(
            &cylinder([0.0; 3], z, 0.1, 0.5),
            &cylinder([0.0, 0.6, 0.1], Vector3::x(), 0.1, 2.0),
            0.4,
        );
        // End to end on one axis: the caps' gap.
        check(
            &cylinder([0.0; 3], z, 0.1, 0.5),
            &cylinder([0.0, 0.0, 1.3], z, 0.3, 0.5),
            0.3,
        );
        // Rim to rim: two cylinders on parallel axes, one above the other, offset sideways by
        // more than both radii: the rims' nearest points.
        let (dx, dz): (f64, f64) = (0.5, 1.2);
        check(
            &cylinder([0.0; 3], z, 0.1, 0.5),
            &cylinder([dx, 0.0, dz], z, 0.15, 0.5),
            (dx - 0.25).hypot(dz - 1.0),
        );
        // Touching side to side, and overlapping: in collision at distance 0.
        let g = check(
            &cylinder([0.0; 3], z, 0.1, 0.5),
            &cylinder([0.25, 0.0, 0.0], z, 0.15, 0.5),
            0.0,
        );
        assert!(g.in_collision);
        let g = check(
            &cylinder([0.0; 3], z, 0.3, 0.5),
            &cylinder(
                [0.1, 0.2, 0.3],
                Vector3::new(1.0, 1.0, 0.0).normalize(),
                0.2,
                0.5,
            ),
            0.0,
        );
        assert!(g.in_collision);
        // One inside the other.
        let g = check(
            &cylinder([0.0; 3], z, 0.5, 0.5),
            &cylinder([0.1, 0.0, 0.0], z, 0.1, 0.1),
            0.0,
        );
        assert!(g.in_collision);
    }

    /// Points on a cylinder's surface, spaced about `step` m.
    fn surface(c: &PlacedCylinder, step: f64) -> Vec<Point3<f64>> {
        let mut points = Vec::new();
        let around = ((std::f64::consts::TAU * c.radius / step).ceil() as usize).max(8);
        let along = ((2.0 * c.half_height / step).ceil() as usize).max(1);
        let rings = ((c.radius / step).ceil() as usize).max(1);
        for k in 0..around {
            let angle = std::f64::consts::TAU * k as f64 / around as f64;
            for l in 0..=along {
                let z = -c.half_height + 2.0 * c.half_height * l as f64 / along as f64;
                points.push(Point3::new(
                    c.radius * angle.cos(),
                    c.radius * angle.sin(),
                    z,
                ));
            }
            for m in 0..rings {
                let r = c.radius * m as f64 / rings as f64;
                for z in [-c.half_height, c.half_height] {
                    points.push(Point3::new(r * angle.cos(), r * angle.sin(), z));
                }
            }
        }
        points
            .into_iter()
            .map(|p| c.world_from_cylinder * p)
            .collect()
    }

    #[test]
    fn random_pairs_lie_at_most_the_sampled_distance_and_within_its_spacing() {
        let mut random = SplitMix64(0xc11);
        let mut unit = || random.unit();
        let step = 0.006;
        let mut disjoint = 0;
        for _ in 0..40 {
            let make = |unit: &mut dyn FnMut() -> f64| {
                let axis = Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
                cylinder(
                    [unit() * 0.6, unit() * 0.6, unit() * 0.6],
                    axis,
                    0.02 + unit() * 0.1,
                    unit() * 0.2,
                )
            };
            let a = make(&mut unit);
            let b = make(&mut unit);
            let g = cylinder_gap(&a, &b);
            assert!(g.settled, "{a:?} {b:?}");
            assert!(inside(&a, &g.point, 1e-12) && inside(&b, &g.other_point, 1e-12));
            if g.in_collision {
                continue;
            }
            disjoint += 1;
            let (sa, sb) = (surface(&a, step), surface(&b, step));
            let sampled = sa
                .iter()
                .flat_map(|p| sb.iter().map(move |q| (p - q).norm()))
                .fold(f64::INFINITY, f64::min);
            // Never above a distance that two points of the solids realise; within the samples'
            // spacing (a sample lies within step of every surface point) below it.
            assert!(
                g.distance <= sampled + 1e-12,
                "{} above {sampled}",
                g.distance
            );
            assert!(
                g.distance >= sampled - 2.0 * step,
                "{} far below {sampled}",
                g.distance
            );
        }
        assert!(disjoint > 12, "{disjoint}");
    }

    #[test]
    fn the_capsule_bound_is_the_axes_distance_less_the_radii_and_never_above_the_gap() {
        let mut random = SplitMix64(0xca5);
        let mut unit = || random.unit();
        for round in 0..400 {
            let make = |unit: &mut dyn FnMut() -> f64| {
                // A third on parallel axes, some of length 0.
                let axis = if round % 3 == 0 {
                    Vector3::new(0.3, -0.5, 0.8).normalize()
                } else {
                    Vector3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize()
                };
                let half = if round % 7 == 0 { 0.0 } else { unit() * 0.3 };
                cylinder([unit(), unit(), unit()], axis, 0.01 + unit() * 0.1, half)
            };
            let (a, b) = (make(&mut unit), make(&mut unit));
            let (na, nb) = (NarrowCylinder::new(&a), NarrowCylinder::new(&b));
            let (bound, p, q) = na.capsule_gap(&nb);
            // The axes' distance, sampled along both segments.
            let along = |c: &PlacedCylinder, k: usize| {
                let t = (k as f64 / 200.0 * 2.0 - 1.0) * c.half_height;
                c.world_from_cylinder * Point3::new(0.0, 0.0, t)
            };
            let sampled = (0..=200)
                .flat_map(|i| (0..=200).map(move |j| (i, j)))
                .map(|(i, j)| (along(&a, i) - along(&b, j)).norm())
                .fold(f64::INFINITY, f64::min);
            let axes = (q - p).norm();
            let spacing = (a.half_height + b.half_height) / 100.0;
            assert!(
                axes <= sampled + 1e-12 && axes >= sampled - spacing,
                "{axes} vs {sampled}"
            );
            assert!(inside(&a, &p, 1e-12) && inside(&b, &q, 1e-12));
            assert!((bound - (axes - a.radius - b.radius)).abs() < 1e-15);
            let gap = cylinder_gap(&a, &b);
            assert!(
                bound <= gap.distance + 1e-12,
                "{bound} above {}",
                gap.distance
            );
        }
    }

    #[test]
    fn near_parallel_and_random_pairs_settle_with_the_points_inside_the_solids() {
        // A third of the pairs on axes parallel within 1e-3 rad: faces that meet at a small angle,
        // where projections alone creep.
        let mut random = SplitMix64(0x77);
        let (mut unsettled, mut collisions) = (0, 0);
        let pairs = 20_000;
        for i in 0..pairs {
            let mut u = || random.unit();
            let scale = if i % 2 == 0 { 0.6 } else { 0.3 };
            let mut axis = || Vector3::new(u() - 0.5, u() - 0.5, u() - 0.5).normalize();
            let (axis_a, jitter, other_axis) = (axis(), axis(), axis());
            let axis_b = if i % 3 == 0 {
                (axis_a + jitter * 1e-3).normalize()
            } else {
                other_axis
            };
            let a = cylinder(
                [u() * scale, u() * scale, u() * scale],
                axis_a,
                0.02 + u() * 0.1,
                u() * 0.2,
            );
            let b = cylinder(
                [u() * scale, u() * scale, u() * scale],
                axis_b,
                0.02 + u() * 0.1,
                u() * 0.2,
            );
            let g = cylinder_gap(&a, &b);
            assert!(
                inside(&a, &g.point, 1e-12) && inside(&b, &g.other_point, 1e-12),
                "{g:?}"
            );
            let apart = (g.other_point - g.point).norm();
            assert!(g.distance <= apart + 1e-15, "{g:?}");
            if g.settled {
                assert!(apart - g.distance <= 1e-10, "{g:?}");
            }
            unsettled += usize::from(!g.settled);
            collisions += usize::from(g.in_collision);
        }
        // Measured: 7 in 200,000 (started where the axes come closest; 11, their bounds 2e-10 to
        // 2e-5 m apart, when started from the other's center).
        assert!(
            unsettled * 2000 <= pairs,
            "{unsettled} of {pairs} unsettled"
        );
        assert!(
            collisions > pairs / 10 && collisions < pairs * 9 / 10,
            "{collisions}"
        );
    }

    #[test]
    fn each_cylinder_gets_its_nearest_partner_of_each_kind() {
        let z = Vector3::z();
        let cylinders = vec![
            Some(cylinder([0.0; 3], z, 0.1, 0.2)),
            Some(cylinder([0.5, 0.0, 0.0], z, 0.1, 0.2)),
            Some(cylinder([0.0, 0.35, 0.0], z, 0.1, 0.2)),
            None,
            Some(cylinder([5.0, 0.0, 0.0], z, 0.1, 0.2)),
        ];
        let pairs = CylinderPairs::new(
            5,
            [
                (1, 0, PairKind::Own),
                (0, 2, PairKind::Robot),
                (1, 2, PairKind::Robot),
                (3, 2, PairKind::Own),
                (4, 0, PairKind::Robot),
            ],
        );
        let report = pairs.nearest(&cylinders, 1.0);
        let find = |c: usize, kind: PairKind| {
            report
                .iter()
                .find(|p| p.cylinder == c && p.kind == kind)
                .copied()
        };
        let self0 = find(0, PairKind::Own).unwrap();
        assert_eq!((self0.status, self0.other), (Status::Ok, Some(1)));
        assert!((self0.distance - 0.3).abs() < 1e-10);
        let robot0 = find(0, PairKind::Robot).unwrap();
        assert_eq!(robot0.other, Some(2));
        assert!((robot0.distance - 0.15).abs() < 1e-10);
        let (p, q) = robot0.points.unwrap();
        assert!(
            (p - Point3::new(0.0, 0.1, p.z)).norm() < 1e-9
                && (q - Point3::new(0.0, 0.25, q.z)).norm() < 1e-9
        );
        // A partner without a pose: its nearest is not known.
        assert_eq!(find(2, PairKind::Own).unwrap().status, Status::NoPose);
        assert_eq!(find(3, PairKind::Own).unwrap().status, Status::NoPose);
        // Beyond the margin.
        let far = find(4, PairKind::Robot).unwrap();
        assert_eq!(
            (far.status, far.distance),
            (Status::OutOfRange, f64::INFINITY)
        );
        // No entry for a kind a cylinder has no partner of.
        assert!(find(4, PairKind::Own).is_none() && find(3, PairKind::Robot).is_none());
        // Cylinder order, robot before self.
        let order: Vec<_> = report.iter().map(|p| (p.cylinder, p.kind as u8)).collect();
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(order, sorted);
    }
}
