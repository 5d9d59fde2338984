//! The application's logic, free of ROS: joint positions in (checked, merged), a distance report
//! out, on the current map snapshot; the counters, the joint history and the map-update policy
//! ([`MapUpdater`]). The node and the replay both drive this one layer, each with its own clock
//! ([`Now`]), so they cannot disagree.

mod clouds;
mod joints;
mod safety;
mod timed;
mod transforms;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use nalgebra::{Isometry3, Point3, Vector3};

use crate::distance::{
    ClassReports, ClosestPair, CylinderDistance, CylinderPairs, DistanceQuery, DistanceReport,
    PairDistance, PairKind, PlacedCylinder, Status,
};
use crate::map::{MapConfig, MapError, OccupancyMap};
use crate::robot::{JointPositions, Placement, RobotError, RobotModel};

pub use clouds::{
    CloudContext, CloudIntegrator, CloudPolicy, CloudStats, DepthCloud, Integration, JointSource,
    MapUpdater, Remark, SkipReason, TransformSource,
};
pub use joints::{name_list, Accepted, JointHistory, JointInput, Rejection};
pub use safety::{
    outranks, LastVerdict, Level, Observation, Obstacle, SafetyMonitor, SafetyPolicy, SafetyState,
    Separation, Situation, Ssm, Thresholds, Verdict,
};
pub use timed::{Missing, TimedSamples};
pub use transforms::{StampedTransform, TransformBuffer, TransformError};

/// The time an event is handled at, from the clock that drives the tracking.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Now {
    /// The clock stamps are compared with, ns since the epoch (the wall clock live, the
    /// recording's in a replay).
    pub stamp_ns: i64,
    /// A clock that never goes back, for waits and ages, ns (monotonic live, the recording's in a
    /// replay).
    pub steady_ns: i64,
}

impl Now {
    /// The same time on both clocks (a recording has only one).
    pub fn at(time_ns: i64) -> Self {
        Self {
            stamp_ns: time_ns,
            steady_ns: time_ns,
        }
    }

    /// Seconds from the steady time `earlier_ns` to now.
    pub fn seconds_since(&self, earlier_ns: i64) -> f64 {
        self.steady_ns.saturating_sub(earlier_ns) as f64 * 1e-9
    }
}

/// The live clock: the wall clock for stamps, a monotonic one for waits and ages.
#[derive(Clone, Copy, Debug)]
pub struct SystemClock {
    start: Instant,
}

impl Default for SystemClock {
    fn default() -> Self {
        Self {
            start: Instant::now(),
        }
    }
}

impl SystemClock {
    /// The time now on both clocks.
    pub fn now(&self) -> Now {
        Now {
            stamp_ns: wall_nanos(),
            steady_ns: i64::try_from(self.start.elapsed().as_nanos()).unwrap_or(i64::MAX),
        }
    }
}

/// The wall clock, ns since the epoch (0 before it, saturated far after it).
pub fn wall_nanos() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// A map the distances are computed on; replaced as a whole, never changed in place.
#[derive(Clone, Debug)]
pub struct MapSnapshot {
    /// The map itself, shared with whoever reads or saves it.
    pub map: Arc<OccupancyMap>,
    /// 1 for the first map, +1 for every change.
    pub revision: u64,
    /// The map holds at least one known cell: a map of nothing known is no map (NO_MAP).
    pub known: bool,
    /// Steady time it became current, ns.
    pub updated_ns: i64,
}

impl MapSnapshot {
    fn new(map: Arc<OccupancyMap>, revision: u64, now: Now) -> Self {
        Self {
            known: map.has_known_cells(),
            map,
            revision,
            updated_ns: now.steady_ns,
        }
    }
}

/// Counts since start-up, for /diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Joint states received, decodable or not.
    pub joint_states_received: u64,
    /// Not used at all: bad arrays, NaN, no joint of the robot, undecodable, older than the
    /// newest.
    pub joint_states_dropped: u64,
    /// Of those dropped, stamped before the newest joint state of one of their joints.
    pub joint_states_older: u64,
    /// Used, but superseded by a newer one before their distances were computed.
    pub joint_states_skipped: u64,
    /// Used with names that are not joints of the robot ignored.
    pub joint_states_with_unknown_names: u64,
    /// Never received: gaps in a publisher's sequence numbers (lost on the way, or overwritten
    /// in a queue before they were read).
    pub joint_states_lost: u64,
    /// Distances published.
    pub distances_published: u64,
    /// Computed but not sent: the publisher refused (a reliable subscriber's window was full).
    pub distances_not_sent: u64,
}

/// The distances of every cylinder at the last known joint positions, on one map snapshot.
#[derive(Clone, Debug)]
pub struct Distances {
    /// The stamp of the joint state they answer, ns.
    pub stamp_ns: i64,
    /// Per cylinder, in the robot description's order.
    pub report: DistanceReport,
    /// Each cylinder where it was (none without a pose).
    pub cylinders: Vec<Option<PlacedCylinder>>,
    /// The revision of the map they were computed on (0: none).
    pub map_revision: u64,
    /// Obstacles farther than this are out of range, m.
    pub margin: f64,
    /// With speed and separation monitoring: the distances to static and to sensed obstacles
    /// apart (`report` is the nearer of each pair).
    pub classes: Option<ClassReports>,
    /// The safety verdict, once judged ([`Tracker::judge`]; none without a safety policy).
    pub verdict: Option<Verdict>,
    /// Per cylinder with partners, its nearest partner of each kind ([`Tracker::set_pairs`]);
    /// empty without pairs.
    pub pairs: Vec<PairDistance>,
    /// Per robot ([`RobotModel::parts`]), the stamp of the joint states its pose combines (the
    /// oldest of its joints' newest), ns; `None` before any.
    pub robot_stamps: Vec<Option<i64>>,
    /// Per robot, why its cylinders have no pose although its joints are known: its joint
    /// states are stale beside the newest robot's (`None`: not stale).
    pub stale: Vec<Option<String>>,
}

/// Start-up failures of the tracker: the robot or the map could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error(transparent)]
    /// The robot could not be loaded.
    Robot(#[from] RobotError),
    #[error(transparent)]
    /// The map could not be loaded.
    Map(#[from] MapError),
}

/// Publishers whose sequence numbers are followed; more (publishers that came and went) restart
/// the count rather than grow without bound.
const MAX_PUBLISHERS: usize = 1024;

/// The robot, its last known joint positions, the map, the query and the counts.
pub struct Tracker {
    robot: RobotModel,
    query: DistanceQuery,
    map_config: MapConfig,
    positions: JointPositions,
    placement: Placement,
    map: MapSnapshot,
    counters: Counters,
    /// The positions by stamp, shared with whoever integrates clouds (the self filter).
    history: Arc<Mutex<JointHistory>>,
    /// Steady time the last joint state was used, ns.
    last_joint_state_ns: Option<i64>,
    /// The stamp of the last joint state used: the stamp of the distances a map change answers.
    last_stamp_ns: Option<i64>,
    /// From the arrival of the last integrated cloud to the distances on the map that holds it, s.
    last_cloud_to_distance: Option<f64>,
    /// The last sequence number seen from each publisher of joint states.
    sequences: HashMap<Vec<u8>, i64>,
    /// Per joint of the robot's tree, the stamp of the newest joint state that set it, ns.
    joint_stamps: Vec<Option<i64>>,
    /// Per joint of the robot's tree, the steady time a joint state last set it, ns.
    joint_arrivals: Vec<Option<i64>>,
    /// A robot of several whose joint states are older than the newest robot's by more than
    /// this has no pose, ns.
    max_stamp_skew_ns: i64,
    /// After this long with only older joint states, their clock is accepted, ns.
    clock_reset_after_ns: i64,
    /// The verdicts, when a safety policy is set.
    safety: Option<SafetyMonitor>,
    /// The cylinder pairs whose distances count (none by default).
    pairs: CylinderPairs,
    /// The joints' rates (rad/s, m/s), from the joint states' velocities or their positions'
    /// differences.
    rates: JointPositions,
    /// The robot a moment ahead of and behind the last known positions, for the cylinders'
    /// velocities.
    ahead: Placement,
    behind: Placement,
}

/// Half the time step of the cylinders' velocities by central differences, s: small against
/// any motion, large against rounding.
const VELOCITY_STEP: f64 = 1e-4;

impl Tracker {
    /// A tracker of `robot` on the map of the configuration, loaded now: a bad file is an error.
    /// Returns the warnings of the map's loading too.
    pub fn load(
        robot: RobotModel,
        map: &MapConfig,
        query: DistanceQuery,
        joint_state_timeout: f64,
        now: Now,
    ) -> Result<(Self, Vec<String>), TrackerError> {
        let (occupancy, reports) = OccupancyMap::from_config(map, &mut |_, _, _| {})?;
        let warnings = reports
            .iter()
            .flat_map(|r| r.warnings.iter().map(|w| w.to_string()))
            .collect();
        let tracker = Self::new(robot, occupancy, map, query, joint_state_timeout, now);
        Ok((tracker, warnings))
    }

    /// A tracker of `robot` on `map` (built from `map_config`). Joint states older than the
    /// newest of their joints are dropped, until `joint_state_timeout` (s) passes with none but
    /// older ones: then their clock is accepted.
    pub fn new(
        robot: RobotModel,
        map: OccupancyMap,
        map_config: &MapConfig,
        query: DistanceQuery,
        joint_state_timeout: f64,
        now: Now,
    ) -> Self {
        Self {
            joint_stamps: vec![None; robot.tree().joints().len()],
            joint_arrivals: vec![None; robot.tree().joints().len()],
            max_stamp_skew_ns: i64::MAX,
            clock_reset_after_ns: (joint_state_timeout * 1e9).clamp(0.0, i64::MAX as f64) as i64,
            positions: robot.unknown_positions(),
            rates: robot.unknown_positions(),
            robot,
            query,
            map_config: map_config.clone(),
            placement: Placement::default(),
            map: MapSnapshot::new(Arc::new(map), 1, now),
            counters: Counters::default(),
            history: Arc::default(),
            last_joint_state_ns: None,
            last_stamp_ns: None,
            last_cloud_to_distance: None,
            sequences: HashMap::new(),
            safety: None,
            pairs: CylinderPairs::default(),
            ahead: Placement::default(),
            behind: Placement::default(),
        }
    }

    /// Every distance from now on comes with the distances of `pairs` (cylinder indices of the
    /// robot's description): each cylinder's nearest partner of each kind.
    pub fn set_pairs(&mut self, pairs: CylinderPairs) {
        self.pairs = pairs;
    }

    /// A robot of several whose joint states are stamped more than `seconds` before the newest
    /// robot's has no pose from now on (nor has one whose joint states arrived more than
    /// `node.joint_state_timeout` before the newest robot's). Unlimited by default.
    pub fn set_max_stamp_skew(&mut self, seconds: f64) {
        self.max_stamp_skew_ns = (seconds * 1e9).clamp(0.0, i64::MAX as f64) as i64;
    }

    /// Takes a joint state of the robots `robots` (by index in [`RobotModel::parts`]: those on
    /// one joint-state topic), whose names are the robots' own, without their prefix in the
    /// model: as [`Self::joint_state`] for the joints of each robot. A name none of them has
    /// is ignored.
    pub fn joint_state_of(
        &mut self,
        robots: &[usize],
        input: &JointInput,
        now: Now,
    ) -> Result<Accepted, Rejection> {
        let prefixes: Vec<String> = robots
            .iter()
            .filter_map(|&r| self.robot.parts().get(r))
            .map(|p| p.prefix())
            .collect();
        if prefixes.iter().all(String::is_empty) {
            return self.joint_state(input, now);
        }
        if let Err(rejection) = joints::check(input) {
            self.counters.joint_states_received += 1;
            self.counters.joint_states_dropped += 1;
            return Err(rejection);
        }
        let repeat = |values: &[f64]| -> Vec<f64> {
            let n = prefixes.len();
            if values.is_empty() {
                Vec::new()
            } else {
                values
                    .iter()
                    .cycle()
                    .take(values.len() * n)
                    .copied()
                    .collect()
            }
        };
        let names: Vec<String> = prefixes
            .iter()
            .flat_map(|p| input.names.iter().map(move |n| format!("{p}{n}")))
            .collect();
        let (positions, velocities, efforts) = (
            repeat(input.positions),
            repeat(input.velocities),
            repeat(input.efforts),
        );
        let expanded = JointInput {
            names: &names,
            positions: &positions,
            velocities: &velocities,
            efforts: &efforts,
            stamp_ns: input.stamp_ns,
        };
        // A name is ignored when every robot of the topic ignored it.
        let unknown = |ignored: &[String]| -> Vec<String> {
            let ignored: std::collections::HashSet<&str> =
                ignored.iter().map(String::as_str).collect();
            input
                .names
                .iter()
                .filter(|n| {
                    prefixes
                        .iter()
                        .all(|p| ignored.contains(format!("{p}{n}").as_str()))
                })
                .cloned()
                .collect()
        };
        match self.joint_state(&expanded, now) {
            Ok(mut accepted) => {
                accepted.ignored = unknown(&accepted.ignored);
                Ok(accepted)
            }
            Err(Rejection::NoKnownJoint(_)) => Err(Rejection::NoKnownJoint(input.names.to_vec())),
            Err(rejection) => Err(rejection),
        }
    }

    /// Every distance from now on comes with a verdict of `policy`.
    pub fn set_safety(&mut self, policy: SafetyPolicy) {
        self.safety = Some(SafetyMonitor::new(policy));
    }

    /// The safety policy, if any.
    pub fn safety(&self) -> Option<&SafetyPolicy> {
        self.safety.as_ref().map(SafetyMonitor::policy)
    }

    /// The robot tracked.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// The map the distances are computed on.
    pub fn map(&self) -> &MapSnapshot {
        &self.map
    }

    /// The counts since start-up.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The joint positions by stamp, for a [`MapUpdater`] on another thread.
    pub fn joint_history(&self) -> Arc<Mutex<JointHistory>> {
        self.history.clone()
    }

    /// Steady time the last joint state was used, ns.
    pub fn last_joint_state_ns(&self) -> Option<i64> {
        self.last_joint_state_ns
    }

    /// From the arrival of the last integrated cloud to the distances on the map that holds it, s.
    pub fn last_cloud_to_distance(&self) -> Option<f64> {
        self.last_cloud_to_distance
    }

    /// The current map counts as made `now` (its age counts from then): a replay's clock starts
    /// with its first event, not where the tracker was made.
    pub fn map_made_at(&mut self, now: Now) {
        self.map.updated_ns = now.steady_ns;
    }

    /// A map of one's own to change (clouds go into it), starting as the current one.
    pub fn map_to_build_on(&self) -> OccupancyMap {
        (*self.map.map).clone()
    }

    /// Makes `map` the current one, a new revision; returns the one it replaces, and the
    /// distances at the last known positions on it when a joint state was ever used (a robot
    /// that stands still sees what arrived).
    pub fn map_changed(
        &mut self,
        map: Arc<OccupancyMap>,
        now: Now,
    ) -> (Arc<OccupancyMap>, Option<Distances>) {
        let revision = self.map.revision + 1;
        let old = std::mem::replace(&mut self.map, MapSnapshot::new(map, revision, now));
        let answer = self.last_stamp_ns.map(|stamp| self.distances_at(stamp));
        (old.map, answer)
    }

    /// The distances on the map holding a cloud that arrived at steady time `arrived_ns` are
    /// out `now`.
    pub fn cloud_answered(&mut self, arrived_ns: i64, now: Now) {
        self.last_cloud_to_distance = Some(now.seconds_since(arrived_ns));
    }

    /// Forgets every cell (static ones too): NO_MAP until the map gets data again. A map change
    /// like any other: the distances at the last joint state, if any.
    pub fn clear_map(&mut self, now: Now) -> Result<Option<Distances>, MapError> {
        let mut map = OccupancyMap::new(self.map_config.resolution, self.map_config.occupancy)?;
        map.set_protect_static(self.map_config.static_cad);
        Ok(self.map_changed(Arc::new(map), now).1)
    }

    /// Takes the positions of one joint state, all or nothing, into the last known positions.
    /// One stamped before the newest joint state of one of its joints is dropped
    /// ([`Rejection::Older`]), unless only such ones came for the joint state timeout: then the
    /// publishers' clock went back for good (a restarted publisher, a replayed clock), it is
    /// accepted, and a warning says so.
    pub fn joint_state(&mut self, input: &JointInput, now: Now) -> Result<Accepted, Rejection> {
        self.counters.joint_states_received += 1;
        let joints: Vec<usize> = input
            .names
            .iter()
            .filter_map(|name| self.robot.tree().joint_index(name))
            .collect();
        let newest = joints
            .iter()
            .filter_map(|&j| self.joint_stamps.get(j).copied().flatten())
            .max();
        let behind = newest.filter(|&n| input.stamp_ns < n);
        let waited = self
            .last_joint_state_ns
            .map_or(i64::MAX, |t| now.steady_ns.saturating_sub(t));
        if let Some(newest) = behind.filter(|_| waited <= self.clock_reset_after_ns) {
            self.counters.joint_states_dropped += 1;
            self.counters.joint_states_older += 1;
            let seconds = newest.saturating_sub(input.stamp_ns) as f64 * 1e-9;
            return Err(Rejection::Older(seconds));
        }
        let before = self.positions.clone();
        let result = joints::apply(&self.robot, &mut self.positions, input);
        match result {
            Ok(mut accepted) => {
                self.update_rates(input, &before, behind.is_some());
                self.last_joint_state_ns = Some(now.steady_ns);
                if !accepted.ignored.is_empty() {
                    self.counters.joint_states_with_unknown_names += 1;
                }
                if let Some(newest) = behind {
                    // Every joint's newest stamp is of the old clock now.
                    self.joint_stamps.fill(None);
                    accepted.warnings.push(format!(
                        "the stamps went back {:.6} s, and for {:.3} s (more than \
                        node.joint_state_timeout) only older joint states came: their clock is \
                        accepted from now on",
                        newest.saturating_sub(input.stamp_ns) as f64 * 1e-9,
                        waited as f64 * 1e-9
                    ));
                }
                for &j in &joints {
                    if let Some(stamp) = self.joint_stamps.get_mut(j) {
                        *stamp = Some(stamp.map_or(input.stamp_ns, |s| s.max(input.stamp_ns)));
                    }
                    if let Some(arrival) = self.joint_arrivals.get_mut(j) {
                        *arrival = Some(now.steady_ns);
                    }
                }
                Ok(accepted)
            }
            Err(rejection) => {
                self.counters.joint_states_dropped += 1;
                Err(rejection)
            }
        }
    }

    /// A joint state that could not even be decoded: counted as received and dropped.
    pub fn undecodable(&mut self) {
        self.counters.joint_states_received += 1;
        self.counters.joint_states_dropped += 1;
    }

    /// The rate of each joint `input` set: its velocity if given, else the difference of its
    /// positions over their stamps; unknown without either (or when the clock was reset).
    fn update_rates(&mut self, input: &JointInput, before: &JointPositions, clock_reset: bool) {
        for (k, name) in input.names.iter().enumerate() {
            let Some(j) = self.robot.tree().joint_index(name) else {
                continue;
            };
            let given = input.velocities.get(k).copied().filter(|v| v.is_finite());
            let rate = match (given, self.joint_stamps.get(j).copied().flatten()) {
                (Some(v), _) => Some(v),
                (None, Some(earlier)) if !clock_reset => {
                    let seconds = input.stamp_ns.saturating_sub(earlier) as f64 * 1e-9;
                    if seconds <= 0.0 {
                        // The same stamp again: the rate stands.
                        continue;
                    }
                    match (before.value(j), self.positions.value(j)) {
                        (Some(p0), Some(p1)) => Some((p1 - p0) / seconds),
                        _ => None,
                    }
                }
                _ => None,
            };
            self.rates.set_value(j, rate);
        }
    }

    /// The `used` joint states applied since the last answer are answered: the last one's
    /// positions stand at `stamp_ns` (into the history, the stamp of the distances); the ones
    /// before it were superseded (skipped). Returns the distances to publish (to judge:
    /// [`Self::judge`]).
    pub fn answer(&mut self, used: u64, stamp_ns: i64) -> Distances {
        self.counters.joint_states_skipped += used.saturating_sub(1);
        if let Ok(mut history) = self.history.lock() {
            history.push(stamp_ns, self.positions.clone());
        }
        self.last_stamp_ns = Some(stamp_ns);
        self.distances_at(stamp_ns)
    }

    /// Counts the messages of `publisher` that never arrived before this one, `sequence`.
    pub fn note_sequence(&mut self, publisher: &[u8], sequence: i64) {
        match self.sequences.get_mut(publisher) {
            Some(last) => {
                // The numbers come from the remote writer: no arithmetic on them may overflow.
                let gap = i128::from(sequence) - i128::from(*last) - 1;
                if gap > 0 {
                    let gap = u64::try_from(gap).unwrap_or(u64::MAX);
                    self.counters.joint_states_lost =
                        self.counters.joint_states_lost.saturating_add(gap);
                }
                *last = (*last).max(sequence);
            }
            None => {
                if self.sequences.len() >= MAX_PUBLISHERS {
                    self.sequences.clear();
                }
                self.sequences.insert(publisher.to_vec(), sequence);
            }
        }
    }

    /// Counts a publication of distances: sent, or refused by the publisher.
    pub fn published(&mut self, sent: bool) {
        if sent {
            self.counters.distances_published += 1;
        } else {
            self.counters.distances_not_sent += 1;
        }
    }

    /// The distances of every cylinder at the last known positions, on the current map (not yet
    /// judged: [`Self::judge`]).
    fn distances_at(&mut self, stamp_ns: i64) -> Distances {
        self.robot.place_into(&self.positions, &mut self.placement);
        let (robot_stamps, stale) = self.robots_in_step();
        for (part, _) in self
            .robot
            .parts()
            .iter()
            .zip(&stale)
            .filter(|(_, s)| s.is_some())
        {
            for c in part.cylinders.clone() {
                self.placement.world_from_cylinder[c] = None;
            }
        }
        let cylinders = PlacedCylinder::place_all(self.robot.cylinders(), &self.placement);
        let by_class = self
            .safety
            .as_ref()
            .is_some_and(|s| s.policy().ssm.is_some());
        let (report, classes) = if !self.map.known {
            (DistanceReport::no_map(&cylinders), None)
        } else if by_class {
            let (nearest, classes) = self.query.run_by_class(&self.map.map, &cylinders);
            (nearest, Some(classes))
        } else {
            (self.query.run(&self.map.map, &cylinders), None)
        };
        let pairs = self.pairs.nearest(&cylinders, self.query.margin);
        Distances {
            stamp_ns,
            report,
            pairs,
            cylinders,
            map_revision: self.map.revision,
            margin: self.query.margin,
            classes,
            verdict: None,
            robot_stamps,
            stale,
        }
    }

    /// Per robot, the stamp its pose combines (the oldest of its joints' newest stamps) and,
    /// with several robots, why it is stale: stamped more than the skew allowed before the
    /// newest robot, or its joint states arrived more than the joint state timeout before the
    /// newest robot's.
    fn robots_in_step(&self) -> (Vec<Option<i64>>, Vec<Option<String>>) {
        let oldest = |times: &[Option<i64>], joints: std::ops::Range<usize>| {
            times
                .get(joints)
                .and_then(|t| t.iter().flatten().copied().min())
        };
        let parts = self.robot.parts();
        let stamps: Vec<Option<i64>> = parts
            .iter()
            .map(|p| oldest(&self.joint_stamps, p.joints.clone()))
            .collect();
        let arrivals: Vec<Option<i64>> = parts
            .iter()
            .map(|p| oldest(&self.joint_arrivals, p.joints.clone()))
            .collect();
        let newest_stamp = stamps.iter().flatten().max().copied();
        let newest_arrival = arrivals.iter().flatten().max().copied();
        let stale = parts
            .iter()
            .enumerate()
            .map(|(r, part)| {
                let (Some(stamp), Some(newest)) = (stamps[r], newest_stamp) else {
                    return None;
                };
                let behind = newest.saturating_sub(stamp);
                if behind > self.max_stamp_skew_ns {
                    return Some(format!(
                        "robot '{}': its joint states are stamped {:.3} s before the newest \
                        robot's, more than robots.max_stamp_skew",
                        part.name,
                        behind as f64 * 1e-9
                    ));
                }
                let waited = newest_arrival
                    .zip(arrivals[r])
                    .map_or(0, |(n, a)| n.saturating_sub(a));
                (waited > self.clock_reset_after_ns).then(|| {
                    format!(
                        "robot '{}': no joint state for {:.3} s while other robots' came, more \
                        than node.joint_state_timeout",
                        part.name,
                        waited as f64 * 1e-9
                    )
                })
            })
            .collect();
        (stamps, stale)
    }

    /// The verdict of `distances` (the last ones answered: at the current positions) at `now`,
    /// into them; none without a safety policy. Apart from [`Self::answer`] so that the node
    /// publishes the distances before it judges them.
    pub fn judge(&mut self, distances: &mut Distances, now: Now) {
        distances.verdict = self.verdict(distances, now);
    }

    /// The verdict of `distances` at `now`.
    fn verdict(&mut self, distances: &Distances, now: Now) -> Option<Verdict> {
        let ssm = self.safety.as_ref()?.policy().ssm.is_some();
        if ssm {
            let ahead = self.positions.advanced(&self.rates, VELOCITY_STEP);
            let behind = self.positions.advanced(&self.rates, -VELOCITY_STEP);
            self.robot.place_into(&ahead, &mut self.ahead);
            self.robot.place_into(&behind, &mut self.behind);
        }
        // With speeds: per robot, a bound of the speed of any point of its cylinders (none while
        // one of them has none), for the robot pairs out of range; only where some are.
        let out_of_range = distances
            .pairs
            .iter()
            .any(|p| p.kind == PairKind::Robot && p.other.is_none());
        let fastest: Vec<Option<f64>> = if ssm && out_of_range {
            let anywhere = CylinderDistance {
                status: Status::OutOfRange,
                distance: f64::INFINITY,
                in_collision: false,
                closest: None,
            };
            self.robot
                .parts()
                .iter()
                .map(|part| {
                    part.cylinders
                        .clone()
                        .map(|c| self.speed(c, &anywhere))
                        .try_fold(0.0, |fastest: f64, speed| speed.map(|s| fastest.max(s)))
                })
                .collect()
        } else {
            Vec::new()
        };
        let observations: Vec<(&str, Vec<Observation>)> = self
            .robot
            .cylinders()
            .iter()
            .enumerate()
            .map(|(c, cylinder)| {
                let distance = &distances.report.cylinders[c];
                let placed = !matches!(distance.status, Status::NoPose | Status::NoMap);
                let observations = match &distances.classes {
                    // A class the map has no cell of is nowhere: nothing to observe.
                    Some(classes) if ssm && placed => [
                        (Obstacle::Static, &classes.structure),
                        (Obstacle::Sensed, &classes.sensed),
                    ]
                    .into_iter()
                    .filter_map(|(obstacle, report)| {
                        let report = report.as_ref()?;
                        Some(self.observation(c, obstacle, &report.cylinders[c]))
                    })
                    .collect(),
                    // Constant thresholds need no speed.
                    _ => vec![Observation {
                        obstacle: Obstacle::Any,
                        distance: *distance,
                        approach_speed: None,
                        obstacle_speed: None,
                    }],
                };
                let mut observations = observations;
                // The nearest cylinder of another robot is an obstacle that moves.
                let robot = distances
                    .pairs
                    .iter()
                    .find(|p| p.cylinder == c && p.kind == PairKind::Robot);
                observations.extend(robot.map(|pair| self.robot_observation(pair, ssm, &fastest)));
                (cylinder.name.as_str(), observations)
            })
            .collect();
        let no_pose: Vec<String> = distances
            .report
            .cylinders
            .iter()
            .enumerate()
            .map(|(c, d)| match d.status {
                Status::NoPose => {
                    let missing: Vec<&str> = self
                        .robot
                        .joints_moving_cylinder(c)
                        .filter(|j| self.positions.get(self.robot.tree(), j).is_none())
                        .collect();
                    let stale = distances.stale.get(self.robot.part_of_cylinder(c));
                    match (missing.is_empty(), stale.cloned().flatten()) {
                        (false, _) => format!("joints never received: {}", missing.join(", ")),
                        (true, Some(stale)) => stale,
                        (true, None) => String::new(),
                    }
                }
                _ => String::new(),
            })
            .collect();
        let situation = Situation {
            stamp_ns: distances.stamp_ns,
            joint_state_age: (now.stamp_ns.saturating_sub(distances.stamp_ns) as f64 * 1e-9)
                .max(0.0),
            map_age: now.seconds_since(self.map.updated_ns),
            cylinders: &observations,
            no_pose: &no_pose,
        };
        let monitor = self.safety.as_mut()?;
        Some(monitor.assess(&situation, now.steady_ns))
    }

    /// One cylinder's distance to one class, with its approach speed when the rates allow (the
    /// placements ahead and behind are current).
    fn observation(
        &self,
        cylinder: usize,
        obstacle: Obstacle,
        distance: &CylinderDistance,
    ) -> Observation {
        Observation {
            obstacle,
            distance: *distance,
            approach_speed: self.speed(cylinder, distance),
            obstacle_speed: None,
        }
    }

    /// A cylinder's nearest of another robot as an obstacle; with `speeds`, the approach speed
    /// of each towards the other (out of range: the fastest of the other robots, `fastest`
    /// per robot).
    fn robot_observation(
        &self,
        pair: &PairDistance,
        speeds: bool,
        fastest: &[Option<f64>],
    ) -> Observation {
        let as_seen = |points: Option<(Point3<f64>, Point3<f64>)>| CylinderDistance {
            status: pair.status,
            distance: pair.distance,
            in_collision: pair.in_collision,
            closest: points.map(|(cylinder_point, obstacle_point)| ClosestPair {
                cylinder_point,
                obstacle_point,
                voxel_center: obstacle_point,
                voxel_size: 0.0,
            }),
        };
        let distance = as_seen(pair.points);
        let (approach_speed, obstacle_speed) = if speeds {
            let mine = self.robot.part_of_cylinder(pair.cylinder);
            let theirs = match pair.other {
                Some(other) => self.speed(other, &as_seen(pair.points.map(|(p, q)| (q, p)))),
                None => fastest
                    .iter()
                    .enumerate()
                    .filter(|&(robot, _)| robot != mine)
                    .try_fold(0.0, |bound: f64, (_, speed)| speed.map(|s| bound.max(s))),
            };
            (self.speed(pair.cylinder, &distance), theirs)
        } else {
            (None, None)
        };
        Observation {
            obstacle: Obstacle::Robot,
            distance,
            approach_speed,
            obstacle_speed,
        }
    }

    /// The speed of a cylinder's closest point towards its obstacle (out of range: a bound of
    /// the speed of any of its points), when the rates allow (the placements ahead and behind are
    /// current), m/s.
    fn speed(&self, cylinder: usize, distance: &CylinderDistance) -> Option<f64> {
        let pose = |placement: &Placement| {
            placement
                .world_from_cylinder
                .get(cylinder)
                .copied()
                .flatten()
        };
        match (pose(&self.placement), pose(&self.ahead), pose(&self.behind)) {
            (Some(now), Some(ahead), Some(behind)) => Some(approach_speed(
                &now,
                &ahead,
                &behind,
                self.robot.cylinders()[cylinder].radius,
                self.robot.cylinders()[cylinder].half_height,
                distance,
            )),
            _ => None,
        }
    }

    /// How many cylinders have no pose at the last known positions (joints never received).
    pub fn cylinders_without_pose(&self) -> usize {
        self.placement
            .world_from_cylinder
            .iter()
            .filter(|p| p.is_none())
            .count()
    }
}

/// The speed of a cylinder's closest point towards its obstacle (clamped at 0; in contact, its
/// whole speed), with the cylinder at `now` and [`VELOCITY_STEP`] ahead and behind; out of range,
/// a bound of the speed of any point of the cylinder. m/s.
fn approach_speed(
    now: &Isometry3<f64>,
    ahead: &Isometry3<f64>,
    behind: &Isometry3<f64>,
    radius: f64,
    half_height: f64,
    distance: &CylinderDistance,
) -> f64 {
    let velocity = |local: &nalgebra::Point3<f64>| -> Vector3<f64> {
        (ahead * local - behind * local) / (2.0 * VELOCITY_STEP)
    };
    match &distance.closest {
        Some(pair) => {
            let local = now.inverse_transform_point(&pair.cylinder_point);
            let v = velocity(&local);
            let towards = pair.obstacle_point - pair.cylinder_point;
            let length = towards.norm();
            if distance.in_collision || length < 1e-12 {
                v.norm()
            } else {
                v.dot(&towards).max(0.0) / length
            }
        }
        None => {
            // Velocity is affine over a rigid body: a point of the cylinder moves at most as fast
            // as the faster end of its axis plus the radius times the angular speed.
            let spin = (ahead.rotation * behind.rotation.inverse()).angle() / (2.0 * VELOCITY_STEP);
            let ends = [half_height, -half_height]
                .map(|z| velocity(&nalgebra::Point3::new(0.0, 0.0, z)).norm());
            ends[0].max(ends[1]) + radius * spin
        }
    }
}

/// The shipped KR210 arm, for the tests of the tracking.
#[cfg(test)]
fn shipped_arm() -> RobotModel {
    let robots = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/kr210");
    RobotModel::load(&crate::robot::RobotConfig {
        urdf: Some(robots.join("kr210.urdf")),
        description: Some(robots.join("kr210.xml")),
        packages: crate::robot::PackageMap::default(),
        mesh_padding: 0.0,
        world_frame: "world".into(),
        world_from_root: nalgebra::Isometry3::identity(),
    })
    .unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::OccupancyParams;

    const S: i64 = 1_000_000_000;

    /// The shipped arm on an empty map; older joint states dropped for 0.5 s.
    fn tracker() -> Tracker {
        let robot = shipped_arm();
        let config = MapConfig {
            resolution: 0.1,
            occupancy: OccupancyParams::default(),
            static_cad: false,
            file: None,
            cad_models: Vec::new(),
            self_filter_padding: 0.0,
        };
        let map = OccupancyMap::new(config.resolution, config.occupancy).unwrap();
        let query = DistanceQuery {
            margin: 0.5,
            method: Default::default(),
        };
        Tracker::new(robot, map, &config, query, 0.5, Now::at(0))
    }

    /// A joint state of `names` at `value`, stamped `stamp_ns`, handled at steady `at_ns`.
    fn send(
        tracker: &mut Tracker,
        names: &[&str],
        value: f64,
        stamp_ns: i64,
        at_ns: i64,
    ) -> Result<Accepted, Rejection> {
        let names: Vec<String> = names.iter().map(|n| n.to_string()).collect();
        let positions = vec![value; names.len()];
        let input = JointInput {
            names: &names,
            positions: &positions,
            velocities: &[],
            efforts: &[],
            stamp_ns,
        };
        tracker.joint_state(&input, Now::at(at_ns))
    }

    #[test]
    fn older_joint_states_are_dropped_until_only_they_came_for_the_timeout() {
        let mut tracker = tracker();
        let all = [
            "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
        ];
        assert!(send(&mut tracker, &all, 0.0, 100 * S, 0).is_ok());
        // The same stamp again, and a newer one: taken.
        assert!(send(&mut tracker, &all, 0.0, 100 * S, S / 100).is_ok());
        assert!(send(&mut tracker, &all, 0.1, 101 * S, S / 50).is_ok());
        // A restarted publisher's clock: older, dropped and counted while the newer is in force.
        let older = send(&mut tracker, &all, 0.2, 50 * S, S / 10);
        assert_eq!(older.unwrap_err(), Rejection::Older(51.0));
        assert_eq!(tracker.counters().joint_states_older, 1);
        assert_eq!(tracker.counters().joint_states_dropped, 1);
        // Only older ones for up to the timeout: still dropped (the positions stay).
        assert!(send(&mut tracker, &all, 0.2, 50 * S + 1, S / 50 + S / 2).is_err());
        assert_eq!(tracker.counters().joint_states_older, 2);
        // Past it: the new clock is accepted, said so, and its own order holds from then on.
        let accepted = send(&mut tracker, &all, 0.2, 51 * S, S / 50 + S / 2 + 1).unwrap();
        assert!(
            accepted
                .warnings
                .iter()
                .any(|w| w.contains("accepted from now on")),
            "{:?}",
            accepted.warnings
        );
        assert!(send(&mut tracker, &all, 0.3, 52 * S, S).is_ok());
        assert!(send(&mut tracker, &all, 0.3, 51 * S, S + 1).is_err());
        assert_eq!(tracker.counters().joint_states_older, 3);
    }

    /// Two shipped arms, `left` at the origin and `right` `apart` m along x facing it, every pair
    /// of the two counted; on a map of one far cell, a skew of 0.1 s and a timeout of 0.5 s.
    fn cell(apart: f64) -> Tracker {
        let mut right = shipped_arm();
        right.world_from_root = Isometry3::new(
            Vector3::new(apart, 0.0, 0.0),
            Vector3::new(0.0, 0.0, std::f64::consts::PI),
        );
        let robot = RobotModel::combine(
            "world",
            vec![("left".into(), shipped_arm()), ("right".into(), right)],
        )
        .unwrap();
        let pairs = robot.pairings(&Default::default()).unwrap();
        let counted = pairs
            .iter()
            .filter(|p| p.kind == crate::robot::PairKind::Robot)
            .map(|p| (p.cylinders.0, p.cylinders.1, p.kind));
        let mut tracker = tracker();
        // One cell far from both: a map (not NO_MAP) with nothing within the margin.
        let mut map = OccupancyMap::new(0.1, OccupancyParams::default()).unwrap();
        map.insert_point_hits(&[nalgebra::Point3::new(20.0, 20.0, 20.0)], true);
        let config = tracker.map_config.clone();
        tracker = Tracker::new(robot, map, &config, tracker.query, 0.5, Now::at(0));
        tracker.set_pairs(CylinderPairs::new(
            tracker.robot().cylinders().len(),
            counted,
        ));
        tracker.set_max_stamp_skew(0.1);
        tracker
    }

    const ARM: [&str; 6] = [
        "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
    ];

    /// A joint state of `robots` (by index), all joints of the arm at 0, stamped `stamp_ns`,
    /// handled at steady `at_ns`.
    fn send_to(tracker: &mut Tracker, robots: &[usize], stamp_ns: i64, at_ns: i64) -> Accepted {
        let names: Vec<String> = ARM.iter().map(|n| n.to_string()).collect();
        let input = JointInput {
            names: &names,
            positions: &[0.0; 6],
            velocities: &[],
            efforts: &[],
            stamp_ns,
        };
        tracker
            .joint_state_of(robots, &input, Now::at(at_ns))
            .unwrap()
    }

    #[test]
    fn each_robot_takes_its_own_joints_and_is_stale_beyond_the_skew_or_the_timeout() {
        let mut tracker = cell(6.0);
        let parts = tracker.robot().parts().to_vec();
        assert_eq!(parts.len(), 2);
        let (left, right) = (parts[0].cylinders.clone(), parts[1].cylinders.clone());
        assert!(tracker.robot().cylinders()[right.start]
            .name
            .starts_with("right/"));
        // Only the left arm's joints: the right one has no pose, its pairs neither.
        send_to(&mut tracker, &[0], 10 * S, 0);
        let distances = tracker.answer(1, 10 * S);
        assert_eq!(distances.robot_stamps, [Some(10 * S), None]);
        let status = |d: &Distances, c: usize| d.report.cylinders[c].status;
        assert!(left
            .clone()
            .all(|c| status(&distances, c) == Status::OutOfRange));
        // (Its base, fixed to its root, stands where it was put.)
        let moving = |c: &usize| tracker.robot().joints_moving_cylinder(*c).next().is_some();
        assert!(right
            .clone()
            .filter(moving)
            .all(|c| status(&distances, c) == Status::NoPose));
        assert!(right.clone().any(|c| !moving(&c)));
        // The left arm's nearest of the right one is not known: NO_POSE, not a guess.
        let of_left: Vec<_> = distances
            .pairs
            .iter()
            .filter(|p| left.contains(&p.cylinder))
            .collect();
        assert_eq!(of_left.len(), left.len());
        assert!(of_left.iter().all(|p| p.status == Status::NoPose));
        // Both, within the skew: every pair of the two is measured; the arms face each other
        // 6 m apart, beyond the margin.
        send_to(&mut tracker, &[1], 10 * S - S / 20, S / 100);
        let distances = tracker.answer(1, 10 * S - S / 20);
        assert!(distances.stale.iter().all(Option::is_none));
        assert!(right
            .clone()
            .all(|c| status(&distances, c) == Status::OutOfRange));
        assert!(distances
            .pairs
            .iter()
            .all(|p| p.status == Status::OutOfRange && p.kind == crate::robot::PairKind::Robot));
        assert_eq!(distances.pairs.len(), left.len() + right.len());
        // The left arm runs 0.2 s ahead: the right one is stale, said why.
        send_to(&mut tracker, &[0], 10 * S + S / 5, S / 50);
        let distances = tracker.answer(1, 10 * S + S / 5);
        let why = distances.stale[1].clone().unwrap();
        assert!(
            why.contains("robot 'right'") && why.contains("robots.max_stamp_skew"),
            "{why}"
        );
        assert!(distances.stale[0].is_none());
        assert!(right
            .clone()
            .all(|c| status(&distances, c) == Status::NoPose));
        assert!(left
            .clone()
            .all(|c| status(&distances, c) == Status::OutOfRange));
        // One message for both (one topic): both current again.
        send_to(&mut tracker, &[0, 1], 10 * S + S / 4, S / 40);
        let distances = tracker.answer(1, 10 * S + S / 4);
        assert!(distances.stale.iter().all(Option::is_none));
        // Stamps in step, but the right arm's came 0.6 s before the left's: stale by the timeout.
        send_to(&mut tracker, &[1], 11 * S, S);
        send_to(&mut tracker, &[0], 11 * S, S + 6 * S / 10);
        let distances = tracker.answer(1, 11 * S);
        let why = distances.stale[1].clone().unwrap();
        assert!(why.contains("node.joint_state_timeout"), "{why}");
    }

    #[test]
    fn the_verdict_counts_the_other_robot_as_an_obstacle() {
        let mut tracker = cell(2.6);
        let cylinders = tracker.robot().cylinders().len();
        tracker.set_safety(SafetyPolicy {
            thresholds: vec![
                Thresholds {
                    warning: 0.3,
                    stop: 0.1
                };
                cylinders
            ],
            ssm: None,
            hysteresis: 0.0,
            hold_time: 0.0,
            joint_state_timeout: 0.5,
            max_map_age: None,
            watchdog: 1.0,
            margin: 0.5,
        });
        let names: Vec<String> = ARM.iter().map(|n| n.to_string()).collect();
        let bent = [0.1, 0.05, 0.6, 0.2, 0.8, 0.0];
        for (robot, positions) in [(0, &bent), (1, &[0.0; 6])] {
            let input = JointInput {
                names: &names,
                positions,
                velocities: &[],
                efforts: &[],
                stamp_ns: S,
            };
            tracker
                .joint_state_of(&[robot], &input, Now::at(0))
                .unwrap();
        }
        let mut distances = tracker.answer(1, S);
        tracker.judge(&mut distances, Now::at(0));
        // The left forearm reaches the right flange; nothing of the map is near either.
        let verdict = distances.verdict.unwrap();
        assert_eq!(verdict.state, SafetyState::ProtectiveStop, "{verdict:?}");
        assert_eq!(verdict.obstacle, Some(Obstacle::Robot));
        assert_eq!(verdict.distance, 0.0);
        let decider = &tracker.robot().cylinders()[verdict.cylinder.unwrap()].name;
        assert!(
            ["left/forearm", "right/flange"].contains(&decider.as_str()),
            "{decider}"
        );
    }

    #[test]
    fn a_topic_of_several_robots_ignores_only_names_none_of_them_has() {
        let mut tracker = cell(6.0);
        let names: Vec<String> = ["joint_1", "gripper"]
            .iter()
            .map(|n| n.to_string())
            .collect();
        let input = JointInput {
            names: &names,
            positions: &[0.1, 0.2],
            velocities: &[],
            efforts: &[],
            stamp_ns: S,
        };
        let accepted = tracker.joint_state_of(&[0, 1], &input, Now::at(0)).unwrap();
        assert_eq!(accepted.ignored, ["gripper"]);
        let tree = tracker.robot().tree();
        for joint in ["left/joint_1", "right/joint_1"] {
            assert_eq!(tracker.positions.get(tree, joint), Some(0.1));
        }
        // A name given twice is refused as given, not as the robots' copies.
        let twice: Vec<String> = ["joint_1", "joint_1"]
            .iter()
            .map(|n| n.to_string())
            .collect();
        let input = JointInput {
            names: &twice,
            ..input
        };
        let refused = tracker
            .joint_state_of(&[0, 1], &input, Now::at(1))
            .unwrap_err();
        assert_eq!(refused, Rejection::Duplicate("joint_1".into()));
        let none: Vec<String> = vec!["gripper".into()];
        let input = JointInput {
            names: &none,
            positions: &[0.0],
            ..input
        };
        let refused = tracker
            .joint_state_of(&[1], &input, Now::at(2))
            .unwrap_err();
        assert_eq!(refused, Rejection::NoKnownJoint(vec!["gripper".into()]));
    }

    #[test]
    fn publishers_of_different_joints_do_not_order_each_other() {
        let mut tracker = tracker();
        assert!(send(&mut tracker, &["joint_1", "joint_2"], 0.0, 10 * S, 0).is_ok());
        // Another publisher's joints, on a clock 1 s behind: not older than any of *its* joints.
        assert!(send(&mut tracker, &["joint_3", "joint_4"], 0.0, 9 * S, 1).is_ok());
        // A message naming both sets is ordered against the newest of them.
        assert!(send(&mut tracker, &["joint_2", "joint_3"], 0.0, 9 * S + 1, 2).is_err());
        assert!(send(&mut tracker, &["joint_2", "joint_3"], 0.0, 10 * S, 3).is_ok());
        assert_eq!(tracker.counters().joint_states_older, 1);
    }
}
