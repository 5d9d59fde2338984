//! The closest points of two cylinders from a direction that separates them: each solid's
//! support set along it (a rim point, a side's segment or a cap's disc) and the closest pair of
//! the two sets, found in the plane across the direction. Where faces meet at a small angle,
//! alternating projections creep towards the pair; from the best direction, whose lower bound
//! is exact at the faces' kink, this finds it at once.

use nalgebra::{Point3, Vector2, Vector3};

/// How close to 0 a direction's part along an axis (or across it) must be for the side (or the
/// cap) to count as the support set.
const FACE_TOLERANCE: f64 = 1e-12;

/// A solid cylinder: center, unit axis, half height, radius (world frame, m).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solid {
    pub center: Vector3<f64>,
    pub axis: Vector3<f64>,
    pub half_height: f64,
    pub radius: f64,
}

/// A support set: where a solid reaches farthest along a direction.
#[derive(Clone, Copy, Debug)]
enum Support {
    Point(Vector3<f64>),
    /// A side's line, from one rim to the other.
    Segment(Vector3<f64>, Vector3<f64>),
    /// A cap: center and radius, in the plane across the axis.
    Disc(Vector3<f64>, f64),
}

impl Solid {
    /// The set of the solid's points farthest along the unit `n`: the side's segment where `n`
    /// lies across the axis, a cap where along it, else a rim's point.
    fn support(&self, n: &Vector3<f64>) -> Support {
        let along = n.dot(&self.axis);
        let across = n - self.axis * along;
        let radial = across.norm();
        let cap = self.center + self.axis * (self.half_height * along.signum());
        if radial <= FACE_TOLERANCE {
            return Support::Disc(cap, self.radius);
        }
        let rim = across * (self.radius / radial);
        if along.abs() <= FACE_TOLERANCE {
            let h = self.axis * self.half_height;
            return Support::Segment(self.center + rim - h, self.center + rim + h);
        }
        Support::Point(cap + rim)
    }
}

/// The plane across a direction: two unit vectors orthogonal to it and to each other.
struct Plane {
    e1: Vector3<f64>,
    e2: Vector3<f64>,
}

impl Plane {
    fn across(n: &Vector3<f64>) -> Self {
        let helper = if n.x.abs() < 0.6 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = n.cross(&helper).normalize();
        Self {
            e2: n.cross(&e1),
            e1,
        }
    }

    fn flat(&self, v: &Vector3<f64>) -> Vector2<f64> {
        Vector2::new(v.dot(&self.e1), v.dot(&self.e2))
    }
}

/// The point of segment `a`-`b` nearest to `p`, as its parameter in [0, 1].
fn along_segment(a: Vector2<f64>, b: Vector2<f64>, p: Vector2<f64>) -> f64 {
    let d = b - a;
    let length2 = d.norm_squared();
    if length2 <= 0.0 {
        0.0
    } else {
        ((p - a).dot(&d) / length2).clamp(0.0, 1.0)
    }
}

/// In the plane: a shape's nearest point to `p`, and a point of the shape (lifted to 3D) for a
/// point of it in the plane.
struct Flat {
    support: Support,
    /// The shape's points in the plane: a point, a segment's ends, a disc's center.
    a: Vector2<f64>,
    b: Vector2<f64>,
}

impl Flat {
    fn new(support: Support, plane: &Plane) -> Self {
        let (a, b) = match support {
            Support::Point(p) => (p, p),
            Support::Segment(p, q) => (p, q),
            Support::Disc(c, _) => (c, c),
        };
        Self {
            support,
            a: plane.flat(&a),
            b: plane.flat(&b),
        }
    }

    /// The shape's nearest point to `p` in the plane, and the same point in 3D.
    fn nearest(&self, p: Vector2<f64>, plane: &Plane) -> (Vector2<f64>, Vector3<f64>) {
        match self.support {
            Support::Point(x) => (self.a, x),
            Support::Segment(x, y) => {
                let t = along_segment(self.a, self.b, p);
                (self.a + (self.b - self.a) * t, x + (y - x) * t)
            }
            Support::Disc(c, r) => {
                let offset = p - self.a;
                let length = offset.norm();
                let offset = if length > r {
                    offset * (r / length)
                } else {
                    offset
                };
                (
                    self.a + offset,
                    c + plane.e1 * offset.x + plane.e2 * offset.y,
                )
            }
        }
    }
}

/// A pair of points of `a` and `b` that comes close to their distance when `n` (unit, from `a`
/// towards `b`) nearly separates them best: the closest pair of their support sets along `n`
/// and `-n`, found across `n`. The points are the solids' (the caller projects them onto them
/// to be exact); how close they come is what their distance tells.
pub(crate) fn closest_supports(
    a: &Solid,
    b: &Solid,
    n: &Vector3<f64>,
) -> (Point3<f64>, Point3<f64>) {
    let plane = Plane::across(n);
    let fa = Flat::new(a.support(n), &plane);
    let fb = Flat::new(b.support(&-n), &plane);
    // Each shape is a point, a segment or a disc. The closest pair of two such has a point that
    // is one shape's nearest to an end or the center of the other (or the segments cross): from
    // each of those, the other shape's nearest point, and back.
    let mut best: Option<(f64, Vector3<f64>, Vector3<f64>)> = None;
    let mut consider = |pair: (f64, Vector3<f64>, Vector3<f64>)| {
        if best.is_none_or(|b| pair.0 < b.0) {
            best = Some(pair);
        }
    };
    for q in [fa.a, fa.b] {
        let (y2, y) = fb.nearest(q, &plane);
        let (x2, x) = fa.nearest(y2, &plane);
        consider(((y2 - x2).norm(), x, y));
    }
    for q in [fb.a, fb.b] {
        let (x2, x) = fa.nearest(q, &plane);
        let (y2, y) = fb.nearest(x2, &plane);
        consider(((y2 - x2).norm(), x, y));
    }
    if let (Support::Segment(x0, x1), Support::Segment(y0, y1)) = (fa.support, fb.support) {
        if let Some((s, t)) = crossing(fa.a, fa.b, fb.a, fb.b) {
            consider((0.0, x0 + (x1 - x0) * s, y0 + (y1 - y0) * t));
        }
    }
    match best {
        Some((_, x, y)) => (Point3::from(x), Point3::from(y)),
        None => (Point3::from(a.center), Point3::from(b.center)),
    }
}

/// Where segments `a0`-`a1` and `b0`-`b1` of the plane cross, as their parameters; `None` if they
/// do not (parallel ones included).
fn crossing(
    a0: Vector2<f64>,
    a1: Vector2<f64>,
    b0: Vector2<f64>,
    b1: Vector2<f64>,
) -> Option<(f64, f64)> {
    let (da, db) = (a1 - a0, b1 - b0);
    let denominator = da.perp(&db);
    if denominator == 0.0 {
        return None;
    }
    let w = b0 - a0;
    let (s, t) = (w.perp(&db) / denominator, w.perp(&da) / denominator);
    ((0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t)).then_some((s, t))
}
