//! `odt run`: the ROS 2 node. One [`Node`] value with one method per event (joint states, a map
//! update, a save, a clear, a tick, a DDS failure), each testable without DDS; the run loop
//! only waits for the next event and hands it over. Everything computed comes from the tracking.
//! The safety verdict between joint states comes from a timer on a thread of its own, so that it
//! goes on when this loop is busy or stuck.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::stream::FuturesUnordered;
use futures::{FutureExt, StreamExt};
use ros2_client::dds::{Server, Subscription};
use ros2_client::qos::{Durability, Reliability};
use ros2_client::RmwRequestId;
use thiserror::Error;

use crate::config::schema::Declared;
use crate::config::Config;
use crate::map::OccupancyMap;
use crate::tracking::{
    name_list, CloudStats, Distances, LastVerdict, MapUpdater, SafetyPolicy, SystemClock, Tracker,
    TrackerError,
};

use super::dds::{self, publisher, qos, reliable, subscription, DdsSettings, DdsThreads};
use super::diagnostics;
use super::log::{forward_dependency_logs, DependencyLine, DependencyLines, Logger};
use super::msg::{
    wall_nanos, DiagnosticArray, DistanceArray, Empty, Header, JointState, MarkerArray,
    PairDistanceArray, ParameterEvent, PointCloud2, SafetyState, SaveMapRequest, SaveMapResponse,
    TFMessage, Time,
};
use super::names::{LogLevel, NameError, NodeNames};
use super::parameters::{events_publisher, ParameterServers, ParameterTable};
use super::save::save;
use super::sensing::{Command, Endpoints, MapUpdate, Sensing};

/// How the node is started: its names, its DDS domain and its logging.
#[derive(Clone, Debug)]
pub struct NodeSettings {
    /// The node's namespace, name and remapping rules.
    pub names: NodeNames,
    /// The DDS domain, and whether only the loopback network is used.
    pub dds: DdsSettings,
    /// Log lines below this are not logged.
    pub log_level: LogLevel,
    /// Log lines go to /rosout.
    pub rosout_logs: bool,
    /// Log lines go to the console (stderr).
    pub stdout_logs: bool,
    /// The parameters, as its parameter services serve them.
    pub parameters: Vec<Declared>,
    /// The DDS Security it runs with (SROS2's switches).
    pub security: super::security::Security,
}

/// Why the node could not start, or had to stop.
#[derive(Debug, Error)]
pub enum NodeError {
    /// DDS Security is enforced but cannot be given (a missing file of the enclave, or this
    /// build has none).
    #[error("DDS Security: {0}")]
    Security(String),
    /// A ROS 2 environment variable (`ROS_DOMAIN_ID`, `ROS_LOCALHOST_ONLY`,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`) has a value that cannot be used.
    #[error("environment variable {variable}: {message}")]
    Environment {
        /// The variable.
        variable: String,
        /// Why its value cannot be used.
        message: String,
    },
    /// DDS could not set up the node, a topic, a service or the sensing thread at start-up;
    /// says which. (A DDS that fails later is rebuilt, not an error of the run.)
    #[error("DDS: {0}")]
    Dds(String),
    /// The node's name or namespace, or a topic or service name, is not a valid ROS 2 name.
    #[error(transparent)]
    Name(#[from] NameError),
    /// The robot or the map cannot be loaded.
    #[error(transparent)]
    Tracker(#[from] TrackerError),
}

/// Joint states taken at once before the distances are computed: bounds a batch when they arrive
/// faster than they are read.
const MAX_BATCH: usize = 1000;

/// The newest joint states of a batch answered each: a burst DDS hands over at once (the node's
/// thread woke late) is answered in full, in order. More waiting means the node fell behind: the
/// older ones are applied but not answered (skipped), so the newest answer waits for at most this
/// many computations.
const MAX_ANSWERED: usize = 4;

/// One joint state as DDS handed it over.
pub struct JointSample {
    /// The topic it came on, by index in the configuration's joint-state topics.
    pub topic: usize,
    /// The message, or why it could not be decoded.
    pub state: Result<JointState, String>,
    /// Its publisher's id and sequence number (gaps are lost messages).
    pub publisher: Option<(Vec<u8>, i64)>,
    /// When DDS received it, wall ns.
    pub received_ns: Option<i64>,
}

/// Where the node's messages go: the publishers live, a recorder in tests. An error is the
/// publisher's refusal, as text.
pub trait Outputs {
    /// Publishes on `distances` (in the node's namespace).
    fn distances(&mut self, message: DistanceArray) -> Result<(), String>;
    /// Publishes on `pair_distances` (in the node's namespace).
    fn pair_distances(&mut self, message: PairDistanceArray) -> Result<(), String>;
    /// Publishes on `distance_markers` (in the node's namespace).
    fn markers(&mut self, message: MarkerArray) -> Result<(), String>;
    /// Publishes on `/diagnostics`.
    fn diagnostics(&mut self, message: DiagnosticArray) -> Result<(), String>;
    /// Publishes on `safety` (in the node's namespace).
    fn safety(&mut self, message: SafetyState) -> Result<(), String>;
}

/// What the distance path and the safety timer share: the last verdict and the times it
/// depends on, and the publisher of `safety` (replaced when DDS is rebuilt).
#[derive(Default)]
struct SafetyShared {
    last: Mutex<LastVerdict>,
    publisher: Mutex<Option<ros2_client::dds::Publisher<SafetyState>>>,
    /// Verdicts the timer could not publish.
    not_sent: std::sync::atomic::AtomicU64,
}

impl SafetyShared {
    /// Nothing verified yet, on a map that became current at steady `map_updated_ns`.
    fn new(map_updated_ns: i64) -> Self {
        Self {
            last: Mutex::new(LastVerdict {
                map_updated_ns,
                ..LastVerdict::default()
            }),
            ..Self::default()
        }
    }

    fn update(&self, change: impl FnOnce(&mut LastVerdict)) {
        if let Ok(mut last) = self.last.lock() {
            change(&mut last);
        }
    }

    fn publish(&self, message: SafetyState) -> Result<(), String> {
        match self.publisher.lock() {
            Ok(publisher) => match publisher.as_ref() {
                Some(p) => p.publish(message).map_err(|e| e.to_string()),
                None => Err("no publisher (DDS is being rebuilt)".into()),
            },
            Err(_) => Err("the publisher's lock is poisoned".into()),
        }
    }
}

/// The safety timer: every `period`, the verdict from the clock alone (UNKNOWN when joint
/// states stopped, the distances hang, or the map is too old) on `safety`, until `stop` closes.
fn safety_timer(
    shared: Arc<SafetyShared>,
    policy: SafetyPolicy,
    clock: SystemClock,
    cylinders: Vec<crate::robot::Cylinder>,
    frame: String,
    period: Duration,
    stop: smol::channel::Receiver<()>,
) {
    let mut next = std::time::Instant::now() + period;
    loop {
        let stopped = smol::block_on(async {
            futures::select! {
                _ = stop.recv().fuse() => true,
                _ = FutureExt::fuse(smol::Timer::at(next)) => false,
            }
        });
        if stopped {
            return;
        }
        // A late wake-up does not bunch the ticks that were missed.
        next = (next + period).max(std::time::Instant::now());
        let Some(last) = shared.last.lock().ok().map(|l| l.clone()) else {
            continue;
        };
        let verdict = policy.verdict_between(&last, clock.now());
        if shared
            .publish(SafetyState::new(&verdict, &cylinders, &frame))
            .is_err()
        {
            shared
                .not_sent
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// When what a publication answers arrived: DDS's reception (wall ns), or the node's steady time.
#[derive(Clone, Copy)]
enum Since {
    Wall(i64),
    Steady(i64),
}

/// The node's end of the sensing thread.
pub struct SensingLink {
    commands: smol::channel::Sender<Command>,
    /// The maps replaced, back to the sensing thread: it reuses or frees them, off this loop.
    recycle: smol::channel::Sender<Arc<OccupancyMap>>,
    stats: Arc<Mutex<CloudStats>>,
    thread: std::thread::JoinHandle<()>,
}

/// The node's state and its handlers.
pub struct Node<O> {
    tracker: Tracker,
    clock: SystemClock,
    outputs: O,
    log: Logger,
    sensing: Option<SensingLink>,
    world_frame: String,
    /// Each joint-state topic and the robots (by index) whose joint states it carries.
    joint_topics: Vec<(String, Vec<usize>)>,
    joint_state_timeout: f64,
    /// With clouds: a map older than this is warned about, s.
    max_map_age: Option<f64>,
    marker_period_ns: Option<i64>,
    last_markers_ns: Option<i64>,
    /// When the last joint state used arrived: the latency of a map update's answer counts from it.
    last_since: Option<Since>,
    /// +1 on every ~/clear_map: a map update made before it is stale.
    generation: u64,
    /// The node's latencies since the last diagnostics report, s.
    latencies: Vec<f64>,
    dropped_at_last_report: u64,
    started_ns: i64,
    name: String,
    hardware_id: String,
    /// Times the node rebuilt its DDS, and that many up to the last diagnostics report.
    dds_rebuilds: u64,
    dds_rebuilds_at_last_report: u64,
    /// Shared with the safety timer.
    safety: Arc<SafetyShared>,
    safety_not_sent_at_last_report: u64,
}

impl<O: Outputs> Node<O> {
    /// A node around `tracker`, publishing to `outputs`, logging to `log`.
    pub fn new(
        tracker: Tracker,
        config: &Config,
        clock: SystemClock,
        outputs: O,
        log: Logger,
        name: String,
    ) -> Self {
        let robot = tracker.robot();
        let hardware_id = format!("{} {}", robot.brand, robot.model);
        let marker_rate = config.node.marker_rate;
        Self {
            clock,
            outputs,
            log,
            sensing: None,
            world_frame: config.robots.world_frame.clone(),
            joint_topics: config.robots.joint_state_topics(),
            joint_state_timeout: config.node.joint_state_timeout,
            max_map_age: (!config.clouds.topics.is_empty()).then_some(config.clouds.max_map_age),
            marker_period_ns: (marker_rate > 0.0).then(|| (1e9 / marker_rate).min(1e15) as i64),
            last_markers_ns: None,
            last_since: None,
            generation: 0,
            latencies: Vec::new(),
            dropped_at_last_report: 0,
            started_ns: clock.now().steady_ns,
            name,
            hardware_id,
            dds_rebuilds: 0,
            dds_rebuilds_at_last_report: 0,
            safety: Arc::new(SafetyShared::new(tracker.map().updated_ns)),
            safety_not_sent_at_last_report: 0,
            tracker,
        }
    }

    /// Runs `compute` (a distance computation) with the safety timer's watchdog on it.
    fn watched<T>(&mut self, compute: impl FnOnce(&mut Tracker, crate::tracking::Now) -> T) -> T {
        let now = self.clock.now();
        self.safety
            .update(|last| last.computing_since_ns = Some(now.steady_ns));
        let result = compute(&mut self.tracker, now);
        self.safety.update(|last| last.computing_since_ns = None);
        result
    }

    /// The tracking the node drives.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Logs `text` at `level` (if at or above the node's log level).
    pub fn log(&mut self, level: LogLevel, text: &str) {
        self.log.log(level, text);
    }

    /// Joint states taken at once: each checked and applied in order; the last
    /// [`MAX_ANSWERED`] of them answered each (the distances at its positions, stamped with its
    /// stamp), the ones before counted as skipped. The newest one used is always answered.
    pub fn on_joint_states(&mut self, batch: Vec<JointSample>) {
        let arrival = self.clock.now();
        let answered_from = batch.len().saturating_sub(MAX_ANSWERED);
        // Used since the last answer, and the newest of them.
        let mut unanswered = 0u64;
        let mut newest: Option<(Time, Since)> = None;
        for (index, sample) in batch.into_iter().enumerate() {
            if let Some((publisher, sequence)) = &sample.publisher {
                self.tracker.note_sequence(publisher, *sequence);
            }
            let Some((topic, robots)) = self.joint_topics.get(sample.topic) else {
                continue;
            };
            let state = match sample.state {
                Ok(state) => state,
                Err(e) => {
                    self.tracker.undecodable();
                    self.log.throttled(
                        "undecodable",
                        LogLevel::Warn,
                        &format!("{topic}: a message could not be read, dropped: {e}"),
                    );
                    continue;
                }
            };
            match self.tracker.joint_state_of(robots, &state.input(), arrival) {
                Ok(accepted) => {
                    unanswered += 1;
                    let since = sample
                        .received_ns
                        .map_or(Since::Steady(arrival.steady_ns), Since::Wall);
                    newest = Some((state.header.stamp, since));
                    if !accepted.ignored.is_empty() {
                        self.log.throttled(
                            "unknown_joints",
                            LogLevel::Warn,
                            &format!(
                            "{topic}: names that are not movable joints of the robot ignored: {}",
                            name_list(&accepted.ignored)),
                        );
                    }
                    for warning in &accepted.warnings {
                        self.log.throttled(
                            "joint_warning",
                            LogLevel::Warn,
                            &format!("{topic}: {warning}"),
                        );
                    }
                    if index >= answered_from {
                        self.answer(std::mem::take(&mut unanswered), state.header.stamp, since);
                    }
                }
                Err(rejection) => self.log.throttled(
                    rejection.kind(),
                    LogLevel::Warn,
                    &format!("{topic}: message dropped: {rejection}"),
                ),
            }
        }
        // The newest used was before the answered ones, which were all dropped.
        if let Some((stamp, since)) = newest.filter(|_| unanswered > 0) {
            self.answer(unanswered, stamp, since);
        }
    }

    /// The distances at the current positions, for the `used` joint states applied since the
    /// last answer, the last of them stamped `stamp`.
    fn answer(&mut self, used: u64, stamp: Time, since: Since) {
        self.last_since = Some(since);
        let distances = self.watched(|tracker, _| tracker.answer(used, stamp.nanos()));
        self.publish(distances, since);
    }

    /// A new map from the sensing thread: current from now on, and answered with the last joint
    /// state's positions (a robot that stands still sees what arrived).
    pub fn on_map_update(&mut self, update: MapUpdate) {
        if update.generation != self.generation {
            return;
        }
        let (replaced, answer) = self.watched(|tracker, now| tracker.map_changed(update.map, now));
        if let Some(link) = &self.sensing {
            let _ = link.recycle.try_send(replaced);
        }
        if let (Some(distances), Some(since)) = (answer, self.last_since) {
            self.publish(distances, since);
        }
        self.tracker
            .cloud_answered(update.cloud_arrived_ns, self.clock.now());
    }

    /// `~/save_map`: the map to write, or the answer when it cannot be (one save at a time:
    /// requests cannot pile up threads or race on a file).
    pub fn on_save(
        &mut self,
        request: SaveMapRequest,
        saving: bool,
    ) -> Result<(String, Arc<OccupancyMap>), SaveMapResponse> {
        if saving {
            return Err(SaveMapResponse {
                success: false,
                message: format!("'{}': another save is in progress, try again", request.path),
            });
        }
        Ok((request.path, self.tracker.map().map.clone()))
    }

    /// A save ended.
    pub fn on_saved(&mut self, response: &SaveMapResponse) {
        let level = if response.success {
            LogLevel::Info
        } else {
            LogLevel::Warn
        };
        self.log
            .log(level, &format!("~/save_map: {}", response.message));
    }

    /// `~/clear_map`: every cell forgotten, here and in the sensing thread.
    pub fn on_clear(&mut self) {
        self.generation += 1;
        if let Some(link) = &self.sensing {
            let _ = link.commands.try_send(Command::Clear {
                generation: self.generation,
            });
        }
        match self.watched(|tracker, now| tracker.clear_map(now)) {
            Ok(answer) => {
                let text = format!(
                    "~/clear_map: map cleared, revision {}: NO_MAP until it has data again",
                    self.tracker.map().revision
                );
                self.log.log(LogLevel::Info, &text);
                if let (Some(distances), Some(since)) = (answer, self.last_since) {
                    self.publish(distances, since);
                }
            }
            Err(e) => self.log.log(LogLevel::Error, &format!("~/clear_map: {e}")),
        }
    }

    /// Once a second: the node's health on /diagnostics.
    pub fn on_tick(&mut self) {
        let now = self.clock.now();
        let clouds = self
            .sensing
            .as_ref()
            .and_then(|link| link.stats.lock().ok().map(|s| *s));
        let status = diagnostics::status(
            &diagnostics::Report {
                tracker: &self.tracker,
                joint_state_timeout: self.joint_state_timeout,
                latencies: &self.latencies,
                clouds,
                max_map_age: self.max_map_age,
                dropped_before: self.dropped_at_last_report,
                dds_rebuilds: self.dds_rebuilds,
                dds_rebuilds_before: self.dds_rebuilds_at_last_report,
                started_ns: self.started_ns,
                node: &self.name,
                hardware_id: &self.hardware_id,
            },
            now,
        );
        let map_age = now.seconds_since(self.tracker.map().updated_ns);
        if let Some(warning) = self
            .max_map_age
            .and_then(|max| diagnostics::stale_map(map_age, max))
        {
            self.log
                .throttled("stale_map", LogLevel::Warn, &format!("clouds: {warning}"));
        }
        let not_sent = self
            .safety
            .not_sent
            .load(std::sync::atomic::Ordering::Relaxed);
        if not_sent > self.safety_not_sent_at_last_report {
            self.log.throttled(
                "safety_timer",
                LogLevel::Error,
                &format!(
                    "safety: the timer could not publish {} verdicts since the last report",
                    not_sent - self.safety_not_sent_at_last_report
                ),
            );
        }
        self.safety_not_sent_at_last_report = not_sent;
        self.dropped_at_last_report = self.tracker.counters().joint_states_dropped;
        self.dds_rebuilds_at_last_report = self.dds_rebuilds;
        self.latencies.clear();
        let array = DiagnosticArray {
            header: Header {
                stamp: Time::from_nanos(now.stamp_ns),
                frame_id: String::new(),
            },
            status: vec![status],
        };
        if let Err(e) = self.outputs.diagnostics(array) {
            self.log.throttled(
                "diagnostics",
                LogLevel::Warn,
                &format!("/diagnostics: could not publish: {e}"),
            );
        }
    }

    /// The participant's DDS threads have ended: nothing is heard or sent until the node rebuilds
    /// its DDS (`on_dds_rebuilt`). Told and counted; the map, the joint history and the counters
    /// are kept.
    pub fn on_dds_failure(&mut self) {
        self.dds_rebuilds += 1;
        let text = format!(
            "DDS: RustDDS's threads have ended (they end when a wait of theirs is interrupted, as \
            after SIGSTOP and SIGCONT): the node can neither hear nor be heard, so it rebuilds its \
            participant and endpoints (rebuild {}); the map, the joint history and the counters \
            are kept",
            self.dds_rebuilds
        );
        self.log.log(LogLevel::Error, &text);
    }

    /// The node's DDS is rebuilt: its publications go to `outputs` and its log to `sink`, the
    /// sensing thread goes on with `endpoints`; `took` is how long the rebuild took.
    pub fn on_dds_rebuilt(
        &mut self,
        outputs: O,
        sink: super::log::LogSink,
        endpoints: Option<Endpoints>,
        took: Duration,
    ) {
        self.outputs = outputs;
        self.log.set_sink(sink);
        if let (Some(link), Some(endpoints)) = (&self.sensing, endpoints) {
            let _ = link
                .commands
                .try_send(Command::Reconnect(Box::new(endpoints)));
        }
        let text = format!(
            "DDS: participant and endpoints rebuilt in {:.0} ms (rebuild {}): listening again",
            took.as_secs_f64() * 1e3,
            self.dds_rebuilds
        );
        self.log.log(LogLevel::Info, &text);
    }

    /// A line a dependency logged (RustDDS, ros2-client): into the node's log, at most one per
    /// 5 s for each of its modules and levels; `dropped` lines were lost before it (the queue was
    /// full).
    pub fn on_dependency_log(&mut self, line: DependencyLine, dropped: u64) {
        if dropped > 0 {
            self.log.throttled(
                "dependency_lines_dropped",
                LogLevel::Warn,
                &format!(
                    "{dropped} lines the DDS libraries logged were dropped (too many at once)"
                ),
            );
        }
        let key = format!("{}:{}", line.target, line.level.name());
        let text = format!("{}: {}", line.target, line.text);
        self.log.throttled(&key, line.level, &text);
    }

    /// Publishes `distances` (and their markers, at most at the marker rate), then judges them
    /// and publishes the verdict; `since` is when what they answer arrived.
    fn publish(&mut self, mut distances: Distances, since: Since) {
        let mut message = DistanceArray::new(
            &distances,
            self.tracker.robot().cylinders(),
            &self.world_frame,
        );
        let now = self.clock.now();
        message.latency = match since {
            Since::Wall(at) => (wall_nanos() - at).max(0) as f64 * 1e-9,
            Since::Steady(at) => now.seconds_since(at),
        };
        let header = message.header.clone();
        self.latencies.push(message.latency);
        let sent = self.outputs.distances(message);
        self.tracker.published(sent.is_ok());
        if let Err(e) = sent {
            self.log.throttled(
                "publish",
                LogLevel::Error,
                &format!("distances: could not publish: {e}"),
            );
        }
        if !distances.pairs.is_empty() {
            let pairs = PairDistanceArray::new(&distances, self.tracker.robot(), &self.world_frame);
            if let Err(e) = self.outputs.pair_distances(pairs) {
                self.log.throttled(
                    "pair_distances",
                    LogLevel::Error,
                    &format!("pair_distances: could not publish: {e}"),
                );
            }
        }
        // The verdict after the distances: neither its computation nor its publication delays
        // theirs.
        self.watched(|tracker, now| tracker.judge(&mut distances, now));
        if let Some(verdict) = &distances.verdict {
            let state =
                SafetyState::new(verdict, self.tracker.robot().cylinders(), &self.world_frame);
            let joint_state_ns = self.tracker.last_joint_state_ns();
            let map_updated_ns = self.tracker.map().updated_ns;
            self.safety.update(|last| {
                last.verdict = Some(verdict.clone());
                last.joint_state_stamp_ns = Some(distances.stamp_ns);
                last.joint_state_ns = joint_state_ns;
                last.map_updated_ns = map_updated_ns;
            });
            if let Err(e) = self.outputs.safety(state) {
                self.log.throttled(
                    "safety",
                    LogLevel::Error,
                    &format!("safety: could not publish: {e}"),
                );
            }
        }
        if let Some(period) = self.marker_period_ns {
            if self
                .last_markers_ns
                .is_none_or(|t| now.steady_ns.saturating_sub(t) >= period)
            {
                self.last_markers_ns = Some(now.steady_ns);
                if let Err(e) = self.outputs.markers(MarkerArray::new(&distances, &header)) {
                    self.log.throttled(
                        "markers",
                        LogLevel::Warn,
                        &format!("distance_markers: could not publish: {e}"),
                    );
                }
            }
        }
    }
}

/// The node's publishers.
struct Publishers {
    distances: ros2_client::dds::Publisher<DistanceArray>,
    pair_distances: ros2_client::dds::Publisher<PairDistanceArray>,
    markers: ros2_client::dds::Publisher<MarkerArray>,
    diagnostics: ros2_client::dds::Publisher<DiagnosticArray>,
    /// The `safety` publisher is the timer's too.
    safety: Arc<SafetyShared>,
}

impl Outputs for Publishers {
    fn distances(&mut self, message: DistanceArray) -> Result<(), String> {
        self.distances.publish(message).map_err(|e| e.to_string())
    }
    fn pair_distances(&mut self, message: PairDistanceArray) -> Result<(), String> {
        self.pair_distances
            .publish(message)
            .map_err(|e| e.to_string())
    }
    fn markers(&mut self, message: MarkerArray) -> Result<(), String> {
        self.markers.publish(message).map_err(|e| e.to_string())
    }
    fn diagnostics(&mut self, message: DiagnosticArray) -> Result<(), String> {
        self.diagnostics.publish(message).map_err(|e| e.to_string())
    }
    fn safety(&mut self, message: SafetyState) -> Result<(), String> {
        self.safety.publish(message)
    }
}

/// Everything the node made on one DDS participant. RustDDS cannot restart a participant whose
/// threads have ended: the node then drops this whole and connects anew.
struct Connection {
    /// Dropping it stops its spinner, whose thread holds the participant until then.
    _ros_node: ros2_client::dds::Node,
    /// One per joint-state topic, in the configuration's order.
    joint_states: Vec<Subscription<JointState>>,
    save_map: Server<SaveMapRequest, SaveMapResponse>,
    clear_map: Server<Empty, Empty>,
    /// Holds the parameter declaration for late joiners (transient local).
    _parameter_events: ros2_client::dds::Publisher<ParameterEvent>,
    /// Dropping it ends the parameter services' thread.
    _parameters_stop: smol::channel::Sender<()>,
    /// The participant's RustDDS threads, watched.
    threads: DdsThreads,
}

/// A new connection, and what the node loop and the sensing thread take from it.
struct Connected {
    connection: Connection,
    outputs: Publishers,
    sink: super::log::LogSink,
    /// The sensing thread's endpoints (none without cloud topics).
    sensing: Option<Endpoints>,
    /// The DDS Security the participant runs with.
    security: super::security::Security,
}

/// A participant in the settings' domain and, on it, the node with every topic, service and
/// thread it serves.
fn connect(
    config: &Config,
    settings: &NodeSettings,
    safety: &Arc<SafetyShared>,
) -> Result<Connected, NodeError> {
    let names = &settings.names;
    let before = DdsThreads::running();
    let (context, security) = settings.dds.context(&settings.security)?;
    let threads = DdsThreads::running().started_since(&before);
    let mut ros_node = dds::new_node(&context, names, settings.rosout_logs)?;
    let sink = Logger::node_sink(
        names.fully_qualified(),
        settings.stdout_logs,
        settings.rosout_logs.then(|| ros_node.logging_handle()),
    );
    // Best effort asks nothing of the publisher: it matches reliable and best-effort ones alike.
    let joint_states = config
        .robots
        .joint_state_topics()
        .iter()
        .map(|(topic, _)| {
            subscription::<JointState>(
                &mut ros_node,
                names,
                topic,
                qos(Reliability::BestEffort, 100),
            )
        })
        .collect::<Result<_, _>>()?;
    // Keep last 1 (only the newest verdict counts), and a deadline of two timer periods: a
    // subscriber that requests at least that is told when the verdicts stop.
    let deadline = Duration::from_secs_f64(2.0 / config.safety.rate);
    let safety_qos = reliable(1).deadline(Some(deadline));
    let safety_publisher = publisher(&mut ros_node, names, "safety", safety_qos)?;
    if let Ok(mut slot) = safety.publisher.lock() {
        *slot = Some(safety_publisher);
    }
    let outputs = Publishers {
        distances: publisher(&mut ros_node, names, "distances", reliable(10))?,
        pair_distances: publisher(&mut ros_node, names, "pair_distances", reliable(10))?,
        markers: publisher(&mut ros_node, names, "distance_markers", reliable(1))?,
        diagnostics: publisher(&mut ros_node, names, "/diagnostics", reliable(10))?,
        safety: safety.clone(),
    };
    let sensing = sensing_endpoints(&mut ros_node, names, config)?;
    let mapping = dds::service_mapping(config.node.service_mapping);
    let save_map = dds::server::<SaveMapRequest, SaveMapResponse>(
        &mut ros_node,
        names,
        mapping,
        "~/save_map",
        "odt_msgs",
        "SaveMap",
    )?;
    let clear_map = dds::server::<Empty, Empty>(
        &mut ros_node,
        names,
        mapping,
        "~/clear_map",
        "std_srvs",
        "Empty",
    )?;
    let parameters = ParameterTable::new(names.fully_qualified(), &settings.parameters);
    let parameter_servers = ParameterServers::new(&mut ros_node, names, mapping)?;
    let parameter_events = events_publisher(&mut ros_node, names)?;
    let declaration = parameters.declaration(Time::now());
    let (parameters_stop, stop) = smol::channel::bounded(1);
    std::thread::Builder::new()
        .name("odt parameters".into())
        .spawn(move || smol::block_on(parameter_servers.serve(parameters, stop)))
        .map_err(|e| NodeError::Dds(format!("starting the parameter services: {e}")))?;
    dds::spin(&mut ros_node)?;
    parameter_events
        .publish(declaration)
        .map_err(|e| NodeError::Dds(format!("/parameter_events: {e}")))?;
    Ok(Connected {
        connection: Connection {
            _ros_node: ros_node,
            joint_states,
            save_map,
            clear_map,
            _parameter_events: parameter_events,
            _parameters_stop: parameters_stop,
            threads,
        },
        outputs,
        sink,
        sensing,
        security,
    })
}

/// The cloud topics' and TF's subscriptions and the `occupied_voxels` publisher (none without
/// cloud topics).
fn sensing_endpoints(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    config: &Config,
) -> Result<Option<Endpoints>, NodeError> {
    if config.clouds.topics.is_empty() {
        return Ok(None);
    }
    // Clouds are large: two waiting at most (the newest wins anyway).
    let cloud_qos = if config.clouds.reliable {
        reliable(2)
    } else {
        qos(Reliability::BestEffort, 2)
    };
    let mut clouds = Vec::new();
    for topic in &config.clouds.topics {
        let cloud = subscription::<PointCloud2>(node, names, topic, cloud_qos.clone())?;
        clouds.push((names.resolve(topic)?, cloud));
    }
    // /tf best effort (it matches every publisher); /tf_static as tf2 latches it.
    let tf = subscription::<TFMessage>(node, names, "/tf", qos(Reliability::BestEffort, 1000))?;
    let tf_static = subscription::<TFMessage>(
        node,
        names,
        "/tf_static",
        reliable(1000).durability(Durability::TransientLocal),
    )?;
    let occupied_voxels = publisher::<PointCloud2>(node, names, "occupied_voxels", reliable(1))?;
    Ok(Some(Endpoints {
        clouds,
        tf,
        tf_static,
        occupied_voxels,
    }))
}

/// Starts the sensing thread on `endpoints`.
fn start_sensing(
    endpoints: Endpoints,
    config: &Config,
    tracker: &Tracker,
    clock: SystemClock,
    updates: smol::channel::Sender<MapUpdate>,
    warnings: smol::channel::Sender<(&'static str, String)>,
) -> Result<SensingLink, NodeError> {
    let mut map = tracker.map_to_build_on();
    map.set_insert_threads(config.clouds.threads);
    let (commands, command_receiver) = smol::channel::unbounded();
    let (recycle, recycled) = smol::channel::bounded(4);
    let stats = Arc::new(Mutex::new(CloudStats::default()));
    let sensing = Sensing {
        updater: MapUpdater::new(config.cloud_integrator(tracker.robot().clone()), map),
        clock,
        world_frame: config.robots.world_frame.clone(),
        occupied_voxels_rate: config.clouds.occupied_voxels_rate,
        joints: tracker.joint_history(),
        stats: stats.clone(),
        updates,
        recycled,
        commands: command_receiver,
        warnings,
    };
    let thread = std::thread::Builder::new()
        .name("odt sensing".into())
        .spawn(move || sensing.run(endpoints))
        .map_err(|e| NodeError::Dds(format!("starting the sensing thread: {e}")))?;
    Ok(SensingLink {
        commands,
        recycle,
        stats,
        thread,
    })
}

/// How often the node looks whether its participant's DDS threads still run: a rebuild starts
/// within this of their end.
const DDS_WATCH_PERIOD: Duration = Duration::from_millis(100);

/// How long the node waits before it tries again to rebuild a DDS that could not be rebuilt.
const DDS_RETRY_PERIOD: Duration = Duration::from_secs(1);

/// Why the node's loop on one connection ended.
enum Exit {
    /// `shutdown` received.
    Shutdown,
    /// The participant's DDS threads ended.
    DdsEnded,
}

/// Runs the node until `shutdown` receives (or its sender is dropped).
pub fn run(
    config: &Config,
    settings: &NodeSettings,
    shutdown: smol::channel::Receiver<()>,
) -> Result<(), NodeError> {
    let clock = SystemClock::default();
    let dependency_lines = forward_dependency_logs(settings.log_level);
    let (tracker, map_warnings) = config.tracker(clock.now())?;
    let safety = Arc::new(SafetyShared::new(tracker.map().updated_ns));
    let Connected {
        mut connection,
        outputs,
        sink,
        sensing: endpoints,
        security,
    } = connect(config, settings, &safety)?;
    let log = Logger::new(sink, settings.log_level);
    let (update_sender, map_updates) = smol::channel::bounded(1);
    let (warning_sender, sensing_warnings) = smol::channel::bounded(64);
    // The first block_on of the process spawns smol's "async-io" thread, which drives every timer
    // and I/O event when no block_on does, and a thread inherits its creator's scheduling policy:
    // spawned from here it keeps the default one, not the sensing thread's idle policy.
    smol::block_on(std::future::ready(()));
    let sensing = endpoints
        .map(|endpoints| {
            start_sensing(
                endpoints,
                config,
                &tracker,
                clock,
                update_sender,
                warning_sender,
            )
        })
        .transpose()?;
    let mut node = Node::new(
        tracker,
        config,
        clock,
        outputs,
        log,
        settings.names.node.clone(),
    );
    node.sensing = sensing;
    node.safety = safety.clone();
    let (safety_stop, stop) = smol::channel::bounded::<()>(1);
    let timer = match node.tracker().safety() {
        Some(policy) => {
            let (policy, cylinders) = (policy.clone(), node.tracker().robot().cylinders().to_vec());
            let frame = config.robots.world_frame.clone();
            let period = Duration::from_secs_f64(1.0 / config.safety.rate);
            Some(
                std::thread::Builder::new()
                    .name("odt safety".into())
                    .spawn(move || {
                        safety_timer(safety, policy, clock, cylinders, frame, period, stop)
                    })
                    .map_err(|e| NodeError::Dds(format!("starting the safety timer: {e}")))?,
            )
        }
        None => None,
    };
    for warning in &map_warnings {
        node.log(LogLevel::Warn, &format!("map: {warning}"));
    }
    match &security {
        super::security::Security::Off => {}
        super::security::Security::Unsecured(warning) => node.log(LogLevel::Warn, warning),
        #[cfg(feature = "security")]
        super::security::Security::Secured(enclave) => node.log(
            LogLevel::Info,
            &format!(
                "DDS Security ({}): enclave '{}' ({})",
                if enclave.enforce {
                    "enforced"
                } else {
                    "permissive"
                },
                enclave.name,
                enclave.directory.display()
            ),
        ),
    }
    let robot = node.tracker().robot();
    let started = format!(
        "tracking {} cylinders of {} {} in frame '{}' on DDS domain {}{}; map revision {}",
        robot.cylinders().len(),
        robot.brand,
        robot.model,
        robot.world_frame,
        settings.dds.domain_id,
        if settings.dds.localhost_only {
            " (localhost only)"
        } else {
            ""
        },
        node.tracker().map().revision,
    );
    node.log(LogLevel::Info, &started);

    let channels = Channels {
        shutdown: &shutdown,
        map_updates: &map_updates,
        sensing_warnings: &sensing_warnings,
        dependency_lines: dependency_lines.as_ref(),
    };
    loop {
        if connection.threads.count() == 0 {
            node.log(
                LogLevel::Warn,
                "DDS: RustDDS's threads cannot be found in /proc/self/task: should they end, \
                the node would not notice",
            );
        }
        match smol::block_on(serve(&mut node, &connection, &channels)) {
            Exit::Shutdown => break,
            Exit::DdsEnded => {
                node.on_dds_failure();
                match reconnect(&mut node, config, settings, &shutdown) {
                    Some(rebuilt) => connection = rebuilt,
                    None => break,
                }
            }
        }
    }
    node.log(LogLevel::Info, "shutting down");
    drop(safety_stop);
    if let Some(timer) = timer {
        let _ = timer.join();
    }
    if let Some(link) = node.sensing.take() {
        // Closing its command channel ends the sensing thread after the cloud in hand.
        drop(link.commands);
        let _ = link.thread.join();
    }
    Ok(())
}

/// A new connection for `node`, tried again every [`DDS_RETRY_PERIOD`] until one is made
/// (`None`: `shutdown` received meanwhile).
fn reconnect(
    node: &mut Node<Publishers>,
    config: &Config,
    settings: &NodeSettings,
    shutdown: &smol::channel::Receiver<()>,
) -> Option<Connection> {
    loop {
        let started = std::time::Instant::now();
        match connect(config, settings, &node.safety) {
            Ok(connected) => {
                node.on_dds_rebuilt(
                    connected.outputs,
                    connected.sink,
                    connected.sensing,
                    started.elapsed(),
                );
                return Some(connected.connection);
            }
            Err(e) => {
                node.log.throttled(
                    "dds_rebuild",
                    LogLevel::Error,
                    &format!(
                        "DDS: could not rebuild the node's DDS, trying again in {} s: {e}",
                        DDS_RETRY_PERIOD.as_secs()
                    ),
                );
                let stopped = smol::block_on(async {
                    futures::select! {
                        _ = shutdown.recv().fuse() => true,
                        _ = FutureExt::fuse(smol::Timer::after(DDS_RETRY_PERIOD)) => false,
                    }
                });
                if stopped {
                    return None;
                }
            }
        }
    }
}

/// What the node's loop hears besides DDS.
struct Channels<'a> {
    shutdown: &'a smol::channel::Receiver<()>,
    map_updates: &'a smol::channel::Receiver<MapUpdate>,
    sensing_warnings: &'a smol::channel::Receiver<(&'static str, String)>,
    /// What the dependencies log (none if the process had a `log` backend already).
    dependency_lines: Option<&'a DependencyLines>,
}

/// The node's loop on `connection`: waits for the next event and hands it to `node`, until
/// `shutdown` or the end of the connection's DDS threads.
async fn serve(
    node: &mut Node<Publishers>,
    connection: &Connection,
    channels: &Channels<'_>,
) -> Exit {
    let Connection {
        joint_states,
        save_map,
        clear_map,
        threads,
        ..
    } = connection;
    let reply = |node: &mut Node<Publishers>, service: &str, sent: Result<(), String>| {
        if let Err(e) = sent {
            node.log(LogLevel::Warn, &format!("{service}: could not reply: {e}"));
        }
    };
    let mut joint_stream =
        futures::stream::select_all(joint_states.iter().enumerate().map(|(topic, s)| {
            s.async_stream()
                .map(move |sample| (topic, sample))
                .boxed_local()
        }));
    let mut save_requests = std::pin::pin!(save_map.receive_request_stream());
    let mut clear_requests = std::pin::pin!(clear_map.receive_request_stream());
    let mut diagnostics_timer = smol::Timer::interval(Duration::from_secs(1));
    let mut watch_timer = smol::Timer::interval(DDS_WATCH_PERIOD);
    let mut pending_saves = FuturesUnordered::new();
    // (A channel that never closes nor brings a line, where the process had a backend already.)
    let (_open, no_lines) = smol::channel::bounded::<DependencyLine>(1);
    let dependency_lines = channels.dependency_lines.map_or(&no_lines, |d| &d.lines);
    let exit = loop {
        futures::select! {
            (topic, first) = joint_stream.select_next_some() => {
                let mut batch = vec![joint_sample(topic, first)];
                while batch.len() < MAX_BATCH {
                    match joint_states[topic].take() {
                        Ok(Some(sample)) => batch.push(joint_sample::<ros2_client::ReadError>(topic, Ok(sample))),
                        Ok(None) => break,
                        Err(e) => batch.push(joint_sample(topic, Err(e))),
                    }
                }
                node.on_joint_states(batch);
            }
            update = channels.map_updates.recv().fuse() => {
                if let Ok(update) = update {
                    node.on_map_update(update);
                }
            }
            warning = channels.sensing_warnings.recv().fuse() => {
                if let Ok((kind, text)) = warning {
                    node.log.throttled(kind, LogLevel::Warn, &text);
                }
            }
            request = save_requests.select_next_some() => match request {
                Ok((id, request)) => match node.on_save(request, !pending_saves.is_empty()) {
                    Ok((path, map)) => pending_saves.push(save(path, map).map(move |r| (id, r)).boxed()),
                    Err(busy) => reply(node, "~/save_map", save_map.send_response(id, busy).map_err(|e| format!("{e:?}"))),
                },
                Err(e) => node.log.throttled("save_request", LogLevel::Warn,
                    &format!("~/save_map: a request could not be read: {e}")),
            },
            saved = pending_saves.select_next_some() => {
                let (id, response): (RmwRequestId, SaveMapResponse) = saved;
                node.on_saved(&response);
                reply(node, "~/save_map", save_map.send_response(id, response).map_err(|e| format!("{e:?}")));
            }
            request = clear_requests.select_next_some() => match request {
                Ok((id, _)) => {
                    node.on_clear();
                    reply(node, "~/clear_map", clear_map.send_response(id, Empty::default()).map_err(|e| format!("{e:?}")));
                }
                Err(e) => node.log.throttled("clear_request", LogLevel::Warn,
                    &format!("~/clear_map: a request could not be read: {e}")),
            },
            line = dependency_lines.recv().fuse() => {
                if let (Ok(line), Some(lines)) = (line, channels.dependency_lines) {
                    let dropped = lines.dropped.swap(0, std::sync::atomic::Ordering::Relaxed);
                    node.on_dependency_log(line, dropped);
                }
            }
            _ = watch_timer.next().fuse() => {
                if threads.one_ended() {
                    break Exit::DdsEnded;
                }
            }
            _ = diagnostics_timer.next().fuse() => node.on_tick(),
            _ = channels.shutdown.recv().fuse() => break Exit::Shutdown,
        }
    };
    // A save in flight finishes (its file whole) and is answered, where DDS still can, before
    // the node goes on.
    while let Some((id, response)) = pending_saves.next().await {
        node.on_saved(&response);
        let _ = save_map.send_response(id, response);
    }
    exit
}

/// A joint state from the subscription, as the node's handler takes it.
fn joint_sample<E: std::fmt::Display>(
    topic: usize,
    sample: Result<(JointState, ros2_client::MessageInfo), E>,
) -> JointSample {
    match sample {
        Ok((state, info)) => JointSample {
            topic,
            state: Ok(state),
            publisher: Some((
                info.publisher_gid().as_bytes().to_vec(),
                info.sequence_number(),
            )),
            received_ns: info.received_timestamp().map(|t| t.to_nanos()),
        },
        Err(e) => JointSample {
            topic,
            state: Err(e.to_string()),
            publisher: None,
            received_ns: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::config::Parameters;
    use crate::distance::Status;
    use crate::ros::msg::DiagnosticStatus;

    /// What the node published, kept for the test to read.
    #[derive(Clone, Default)]
    struct Recorder {
        distances: Arc<Mutex<Vec<DistanceArray>>>,
        pair_distances: Arc<Mutex<Vec<PairDistanceArray>>>,
        diagnostics: Arc<Mutex<Vec<DiagnosticArray>>>,
        safety: Arc<Mutex<Vec<SafetyState>>>,
        /// Refuse the distances, as a full reliable window does.
        refuse: bool,
    }

    impl Outputs for Recorder {
        fn distances(&mut self, message: DistanceArray) -> Result<(), String> {
            if self.refuse {
                return Err("window full".into());
            }
            self.distances.lock().unwrap().push(message);
            Ok(())
        }
        fn pair_distances(&mut self, message: PairDistanceArray) -> Result<(), String> {
            self.pair_distances.lock().unwrap().push(message);
            Ok(())
        }
        fn markers(&mut self, _: MarkerArray) -> Result<(), String> {
            Ok(())
        }
        fn diagnostics(&mut self, message: DiagnosticArray) -> Result<(), String> {
            self.diagnostics.lock().unwrap().push(message);
            Ok(())
        }
        fn safety(&mut self, message: SafetyState) -> Result<(), String> {
            self.safety.lock().unwrap().push(message);
            Ok(())
        }
    }

    fn shipped_node(outputs: Recorder) -> (Node<Recorder>, Arc<Mutex<Vec<String>>>) {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/params.yaml");
        let mut parameters = Parameters::default();
        parameters
            .read_file(&path, crate::config::NODE_NAME)
            .unwrap();
        let config = Config::from_parameters(parameters).unwrap();
        let clock = SystemClock::default();
        let (tracker, _) = config.tracker(clock.now()).unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink_lines = lines.clone();
        let log = Logger::new(
            Box::new(move |_, text| sink_lines.lock().unwrap().push(text.to_string())),
            LogLevel::Debug,
        );
        let node = Node::new(tracker, &config, clock, outputs, log, "odt".into());
        (node, lines)
    }

    fn sample(names: &[&str], positions: &[f64], stamp_ns: i64) -> JointSample {
        JointSample {
            topic: 0,
            state: Ok(JointState {
                header: Header {
                    stamp: Time::from_nanos(stamp_ns),
                    frame_id: String::new(),
                },
                name: names.iter().map(|n| n.to_string()).collect(),
                position: positions.to_vec(),
                ..JointState::default()
            }),
            publisher: None,
            received_ns: None,
        }
    }

    const JOINTS: [&str; 6] = [
        "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
    ];

    #[test]
    fn beyond_the_newest_few_a_batch_is_skipped_but_applied() {
        let recorder = Recorder::default();
        let (mut node, _) = shipped_node(recorder.clone());
        let n = MAX_ANSWERED + 3;
        // Partial joint states: the first one alone places the whole arm, skipped or not.
        let mut batch = vec![sample(&JOINTS, &[0.2; 6], 1)];
        batch.extend((1..n).map(|k| sample(&["joint_1"], &[0.01 * k as f64], 1 + k as i64)));
        node.on_joint_states(batch);
        let published = recorder.distances.lock().unwrap().clone();
        let stamps: Vec<Time> = published.iter().map(|m| m.header.stamp).collect();
        let newest: Vec<Time> = (n - MAX_ANSWERED + 1..=n)
            .map(|k| Time::from_nanos(k as i64))
            .collect();
        assert_eq!(stamps, newest);
        assert!(published
            .iter()
            .all(|m| m.cylinders.iter().all(|c| c.status != Status::NoPose as u8)));
        let counters = *node.tracker().counters();
        assert_eq!(counters.joint_states_skipped, (n - MAX_ANSWERED) as u64);
        assert_eq!(counters.distances_published, MAX_ANSWERED as u64);

        // The newest used is answered even when the ones after it were all dropped.
        recorder.distances.lock().unwrap().clear();
        let mut batch = vec![sample(&JOINTS, &[0.3; 6], 100)];
        batch.extend((0..MAX_ANSWERED).map(|k| sample(&["nope"], &[0.0], 101 + k as i64)));
        node.on_joint_states(batch);
        let published = recorder.distances.lock().unwrap().clone();
        assert_eq!(published.len(), 1);
        assert_eq!(published[0].header.stamp, Time::from_nanos(100));
    }

    #[test]
    fn a_burst_is_answered_in_order_each_used_joint_state() {
        let recorder = Recorder::default();
        let (mut node, lines) = shipped_node(recorder.clone());
        let bad = JointSample {
            topic: 0,
            state: Err("truncated".into()),
            publisher: None,
            received_ns: None,
        };
        node.on_joint_states(vec![
            sample(&JOINTS, &[0.0; 6], 1_000),
            sample(&["joint_1", "joint_1"], &[0.0, 0.1], 2_000),
            bad,
            sample(&JOINTS, &[0.1; 6], 3_000),
        ]);
        let published = recorder.distances.lock().unwrap().clone();
        let stamps: Vec<Time> = published.iter().map(|m| m.header.stamp).collect();
        assert_eq!(
            stamps,
            vec![Time::from_nanos(1_000), Time::from_nanos(3_000)]
        );
        let answer = &published[1];
        assert_eq!(answer.header.frame_id, "world");
        assert!(answer.latency >= 0.0);
        assert!(answer
            .cylinders
            .iter()
            .all(|c| c.status != Status::NoPose as u8 && c.status != Status::NoMap as u8));
        // Each at its own positions.
        assert_ne!(published[0].cylinders, published[1].cylinders);
        let counters = *node.tracker().counters();
        assert_eq!(counters.joint_states_received, 4);
        assert_eq!(counters.joint_states_dropped, 2);
        assert_eq!(counters.joint_states_skipped, 0);
        assert_eq!(counters.distances_published, 2);
        let lines = lines.lock().unwrap().join("\n");
        assert!(lines.contains("'joint_1' is given twice"), "{lines}");
        assert!(
            lines.contains("could not be read, dropped: truncated"),
            "{lines}"
        );
    }

    #[test]
    fn a_refused_publication_is_counted_and_a_cleared_map_is_no_map() {
        let (mut node, lines) = shipped_node(Recorder {
            refuse: true,
            ..Recorder::default()
        });
        node.on_joint_states(vec![sample(&JOINTS, &[0.0; 6], 5)]);
        assert_eq!(node.tracker().counters().distances_not_sent, 1);
        assert!(lines
            .lock()
            .unwrap()
            .iter()
            .any(|l| l.contains("window full")));
        let revision = node.tracker().map().revision;
        node.on_clear();
        assert_eq!(node.tracker().map().revision, revision + 1);
        assert!(!node.tracker().map().known);
        // A save while another runs is refused at once; otherwise the current map is handed out.
        let request = SaveMapRequest {
            path: "x.bt".into(),
        };
        assert!(!node.on_save(request.clone(), true).unwrap_err().success);
        let (path, map) = node.on_save(request, false).unwrap();
        assert_eq!(path, "x.bt");
        assert!(Arc::ptr_eq(&map, &node.tracker().map().map));
    }

    #[test]
    fn a_tick_reports_the_counts_and_no_map() {
        let recorder = Recorder::default();
        let (mut node, _) = shipped_node(recorder.clone());
        node.on_joint_states(vec![sample(&JOINTS, &[0.0; 6], 5)]);
        node.on_clear();
        node.on_tick();
        let reports = recorder.diagnostics.lock().unwrap().clone();
        let status = &reports[0].status[0];
        assert_eq!(status.level, DiagnosticStatus::ERROR);
        assert!(status.message.contains("no map"), "{}", status.message);
        let value = |key: &str| {
            status
                .values
                .iter()
                .find(|kv| kv.key == key)
                .map(|kv| kv.value.clone())
        };
        assert_eq!(value("joint_states_received").as_deref(), Some("1"));
        // The clear is a map change: the distances at the last joint state again, on no map.
        assert_eq!(value("distances_published").as_deref(), Some("2"));
        assert_eq!(value("distances_in_last_period").as_deref(), Some("2"));
        let published = recorder.distances.lock().unwrap().clone();
        let [before, after] = published.as_slice() else {
            panic!("{} distances published", published.len());
        };
        assert_eq!(after.header.stamp, before.header.stamp);
        assert_eq!(after.map_revision, before.map_revision + 1);
        assert!(after
            .cylinders
            .iter()
            .all(|c| c.status == Status::NoMap as u8));
    }
}
