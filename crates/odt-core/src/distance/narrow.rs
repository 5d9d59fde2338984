//! The narrow phase: one cylinder against one voxel cube. parry's GJK gives closest points; a
//! support-function lower bound certifies them, and alternating projections (then, where they
//! converge slowly, the cube's vertices, edges and faces one by one) close the gap where GJK
//! stopped early. This is the one place where nalgebra meets parry's glam types.

use nalgebra::{Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query::details::closest_points_segment_segment_with_locations_nD;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Cuboid, Cylinder as ParryCylinder, SegmentPointLocation};

use super::faces;
use super::PlacedCylinder;
use crate::map::Aabb;

/// A pair's distance is settled when its certified lower and upper bounds are this close, m.
pub(crate) const SETTLED_GAP: f64 = 1e-10;
/// A pair the projections and the features leave unsettled is accepted at this gap, m (the
/// features settle every pair of the shared bus scenario below 3e-10 m).
const ACCEPTED_GAP: f64 = 1e-9;
/// Closest points this close mean the shapes touch: the pair is in collision, m.
pub(crate) const CONTACT: f64 = 1e-10;
/// Alternating projections that close a gap before the cube's features are tried one by one
/// (projections converge linearly, slowly where a rim or the side meets an edge nearly
/// tangentially; one or two settle most pairs).
const PROJECTIONS: usize = 64;
/// Alternating projections after the features, at most, for a pair above `ACCEPTED_GAP` (none
/// on the shared bus scenario).
const MORE_PROJECTIONS: usize = 10_000;
/// Golden-section steps along a cube edge: the interval shrinks to 0.618^60 (about 3e-13) of the
/// edge.
const EDGE_STEPS: usize = 60;
/// How far beyond the best gap an edge's distance from the axis, less the radius, must lie for
/// the edge to be passed over, m.
const FEATURE_SLACK: f64 = 1e-12;
/// Projections from the cylinder's support along each face normal.
const FACE_PROJECTIONS: usize = 8;
/// Rounds of projections between two cylinders, at most; beyond, the lower bound is reported as
/// it stands (never above the distance) and the pair counted as unsettled.
const PAIR_ROUNDS: usize = 2_000;
/// The longest a round's step is stretched to, in its own lengths.
const MAX_STRETCH: f64 = 1e6;
/// Alternating projections that look for a common point when GJK reports an intersection.
const MAX_CONTACT_PROJECTIONS: usize = 1_000;

/// The distances a pair must beat to matter: below `limit`, or equal to it when `inclusive`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Bound {
    pub limit: f64,
    pub inclusive: bool,
}

impl Bound {
    pub fn admits(&self, distance: f64) -> bool {
        distance < self.limit || (self.inclusive && distance <= self.limit)
    }
}

/// A settled pair: the certified distance (never above the true one, at most `SETTLED_GAP`
/// below it, `ACCEPTED_GAP` at worst) and the closest points in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SettledPair {
    pub distance: f64,
    pub cylinder_point: Point3<f64>,
    pub obstacle_point: Point3<f64>,
    pub in_collision: bool,
}

/// A cylinder ready for the narrow phase and for lower bounds on whole octree nodes.
///
/// parry's cylinder lies along its local y, ODT's along local z: `local` is parry's frame, its
/// y axis ODT's z axis, its origin the cylinder's center.
pub(crate) struct NarrowCylinder {
    shape: ParryCylinder,
    radius: f64,
    half_height: f64,
    world_from_local: Pose,
    local_from_world: Pose,
    center: Vector3<f64>,
    axis: Vector3<f64>,
}

fn to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn to_point(v: Vector) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}

/// The largest `n . x` over a cylinder centered at the origin along y, for a unit `n`. The
/// radial part is `|(n.x, n.z)|`, not `sqrt(1 - n.y^2)`, which cancels to 1e-8 near the axis.
fn cylinder_support(n: Vector, radius: f64, half_height: f64) -> f64 {
    half_height * n.y.abs() + radius * (n.x * n.x + n.z * n.z).sqrt()
}

/// The point of a segment at a location parry found on it.
fn segment_point((a, b): (Vector, Vector), location: SegmentPointLocation) -> Vector {
    match location {
        SegmentPointLocation::OnVertex(0) => a,
        SegmentPointLocation::OnVertex(_) => b,
        SegmentPointLocation::OnEdge([u, v]) => a * u + b * v,
    }
}

/// The point of a cylinder centered at the origin along y nearest to `p`.
fn project_on_cylinder(p: Vector, radius: f64, half_height: f64) -> Vector {
    let radial = (p.x * p.x + p.z * p.z).sqrt();
    let scale = if radial > radius {
        radius / radial
    } else {
        1.0
    };
    Vector::new(
        p.x * scale,
        p.y.clamp(-half_height, half_height),
        p.z * scale,
    )
}

/// An axis-aligned cube of the world as the narrow phase sees it from the cylinder.
struct LocalCube {
    /// The cube's frame (world axes, origin at its center) in the cylinder's frame.
    local_from_cube: Pose,
    half: f64,
    shape: Cuboid,
}

impl LocalCube {
    /// The smallest `n . y` over the cube, `n` in the cylinder's frame.
    fn min_along(&self, n: Vector) -> f64 {
        let m = self.local_from_cube.rotation.inverse() * n;
        n.dot(self.local_from_cube.translation) - self.half * (m.x.abs() + m.y.abs() + m.z.abs())
    }

    fn project(&self, p: Vector) -> Vector {
        let q = self.local_from_cube.inverse_transform_point(p);
        let h = self.half;
        let clamped = Vector::new(q.x.clamp(-h, h), q.y.clamp(-h, h), q.z.clamp(-h, h));
        self.local_from_cube.transform_point(clamped)
    }
}

/// The closest points of two segments, each given by its center, unit direction and half
/// length (the axes of two cylinders), as Ericson's closest-points-of-two-segments has it; a
/// segment of length 0 is its center.
fn closest_on_segments(
    (c1, d1, h1): (&Vector3<f64>, &Vector3<f64>, f64),
    (c2, d2, h2): (&Vector3<f64>, &Vector3<f64>, f64),
) -> (Point3<f64>, Point3<f64>) {
    // Parameters s, t along the unit directions, within [-h1, h1] and [-h2, h2].
    let r = c1 - c2;
    let b = d1.dot(d2);
    let (c, f) = (d1.dot(&r), d2.dot(&r));
    let denominator = 1.0 - b * b;
    let mut s = if h1 > 0.0 && denominator > 1e-12 {
        ((b * f - c) / denominator).clamp(-h1, h1)
    } else {
        0.0
    };
    let mut t = if h2 > 0.0 {
        (b * s + f).clamp(-h2, h2)
    } else {
        0.0
    };
    if h1 > 0.0 {
        s = (b * t - c).clamp(-h1, h1);
    }
    if h2 > 0.0 {
        t = (b * s + f).clamp(-h2, h2);
    }
    (Point3::from(c1 + d1 * s), Point3::from(c2 + d2 * t))
}

/// A direction that separates the cylinder from the world up to some distance: every point `y`
/// of an obstacle farther along `normal` than `reach` is at least `normal . y - reach` away.
/// The direction of the best pair so far bounds every other cube at the cost of a dot product.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Separation {
    normal: Vector3<f64>,
    /// The largest `normal . x` over the cylinder, world frame.
    reach: f64,
}

impl Separation {
    /// A lower bound of the distance to every point of a box (negative where the box reaches
    /// past the cylinder's support).
    pub fn lower_bound(&self, bounds: &Aabb) -> f64 {
        // The box's smallest `normal . y`: each axis at the face that lies lower along it.
        let n = &self.normal;
        let low = |a: usize| (n[a] * bounds.min[a]).min(n[a] * bounds.max[a]);
        low(0) + low(1) + low(2) - self.reach
    }
}

impl NarrowCylinder {
    pub fn new(cylinder: &PlacedCylinder) -> Self {
        let z_from_y = Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2);
        let q = cylinder.world_from_cylinder.rotation.quaternion();
        let rotation = Rotation::from_xyzw(q.i, q.j, q.k, q.w) * z_from_y;
        let world_from_local = Pose::from_parts(
            to_glam(&cylinder.world_from_cylinder.translation.vector),
            rotation,
        );
        Self {
            // `+ 0.0` turns a half height of -0.0 (a disc) into +0.0, which parry requires.
            shape: ParryCylinder::new(cylinder.half_height + 0.0, cylinder.radius),
            radius: cylinder.radius,
            half_height: cylinder.half_height,
            local_from_world: world_from_local.inverse(),
            world_from_local,
            center: cylinder.world_from_cylinder.translation.vector,
            axis: cylinder.world_from_cylinder.rotation * Vector3::z(),
        }
    }

    /// The certified distance to another cylinder, with the closest points (`cylinder_point`
    /// on this one, `obstacle_point` on the other) and whether the two settled (the bounds met
    /// within `SETTLED_GAP`). Alternating projections between the solids: each pair of points
    /// bounds the distance from above, and their direction, through both supports, from below.
    /// Where two faces meet at a small angle the projections creep towards the end of the
    /// wedge: each round also tries its step longer and longer, and the closest pair of both
    /// solids' support sets along the best direction (`faces::closest_supports`) is tried as
    /// well (any points of the solids are valid; only the bounds decide).
    pub fn gap_to(&self, other: &NarrowCylinder) -> (SettledPair, bool) {
        // A point of this solid, and the gap from it to the other.
        let gap_from = |p: Point3<f64>| {
            let q = other.nearest_point(&p);
            (p, q, (q - p).norm())
        };
        // From the point of this solid nearest the other's axis where the axes come closest.
        let (_, _, on_other_axis) = self.capsule_gap(other);
        let (mut p, mut q, mut upper) = gap_from(self.nearest_point(&on_other_axis));
        let mut lower = f64::NEG_INFINITY;
        let mut settled = false;
        for _ in 0..PAIR_ROUNDS {
            if upper <= CONTACT {
                let pair = SettledPair {
                    distance: 0.0,
                    cylinder_point: p,
                    obstacle_point: q,
                    in_collision: true,
                };
                return (pair, true);
            }
            let (bound, direction) = self.lower_bound_to(other, &((q - p) / upper));
            if bound > lower {
                lower = bound;
                // The support sets along the best direction: where faces meet at a small angle,
                // their closest pair is what the projections creep towards.
                let (x, y) = faces::closest_supports(&self.solid(), &other.solid(), &direction);
                let x = self.nearest_point(&x);
                let y = other.nearest_point(&y);
                let gap = (y - x).norm();
                if gap < upper {
                    (p, q, upper) = (x, y, gap);
                    if upper <= CONTACT {
                        continue;
                    }
                    // And the bound along the new points' own direction.
                    lower = lower.max(self.lower_bound_to(other, &((q - p) / upper)).0);
                }
            }
            if upper - lower <= SETTLED_GAP {
                settled = true;
                break;
            }
            let (next, next_q, next_upper) = gap_from(self.nearest_point(&q));
            let step = next - p;
            let mut best = (next, next_q, next_upper);
            let mut stretch = 2.0;
            while stretch <= MAX_STRETCH {
                let tried = gap_from(self.nearest_point(&(p + step * stretch)));
                if tried.2 >= best.2 {
                    break;
                }
                best = tried;
                stretch *= 2.0;
            }
            if best.2 >= upper {
                // No progress left in floats: the bounds stand where they are.
                break;
            }
            (p, q, upper) = best;
        }
        let pair = SettledPair {
            distance: lower.max(0.0).min(upper),
            cylinder_point: p,
            obstacle_point: q,
            in_collision: false,
        };
        (pair, settled)
    }

    /// A lower bound of the distance to another cylinder from the direction `n` (unit, from
    /// this one towards the other) and the directions near it that a cylinder's support has a
    /// kink at: across either axis or both (sides), along either (caps). Nothing of the other
    /// lies before its support along a direction, nothing of this one beyond its own; at a kink a
    /// direction a little off loses in proportion, so the snapped one settles what `n` cannot.
    fn lower_bound_to(&self, other: &NarrowCylinder, n: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (a, b) = (&self.axis, &other.axis);
        let toward = |m: Vector3<f64>| if m.dot(n) < 0.0 { -m } else { m };
        let mut best = (f64::NEG_INFINITY, *n);
        for m in [
            *n,
            n - a * n.dot(a),
            n - b * n.dot(b),
            toward(a.cross(b)),
            toward(*a),
            toward(*b),
        ] {
            if let Some(m) = m.try_normalize(0.0) {
                let bound = -other.separation_along(-m).reach - self.separation_along(m).reach;
                if bound > best.0 {
                    best = (bound, m);
                }
            }
        }
        best
    }

    fn solid(&self) -> faces::Solid {
        faces::Solid {
            center: self.center,
            axis: self.axis,
            half_height: self.half_height,
            radius: self.radius,
        }
    }

    /// The point of the solid nearest to `p`, world frame: in the axis's and the radius's
    /// coordinates the solid is a rectangle, and the nearest point is the clamp.
    pub fn nearest_point(&self, p: &Point3<f64>) -> Point3<f64> {
        let offset = p.coords - self.center;
        let along = offset.dot(&self.axis);
        let across = offset - self.axis * along;
        let radial = across.norm();
        let scale = if radial > self.radius {
            self.radius / radial
        } else {
            1.0
        };
        Point3::from(
            self.center
                + self.axis * along.clamp(-self.half_height, self.half_height)
                + across * scale,
        )
    }

    /// A lower bound of the distance to another cylinder: their axes' distance less both radii
    /// (each cylinder lies in the capsule about its axis); with the axes' closest points.
    pub fn capsule_gap(&self, other: &NarrowCylinder) -> (f64, Point3<f64>, Point3<f64>) {
        let (p, q) = closest_on_segments(
            (&self.center, &self.axis, self.half_height),
            (&other.center, &other.axis, other.half_height),
        );
        ((q - p).norm() - self.radius - other.radius, p, q)
    }

    /// The exact axis-aligned bounds, world frame.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        axis_aligned_bounds(&self.center, &self.axis, self.radius, self.half_height)
    }

    /// The separation along the direction of a pair's closest points; `None` in collision.
    pub fn separation(&self, pair: &SettledPair) -> Option<Separation> {
        let normal = (pair.obstacle_point - pair.cylinder_point).try_normalize(0.0)?;
        Some(self.separation_along(normal))
    }

    /// The separation along a unit `normal`, world frame.
    fn separation_along(&self, normal: Vector3<f64>) -> Separation {
        let n_axis = normal.dot(&self.axis);
        // The radial part as a norm, not sqrt(1 - n_axis^2): see `cylinder_support`.
        let reach = normal.dot(&self.center)
            + self.half_height * n_axis.abs()
            + self.radius * (normal - self.axis * n_axis).norm();
        Separation { normal, reach }
    }

    /// A lower bound of the distance to an axis-aligned box, and the direction it was found
    /// along (`None` where the projections meet: the bound is 0). Two rounds of alternating
    /// projections between the solid cylinder and the box, from the box's center, give a
    /// direction, and the box's and the cylinder's supports along it a bound; the cap's plane
    /// facing the box gives another, and the larger counts. Exact when the direction separates
    /// them best, as for a face seen square on by a cap or the side, or a box beside the rim.
    /// Never above the distance.
    pub fn lower_bound(&self, bounds: &Aabb) -> (f64, Option<Separation>) {
        let (h, r, a) = (self.half_height, self.radius, &self.axis);
        let (lo, hi) = (
            bounds.min.coords - self.center,
            bounds.max.coords - self.center,
        );
        // max/min rather than clamp: no panic path.
        let onto_cylinder = |q: &Vector3<f64>| {
            let t = q.dot(a);
            let radial = q - a * t;
            let length = radial.norm();
            let radial = if length > r {
                radial * (r / length)
            } else {
                radial
            };
            a * t.max(-h).min(h) + radial
        };
        let mut q = 0.5 * (lo + hi);
        let mut w = Vector3::zeros();
        for _ in 0..2 {
            let p = onto_cylinder(&q);
            q = p.sup(&lo).inf(&hi);
            w = q - p;
        }
        let length = w.norm();
        if length <= 0.0 {
            return (0.0, None);
        }
        let projected = self.separation_along(w / length);
        // The cap's plane on the box's side: where a cap lies almost parallel to a face (a base
        // over a floor, tilted by rounding), the projections barely turn from the vertical and
        // bound every box by the rim's lowest point; the plane bounds each by its own gap.
        let cap = self.separation_along(if (lo + hi).dot(a) < 0.0 { -a } else { *a });
        let (by_projection, by_cap) = (projected.lower_bound(bounds), cap.lower_bound(bounds));
        if by_cap > by_projection {
            (by_cap.max(0.0), Some(cap))
        } else {
            (by_projection.max(0.0), Some(projected))
        }
    }

    fn local_cube(&self, center: &Point3<f64>, size: f64) -> LocalCube {
        let half = 0.5 * size;
        LocalCube {
            local_from_cube: Pose::from_parts(
                self.local_from_world
                    .transform_point(to_glam(&center.coords)),
                self.local_from_world.rotation,
            ),
            half,
            shape: Cuboid::new(Vector::splat(half)),
        }
    }

    /// The certified lower bound along `direction` (from the cylinder towards the cube).
    fn lower_bound_along(&self, cube: &LocalCube, direction: Vector) -> f64 {
        match direction.try_normalize() {
            Some(n) => cube.min_along(n) - cylinder_support(n, self.radius, self.half_height),
            None => f64::NEG_INFINITY,
        }
    }

    /// The distance to the cube at `center` with edge `size` if it is within `bound`, settled
    /// (certified to `SETTLED_GAP`, `ACCEPTED_GAP` at worst); `None` when it is certainly
    /// outside. GJK stops early once its lower bound passes `gjk_limit` (infinite to run it to
    /// the end, as the paper does).
    pub fn pair(
        &self,
        center: &Point3<f64>,
        size: f64,
        gjk_limit: f64,
        bound: Bound,
    ) -> Option<SettledPair> {
        let cube = self.local_cube(center, size);
        let pos12 = &cube.local_from_cube;
        let mut simplex = VoronoiSimplex::new();
        let start = (-pos12.translation).try_normalize().unwrap_or(Vector::X);
        simplex.reset(CsoPoint::from_shapes(
            pos12,
            &self.shape,
            &cube.shape,
            start,
        ));
        let (p, q, lower) = match gjk::closest_points(
            pos12,
            &self.shape,
            &cube.shape,
            gjk_limit,
            true,
            &mut simplex,
        ) {
            // Beyond `gjk_limit` along `direction`, or GJK's iteration cap (100, with
            // `Vector::X`): only a certified bound outside `bound` drops the pair.
            GJKResult::NoIntersection(direction) => {
                if !bound.admits(self.lower_bound_along(&cube, direction).max(0.0)) {
                    return None;
                }
                self.projected_pair(&cube)
            }
            GJKResult::ClosestPoints(p, q, direction) => {
                let lower = self
                    .lower_bound_along(&cube, direction)
                    .max(self.lower_bound_along(&cube, q - p));
                (p, q, lower)
            }
            // Proximity only answers a request without exact distances.
            GJKResult::Proximity(_) | GJKResult::Intersection => match self.common_point(&cube) {
                Some((p, q)) => return bound.admits(0.0).then(|| self.contact(&cube, p, q)),
                None => self.projected_pair(&cube),
            },
        };
        self.settle(&cube, p, q, lower, bound)
    }

    /// A start for `settle` without GJK's points: the cylinder's point nearest the cube's center,
    /// the cube's point nearest to that, and the bound along them.
    fn projected_pair(&self, cube: &LocalCube) -> (Vector, Vector, f64) {
        let p = project_on_cylinder(
            cube.local_from_cube.translation,
            self.radius,
            self.half_height,
        );
        let q = cube.project(p);
        (p, q, self.lower_bound_along(cube, q - p))
    }

    /// Alternating projections from the cube's center: a point of the cylinder and a point of
    /// the cube that coincide (within `CONTACT`), or `None` when the shapes turn out to be apart.
    fn common_point(&self, cube: &LocalCube) -> Option<(Vector, Vector)> {
        let mut q = cube.local_from_cube.translation;
        let mut p = project_on_cylinder(q, self.radius, self.half_height);
        for _ in 0..MAX_CONTACT_PROJECTIONS {
            q = cube.project(p);
            if (q - p).length() <= CONTACT {
                return Some((p, q));
            }
            if self.lower_bound_along(cube, q - p) > 0.0 {
                return None;
            }
            p = project_on_cylinder(q, self.radius, self.half_height);
        }
        // GJK found the origin inside the shapes' difference and no separating direction was
        // seen: they touch, to within what the projections resolved.
        Some((p, q))
    }

    /// The pair in collision. Its witnesses are one common point where one is found: projections
    /// converge slowly when the solids only touch, and there a feature of the cube (a corner on
    /// the cylinder's surface, say) often is that point.
    fn contact(&self, cube: &LocalCube, p: Vector, q: Vector) -> SettledPair {
        let (cylinder_point, obstacle_point) = if (q - p).length() <= CONTACT {
            (p, q)
        } else {
            match self.by_features(cube) {
                (_, upper, fp, fq) if upper < (q - p).length() => (fp, fq),
                _ => (p, q),
            }
        };
        SettledPair {
            distance: 0.0,
            cylinder_point: to_point(self.world_from_local.transform_point(cylinder_point)),
            obstacle_point: to_point(self.world_from_local.transform_point(obstacle_point)),
            in_collision: true,
        }
    }

    /// Closes the gap between the certified lower bound and the distance of the points `p` (on
    /// the cylinder) and `q` (on the cube): alternating projections, then the cube's features,
    /// then more projections, each only while the pair is unsettled and can still be within
    /// `bound`.
    fn settle(
        &self,
        cube: &LocalCube,
        p: Vector,
        q: Vector,
        lower: f64,
        bound: Bound,
    ) -> Option<SettledPair> {
        let mut pair = Settling {
            upper: (q - p).length(),
            lower,
            p,
            best: (p, q),
        };
        pair.project(self, cube, bound, PROJECTIONS, SETTLED_GAP);
        if pair.open(bound, SETTLED_GAP) {
            let (lower, upper, p, q) = self.by_features(cube);
            pair.lower = pair.lower.max(lower);
            if upper < pair.upper {
                (pair.upper, pair.p, pair.best) = (upper, p, (p, q));
            }
            pair.project(self, cube, bound, MORE_PROJECTIONS, ACCEPTED_GAP);
        }
        let distance = pair.lower.max(0.0);
        if !bound.admits(distance) {
            return None;
        }
        let (p, q) = pair.best;
        // Touching within CONTACT, or a lower bound that cannot tell the pair apart: in
        // collision (the safe side).
        if pair.upper <= CONTACT || distance == 0.0 {
            return Some(self.contact(cube, p, q));
        }
        Some(SettledPair {
            distance,
            cylinder_point: to_point(self.world_from_local.transform_point(p)),
            obstacle_point: to_point(self.world_from_local.transform_point(q)),
            in_collision: false,
        })
    }
}

/// A pair being settled: certified bounds, the projections' current point on the cylinder, and
/// the closest pair of points so far.
struct Settling {
    lower: f64,
    upper: f64,
    p: Vector,
    best: (Vector, Vector),
}

impl Settling {
    /// Bounds farther apart than `gap`, and still possibly within `bound`.
    fn open(&self, bound: Bound, gap: f64) -> bool {
        self.upper - self.lower > gap && bound.admits(self.lower.max(0.0))
    }

    fn project(
        &mut self,
        cylinder: &NarrowCylinder,
        cube: &LocalCube,
        bound: Bound,
        steps: usize,
        gap: f64,
    ) {
        for _ in 0..steps {
            if !self.open(bound, gap) {
                return;
            }
            let q = cube.project(self.p);
            self.p = project_on_cylinder(q, cylinder.radius, cylinder.half_height);
            let gap = (q - self.p).length();
            if gap < self.upper {
                self.upper = gap;
                self.best = (self.p, q);
            }
            self.lower = self.lower.max(cylinder.lower_bound_along(cube, q - self.p));
        }
    }
}

impl NarrowCylinder {
    /// The distance to the cube by its features, for pairs that projections settle slowly: the
    /// cube's nearest point is on a vertex, an edge or a face. For a vertex, its projection on
    /// the cylinder; for an edge, the minimum along it of the distance to the cylinder (convex,
    /// by golden section); for a face, the cylinder's support along its normal. Each gives a
    /// pair of points and a direction; along the active feature's direction the supports meet,
    /// so the best lower bound meets the best pair. Returns (lower, upper, point on the
    /// cylinder, point on the cube).
    fn by_features(&self, cube: &LocalCube) -> (f64, f64, Vector, Vector) {
        let (r, h, e) = (self.radius, self.half_height, cube.half);
        let in_local = |c: [f64; 3]| {
            cube.local_from_cube
                .transform_point(Vector::new(c[0], c[1], c[2]))
        };
        let onto_cylinder = |q: Vector| project_on_cylinder(q, r, h);
        let mut lower = f64::NEG_INFINITY;
        let mut best = (f64::INFINITY, Vector::ZERO, Vector::ZERO);
        let mut consider = |p: Vector, q: Vector, best: &mut (f64, Vector, Vector)| {
            let gap = (q - p).length();
            if gap < best.0 {
                *best = (gap, p, q);
            }
            lower = lower.max(self.lower_bound_along(cube, q - p));
        };
        let signs = [-e, e];
        let spine = (Vector::new(0.0, -h, 0.0), Vector::new(0.0, h, 0.0));
        for x in signs {
            for y in signs {
                for z in signs {
                    let q = in_local([x, y, z]);
                    consider(onto_cylinder(q), q, &mut best);
                }
            }
        }
        for axis in 0..3 {
            for a in signs {
                for b in signs {
                    let on_edge = |t: f64| {
                        let mut c = [0.0; 3];
                        c[axis] = t;
                        c[(axis + 1) % 3] = a;
                        c[(axis + 2) % 3] = b;
                        in_local(c)
                    };
                    // The solid lies within r of its axis: an edge farther than that from the
                    // axis, by more than the best gap so far, cannot hold the cube's nearest
                    // point (the slack covers rounding in the segments' distance).
                    let (from, to) = (on_edge(-e), on_edge(e));
                    let (on_axis, on_segment) = closest_points_segment_segment_with_locations_nD(
                        (&spine.0, &spine.1),
                        (&from, &to),
                    );
                    let apart = (segment_point(spine, on_axis)
                        - segment_point((from, to), on_segment))
                    .length();
                    if apart - r > best.0 + FEATURE_SLACK {
                        continue;
                    }
                    let gap = |t: f64| {
                        let q = on_edge(t);
                        (q - onto_cylinder(q)).length()
                    };
                    let ratio = 0.5 * (5f64.sqrt() - 1.0);
                    let (mut lo, mut hi) = (-e, e);
                    let (mut t1, mut t2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
                    let (mut g1, mut g2) = (gap(t1), gap(t2));
                    for _ in 0..EDGE_STEPS {
                        if g1 <= g2 {
                            hi = t2;
                            (t2, g2) = (t1, g1);
                            t1 = hi - ratio * (hi - lo);
                            g1 = gap(t1);
                        } else {
                            lo = t1;
                            (t1, g1) = (t2, g2);
                            t2 = lo + ratio * (hi - lo);
                            g2 = gap(t2);
                        }
                    }
                    let q = on_edge(0.5 * (lo + hi));
                    consider(onto_cylinder(q), q, &mut best);
                }
            }
        }
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                // The face whose outward normal is `o` faces a cylinder lying along -o.
                let mut o = [0.0; 3];
                o[axis] = sign;
                let n = -(cube.local_from_cube.rotation * Vector::new(o[0], o[1], o[2]));
                let radial = Vector::new(n.x, 0.0, n.z);
                let mut p = radial.try_normalize().unwrap_or(Vector::ZERO) * r
                    + Vector::new(0.0, h.copysign(n.y), 0.0);
                // Where the support is a whole cap or side line, its chosen point need not face
                // the face: a few projections (fast between flat parts) find one that does.
                for _ in 0..FACE_PROJECTIONS {
                    let q = cube.project(p);
                    consider(p, q, &mut best);
                    p = onto_cylinder(q);
                }
            }
        }
        let (upper, p, q) = best;
        (lower, upper, p, q)
    }
}

/// The exact axis-aligned bounds of a cylinder: half extent `h |a_i| + r sqrt(a_j^2 + a_k^2)`
/// (that is `r sqrt(1 - a_i^2)`, without its cancellation) along each world axis, `a` its axis.
fn axis_aligned_bounds(
    center: &Vector3<f64>,
    axis: &Vector3<f64>,
    radius: f64,
    half_height: f64,
) -> (Point3<f64>, Point3<f64>) {
    let extent = Vector3::from_fn(|i, _| {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        half_height * axis[i].abs() + radius * (axis[j] * axis[j] + axis[k] * axis[k]).sqrt()
    });
    let center = Point3::from(*center);
    (center - extent, center + extent)
}

pub(crate) fn cylinder_bounds(cylinder: &PlacedCylinder) -> (Point3<f64>, Point3<f64>) {
    axis_aligned_bounds(
        &cylinder.world_from_cylinder.translation.vector,
        &(cylinder.world_from_cylinder.rotation * Vector3::z()),
        cylinder.radius,
        cylinder.half_height,
    )
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

    use super::*;
    use crate::random::SplitMix64;

    fn random_pair(random: &mut SplitMix64) -> (NarrowCylinder, Point3<f64>, f64) {
        let mut range = |low: f64, high: f64| low + (high - low) * random.unit();
        let axis = Vector3::new(range(-1.0, 1.0), range(-1.0, 1.0), range(-1.0, 1.0));
        let angle = range(0.0, 3.0);
        let (radius, half_height, size) = (range(0.01, 0.2), range(0.01, 1.0), range(0.005, 0.4));
        let center = Point3::new(range(-1.5, 1.5), range(-1.5, 1.5), range(-1.5, 1.5));
        let cylinder = NarrowCylinder::new(&PlacedCylinder {
            radius,
            half_height,
            world_from_cylinder: Isometry3::from_parts(
                Translation3::new(range(-0.1, 0.1), 0.0, 0.0),
                UnitQuaternion::from_scaled_axis(axis.normalize() * angle),
            ),
        });
        (cylinder, center, size)
    }

    #[test]
    fn the_features_bound_every_separated_pair_closely() {
        let mut random = SplitMix64(41);
        let mut separated = 0;
        let mut worst = 0.0f64;
        for _ in 0..3000 {
            let (cylinder, center, size) = random_pair(&mut random);
            let cube = cylinder.local_cube(&center, size);
            let (lower, upper, p, q) = cylinder.by_features(&cube);
            // Bounds are bounds: a certified lower bound never passes a pair's distance.
            assert!(lower <= upper + 1e-15, "{lower} > {upper}");
            assert!(((q - p).length() - upper).abs() < 1e-15);
            if lower > 1e-6 {
                separated += 1;
                worst = worst.max(upper - lower);
            }
        }
        // The features alone; projections resume from their best pair where this is above
        // ACCEPTED_GAP (`settle`).
        assert!(worst <= 1e-8, "gap {worst}");
        assert!(
            separated > 1000,
            "the cases must be mostly apart: {separated}"
        );
    }

    #[test]
    fn settled_pairs_agree_with_the_features() {
        let mut random = SplitMix64(43);
        let open = Bound {
            limit: f64::INFINITY,
            inclusive: true,
        };
        for _ in 0..3000 {
            let (cylinder, center, size) = random_pair(&mut random);
            let (lower, upper, _, _) = cylinder.by_features(&cylinder.local_cube(&center, size));
            let pair = cylinder
                .pair(&center, size, f64::INFINITY, open)
                .expect("an unbounded pair is always within");
            if lower > 1e-6 {
                assert!(!pair.in_collision);
                assert!(
                    pair.distance <= upper + 1e-12,
                    "{} above {upper}",
                    pair.distance
                );
                assert!(
                    pair.distance >= lower - ACCEPTED_GAP,
                    "{} below {lower}",
                    pair.distance
                );
            }
            if upper <= CONTACT {
                assert!(pair.in_collision && pair.distance == 0.0);
            }
        }
    }
}
