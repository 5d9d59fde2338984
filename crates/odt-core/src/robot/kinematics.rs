//! The kinematic tree: links joined by joints, and forward kinematics from joint positions.
//!
//! The tree does not know where it came from; `urdf.rs` is the adapter that builds it from a URDF.

use std::collections::HashMap;
use std::fmt;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

/// How a joint moves its child link relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// No motion: the child keeps the joint frame; takes no position.
    Fixed,
    /// Rotation about the axis, limited to [lower, upper] rad.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis, limited to [lower, upper] m.
    Prismatic,
}

/// Position limits of a joint: rad for rotations, m for translations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// The lowest position, rad or m.
    pub lower: f64,
    /// The highest position, rad or m.
    pub upper: f64,
}

/// A joint whose position follows another's: `position = multiplier * leader + offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mimic {
    /// The name of the joint followed.
    pub leader: String,
    /// Scales the leader's position.
    pub multiplier: f64,
    /// Added after scaling, rad or m.
    pub offset: f64,
}

/// A joint as a source describes it, by link names.
#[derive(Clone, Debug)]
pub struct JointDefinition {
    /// Unique among the tree's joints; what joint states call it.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// The link it hangs on.
    pub parent_link: String,
    /// The link it moves.
    pub child_link: String,
    /// The joint frame in the parent link frame (the URDF `<origin>`).
    pub parent_from_joint: Isometry3<f64>,
    /// The motion axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// The position range (revolute and prismatic joints); `None`: unlimited.
    pub limits: Option<JointLimits>,
    /// The joint it follows, if its position is another's.
    pub mimic: Option<Mimic>,
}

/// A structural defect of a tree: a loop, two roots, a dangling name.
#[derive(Debug, Error, PartialEq)]
pub enum TreeError {
    /// Two links have this name.
    #[error("two links are named '{0}'")]
    DuplicateLink(String),
    /// Two joints have this name.
    #[error("two joints are named '{0}'")]
    DuplicateJoint(String),
    /// A joint names a parent or child link that is not in the tree.
    #[error("joint '{joint}': {role} link '{link}' does not exist")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// `"parent"` or `"child"`.
        role: &'static str,
        /// The missing link's name.
        link: String,
    },
    /// A link is the child of two joints.
    #[error("link '{link}' is the child of two joints, '{first}' and '{second}' (a loop: a tree has one parent per link)")]
    TwoParents {
        /// The link.
        link: String,
        /// The joint found first with it as child.
        first: String,
        /// The second such joint.
        second: String,
    },
    /// Every link has a parent joint, so none is the root.
    #[error("the links form a loop: every link has a parent, so there is no root")]
    NoRoot,
    /// More than one link has no parent joint; holds their names.
    #[error("the tree has {} roots ({}); a robot has exactly one", .0.len(), .0.join(", "))]
    ManyRoots(Vec<String>),
    /// These links cannot be reached from the root: they lie on, or hang from, a loop of joints.
    #[error("links {0:?} are not reachable from the root (a loop)")]
    Unreachable(Vec<String>),
    /// A joint mimics a joint that is not in the tree.
    #[error("joint '{joint}' mimics joint '{leader}', which does not exist")]
    UnknownMimicLeader {
        /// The mimicking joint.
        joint: String,
        /// The missing leader's name.
        leader: String,
    },
    /// A joint mimics a fixed joint, which has no position to follow.
    #[error("joint '{joint}' mimics the fixed joint '{leader}'")]
    FixedMimicLeader {
        /// The mimicking joint.
        joint: String,
        /// The fixed leader.
        leader: String,
    },
    /// Following the mimics from this joint never reaches a joint with its own position.
    #[error("mimic joints form a cycle through '{0}'")]
    MimicCycle(String),
}

/// Where a moving joint takes its position from: its own value, or a leader's through a linear map.
#[derive(Clone, Copy, Debug)]
struct PositionSource {
    joint: usize,
    multiplier: f64,
    offset: f64,
}

/// Links and joints of one robot, checked to form a tree, in an order that computes parents first.
#[derive(Clone, Debug)]
pub struct KinematicTree {
    links: Vec<String>,
    joints: Vec<JointDefinition>,
    link_index: HashMap<String, usize>,
    joint_index: HashMap<String, usize>,
    root: usize,
    /// Joints in breadth-first order from the root: a joint's parent link is placed before it.
    joint_order: Vec<usize>,
    joint_parent: Vec<usize>,
    joint_child: Vec<usize>,
    /// For every joint, where its position comes from (itself unless it mimics).
    position_source: Vec<PositionSource>,
    /// For every link, the joints between it and the root.
    link_ancestor_joints: Vec<Vec<usize>>,
}

impl KinematicTree {
    /// Checks that the joints join the links into one tree and resolves mimic chains.
    pub fn new(links: Vec<String>, joints: Vec<JointDefinition>) -> Result<Self, TreeError> {
        let mut link_index = HashMap::new();
        for (i, link) in links.iter().enumerate() {
            if link_index.insert(link.clone(), i).is_some() {
                return Err(TreeError::DuplicateLink(link.clone()));
            }
        }
        let mut joint_index = HashMap::new();
        let mut joint_parent = Vec::with_capacity(joints.len());
        let mut joint_child = Vec::with_capacity(joints.len());
        let mut parent_joint_of_link: Vec<Option<usize>> = vec![None; links.len()];
        for (j, joint) in joints.iter().enumerate() {
            if joint_index.insert(joint.name.clone(), j).is_some() {
                return Err(TreeError::DuplicateJoint(joint.name.clone()));
            }
            let find = |role: &'static str, link: &str| {
                link_index
                    .get(link)
                    .copied()
                    .ok_or_else(|| TreeError::UnknownLink {
                        joint: joint.name.clone(),
                        role,
                        link: link.to_string(),
                    })
            };
            let parent = find("parent", &joint.parent_link)?;
            let child = find("child", &joint.child_link)?;
            if let Some(first) = parent_joint_of_link[child] {
                return Err(TreeError::TwoParents {
                    link: joint.child_link.clone(),
                    first: joints[first].name.clone(),
                    second: joint.name.clone(),
                });
            }
            parent_joint_of_link[child] = Some(j);
            joint_parent.push(parent);
            joint_child.push(child);
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| parent_joint_of_link[l].is_none())
            .collect();
        let root = match roots.as_slice() {
            [] => return Err(TreeError::NoRoot),
            [root] => *root,
            many => {
                return Err(TreeError::ManyRoots(
                    many.iter().map(|&l| links[l].clone()).collect(),
                ))
            }
        };

        let mut children_joints: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (j, &parent) in joint_parent.iter().enumerate() {
            children_joints[parent].push(j);
        }
        let mut joint_order = Vec::with_capacity(joints.len());
        let mut link_ancestor_joints: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        let mut reached = vec![false; links.len()];
        reached[root] = true;
        let mut frontier = vec![root];
        while let Some(link) = frontier.pop() {
            for &j in &children_joints[link] {
                let child = joint_child[j];
                let mut ancestors = link_ancestor_joints[link].clone();
                ancestors.push(j);
                link_ancestor_joints[child] = ancestors;
                reached[child] = true;
                joint_order.push(j);
                frontier.push(child);
            }
        }
        if joint_order.len() != joints.len() {
            let unreachable = (0..links.len())
                .filter(|&l| !reached[l])
                .map(|l| links[l].clone())
                .collect();
            return Err(TreeError::Unreachable(unreachable));
        }

        let position_source = resolve_mimics(&joints, &joint_index)?;
        Ok(Self {
            links,
            joints,
            link_index,
            joint_index,
            root,
            joint_order,
            joint_parent,
            joint_child,
            position_source,
            link_ancestor_joints,
        })
    }

    /// The link names, in the order given; a link's index is its place here.
    pub fn links(&self) -> &[String] {
        &self.links
    }

    /// The joints, in the order given; a joint's index is its place here.
    pub fn joints(&self) -> &[JointDefinition] {
        &self.joints
    }

    /// The one link without a parent joint.
    pub fn root_link(&self) -> &str {
        &self.links[self.root]
    }

    /// The index of the link named `name` in [`Self::links`].
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_index.get(name).copied()
    }

    /// The index of the joint named `name` in [`Self::joints`].
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_index.get(name).copied()
    }

    /// The joints whose own values move the robot: not fixed and not mimicking another.
    pub fn independent_joints(&self) -> impl Iterator<Item = &JointDefinition> {
        self.joints
            .iter()
            .filter(|j| j.kind != JointKind::Fixed && j.mimic.is_none())
    }

    /// The independent joints whose values a pose of `link` needs: the ones between it and the root.
    pub fn joints_moving_link(&self, link: usize) -> impl Iterator<Item = &str> + '_ {
        let mut needed: Vec<usize> = self.link_ancestor_joints[link]
            .iter()
            .filter(|&&j| self.joints[j].kind != JointKind::Fixed)
            .map(|&j| self.position_source[j].joint)
            .collect();
        needed.sort_unstable();
        needed.dedup();
        needed
            .into_iter()
            .map(move |j| self.joints[j].name.as_str())
    }

    /// Every link's pose in the world frame, given the root's; `None` for a link behind a joint
    /// whose position is unknown.
    pub fn link_poses_into(
        &self,
        world_from_root: &Isometry3<f64>,
        positions: &JointPositions,
        world_from_link: &mut Vec<Option<Isometry3<f64>>>,
    ) {
        world_from_link.clear();
        world_from_link.resize(self.links.len(), None);
        world_from_link[self.root] = Some(*world_from_root);
        for &j in &self.joint_order {
            let Some(world_from_parent) = world_from_link[self.joint_parent[j]] else {
                continue;
            };
            let joint = &self.joints[j];
            let parent_from_child = match joint.kind {
                JointKind::Fixed => Some(joint.parent_from_joint),
                kind => self
                    .position(positions, j)
                    .map(|q| joint.parent_from_joint * joint_motion(kind, &joint.axis, q)),
            };
            world_from_link[self.joint_child[j]] = parent_from_child.map(|p| world_from_parent * p);
        }
    }

    /// The position of a moving joint: its own value, or its leader's through the mimic map.
    fn position(&self, positions: &JointPositions, joint: usize) -> Option<f64> {
        let source = self.position_source[joint];
        positions.values[source.joint].map(|v| source.multiplier * v + source.offset)
    }
}

/// The child-from-joint-frame motion of a moving joint at position `q` (rad or m).
fn joint_motion(kind: JointKind, axis: &Unit<Vector3<f64>>, q: f64) -> Isometry3<f64> {
    match kind {
        JointKind::Fixed => Isometry3::identity(),
        JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(axis, q),
        ),
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(axis.into_inner() * q),
            UnitQuaternion::identity(),
        ),
    }
}

/// Follows every mimic chain to the joint whose value it takes, composing the linear maps.
fn resolve_mimics(
    joints: &[JointDefinition],
    joint_index: &HashMap<String, usize>,
) -> Result<Vec<PositionSource>, TreeError> {
    let mut sources = Vec::with_capacity(joints.len());
    for (j, joint) in joints.iter().enumerate() {
        let mut source = PositionSource {
            joint: j,
            multiplier: 1.0,
            offset: 0.0,
        };
        let mut steps = 0;
        while let Some(mimic) = &joints[source.joint].mimic {
            let leader =
                *joint_index
                    .get(&mimic.leader)
                    .ok_or_else(|| TreeError::UnknownMimicLeader {
                        joint: joints[source.joint].name.clone(),
                        leader: mimic.leader.clone(),
                    })?;
            if joints[leader].kind == JointKind::Fixed {
                return Err(TreeError::FixedMimicLeader {
                    joint: joints[source.joint].name.clone(),
                    leader: mimic.leader.clone(),
                });
            }
            // position = m1 * (m2 * leader + o2) + o1
            source = PositionSource {
                joint: leader,
                multiplier: source.multiplier * mimic.multiplier,
                offset: source.multiplier * mimic.offset + source.offset,
            };
            steps += 1;
            if steps > joints.len() {
                return Err(TreeError::MimicCycle(joint.name.clone()));
            }
        }
        sources.push(source);
    }
    Ok(sources)
}

/// Positions of a tree's joints (rad or m), each unknown until it is given.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPositions {
    values: Vec<Option<f64>>,
}

/// Something worth telling about a joint value that was still taken (or, for a mimic, passed over).
#[derive(Clone, Debug, PartialEq)]
pub enum JointWarning {
    /// The value is outside the joint's limits; it is taken as given, not clamped.
    OutsideLimits {
        /// The joint.
        joint: String,
        /// The value given, rad or m.
        value: f64,
        /// The joint's limits.
        limits: JointLimits,
    },
    /// A mimic joint's value is computed from its leader; the given one is not used.
    MimicIgnored {
        /// The mimic joint given a value.
        joint: String,
        /// The joint it follows.
        leader: String,
    },
}

impl fmt::Display for JointWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JointWarning::OutsideLimits {
                joint,
                value,
                limits,
            } => write!(
                f,
                "joint '{joint}': value {value} is outside its limits [{}, {}]",
                limits.lower, limits.upper
            ),
            JointWarning::MimicIgnored { joint, leader } => write!(
                f,
                "joint '{joint}' mimics '{leader}': its position is computed from '{leader}', the given value is not used"
            ),
        }
    }
}

impl JointPositions {
    /// Every joint of `tree` unknown.
    pub fn unknown(tree: &KinematicTree) -> Self {
        Self {
            values: vec![None; tree.joints.len()],
        }
    }

    /// Sets one joint by name. Rejects unknown names and non-finite values; a value outside the
    /// limits is taken and reported.
    pub fn set(
        &mut self,
        tree: &KinematicTree,
        name: &str,
        value: f64,
    ) -> Result<Option<JointWarning>, JointValueError> {
        let j = tree
            .joint_index(name)
            .ok_or_else(|| JointValueError::UnknownJoint(name.to_string()))?;
        if !value.is_finite() {
            return Err(JointValueError::NotFinite {
                joint: name.to_string(),
                value,
            });
        }
        let joint = &tree.joints[j];
        if let Some(mimic) = &joint.mimic {
            return Ok(Some(JointWarning::MimicIgnored {
                joint: name.to_string(),
                leader: mimic.leader.clone(),
            }));
        }
        if joint.kind == JointKind::Fixed {
            return Err(JointValueError::Fixed(name.to_string()));
        }
        self.values[j] = Some(value);
        Ok(joint
            .limits
            .filter(|l| value < l.lower || value > l.upper)
            .map(|limits| JointWarning::OutsideLimits {
                joint: name.to_string(),
                value,
                limits,
            }))
    }

    /// The value given for a joint, if any.
    pub fn get(&self, tree: &KinematicTree, name: &str) -> Option<f64> {
        tree.joint_index(name).and_then(|j| self.values[j])
    }

    /// The value of the tree's joint `joint` (its index), if given.
    pub fn value(&self, joint: usize) -> Option<f64> {
        self.values.get(joint).copied().flatten()
    }

    /// Sets the tree's joint `joint` (its index) to `value`, unchecked: for rates (rad/s, m/s),
    /// which share the positions' layout but not their limits.
    pub fn set_value(&mut self, joint: usize, value: Option<f64>) {
        if let Some(slot) = self.values.get_mut(joint) {
            *slot = value;
        }
    }

    /// The positions after `seconds` at `rates` (same layout), joint by joint; a joint whose
    /// position or rate is unknown is unknown.
    pub fn advanced(&self, rates: &Self, seconds: f64) -> Self {
        Self {
            values: self
                .values
                .iter()
                .zip(&rates.values)
                .map(|(p, r)| Some((*p)? + (*r)? * seconds))
                .collect(),
        }
    }

    /// The positions `fraction` (0..1) of the way from `self` to `later`, joint by joint; a joint
    /// known in only one of them is unknown (a guess would place the robot where it may not be).
    pub fn interpolate(&self, later: &Self, fraction: f64) -> Self {
        Self {
            values: self
                .values
                .iter()
                .zip(&later.values)
                .map(|(a, b)| match (a, b) {
                    (Some(a), Some(b)) => Some(a + (b - a) * fraction),
                    _ => None,
                })
                .collect(),
        }
    }
}

/// A joint value that cannot be taken.
#[derive(Debug, Error, PartialEq)]
pub enum JointValueError {
    /// No joint of the tree has this name.
    #[error("joint '{0}' is not in the robot")]
    UnknownJoint(String),
    /// The value is NaN or infinite.
    #[error("joint '{joint}': position {value} is not a finite number")]
    NotFinite {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
    /// The joint is fixed: it takes no position.
    #[error("joint '{0}' is fixed: it takes no position")]
    Fixed(String),
}
