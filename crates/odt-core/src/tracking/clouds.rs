//! Depth clouds into the map: the one map-update policy of ODT. A cloud waits (at most
//! [`CloudPolicy::wait`]) for the transform and the joint positions of its own stamp, is inserted
//! only with them, never with a guess; a newer cloud supersedes one still waiting (the newest
//! wins, the other counted). The node's sensing thread and the replay both drive [`MapUpdater`].

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Instant;

use nalgebra::{Isometry3, Point3};

use crate::map::{CloudFilter, OccupancyMap};
use crate::robot::{JointPositions, RobotModel, SelfFilter};

use super::joints::JointHistory;
use super::timed::Missing;
use super::transforms::{StampedTransform, TransformBuffer, TransformError};
use super::Now;

/// How clouds are taken into the map.
#[derive(Clone, Debug, PartialEq)]
pub struct CloudPolicy {
    /// Rays longer than this are cleared up to it and give no hit, m; `None`: unlimited.
    pub max_range: Option<f64>,
    /// The crop box (world frame) and the downsampling leaf.
    pub filter: CloudFilter,
    /// A transform or joint state this close to a cloud's stamp stands for it, s.
    pub tf_tolerance: f64,
    /// How long a cloud waits for its transform and joint state to arrive, s.
    pub wait: f64,
    /// Larger clouds are dropped.
    pub max_points: u64,
    /// A stamp further than this from the clock is dropped, s.
    pub max_stamp_offset: f64,
    /// A sensor origin that moved further than this between two clouds of a topic is warned
    /// about (the transform is used as given), m.
    pub max_transform_jump: f64,
}

/// A depth cloud as it arrived: decoded only when its turn comes (most clouds of a fast sensor
/// are superseded before).
pub trait DepthCloud {
    /// The sensor's frame.
    fn frame(&self) -> &str;
    /// When it was taken, ns.
    fn stamp_ns(&self) -> i64;
    /// Its points in the sensor frame, m; at most `max_points`, else an error that says why.
    fn points(&self, max_points: u64) -> Result<Vec<Point3<f64>>, String>;
}

/// Where the transforms of a cloud's frame come from.
pub trait TransformSource {
    /// `target_from_source` at `time_ns`, or known within `tolerance_ns` of it.
    fn lookup(
        &self,
        target: &str,
        source: &str,
        time_ns: i64,
        tolerance_ns: i64,
    ) -> Result<Isometry3<f64>, TransformError>;
}

impl TransformSource for TransformBuffer {
    fn lookup(
        &self,
        target: &str,
        source: &str,
        time_ns: i64,
        tolerance_ns: i64,
    ) -> Result<Isometry3<f64>, TransformError> {
        TransformBuffer::lookup(self, target, source, time_ns, tolerance_ns)
    }
}

/// Where the robot's joint positions at a cloud's stamp come from (for the self filter).
pub trait JointSource {
    /// The positions at `time_ns`, or known within `tolerance_ns` of it.
    fn at(&self, time_ns: i64, tolerance_ns: i64) -> Result<JointPositions, Missing>;
}

impl JointSource for JointHistory {
    fn at(&self, time_ns: i64, tolerance_ns: i64) -> Result<JointPositions, Missing> {
        JointHistory::at(self, time_ns, tolerance_ns)
    }
}

impl JointSource for Mutex<JointHistory> {
    fn at(&self, time_ns: i64, tolerance_ns: i64) -> Result<JointPositions, Missing> {
        self.lock()
            .map_or(Err(Missing::Earlier), |h| h.at(time_ns, tolerance_ns))
    }
}

/// Counts and times of the clouds, for /diagnostics and a replay's summary.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CloudStats {
    /// Clouds that arrived, decodable or not.
    pub received: u64,
    /// Superseded by a newer cloud before their turn.
    pub skipped: u64,
    /// Malformed, too large, or stamped far from the clock.
    pub dropped: u64,
    /// Their transform to the world frame was not known in time.
    pub without_transform: u64,
    /// The robot's joint positions at their stamp were not known in time.
    pub without_joint_state: u64,
    /// Clouds inserted into the map.
    pub integrated: u64,
    /// Seconds the last integration took (decode to insertion).
    pub last_integration: f64,
    /// Points of the last cloud that went into the map (after filters).
    pub last_points: usize,
    /// Bad transforms refused, and transform messages that could not be decoded.
    pub bad_transforms: u64,
    /// Rays of integrated clouds whose free cells were skipped (no direction in single
    /// precision: OctoMap's walk never ends on them).
    pub degenerate_rays: u64,
    /// Integrated clouds whose sensor origin moved more than `max_transform_jump` since the
    /// topic's cloud before.
    pub transform_jumps: u64,
}

/// Something to tell about a cloud or a transform: its kind (for throttling) and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct Remark {
    /// The kind, for throttling each kind on its own (`cloud_transform`, `bad_transform`, ...).
    pub kind: &'static str,
    /// What to tell, naming the topic.
    pub text: String,
}

/// Why a cloud was not inserted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SkipReason {
    /// Malformed, too large, stamped far from the clock, or refused by the map.
    Dropped,
    /// Its transform to the world frame is not known.
    WithoutTransform,
    /// The robot's joint positions at its stamp are not known (the self filter needs them).
    WithoutJointState,
}

/// What became of a cloud's turn.
#[derive(Clone, Debug, PartialEq)]
pub enum Integration {
    /// Inserted: this many points after the filters; the cloud arrived at `arrived_ns` (steady).
    Inserted {
        /// Points inserted, after the filters.
        points: usize,
        /// Steady time the cloud arrived, ns.
        arrived_ns: i64,
        /// Rays whose free cells were skipped: no direction in single precision (see
        /// [`crate::map::InsertionReport::degenerate_rays`]).
        degenerate_rays: usize,
        /// Where the sensor was (the rays' origin), world frame, m.
        origin: Point3<f64>,
        /// Something to tell although it was inserted (its sensor jumped).
        remark: Option<Remark>,
    },
    /// Not yet: its transform or joint state may still come.
    Wait,
    /// Not inserted, and why.
    Skipped {
        /// Why.
        reason: SkipReason,
        /// What to tell.
        remark: Remark,
    },
}

/// What a cloud is integrated against: the clock, the transforms, the robot's motion.
pub struct CloudContext<'a> {
    /// The clock a stamp is checked against, ns (the wall clock live, the recording's in a replay).
    pub stamp_clock_ns: i64,
    /// The cloud has waited [`CloudPolicy::wait`]: what is missing now will not come in time.
    pub waited_out: bool,
    /// The transforms to the world frame.
    pub transforms: &'a dyn TransformSource,
    /// The robot's joint positions by time.
    pub joints: &'a dyn JointSource,
}

/// Puts a cloud into a map: in the world frame at the cloud's stamp, the robot at that stamp
/// filtered out, cropped and downsampled, with ray clearing from the sensor origin; never with a
/// guessed transform or pose.
#[derive(Clone, Debug)]
pub struct CloudIntegrator {
    /// How clouds are taken.
    pub policy: CloudPolicy,
    /// The frame the map is in.
    pub world_frame: String,
    /// The robot filtered out of the clouds.
    pub robot: RobotModel,
    /// Points within this distance of the robot's cylinders are the robot, m.
    pub self_filter_padding: f64,
}

impl CloudIntegrator {
    /// One cloud into `map`, or why not (yet). `arrived_ns` is handed back in
    /// [`Integration::Inserted`].
    pub fn integrate(
        &self,
        map: &mut OccupancyMap,
        cloud: &dyn DepthCloud,
        topic: &str,
        arrived_ns: i64,
        context: &CloudContext,
    ) -> Integration {
        let skipped = |reason, kind, text| Integration::Skipped {
            reason,
            remark: Remark { kind, text },
        };
        let policy = &self.policy;
        let stamp = cloud.stamp_ns();
        let offset = stamp.saturating_sub(context.stamp_clock_ns) as f64 * 1e-9;
        if offset.abs() > policy.max_stamp_offset {
            return skipped(SkipReason::Dropped, "cloud_stamp", format!(
                "{topic}: cloud dropped: its stamp is {offset:.3} s from the clock (clouds.max_stamp_offset {} s)",
                policy.max_stamp_offset
            ));
        }
        let tolerance = (policy.tf_tolerance * 1e9) as i64;
        let world_from_sensor =
            match context
                .transforms
                .lookup(&self.world_frame, cloud.frame(), stamp, tolerance)
            {
                Ok(t) => t,
                Err(e) if e.is_future() && !context.waited_out => return Integration::Wait,
                Err(e) => {
                    return skipped(
                        SkipReason::WithoutTransform,
                        "cloud_transform",
                        format!("{topic}: cloud skipped: {e}"),
                    )
                }
            };
        let positions = match context.joints.at(stamp, tolerance) {
            Ok(positions) => positions,
            Err(Missing::Later) if !context.waited_out => return Integration::Wait,
            Err(_) => {
                return skipped(SkipReason::WithoutJointState, "cloud_joints", format!(
                    "{topic}: cloud skipped: no joint state within clouds.tf_tolerance of its stamp to filter the robot out"
                ))
            }
        };
        let points = match cloud.points(policy.max_points) {
            Ok(points) => points,
            Err(e) => {
                return skipped(
                    SkipReason::Dropped,
                    "cloud_bad",
                    format!("{topic}: cloud dropped: {e}"),
                )
            }
        };
        let in_world: Vec<Point3<f64>> = points.iter().map(|p| world_from_sensor * p).collect();
        let kept = policy.filter.apply(in_world);
        let placement = self.robot.place(&positions);
        let filter = SelfFilter::new(&self.robot, &placement, self.self_filter_padding);
        let mut to_insert: Vec<Point3<f32>> = kept.iter().map(|p| p.cast::<f32>()).collect();
        filter.retain_outside(&mut to_insert);
        let origin = world_from_sensor.translation.vector.cast::<f32>();
        match map.insert_point_cloud(&to_insert, Point3::from(origin), policy.max_range) {
            Ok(report) => Integration::Inserted {
                points: to_insert.len(),
                arrived_ns,
                degenerate_rays: report.degenerate_rays,
                origin: Point3::from(world_from_sensor.translation.vector),
                remark: None,
            },
            Err(e) => skipped(
                SkipReason::Dropped,
                "cloud_insert",
                format!("{topic}: cloud dropped: {e}"),
            ),
        }
    }
}

/// Where a topic's last integrated cloud was taken.
struct Taken {
    origin: Point3<f64>,
    stamp_ns: i64,
}

/// A cloud waiting for its transform or joint state.
struct Pending<C> {
    cloud: C,
    topic: String,
    /// Steady time of its arrival, ns.
    arrived_ns: i64,
}

/// The map clouds go into, the transforms they are placed with, the cloud waiting its turn, and
/// the counts: the map-update state machine (waiting, superseded, integrated or skipped).
pub struct MapUpdater<C> {
    integrator: CloudIntegrator,
    map: OccupancyMap,
    transforms: TransformBuffer,
    pending: Option<Pending<C>>,
    stats: CloudStats,
    /// Per topic, its last integrated cloud (the clouds' topics are the configuration's).
    last_taken: HashMap<String, Taken>,
}

impl<C: DepthCloud> MapUpdater<C> {
    /// Clouds go into `map` (a copy of the tracker's, see [`super::Tracker::map_to_build_on`]).
    pub fn new(integrator: CloudIntegrator, map: OccupancyMap) -> Self {
        Self {
            integrator,
            map,
            transforms: TransformBuffer::default(),
            pending: None,
            stats: CloudStats::default(),
            last_taken: HashMap::new(),
        }
    }

    /// The map with every cloud integrated so far.
    pub fn map(&self) -> &OccupancyMap {
        &self.map
    }

    /// The policy clouds are taken with.
    pub fn policy(&self) -> &CloudPolicy {
        &self.integrator.policy
    }

    /// The counts so far.
    pub fn stats(&self) -> CloudStats {
        self.stats
    }

    /// A cloud arrived: it waits for its turn, superseding the one waiting (told in the remark).
    pub fn cloud(&mut self, topic: &str, cloud: C, now: Now) -> Option<Remark> {
        self.stats.received += 1;
        let superseded = self.pending.replace(Pending {
            cloud,
            topic: topic.to_string(),
            arrived_ns: now.steady_ns,
        });
        superseded.map(|old| {
            self.stats.skipped += 1;
            Remark {
                kind: "cloud_superseded",
                text: format!("{}: a cloud superseded by a newer one", old.topic),
            }
        })
    }

    /// A cloud that could not even be decoded.
    pub fn undecodable(&mut self, topic: &str, error: &str) -> Remark {
        self.stats.received += 1;
        self.stats.dropped += 1;
        Remark {
            kind: "cloud_undecodable",
            text: format!("{topic}: a cloud could not be read, dropped: {error}"),
        }
    }

    /// A transform, dynamic or static; a bad one is refused (counted, told).
    pub fn transform(&mut self, transform: &StampedTransform, is_static: bool) -> Option<Remark> {
        let error = self.transforms.insert(transform, is_static).err()?;
        self.stats.bad_transforms += 1;
        let topic = if is_static { "/tf_static" } else { "/tf" };
        Some(Remark {
            kind: "bad_transform",
            text: format!("{topic}: transform ignored: {error}"),
        })
    }

    /// A transform message that could not even be decoded: refused as its transforms would be
    /// (counted with them, told).
    pub fn undecodable_transforms(&mut self, is_static: bool, error: &str) -> Remark {
        self.stats.bad_transforms += 1;
        let topic = if is_static { "/tf_static" } else { "/tf" };
        Remark {
            kind: "bad_transform",
            text: format!("{topic}: a message could not be read, ignored: {error}"),
        }
    }

    /// Forgets every cell (static ones too).
    pub fn clear(&mut self) {
        self.map.reset();
    }

    /// The waiting cloud's turn: inserted when its transform and joint positions are known, kept
    /// waiting while they may still come (until it has waited out, or `last_chance`: no more
    /// messages will come), else skipped. `None` when no cloud waits.
    pub fn integrate(
        &mut self,
        now: Now,
        joints: &dyn JointSource,
        last_chance: bool,
    ) -> Option<Integration> {
        let waiting = self.pending.take()?;
        let started = Instant::now();
        let stamp_ns = waiting.cloud.stamp_ns();
        let waited =
            now.steady_ns.saturating_sub(waiting.arrived_ns) as f64 * 1e-9 > self.policy().wait;
        let mut outcome = self.integrator.integrate(
            &mut self.map,
            &waiting.cloud,
            &waiting.topic,
            waiting.arrived_ns,
            &CloudContext {
                stamp_clock_ns: now.stamp_ns,
                waited_out: waited || last_chance,
                transforms: &self.transforms,
                joints,
            },
        );
        match &mut outcome {
            Integration::Inserted {
                points,
                degenerate_rays,
                origin,
                remark,
                ..
            } => {
                let taken = Taken {
                    origin: *origin,
                    stamp_ns,
                };
                if let Some(before) = self.last_taken.insert(waiting.topic.clone(), taken) {
                    let moved = (*origin - before.origin).norm();
                    let max = self.integrator.policy.max_transform_jump;
                    if moved > max {
                        self.stats.transform_jumps += 1;
                        let apart = stamp_ns.saturating_sub(before.stamp_ns) as f64 * 1e-9;
                        *remark = Some(Remark {
                            kind: "transform_jump",
                            text: format!(
                                "{}: the sensor ('{}') moved {moved:.3} m between two clouds \
                                {apart:.3} s apart, more than clouds.max_transform_jump ({max} m): \
                                the cloud is inserted with its transform as given; check the \
                                transforms to '{}'",
                                waiting.topic,
                                waiting.cloud.frame(),
                                self.integrator.world_frame
                            ),
                        });
                    }
                }
                self.stats.integrated += 1;
                self.stats.degenerate_rays += *degenerate_rays as u64;
                self.stats.last_integration = started.elapsed().as_secs_f64();
                self.stats.last_points = *points;
            }
            Integration::Wait => self.pending = Some(waiting),
            Integration::Skipped { reason, .. } => match reason {
                SkipReason::Dropped => self.stats.dropped += 1,
                SkipReason::WithoutTransform => self.stats.without_transform += 1,
                SkipReason::WithoutJointState => self.stats.without_joint_state += 1,
            },
        }
        Some(outcome)
    }

    /// A snapshot of the map to hand to the tracker (see [`OccupancyMap::snapshot`]).
    pub fn snapshot(&mut self) -> OccupancyMap {
        self.map.snapshot()
    }

    /// Takes back a snapshot the tracker no longer shows (see [`OccupancyMap::reclaim`]).
    pub fn reclaim(&mut self, old: std::sync::Arc<OccupancyMap>) {
        self.map.reclaim(old);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::OccupancyParams;

    struct Cloud {
        frame: &'static str,
        stamp_ns: i64,
    }

    impl DepthCloud for Cloud {
        fn frame(&self) -> &str {
            self.frame
        }
        fn stamp_ns(&self) -> i64 {
            self.stamp_ns
        }
        fn points(&self, _: u64) -> Result<Vec<Point3<f64>>, String> {
            Ok(vec![Point3::new(1.0, 0.0, 0.0), Point3::new(1.0, 0.2, 0.0)])
        }
    }

    const S: i64 = 1_000_000_000;

    /// The shipped arm, its joints at zero from `stamp_ns` on, and an updater on an empty map.
    fn setup(stamp_ns: i64) -> (MapUpdater<Cloud>, JointHistory) {
        let robot = super::super::shipped_arm();
        let mut positions = robot.unknown_positions();
        let joints: Vec<String> = (1..=6).map(|i| format!("joint_{i}")).collect();
        robot
            .set_positions(&mut positions, joints.iter().map(|j| (j.as_str(), 0.0)))
            .unwrap();
        let mut history = JointHistory::default();
        history.push(stamp_ns, positions);
        let integrator = CloudIntegrator {
            policy: CloudPolicy {
                max_range: None,
                filter: CloudFilter {
                    crop: None,
                    leaf: 0.0,
                },
                tf_tolerance: 0.05,
                wait: 0.2,
                max_points: 1000,
                max_stamp_offset: 10.0,
                max_transform_jump: 1.0,
            },
            world_frame: "world".into(),
            robot,
            self_filter_padding: 0.05,
        };
        let map = OccupancyMap::new(0.1, OccupancyParams::default()).unwrap();
        (MapUpdater::new(integrator, map), history)
    }

    fn camera(translation: [f64; 3], rotation: [f64; 4]) -> StampedTransform<'static> {
        StampedTransform {
            parent: "world",
            child: "camera",
            stamp_ns: 0,
            translation,
            rotation,
        }
    }

    #[test]
    fn a_cloud_waits_for_its_transform_and_the_newest_supersedes() {
        let (mut updater, joints) = setup(S);
        let at = |s: f64| Now::at((s * 1e9) as i64);
        let cloud = |frame| Cloud { frame, stamp_ns: S };
        assert!(updater.cloud("/depth", cloud("camera"), at(1.0)).is_none());
        assert_eq!(
            updater.integrate(at(1.01), &joints, false),
            Some(Integration::Wait)
        );
        let superseded = updater.cloud("/depth", cloud("camera"), at(1.02)).unwrap();
        assert!(superseded.text.contains("superseded"), "{superseded:?}");
        // A rotation that is not one is refused and counted; the cloud keeps waiting.
        assert!(updater
            .transform(&camera([5.0, 0.0, 1.0], [0.0, 0.0, 0.0, 2.0]), true)
            .is_some());
        assert_eq!(
            updater.integrate(at(1.03), &joints, false),
            Some(Integration::Wait)
        );
        assert!(updater
            .transform(&camera([5.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]), true)
            .is_none());
        match updater.integrate(at(1.04), &joints, false) {
            Some(Integration::Inserted {
                points, arrived_ns, ..
            }) => {
                assert_eq!(points, 2);
                assert_eq!(arrived_ns, at(1.02).steady_ns);
            }
            other => panic!("{other:?}"),
        }
        assert!(updater.map().has_known_cells());
        assert_eq!(updater.integrate(at(1.05), &joints, false), None);
        let stats = updater.stats();
        assert_eq!(
            (
                stats.received,
                stats.skipped,
                stats.integrated,
                stats.bad_transforms
            ),
            (2, 1, 1, 1)
        );
    }

    #[test]
    fn what_cannot_come_in_time_is_skipped_and_counted() {
        let (mut updater, joints) = setup(S);
        updater.transform(&camera([5.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]), true);
        // An unknown frame: waits, then is skipped once it has waited clouds.wait.
        updater.cloud(
            "/depth",
            Cloud {
                frame: "nowhere",
                stamp_ns: S,
            },
            Now::at(S),
        );
        assert_eq!(
            updater.integrate(Now::at(S + S / 10), &joints, false),
            Some(Integration::Wait)
        );
        match updater.integrate(Now::at(S + S / 2), &joints, false) {
            Some(Integration::Skipped { reason, .. }) => {
                assert_eq!(reason, SkipReason::WithoutTransform)
            }
            other => panic!("{other:?}"),
        }
        // No joint state near its stamp, and none to come: skipped at the last chance.
        updater.cloud(
            "/depth",
            Cloud {
                frame: "camera",
                stamp_ns: 3 * S,
            },
            Now::at(3 * S),
        );
        match updater.integrate(Now::at(3 * S), &joints, true) {
            Some(Integration::Skipped { reason, .. }) => {
                assert_eq!(reason, SkipReason::WithoutJointState)
            }
            other => panic!("{other:?}"),
        }
        // Stamped far from the clock: dropped at once.
        updater.cloud(
            "/depth",
            Cloud {
                frame: "camera",
                stamp_ns: S,
            },
            Now::at(100 * S),
        );
        match updater.integrate(Now::at(100 * S), &joints, false) {
            Some(Integration::Skipped { reason, remark }) => {
                assert_eq!(reason, SkipReason::Dropped);
                assert!(remark.text.contains("max_stamp_offset"), "{}", remark.text);
            }
            other => panic!("{other:?}"),
        }
        let stats = updater.stats();
        assert_eq!(
            (
                stats.without_transform,
                stats.without_joint_state,
                stats.dropped,
                stats.integrated
            ),
            (1, 1, 1, 0)
        );
        assert!(!updater.map().has_known_cells());
    }
}
