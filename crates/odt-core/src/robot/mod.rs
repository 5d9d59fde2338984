//! What the robot is and where its cylinders are: the kinematic tree, the cylinders fixed to its
//! links, and their world poses from joint positions.

mod cylinder;
mod description;
mod enclosing;
mod error;
mod kinematics;
mod packages;
mod pairs;
mod self_filter;
mod srdf;
mod trajectory;
mod urdf;

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

pub use cylinder::Cylinder;
pub use description::RobotDescription;
pub use enclosing::{enclosing_points, enclosing_primitive, EnclosingCylinder};
pub use error::RobotError;
pub use kinematics::{
    JointDefinition, JointKind, JointLimits, JointPositions, JointValueError, JointWarning,
    KinematicTree, Mimic, TreeError,
};
pub use packages::PackageMap;
pub use pairs::{Exclusion, PairKind, PairRules, Pairing};
pub use self_filter::SelfFilter;
pub use srdf::{DisabledPair, Srdf};
pub use trajectory::{JointTrajectory, TrajectoryError};
pub use urdf::{CollisionElement, CollisionGeometry, PrimitiveShape, UrdfRobot};

/// The robot part of ODT's configuration, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotConfig {
    /// The URDF: kinematics, and the collision geometry when no description is given.
    /// Required by everything that uses the robot; `None` when only the map is configured.
    pub urdf: Option<PathBuf>,
    /// The XML robot description with the cylinders; `None` derives them from the URDF.
    pub description: Option<PathBuf>,
    /// Where `package://` mesh URIs of the URDF resolve to.
    pub packages: PackageMap,
    /// Added to the radius and both ends of cylinders derived from meshes, m.
    pub mesh_padding: f64,
    /// The name of the fixed frame of the cell, the frame of every output.
    pub world_frame: String,
    /// The robot's root link in the world frame.
    pub world_from_root: Isometry3<f64>,
}

/// The largest radius and half height of a cylinder, m: larger than any robot's part, and far
/// within what the narrow phase computes in f64 against voxels of a millimetre.
pub const MAX_CYLINDER_SIZE: f64 = 1000.0;

/// A robot ready to be placed: its tree, its cylinders bound to links, and where its root stands.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// The robot's maker, from the description (empty when the cylinders are derived).
    pub brand: String,
    /// The robot's model, from the description (the URDF's robot name when derived).
    pub model: String,
    /// The name of the fixed frame of the cell, the frame of every output.
    pub world_frame: String,
    /// The robot's root link in the world frame.
    pub world_from_root: Isometry3<f64>,
    tree: KinematicTree,
    cylinders: Vec<Cylinder>,
    cylinder_link: Vec<usize>,
    parts: Vec<RobotPart>,
}

/// One robot of a model: its name and which of the model's links, joints and cylinders are its.
/// A model of one robot has one part, named `""`; a cell's model ([`RobotModel::combine`]) one
/// per robot, whose names prefix its links', joints' and cylinders' names (`NAME/...`).
#[derive(Clone, Debug, PartialEq)]
pub struct RobotPart {
    /// The robot's name; `""` for the one robot of a model not combined.
    pub name: String,
    /// Its links, by index in [`KinematicTree::links`].
    pub links: Range<usize>,
    /// Its joints, by index in [`KinematicTree::joints`].
    pub joints: Range<usize>,
    /// Its cylinders, by index in [`RobotModel::cylinders`].
    pub cylinders: Range<usize>,
}

impl RobotPart {
    /// What the robot's names are prefixed with in the model: `NAME/`, or nothing.
    pub fn prefix(&self) -> String {
        if self.name.is_empty() {
            String::new()
        } else {
            format!("{}/", self.name)
        }
    }
}

/// World poses of every link and cylinder for one set of joint positions; `None` where a joint
/// the pose depends on is unknown.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Placement {
    /// Per link, in [`KinematicTree::links`] order: its frame in the world frame.
    pub world_from_link: Vec<Option<Isometry3<f64>>>,
    /// Per cylinder, in [`RobotModel::cylinders`] order: its frame in the world frame.
    pub world_from_cylinder: Vec<Option<Isometry3<f64>>>,
}

impl RobotModel {
    /// Reads the URDF and the description (or derives the cylinders) and binds them.
    pub fn load(config: &RobotConfig) -> Result<Self, RobotError> {
        let urdf = UrdfRobot::read(config.urdf.as_ref().ok_or(RobotError::NoUrdf)?)?;
        let description = match &config.description {
            Some(path) => RobotDescription::read(path)?,
            None => derive_description(&urdf, &config.packages, config.mesh_padding)?,
        };
        Self::new(
            urdf,
            description,
            config.description.as_deref(),
            config.world_frame.clone(),
            config.world_from_root,
        )
    }

    /// Binds a description's cylinders to the URDF's links. `description_path` names the
    /// description in errors.
    pub fn new(
        urdf: UrdfRobot,
        description: RobotDescription,
        description_path: Option<&Path>,
        world_frame: String,
        world_from_root: Isometry3<f64>,
    ) -> Result<Self, RobotError> {
        let path = description::description_path(description_path);
        if description.root_frame != urdf.tree.root_link() {
            return Err(RobotError::RootFrameMismatch {
                path,
                root_frame: description.root_frame,
                urdf_root: urdf.tree.root_link().to_string(),
                urdf: urdf.path,
            });
        }
        if let Some(c) = description
            .cylinders
            .iter()
            .find(|c| !(c.radius <= MAX_CYLINDER_SIZE && c.half_height <= MAX_CYLINDER_SIZE))
        {
            return Err(RobotError::CylinderSize {
                path,
                cylinder: c.name.clone(),
                radius: c.radius,
                half_height: c.half_height,
                max: MAX_CYLINDER_SIZE,
            });
        }
        let cylinder_link = description
            .cylinders
            .iter()
            .map(|c| {
                urdf.tree
                    .link_index(&c.link)
                    .ok_or_else(|| RobotError::UnknownCylinderLink {
                        path: path.clone(),
                        cylinder: c.name.clone(),
                        link: c.link.clone(),
                        urdf: urdf.path.clone(),
                    })
            })
            .collect::<Result<_, _>>()?;
        let parts = vec![RobotPart {
            name: String::new(),
            links: 0..urdf.tree.links().len(),
            joints: 0..urdf.tree.joints().len(),
            cylinders: 0..description.cylinders.len(),
        }];
        Ok(Self {
            brand: description.brand,
            model: description.model,
            world_frame,
            world_from_root,
            tree: urdf.tree,
            cylinders: description.cylinders,
            cylinder_link,
            parts,
        })
    }

    /// The robots of a cell as one model, each standing at its `world_from_root` in
    /// `world_frame`: every link, joint and cylinder named `NAME/...` after its robot, the
    /// robots' roots fixed to one link named after the world frame. Cylinders, links and joints
    /// keep each robot's order, robot after robot.
    pub fn combine(
        world_frame: &str,
        robots: Vec<(String, RobotModel)>,
    ) -> Result<Self, RobotError> {
        let mut links = vec![world_frame.to_string()];
        let mut joints = Vec::new();
        let mut mounts = Vec::new();
        let mut cylinders = Vec::new();
        let mut cylinder_link = Vec::new();
        let mut parts = Vec::with_capacity(robots.len());
        for (name, robot) in &robots {
            let prefix = format!("{name}/");
            let named = |n: &str| format!("{prefix}{n}");
            let (link_start, joint_start, cylinder_start) =
                (links.len(), joints.len(), cylinders.len());
            links.extend(robot.tree.links().iter().map(|l| named(l)));
            joints.extend(robot.tree.joints().iter().map(|j| JointDefinition {
                name: named(&j.name),
                parent_link: named(&j.parent_link),
                child_link: named(&j.child_link),
                mimic: j.mimic.as_ref().map(|m| Mimic {
                    leader: named(&m.leader),
                    ..m.clone()
                }),
                ..j.clone()
            }));
            // The joint that mounts the robot has a name no robot's joint can have: those all
            // start with their robot's prefix.
            mounts.push(JointDefinition {
                name: format!("{world_frame}->{name}"),
                kind: JointKind::Fixed,
                parent_link: world_frame.to_string(),
                child_link: named(robot.tree.root_link()),
                parent_from_joint: robot.world_from_root,
                axis: nalgebra::Vector3::z_axis(),
                limits: None,
                mimic: None,
            });
            cylinders.extend(robot.cylinders.iter().map(|c| Cylinder {
                name: named(&c.name),
                link: named(&c.link),
                ..c.clone()
            }));
            cylinder_link.extend(robot.cylinder_link.iter().map(|l| l + link_start));
            parts.push(RobotPart {
                name: name.clone(),
                links: link_start..links.len(),
                joints: joint_start..joints.len(),
                cylinders: cylinder_start..cylinders.len(),
            });
        }
        for (id, cylinder) in cylinders.iter_mut().enumerate() {
            cylinder.id = id as u32;
        }
        joints.extend(mounts);
        let tree = KinematicTree::new(links, joints).map_err(|e| RobotError::Cell {
            robots: names_of(&robots),
            message: e.to_string(),
        })?;
        Ok(Self {
            brand: "robots".into(),
            model: names_of(&robots),
            world_frame: world_frame.to_string(),
            world_from_root: Isometry3::identity(),
            tree,
            cylinders,
            cylinder_link,
            parts,
        })
    }

    /// The robots of the model, each with its share of links, joints and cylinders.
    pub fn parts(&self) -> &[RobotPart] {
        &self.parts
    }

    /// The robot (by index in [`Self::parts`]) a cylinder belongs to.
    pub fn part_of_cylinder(&self, cylinder: usize) -> usize {
        self.parts
            .iter()
            .position(|p| p.cylinders.contains(&cylinder))
            .unwrap_or(0)
    }

    /// The robot (by index in [`Self::parts`]) a link belongs to; `None` for a cell's world link.
    pub fn part_of_link(&self, link: usize) -> Option<usize> {
        self.parts.iter().position(|p| p.links.contains(&link))
    }

    /// The kinematic tree from the URDF.
    pub fn tree(&self) -> &KinematicTree {
        &self.tree
    }

    /// The cylinders in description order, the order of every output.
    pub fn cylinders(&self) -> &[Cylinder] {
        &self.cylinders
    }

    /// The independent joints a cylinder's pose needs.
    pub fn joints_moving_cylinder(&self, cylinder: usize) -> impl Iterator<Item = &str> + '_ {
        self.tree.joints_moving_link(self.cylinder_link[cylinder])
    }

    /// All joints unknown.
    pub fn unknown_positions(&self) -> JointPositions {
        JointPositions::unknown(&self.tree)
    }

    /// Sets joint positions by name, in any order and any subset, as a JointState carries them.
    /// All or nothing: if any entry is rejected, `positions` is left as it was.
    pub fn set_positions<'a>(
        &self,
        positions: &mut JointPositions,
        named: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<Vec<JointWarning>, JointValueError> {
        let mut updated = positions.clone();
        let mut warnings = Vec::new();
        for (name, value) in named {
            warnings.extend(updated.set(&self.tree, name, value)?);
        }
        *positions = updated;
        Ok(warnings)
    }

    /// Places every link and cylinder in the world frame, reusing `placement`'s buffers.
    pub fn place_into(&self, positions: &JointPositions, placement: &mut Placement) {
        self.tree.link_poses_into(
            &self.world_from_root,
            positions,
            &mut placement.world_from_link,
        );
        placement.world_from_cylinder.clear();
        placement.world_from_cylinder.extend(
            self.cylinders
                .iter()
                .zip(&self.cylinder_link)
                .map(|(c, &link)| {
                    placement.world_from_link[link].map(|w| w * c.link_from_cylinder)
                }),
        );
    }

    /// [`Self::place_into`] into new buffers.
    pub fn place(&self, positions: &JointPositions) -> Placement {
        let mut placement = Placement::default();
        self.place_into(positions, &mut placement);
        placement
    }
}

/// The robots' names, as a list in words.
fn names_of(robots: &[(String, RobotModel)]) -> String {
    robots
        .iter()
        .map(|(name, _)| name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A text file of the robot's, with the path in the error.
fn read_text(path: &Path) -> Result<String, RobotError> {
    std::fs::read_to_string(path).map_err(|error| RobotError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// One conservative cylinder per URDF collision element, in link and element order: primitives
/// by their exact enclosing cylinder, meshes along their principal axis grown by `mesh_padding`.
pub fn derive_description(
    urdf: &UrdfRobot,
    packages: &PackageMap,
    mesh_padding: f64,
) -> Result<RobotDescription, RobotError> {
    let base_dir = urdf.path.parent().unwrap_or(Path::new("."));
    let mut per_link: HashMap<&str, usize> = HashMap::new();
    for collision in &urdf.collisions {
        *per_link.entry(collision.link.as_str()).or_default() += 1;
    }
    let mut seen_in_link: HashMap<&str, usize> = HashMap::new();
    let mut names = std::collections::HashSet::new();
    let mut cylinders = Vec::with_capacity(urdf.collisions.len());
    for collision in &urdf.collisions {
        let index_in_link = seen_in_link.entry(collision.link.as_str()).or_default();
        let enclosing = match &collision.geometry {
            CollisionGeometry::Mesh { uri, scale } => {
                let mesh_error = |message: String| RobotError::MeshUri {
                    urdf: urdf.path.clone(),
                    link: collision.link.clone(),
                    uri: uri.clone(),
                    message,
                };
                let path = packages.resolve(uri, base_dir).map_err(mesh_error)?;
                let vertices = crate::mesh::read_vertices(&path).map_err(|e| RobotError::Mesh {
                    urdf: urdf.path.clone(),
                    link: collision.link.clone(),
                    path: path.clone(),
                    message: e.message,
                })?;
                let scaled: Vec<_> = vertices
                    .iter()
                    .map(|v| v.coords.component_mul(scale).into())
                    .collect();
                // Mesh files hold float32: allow for their rounding so that the cylinder also holds
                // the values the file's author meant.
                let largest = scaled
                    .iter()
                    .map(|p: &nalgebra::Point3<f64>| p.coords.amax())
                    .fold(0.0, f64::max);
                let f32_rounding = largest * f64::from(f32::EPSILON);
                enclosing_points(&scaled, mesh_padding + f32_rounding)
                    .ok_or_else(|| mesh_error("the mesh has no vertices".into()))?
            }
            CollisionGeometry::Primitive(shape) => enclosing_primitive(shape),
        };
        let base = match (&collision.name, per_link[collision.link.as_str()]) {
            (Some(name), _) if !name.is_empty() => name.clone(),
            (_, 1) => collision.link.clone(),
            _ => format!("{}_{}", collision.link, index_in_link),
        };
        *index_in_link += 1;
        let mut name = base.clone();
        let mut suffix = 1;
        while !names.insert(name.clone()) {
            name = format!("{base}_{suffix}");
            suffix += 1;
        }
        cylinders.push(Cylinder {
            id: cylinders.len() as u32,
            name,
            link: collision.link.clone(),
            radius: enclosing.radius,
            half_height: enclosing.half_height,
            link_from_cylinder: collision.link_from_geometry * enclosing.geometry_from_cylinder,
        });
    }
    if cylinders.is_empty() {
        return Err(RobotError::Urdf {
            path: urdf.path.clone(),
            message: "no link has a <collision> element to derive cylinders from".into(),
        });
    }
    Ok(RobotDescription {
        brand: String::new(),
        model: urdf.name.clone(),
        root_frame: urdf.tree.root_link().to_string(),
        cylinders,
    })
}
