//! Joint positions in: one joint state checked and taken all or nothing, and the positions kept by
//! the times they were given, for placing the robot at a depth cloud's stamp.

use std::collections::HashSet;

use crate::robot::{JointKind, JointPositions, JointValueError, RobotModel};

use super::timed::{Missing, TimedSamples};

/// One joint state as a sensor message carries it: parallel arrays, positions in rad or m.
/// Velocities and efforts are not used; they are checked only for their lengths (empty, or one
/// per name).
#[derive(Clone, Copy, Debug)]
pub struct JointInput<'a> {
    /// Joint names.
    pub names: &'a [String],
    /// One position per name, rad or m.
    pub positions: &'a [f64],
    /// Empty, or one per name.
    pub velocities: &'a [f64],
    /// Empty, or one per name.
    pub efforts: &'a [f64],
    /// The joint state's stamp (its header's), ns since the epoch.
    pub stamp_ns: i64,
}

/// Why a joint state was not used at all.
#[derive(Debug, PartialEq)]
pub enum Rejection {
    /// Arrays of different lengths, or too many names.
    Lengths(String),
    /// A value the robot model refuses (NaN or infinite).
    Joint(JointValueError),
    /// A joint named twice.
    Duplicate(String),
    /// None of the names is a movable joint of the robot (another robot's joint states).
    NoKnownJoint(Vec<String>),
    /// Stamped this long before the newest joint state of one of its joints, s: a publisher
    /// restarted, or a clock replayed, while the newer one is still in force.
    Older(f64),
}

/// Joint states naming more joints than this are dropped: checking them must stay cheap.
const MAX_JOINT_NAMES: usize = 10_000;
/// Names listed in a log line at most.
const NAMES_TOLD: usize = 10;

/// The first few names, and how many more: a log line stays short whatever a message holds.
pub fn name_list(names: &[String]) -> String {
    let mut text = names
        .iter()
        .take(NAMES_TOLD)
        .map(String::as_str)
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > NAMES_TOLD {
        text.push_str(&format!(" and {} more", names.len() - NAMES_TOLD));
    }
    text
}

impl Rejection {
    /// The kind of problem, for throttling each kind on its own.
    pub fn kind(&self) -> &'static str {
        match self {
            Rejection::Lengths(_) => "joint_states_lengths",
            Rejection::Joint(_) => "joint_states_bad_value",
            Rejection::Duplicate(_) => "joint_states_duplicate",
            Rejection::NoKnownJoint(_) => "joint_states_no_known_joint",
            Rejection::Older(_) => "joint_states_older",
        }
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::Lengths(what) => write!(f, "{what}"),
            Rejection::Joint(e) => write!(f, "{e}"),
            Rejection::Duplicate(joint) => write!(f, "joint '{joint}' is given twice"),
            Rejection::Older(seconds) => write!(
                f,
                "its stamp is {seconds:.6} s before the newest joint state of its joints (a \
                restarted publisher, or a replayed clock?): older ones are dropped until \
                node.joint_state_timeout passes with no newer one"
            ),
            Rejection::NoKnownJoint(names) => write!(
                f,
                "none of its joints is a joint of the robot: {}",
                name_list(names)
            ),
        }
    }
}

/// What a joint state that was used still had wrong.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Accepted {
    /// Names that are not movable joints of the robot (other robots' joints, fixed joints).
    pub ignored: Vec<String>,
    /// Values taken with a remark (outside limits, a mimic joint's value not used).
    pub warnings: Vec<String>,
}

/// Checks what a joint state must have whatever robot it is for: one value per name (velocities
/// and efforts may be empty), not too many names, no name twice.
pub(super) fn check(input: &JointInput) -> Result<(), Rejection> {
    let names = input.names.len();
    if names > MAX_JOINT_NAMES {
        return Err(Rejection::Lengths(format!(
            "{names} names, more than the {MAX_JOINT_NAMES} a joint state may carry"
        )));
    }
    let length_error =
        |field: &str, n: usize| Rejection::Lengths(format!("{n} {field} values for {names} names"));
    if input.positions.len() != names {
        return Err(length_error("position", input.positions.len()));
    }
    for (field, values) in [("velocity", input.velocities), ("effort", input.efforts)] {
        if !values.is_empty() && values.len() != names {
            return Err(length_error(field, values.len()));
        }
    }
    let mut seen = HashSet::with_capacity(names);
    match input.names.iter().find(|name| !seen.insert(name.as_str())) {
        Some(twice) => Err(Rejection::Duplicate(twice.clone())),
        None => Ok(()),
    }
}

/// Sets the joints `input` names into `positions`, all or nothing.
pub(super) fn apply(
    robot: &RobotModel,
    positions: &mut JointPositions,
    input: &JointInput,
) -> Result<Accepted, Rejection> {
    check(input)?;
    let names = input.names.len();
    let mut accepted = Accepted::default();
    let mut known = Vec::with_capacity(names);
    for (name, &value) in input.names.iter().zip(input.positions) {
        let movable = robot
            .tree()
            .joint_index(name)
            .is_some_and(|j| robot.tree().joints()[j].kind != JointKind::Fixed);
        if movable {
            known.push((name.as_str(), value));
        } else {
            accepted.ignored.push(name.clone());
        }
    }
    if known.is_empty() {
        return Err(Rejection::NoKnownJoint(accepted.ignored));
    }
    match robot.set_positions(positions, known) {
        Ok(warnings) => {
            accepted.warnings = warnings.iter().map(|w| w.to_string()).collect();
            Ok(accepted)
        }
        Err(e) => Err(Rejection::Joint(e)),
    }
}

/// Joint positions by the stamps of the joint states that gave them, for placing the robot at a
/// cloud's stamp (the self filter). Bounded: the last 10 s, at most 10,000 entries.
#[derive(Debug)]
pub struct JointHistory(TimedSamples<JointPositions>);

impl Default for JointHistory {
    fn default() -> Self {
        Self(TimedSamples::new(10_000_000_000, 10_000))
    }
}

impl JointHistory {
    /// Adds the positions in force from `stamp_ns` on.
    pub fn push(&mut self, stamp_ns: i64, positions: JointPositions) {
        self.0.push(stamp_ns, positions);
    }

    /// The positions at `time_ns`: interpolated between the joint states around it, or the
    /// nearest one within `tolerance_ns`.
    pub fn at(&self, time_ns: i64, tolerance_ns: i64) -> Result<JointPositions, Missing> {
        self.0
            .at(time_ns, tolerance_ns, |a, b, f| a.interpolate(b, f))
    }
}
