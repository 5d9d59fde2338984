//! Live depth clouds into the map, on a thread of their own: a joint state's distance never waits
//! for a cloud. The thread owns the map being built; after each cloud it hands the node loop an
//! immutable copy, which the loop swaps in whole. Clouds that come faster than they are integrated
//! are conflated (the newest wins, the others counted), and a cloud is inserted only with the
//! transform and the joint positions of its own stamp, never a guess.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::stream::{self, StreamExt};
use futures::FutureExt;
use nalgebra::Point3;
use ros2_client::dds::{Publisher, Subscription};

use crate::config::{CloudConfig, Config};
use crate::map::OccupancyMap;
use crate::robot::{JointPositions, RobotModel, SelfFilter};

use super::cloud;
use super::msg::{wall_nanos, Header, PointCloud2, PointField, TFMessage, Time};
use super::tf::TfBuffer;
use super::timed::Missing;
use super::tracker::JointHistory;

/// What the node loop tells the sensing thread.
pub enum Command {
    /// Forget every cell; later updates carry this generation.
    Clear { generation: u64 },
}

/// A new map for the loop.
pub struct MapUpdate {
    pub map: Arc<OccupancyMap>,
    /// The loop's clear count when the map was made: an update from before a clear is stale.
    pub generation: u64,
    /// When the cloud in it arrived.
    pub cloud_arrived: Instant,
}

/// Counts and times for /diagnostics, shared with the loop.
#[derive(Clone, Copy, Debug, Default)]
pub struct CloudStats {
    pub received: u64,
    /// Superseded by a newer cloud before their turn.
    pub skipped: u64,
    /// Malformed, too large, or stamped far from the node's clock.
    pub dropped: u64,
    /// Their transform to the world frame was not known in time.
    pub without_transform: u64,
    /// The robot's joint positions at their stamp were not known in time.
    pub without_joint_state: u64,
    pub integrated: u64,
    /// Seconds the last integration took (decode to snapshot).
    pub last_integration: f64,
    /// Points of the last cloud that went into the map (after filters).
    pub last_points: usize,
    /// Bad transforms on /tf and /tf_static.
    pub bad_transforms: u64,
}

/// The subscriptions and the publisher the sensing thread works with, made by the node.
pub struct Endpoints {
    pub clouds: Vec<(String, Subscription<PointCloud2>)>,
    pub tf: Subscription<TFMessage>,
    pub tf_static: Subscription<TFMessage>,
    pub occupied_voxels: Publisher<PointCloud2>,
}

/// What the sensing thread needs besides its endpoints.
pub struct Sensing {
    pub integrator: CloudIntegrator,
    pub map: OccupancyMap,
    pub joints: Arc<Mutex<JointHistory>>,
    pub stats: Arc<Mutex<CloudStats>>,
    pub updates: smol::channel::Sender<MapUpdate>,
    /// Maps the loop no longer shows, back for their memory (and to be freed here, not there).
    pub recycled: smol::channel::Receiver<Arc<OccupancyMap>>,
    pub commands: smol::channel::Receiver<Command>,
    /// Warnings for the node's log (the loop tells them, throttled).
    pub warnings: smol::channel::Sender<(&'static str, String)>,
}

/// A cloud waiting for its transform or joint state.
struct Pending {
    cloud: PointCloud2,
    topic: String,
    arrived: Instant,
}

impl Sensing {
    fn warn(&self, kind: &'static str, text: String) {
        let _ = self.warnings.try_send((kind, text));
    }

    fn count(&self, change: impl FnOnce(&mut CloudStats)) {
        if let Ok(mut stats) = self.stats.lock() {
            change(&mut stats);
        }
    }

    /// Runs until the loop's end of the command channel closes.
    pub fn run(mut self, endpoints: Endpoints) {
        // Integrating a cloud keeps a core busy for a hundred milliseconds and more. A niced thread
        // still holds its core for a whole time slice (milliseconds) against a woken distances'
        // thread placed behind it; an idle-policy one gives way at once. Its insertion workers
        // inherit the policy.
        if let Err(e) = thread_priority::set_thread_priority_and_policy(
            thread_priority::thread_native_id(),
            thread_priority::ThreadPriority::Min,
            thread_priority::ThreadSchedulePolicy::Normal(
                thread_priority::NormalThreadSchedulePolicy::Idle,
            ),
        ) {
            self.warn(
                "sched_idle",
                format!(
                    "clouds: could not give the sensing thread the idle scheduling policy: {e:?}"
                ),
            );
        }
        let Endpoints {
            clouds,
            tf,
            tf_static,
            occupied_voxels,
        } = endpoints;
        let mut tf_buffer = TfBuffer::default();
        let mut generation = 0;
        let mut pending: Option<Pending> = None;
        let mut last_voxels: Option<Instant> = None;
        let mut voxels_due = false;
        let voxel_period = (self.integrator.config.occupied_voxels_rate > 0.0).then(|| {
            Duration::from_secs_f64((1.0 / self.integrator.config.occupied_voxels_rate).min(1e6))
        });
        smol::block_on(async {
            let mut cloud_stream = stream::select_all(clouds.iter().map(|(topic, sub)| {
                sub.async_stream()
                    .map(move |sample| (topic.clone(), sample))
                    .boxed()
            }));
            let mut tf_stream = std::pin::pin!(tf.async_stream());
            let mut static_stream = std::pin::pin!(tf_static.async_stream());
            let mut tick = smol::Timer::interval(Duration::from_millis(10));
            loop {
                let mut integrate_now = false;
                futures::select! {
                    sample = cloud_stream.select_next_some() => {
                        let (topic, sample) = sample;
                        self.count(|s| s.received += 1);
                        match sample {
                            Ok((cloud, _)) => {
                                if pending.take().is_some() {
                                    self.count(|s| s.skipped += 1);
                                }
                                // Conflate: whatever else waits on the topics, the newest wins.
                                let mut newest = (topic, cloud);
                                for (topic, sub) in &clouds {
                                    while let Ok(Some((cloud, _))) = sub.take() {
                                        self.count(|s| { s.received += 1; s.skipped += 1 });
                                        newest = (topic.clone(), cloud);
                                    }
                                }
                                pending = Some(Pending { cloud: newest.1, topic: newest.0, arrived: Instant::now() });
                                integrate_now = true;
                            }
                            Err(e) => {
                                self.count(|s| s.dropped += 1);
                                self.warn("cloud_undecodable", format!("{topic}: a cloud could not be read, dropped: {e}"));
                            }
                        }
                    }
                    message = tf_stream.select_next_some() => {
                        if let Ok((message, _)) = message {
                            self.add_transforms(&mut tf_buffer, &message, false);
                            integrate_now = pending.is_some();
                        }
                    }
                    message = static_stream.select_next_some() => {
                        if let Ok((message, _)) = message {
                            self.add_transforms(&mut tf_buffer, &message, true);
                            integrate_now = pending.is_some();
                        }
                    }
                    command = self.commands.recv().fuse() => match command {
                        Ok(Command::Clear { generation: g }) => {
                            generation = g;
                            self.map.reset();
                            voxels_due = true;
                        }
                        Err(_) => break,
                    },
                    _ = tick.next().fuse() => integrate_now = pending.is_some(),
                }
                if integrate_now {
                    if let Some(waiting) = pending.take() {
                        match self.integrate(&waiting, &tf_buffer) {
                            Integration::Inserted { .. } => {
                                voxels_due = true;
                                let update = MapUpdate {
                                    map: Arc::new(self.snapshot()),
                                    generation,
                                    cloud_arrived: waiting.arrived,
                                };
                                // The loop takes the newest; an older one not yet taken goes.
                                let _ = self.updates.force_send(update);
                            }
                            // Not yet: tried again when more transforms or joint states came.
                            Integration::Wait => pending = Some(waiting),
                            Integration::Skipped(_) => {}
                        }
                    }
                }
                if voxels_due
                    && voxel_period.is_some_and(|p| last_voxels.is_none_or(|t| t.elapsed() >= p))
                {
                    voxels_due = false;
                    last_voxels = Some(Instant::now());
                    let message = voxel_cloud(&self.map, &self.integrator.world_frame);
                    if let Err(e) = occupied_voxels.publish(message) {
                        self.warn(
                            "occupied_voxels",
                            format!("occupied_voxels: could not publish: {e}"),
                        );
                    }
                }
            }
        });
    }

    /// A copy of the map, made in the memory of a map the loop gave back where there is one.
    fn snapshot(&self) -> OccupancyMap {
        let mut spare = None;
        while let Ok(old) = self.recycled.try_recv() {
            // Still shared (a save in flight): dropped when that ends; else reused once.
            if let Ok(map) = Arc::try_unwrap(old) {
                spare = Some(map);
            }
        }
        match spare {
            Some(mut copy) => {
                copy.clone_from(&self.map);
                copy
            }
            None => self.map.clone(),
        }
    }

    fn add_transforms(&self, buffer: &mut TfBuffer, message: &TFMessage, is_static: bool) {
        for transform in &message.transforms {
            if let Err(e) = buffer.insert(transform, is_static) {
                self.count(|s| s.bad_transforms += 1);
                let topic = if is_static { "/tf_static" } else { "/tf" };
                self.warn("bad_transform", format!("{topic}: transform ignored: {e}"));
            }
        }
    }

    /// One cloud into the map, or why not (yet), counted and told.
    fn integrate(&mut self, waiting: &Pending, tf: &TfBuffer) -> Integration {
        let started = Instant::now();
        let waited_out = waiting.arrived.elapsed().as_secs_f64() > self.integrator.config.wait;
        let joints = &self.joints;
        let outcome = self.integrator.integrate(
            &mut self.map,
            &waiting.cloud,
            &waiting.topic,
            &CloudContext {
                now_ns: wall_nanos(),
                waited_out,
                tf,
                joints: &|stamp, tolerance| {
                    joints
                        .lock()
                        .map_or(Err(Missing::Earlier), |h| h.at(stamp, tolerance))
                },
            },
        );
        match &outcome {
            Integration::Inserted { points } => {
                let seconds = started.elapsed().as_secs_f64();
                self.count(|s| {
                    s.integrated += 1;
                    s.last_integration = seconds;
                    s.last_points = *points;
                });
            }
            Integration::Wait => {}
            Integration::Skipped(skip) => {
                self.count(|s| match skip.reason {
                    SkipReason::Dropped => s.dropped += 1,
                    SkipReason::WithoutTransform => s.without_transform += 1,
                    SkipReason::WithoutJointState => s.without_joint_state += 1,
                });
                self.warn(skip.kind, skip.message.clone());
            }
        }
        outcome
    }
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

/// A cloud not inserted: why, the kind of warning (for throttling) and its text.
#[derive(Clone, Debug)]
pub struct Skipped {
    pub reason: SkipReason,
    pub kind: &'static str,
    pub message: String,
}

/// What became of a cloud.
#[derive(Clone, Debug)]
pub enum Integration {
    /// Inserted; this many points after the filters.
    Inserted {
        points: usize,
    },
    /// Not yet: its transform or joint state may still come.
    Wait,
    Skipped(Skipped),
}

/// The joint positions at a stamp (ns), within a tolerance (ns).
pub type JointsAt<'a> = dyn Fn(i64, i64) -> Result<JointPositions, Missing> + 'a;

/// What a cloud is integrated against: the clock, the transforms, the robot's motion.
pub struct CloudContext<'a> {
    /// The clock stamps are checked against (the wall clock live, the recording's in a replay).
    pub now_ns: i64,
    /// The cloud has waited `clouds.wait`: what is missing now will not come in time.
    pub waited_out: bool,
    pub tf: &'a TfBuffer,
    pub joints: &'a JointsAt<'a>,
}

/// Puts a cloud into a map as the node does: in the world frame at the cloud's stamp, the robot
/// at that stamp filtered out, cropped and downsampled, with ray clearing from the sensor origin;
/// never with a guessed transform or pose. Shared by the sensing thread and the replay.
#[derive(Clone, Debug)]
pub struct CloudIntegrator {
    pub config: CloudConfig,
    pub world_frame: String,
    pub robot: RobotModel,
    pub self_filter_padding: f64,
}

impl CloudIntegrator {
    /// The integrator of a configuration, for `robot` (loaded from it).
    pub fn new(config: &Config, robot: RobotModel) -> Self {
        Self {
            config: config.clouds.clone(),
            world_frame: config.robot.world_frame.clone(),
            robot,
            self_filter_padding: config.map.self_filter_padding,
        }
    }

    pub fn integrate(
        &self,
        map: &mut OccupancyMap,
        cloud: &PointCloud2,
        topic: &str,
        context: &CloudContext,
    ) -> Integration {
        let skipped = |reason, kind, message| {
            Integration::Skipped(Skipped {
                reason,
                kind,
                message,
            })
        };
        let config = &self.config;
        let stamp = cloud.header.stamp.nanos();
        let offset = stamp.saturating_sub(context.now_ns) as f64 * 1e-9;
        if offset.abs() > config.max_stamp_offset {
            return skipped(SkipReason::Dropped, "cloud_stamp", format!(
                "{topic}: cloud dropped: its stamp is {offset:.3} s from the clock (clouds.max_stamp_offset {} s)",
                config.max_stamp_offset
            ));
        }
        let tolerance = (config.tf_tolerance * 1e9) as i64;
        let world_from_sensor =
            match context
                .tf
                .lookup(&self.world_frame, &cloud.header.frame_id, stamp, tolerance)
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
        let positions = match (context.joints)(stamp, tolerance) {
            Ok(positions) => positions,
            Err(Missing::Later) if !context.waited_out => return Integration::Wait,
            Err(_) => {
                return skipped(SkipReason::WithoutJointState, "cloud_joints", format!(
                    "{topic}: cloud skipped: no joint state within clouds.tf_tolerance of its stamp to filter the robot out"
                ))
            }
        };
        let points = match cloud::points(cloud, config.max_points) {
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
        let kept = config.filter.apply(in_world);
        let placement = self.robot.place(&positions);
        let filter = SelfFilter::new(&self.robot, &placement, self.self_filter_padding);
        let mut to_insert: Vec<Point3<f32>> = kept.iter().map(|p| p.cast::<f32>()).collect();
        filter.retain_outside(&mut to_insert);
        let origin = world_from_sensor.translation.vector.cast::<f32>();
        match map.insert_point_cloud(&to_insert, Point3::from(origin), config.max_range) {
            Ok(_) => Integration::Inserted {
                points: to_insert.len(),
            },
            Err(e) => skipped(
                SkipReason::Dropped,
                "cloud_insert",
                format!("{topic}: cloud dropped: {e}"),
            ),
        }
    }
}

/// The occupied voxels' centres as a PointCloud2 (float32 x, y, z) in the world frame.
fn voxel_cloud(map: &OccupancyMap, world_frame: &str) -> PointCloud2 {
    let centres = map.occupied_centres();
    let mut data = Vec::with_capacity(centres.len() * 12);
    for c in &centres {
        for v in [c.x, c.y, c.z] {
            data.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    let field = |name: &str, offset| PointField {
        name: name.into(),
        offset,
        datatype: PointField::FLOAT32,
        count: 1,
    };
    PointCloud2 {
        header: Header {
            stamp: Time::now(),
            frame_id: world_frame.into(),
        },
        height: 1,
        width: u32::try_from(centres.len()).unwrap_or(u32::MAX),
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        is_bigendian: false,
        point_step: 12,
        row_step: u32::try_from(data.len()).unwrap_or(u32::MAX),
        data: serde_bytes::ByteBuf::from(data),
        is_dense: true,
    }
}
