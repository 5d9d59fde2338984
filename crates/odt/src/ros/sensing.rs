//! Live depth clouds into the map, on a thread of their own: a joint state's distance never waits
//! for a cloud. The thread drives the tracking's [`MapUpdater`] (the one map-update policy) with
//! the clouds and transforms DDS brings, and hands the node loop an immutable copy of the map
//! after each cloud, which the loop swaps in whole.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::stream::{self, StreamExt};
use futures::FutureExt;
use ros2_client::dds::{Publisher, Subscription};

use crate::map::OccupancyMap;
use crate::tracking::{
    CloudStats, Integration, JointHistory, MapUpdater, Now, Remark, SystemClock,
};

use super::msg::{Header, PointCloud2, PointField, TFMessage, Time};

/// Clouds taken from one topic's reader at once beyond the one that woke the thread: more than
/// its history holds, and a bound should the reader keep failing.
const MAX_TAKEN: usize = 64;

/// What the node loop tells the sensing thread.
pub enum Command {
    /// Forget every cell; later updates carry this generation.
    Clear { generation: u64 },
    /// The node rebuilt its DDS: go on with these endpoints (the map and the state kept).
    Reconnect(Box<Endpoints>),
}

/// A new map for the loop.
pub struct MapUpdate {
    pub map: Arc<OccupancyMap>,
    /// The loop's clear count when the map was made: an update from before a clear is stale.
    pub generation: u64,
    /// Steady time the cloud in it arrived, ns.
    pub cloud_arrived_ns: i64,
}

/// The subscriptions and the publisher the sensing thread works with, made by the node.
pub struct Endpoints {
    pub clouds: Vec<(String, Subscription<PointCloud2>)>,
    pub tf: Subscription<TFMessage>,
    pub tf_static: Subscription<TFMessage>,
    pub occupied_voxels: Publisher<PointCloud2>,
}

/// What the sensing loop keeps across endpoints.
#[derive(Default)]
struct LoopState {
    /// The loop's clear count the map is at.
    generation: u64,
    last_voxels: Option<Instant>,
    voxels_due: bool,
}

/// What the sensing thread needs besides its endpoints.
pub struct Sensing {
    pub updater: MapUpdater<PointCloud2>,
    /// The node's clock (the same steady origin as the loop's).
    pub clock: SystemClock,
    pub world_frame: String,
    /// `occupied_voxels` at most this often, Hz; 0: never.
    pub occupied_voxels_rate: f64,
    pub joints: Arc<Mutex<JointHistory>>,
    pub stats: Arc<Mutex<CloudStats>>,
    pub updates: smol::channel::Sender<MapUpdate>,
    /// Maps the loop no longer shows, back for their memory (and to be freed here, not there).
    pub recycled: smol::channel::Receiver<Arc<OccupancyMap>>,
    pub commands: smol::channel::Receiver<Command>,
    /// Warnings for the node's log (the loop tells them, throttled).
    pub warnings: smol::channel::Sender<(&'static str, String)>,
}

impl Sensing {
    fn warn(&self, remark: Remark) {
        let _ = self.warnings.try_send((remark.kind, remark.text));
    }

    /// The updater's counts, for the loop's /diagnostics.
    fn share_stats(&self) {
        if let Ok(mut stats) = self.stats.lock() {
            *stats = self.updater.stats();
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
            self.warn(Remark {
                kind: "sched_idle",
                text: format!(
                    "clouds: could not give the sensing thread the idle scheduling policy: {e:?}"
                ),
            });
        }
        let mut state = LoopState::default();
        let mut endpoints = endpoints;
        while let Some(next) = smol::block_on(self.serve(endpoints, &mut state)) {
            endpoints = next;
        }
    }

    /// Integrates what `endpoints` bring until the loop's end of the command channel closes
    /// (`None`) or the loop hands over new endpoints.
    async fn serve(&mut self, endpoints: Endpoints, state: &mut LoopState) -> Option<Endpoints> {
        let Endpoints {
            clouds,
            tf,
            tf_static,
            occupied_voxels,
        } = endpoints;
        let voxel_period = (self.occupied_voxels_rate > 0.0)
            .then(|| Duration::from_secs_f64((1.0 / self.occupied_voxels_rate).min(1e6)));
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
                    let now = self.clock.now();
                    match sample {
                        Ok((cloud, _)) => {
                            // Superseded clouds are counted, not told: conflation is normal.
                            let _ = self.updater.cloud(&topic, cloud, now);
                            // Whatever else waits on the topics, the newest wins; an
                            // undecodable one is counted and told, and the rest still taken.
                            for (topic, sub) in &clouds {
                                for _ in 0..MAX_TAKEN {
                                    match sub.take() {
                                        Ok(Some((cloud, _))) => {
                                            let _ = self.updater.cloud(topic, cloud, now);
                                        }
                                        Ok(None) => break,
                                        Err(e) => {
                                            let remark = self
                                                .updater
                                                .undecodable(topic, &e.to_string());
                                            self.warn(remark);
                                        }
                                    }
                                }
                            }
                            integrate_now = true;
                        }
                        Err(e) => {
                            let remark = self.updater.undecodable(&topic, &e.to_string());
                            self.warn(remark);
                        }
                    }
                }
                message = tf_stream.select_next_some() => {
                    integrate_now = self.on_transforms(message.map(|(m, _)| m), false);
                }
                message = static_stream.select_next_some() => {
                    integrate_now = self.on_transforms(message.map(|(m, _)| m), true);
                }
                command = self.commands.recv().fuse() => match command {
                    Ok(Command::Clear { generation }) => {
                        state.generation = generation;
                        self.updater.clear();
                        state.voxels_due = true;
                    }
                    Ok(Command::Reconnect(endpoints)) => return Some(*endpoints),
                    Err(_) => return None,
                },
                _ = tick.next().fuse() => integrate_now = true,
            }
            if integrate_now {
                if let Some(outcome) = self.integrate(self.clock.now()) {
                    match outcome {
                        Integration::Inserted {
                            arrived_ns, remark, ..
                        } => {
                            if let Some(remark) = remark {
                                self.warn(remark);
                            }
                            state.voxels_due = true;
                            let update = MapUpdate {
                                map: Arc::new(self.updater.snapshot()),
                                generation: state.generation,
                                cloud_arrived_ns: arrived_ns,
                            };
                            // The loop takes the newest; an older one not yet taken goes.
                            let _ = self.updates.force_send(update);
                        }
                        Integration::Wait => {}
                        Integration::Skipped { remark, .. } => self.warn(remark),
                    }
                }
            }
            self.share_stats();
            if state.voxels_due
                && voxel_period.is_some_and(|p| state.last_voxels.is_none_or(|t| t.elapsed() >= p))
            {
                state.voxels_due = false;
                state.last_voxels = Some(Instant::now());
                let message = voxel_cloud(self.updater.map(), &self.world_frame);
                if let Err(e) = occupied_voxels.publish(message) {
                    self.warn(Remark {
                        kind: "occupied_voxels",
                        text: format!("occupied_voxels: could not publish: {e}"),
                    });
                }
            }
        }
    }

    fn integrate(&mut self, now: Now) -> Option<Integration> {
        // The maps the loop gave back go first: the blocks only they still hold take the next
        // snapshot (and are freed here, not on the distances' thread).
        while let Ok(old) = self.recycled.try_recv() {
            self.updater.reclaim(old);
        }
        self.updater.integrate(now, &*self.joints, false)
    }

    /// A message of /tf or /tf_static, or why it could not be decoded; true if it brought
    /// transforms (a waiting cloud may now be placed).
    fn on_transforms<E: std::fmt::Display>(
        &mut self,
        message: Result<TFMessage, E>,
        is_static: bool,
    ) -> bool {
        match message {
            Ok(message) => {
                for transform in &message.transforms {
                    if let Some(remark) = self.updater.transform(&transform.stamped(), is_static) {
                        self.warn(remark);
                    }
                }
                true
            }
            Err(e) => {
                let remark = self
                    .updater
                    .undecodable_transforms(is_static, &e.to_string());
                self.warn(remark);
                false
            }
        }
    }
}

/// The occupied voxels' centers as a PointCloud2 (float32 x, y, z) in the world frame.
fn voxel_cloud(map: &OccupancyMap, world_frame: &str) -> PointCloud2 {
    let centers = map.occupied_centers();
    let mut data = Vec::with_capacity(centers.len() * 12);
    for c in &centers {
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
        width: u32::try_from(centers.len()).unwrap_or(u32::MAX),
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        is_bigendian: false,
        point_step: 12,
        row_step: u32::try_from(data.len()).unwrap_or(u32::MAX),
        data: serde_bytes::ByteBuf::from(data),
        is_dense: true,
    }
}
