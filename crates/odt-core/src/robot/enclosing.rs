//! Conservative cylinders around URDF collision geometry: every point of the shape lies inside.

use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3,
};

use super::urdf::PrimitiveShape;

/// A cylinder's size and frame: radius and half height in m, the cylinder frame in the geometry frame.
#[derive(Clone, Debug, PartialEq)]
pub struct EnclosingCylinder {
    /// Radius, m.
    pub radius: f64,
    /// Half the length along the axis (the cylinder frame's z), m.
    pub half_height: f64,
    /// The cylinder frame in the geometry frame: centered on the cylinder, z along its axis.
    pub geometry_from_cylinder: Isometry3<f64>,
}

/// The smallest enclosing cylinder of a primitive shape along its own axis (a box: its longest).
pub fn enclosing_primitive(shape: &PrimitiveShape) -> EnclosingCylinder {
    let along_z = |radius, half_height| EnclosingCylinder {
        radius,
        half_height,
        geometry_from_cylinder: Isometry3::identity(),
    };
    match *shape {
        PrimitiveShape::Cylinder { radius, length } => along_z(radius, length / 2.0),
        PrimitiveShape::Capsule { radius, length } => along_z(radius, length / 2.0 + radius),
        PrimitiveShape::Sphere { radius } => along_z(radius, radius),
        PrimitiveShape::Box { size } => enclosing_box(&size),
    }
}

/// The smallest cylinder along the box's longest axis that holds it: radius = half the diagonal
/// of the cross-section.
fn enclosing_box(size: &Vector3<f64>) -> EnclosingCylinder {
    let longest = size.imax();
    let (a, b) = ((longest + 1) % 3, (longest + 2) % 3);
    // The cylinder's z maps to the box's longest axis; its x and y to the other two, cyclically.
    let columns = [
        Vector3::ith(a, 1.0),
        Vector3::ith(b, 1.0),
        Vector3::ith(longest, 1.0),
    ];
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&columns));
    EnclosingCylinder {
        radius: 0.5 * size[a].hypot(size[b]),
        half_height: 0.5 * size[longest],
        geometry_from_cylinder: Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
    }
}

/// A cylinder along the points' principal axis that holds every point, grown by `padding` m in
/// radius and at both ends. The axis is the covariance's main eigenvector; the cross-section is
/// the smallest circle around the points projected on the plane across it.
pub fn enclosing_points(points: &[Point3<f64>], padding: f64) -> Option<EnclosingCylinder> {
    let first = points.first()?;
    let n = points.len() as f64;
    let mean = points
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + (p - first))
        / n
        + first.coords;
    let covariance = points.iter().fold(Matrix3::zeros(), |acc, p| {
        let d = p.coords - mean;
        acc + d * d.transpose()
    }) / n;
    let eigen = SymmetricEigen::new(covariance);
    let axis = eigen
        .eigenvectors
        .column(eigen.eigenvalues.imax())
        .normalize();
    let axis = if axis.iter().all(|c| c.is_finite()) {
        axis
    } else {
        Vector3::z()
    };
    let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });

    // Points in a frame at the mean whose z is the axis.
    let frame = Isometry3::from_parts(mean.into(), rotation);
    let local: Vec<Point3<f64>> = points
        .iter()
        .map(|p| frame.inverse_transform_point(p))
        .collect();
    let (z_min, z_max) = local
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.z), hi.max(p.z))
        });
    let across: Vec<Point2<f64>> = local.iter().map(|p| Point2::new(p.x, p.y)).collect();
    let center = smallest_enclosing_circle(&across);
    let geometry_from_cylinder =
        frame * Isometry3::translation(center.x, center.y, 0.5 * (z_min + z_max));

    // Measure the final frame rather than trust the construction, so rounding cannot leave a
    // point outside.
    let (radius, half_height) = points.iter().fold((0.0_f64, 0.0_f64), |(r, h), p| {
        let q = geometry_from_cylinder.inverse_transform_point(p);
        (r.max(q.x.hypot(q.y)), h.max(q.z.abs()))
    });
    let rounding = 1e-12 * (1.0 + radius.max(half_height));
    Some(EnclosingCylinder {
        radius: radius + rounding + padding,
        half_height: half_height + rounding + padding,
        geometry_from_cylinder,
    })
}

/// The center of the smallest circle holding all points (Welzl's algorithm, iterative form, on a
/// fixed pseudo-random order so that the result does not depend on luck).
fn smallest_enclosing_circle(points: &[Point2<f64>]) -> Point2<f64> {
    let mut order: Vec<Point2<f64>> = points.to_vec();
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    for i in (1..order.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        order.swap(i, (state % (i as u64 + 1)) as usize);
    }
    let inside =
        |c: &Point2<f64>, r: f64, p: &Point2<f64>| (p - c).norm() <= r * (1.0 + 1e-12) + 1e-15;
    let Some(&start) = order.first() else {
        return Point2::origin();
    };
    let (mut center, mut radius) = (start, 0.0);
    for i in 0..order.len() {
        if inside(&center, radius, &order[i]) {
            continue;
        }
        (center, radius) = (order[i], 0.0);
        for j in 0..i {
            if inside(&center, radius, &order[j]) {
                continue;
            }
            center = nalgebra::center(&order[i], &order[j]);
            radius = (order[i] - center).norm();
            for k in 0..j {
                if inside(&center, radius, &order[k]) {
                    continue;
                }
                (center, radius) = circle_through(&order[i], &order[j], &order[k]);
            }
        }
    }
    center
}

/// The circle through three points; for (nearly) collinear ones, the circle on the farthest pair.
fn circle_through(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> (Point2<f64>, f64) {
    let (ab, ac) = (b - a, c - a);
    let cross = ab.perp(&ac);
    if cross.abs() <= 1e-14 * ab.norm_squared().max(ac.norm_squared()) {
        let pairs = [(a, b), (a, c), (b, c)];
        let (p, q) = pairs
            .into_iter()
            .max_by(|x, y| (x.0 - x.1).norm().total_cmp(&(y.0 - y.1).norm()))
            .unwrap_or((a, b));
        let center = nalgebra::center(p, q);
        return (center, (p - center).norm());
    }
    let (ab2, ac2) = (ab.norm_squared(), ac.norm_squared());
    let offset =
        nalgebra::Vector2::new(ac.y * ab2 - ab.y * ac2, ab.x * ac2 - ac.x * ab2) / (2.0 * cross);
    (a + offset, offset.norm())
}
