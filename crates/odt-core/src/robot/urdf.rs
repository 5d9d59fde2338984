//! The URDF adapter: builds the kinematic tree and lists the collision geometry (urdf-rs).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use super::kinematics::{JointDefinition, JointKind, JointLimits, KinematicTree, Mimic};
use super::RobotError;

/// A primitive collision shape, in the URDF's terms (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PrimitiveShape {
    /// A box centered on the geometry frame's origin, its edges along the frame's axes.
    Box {
        /// Edge lengths along x, y and z, m.
        size: Vector3<f64>,
    },
    /// Axis along the local z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Full length along z, m.
        length: f64,
    },
    /// A cylinder of `length` along z with half-spheres on both ends.
    Capsule {
        /// Radius of the cylinder and of the half-spheres, m.
        radius: f64,
        /// Length of the cylindrical part, without the half-spheres, m.
        length: f64,
    },
    /// A sphere centered on the geometry frame's origin.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
}

/// A collision shape of a link.
#[derive(Clone, Debug, PartialEq)]
pub enum CollisionGeometry {
    /// A box, cylinder, capsule or sphere.
    Primitive(PrimitiveShape),
    /// A mesh file by URI, scaled per axis (a negative scale mirrors).
    Mesh {
        /// The `filename` attribute: `package://`, `file://` or a path relative to the URDF.
        uri: String,
        /// Factors along x, y and z of the geometry frame; 1 when the URDF gives none.
        scale: Vector3<f64>,
    },
}

/// One `<collision>` element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionElement {
    /// The link the element belongs to.
    pub link: String,
    /// The element's `name` attribute, if it has one.
    pub name: Option<String>,
    /// The geometry frame in the link frame (the `<origin>`).
    pub link_from_geometry: Isometry3<f64>,
    /// The shape, in the geometry frame.
    pub geometry: CollisionGeometry,
}

/// What ODT takes from a URDF file.
#[derive(Clone, Debug)]
pub struct UrdfRobot {
    /// The file it was read from; names it in errors and anchors relative mesh paths.
    pub path: PathBuf,
    /// The `<robot>` element's `name`.
    pub name: String,
    /// The links and joints, checked to form a tree.
    pub tree: KinematicTree,
    /// Every `<collision>` element, in link order, then element order within a link.
    pub collisions: Vec<CollisionElement>,
}

impl UrdfRobot {
    /// Reads a URDF and checks that its joints form one tree ODT can move.
    pub fn read(path: &Path) -> Result<Self, RobotError> {
        Self::parse(&super::read_text(path)?, path)
    }

    /// Parses URDF text; `path` names the source in errors and anchors relative mesh paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RobotError> {
        let urdf_error = |message: String| RobotError::Urdf {
            path: path.to_path_buf(),
            message,
        };
        check_depth(text).map_err(urdf_error)?;
        // urdf-rs's XML reader (RustyXML) panics on some namespace declarations (`xmlns:xmlns`).
        let robot = crate::caught::caught(|| urdf_rs::read_from_string(text))
            .map_err(urdf_error)?
            .map_err(|e| urdf_error(e.to_string()))?;
        let element_error = |element: String, message: String| RobotError::UrdfElement {
            path: path.to_path_buf(),
            element,
            message,
        };

        let mut joints = Vec::with_capacity(robot.joints.len());
        for joint in &robot.joints {
            let element = format!("joint '{}'", joint.name);
            let kind = match joint.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(element_error(
                        element,
                        format!("joint type {other:?} is not supported (fixed, revolute, continuous and prismatic are)"),
                    ))
                }
            };
            let parent_from_joint = pose(&joint.origin)
                .map_err(|field| element_error(element.clone(), format!("origin {field}")))?;
            let axis = Vector3::from(joint.axis.xyz.0);
            // A fixed joint's axis means nothing (exporters write 0 0 0); a moving joint needs one.
            let axis = if kind == JointKind::Fixed {
                Vector3::z()
            } else {
                axis
            };
            if !axis.iter().all(|c| c.is_finite()) || axis.norm() < 1e-12 {
                return Err(element_error(
                    element,
                    format!(
                        "axis xyz {:?} is not a finite non-zero vector",
                        joint.axis.xyz.0
                    ),
                ));
            }
            let limits = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let (lower, upper) = (joint.limit.lower, joint.limit.upper);
                    if !(lower.is_finite() && upper.is_finite() && lower <= upper) {
                        return Err(element_error(
                            element,
                            format!("limit lower {lower} upper {upper} is not a finite range"),
                        ));
                    }
                    Some(JointLimits { lower, upper })
                }
                JointKind::Fixed | JointKind::Continuous => None,
            };
            let mimic = match &joint.mimic {
                Some(m) => {
                    let multiplier = m.multiplier.unwrap_or(1.0);
                    let offset = m.offset.unwrap_or(0.0);
                    if !(multiplier.is_finite() && offset.is_finite()) {
                        return Err(element_error(
                            element,
                            "mimic multiplier and offset must be finite".into(),
                        ));
                    }
                    Some(Mimic {
                        leader: m.joint.clone(),
                        multiplier,
                        offset,
                    })
                }
                None => None,
            };
            joints.push(JointDefinition {
                name: joint.name.clone(),
                kind,
                parent_link: joint.parent.link.clone(),
                child_link: joint.child.link.clone(),
                parent_from_joint,
                axis: Unit::new_normalize(axis),
                limits,
                mimic,
            });
        }

        let mut collisions = Vec::new();
        for link in &robot.links {
            for (k, collision) in link.collision.iter().enumerate() {
                let element = format!("link '{}' collision {k}", link.name);
                let link_from_geometry = pose(&collision.origin)
                    .map_err(|field| element_error(element.clone(), format!("origin {field}")))?;
                let non_zero = |what: &str, v: f64| {
                    if v.is_finite() && v != 0.0 {
                        Ok(v)
                    } else {
                        Err(element_error(
                            element.clone(),
                            format!("{what} {v} must be a finite non-zero number"),
                        ))
                    }
                };
                let positive = |what: &str, v: f64| {
                    if v.is_finite() && v > 0.0 {
                        Ok(v)
                    } else {
                        Err(element_error(
                            element.clone(),
                            format!("{what} {v} must be a finite number greater than 0"),
                        ))
                    }
                };
                let geometry = match &collision.geometry {
                    urdf_rs::Geometry::Box { size } => {
                        CollisionGeometry::Primitive(PrimitiveShape::Box {
                            size: Vector3::new(
                                positive("box size x", size.0[0])?,
                                positive("box size y", size.0[1])?,
                                positive("box size z", size.0[2])?,
                            ),
                        })
                    }
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        CollisionGeometry::Primitive(PrimitiveShape::Cylinder {
                            radius: positive("cylinder radius", *radius)?,
                            length: positive("cylinder length", *length)?,
                        })
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        CollisionGeometry::Primitive(PrimitiveShape::Capsule {
                            radius: positive("capsule radius", *radius)?,
                            length: positive("capsule length", *length)?,
                        })
                    }
                    urdf_rs::Geometry::Sphere { radius } => {
                        CollisionGeometry::Primitive(PrimitiveShape::Sphere {
                            radius: positive("sphere radius", *radius)?,
                        })
                    }
                    urdf_rs::Geometry::Mesh { filename, scale } => {
                        let scale = scale.map(|s| s.0).unwrap_or([1.0; 3]);
                        CollisionGeometry::Mesh {
                            uri: filename.clone(),
                            scale: Vector3::new(
                                non_zero("mesh scale x", scale[0])?,
                                non_zero("mesh scale y", scale[1])?,
                                non_zero("mesh scale z", scale[2])?,
                            ),
                        }
                    }
                };
                collisions.push(CollisionElement {
                    link: link.name.clone(),
                    name: collision.name.clone(),
                    link_from_geometry,
                    geometry,
                });
            }
        }

        if robot.links.is_empty() {
            return Err(RobotError::Urdf {
                path: path.to_path_buf(),
                message: "the robot has no <link>".into(),
            });
        }
        let links = robot.links.iter().map(|l| l.name.clone()).collect();
        let tree = KinematicTree::new(links, joints).map_err(|e| RobotError::Tree {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            name: robot.name,
            tree,
            collisions,
        })
    }
}

/// A URDF `<origin xyz rpy>` as an isometry; rpy is R = Rz(yaw) Ry(pitch) Rx(roll).
fn pose(origin: &urdf_rs::Pose) -> Result<Isometry3<f64>, String> {
    let [x, y, z] = origin.xyz.0;
    let [roll, pitch, yaw] = origin.rpy.0;
    if ![x, y, z].iter().all(|v| v.is_finite()) {
        return Err(format!("xyz {:?} is not finite", origin.xyz.0));
    }
    if ![roll, pitch, yaw].iter().all(|v| v.is_finite()) {
        return Err(format!("rpy {:?} is not finite", origin.rpy.0));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(roll, pitch, yaw)),
    ))
}

/// Elements a URDF may nest: a robot's are a few deep (robot, link, collision, geometry, mesh),
/// a simulator's extensions a few more.
const MAX_DEPTH: usize = 64;

/// Refuses a document nested deeper than [`MAX_DEPTH`]: urdf-rs's readers take time quadratic in
/// the depth (20,000 nested elements, 0.3 MB, take seconds). A document quick-xml cannot read is
/// left to urdf-rs, whose error names the problem.
fn check_depth(text: &str) -> Result<(), String> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut depth = 0usize;
    loop {
        match reader.read_event() {
            Ok(quick_xml::events::Event::Start(_)) => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(format!(
                        "elements nested more than {MAX_DEPTH} deep (at byte {}): not a robot description",
                        reader.buffer_position()
                    ));
                }
            }
            Ok(quick_xml::events::Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(quick_xml::events::Event::Eof) | Err(_) => return Ok(()),
            Ok(_) => {}
        }
    }
}
