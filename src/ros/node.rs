//! `odt run`: the ROS 2 node on ros2-client (RustDDS). Joint states in; distances, markers and
//! diagnostics out; the map services. Everything it computes comes from the [`Tracker`].

use std::collections::HashMap;
use std::io::Write as _;
use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::stream::FuturesUnordered;
use futures::{FutureExt, StreamExt};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::dds::{NodeLoggingHandle, RosoutRaw, ServiceMapping};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions, QosProfile, RmwRequestId,
    ServiceTypeName,
};
use thiserror::Error;

use crate::config::{Config, RequestReplyMapping};

use super::msg::{
    wall_nanos, DiagnosticArray, DiagnosticStatus, DistanceArray, Empty, Header, JointState,
    KeyValue, MarkerArray, PointCloud2, RosMessage, SaveMapRequest, SaveMapResponse, TFMessage,
    Time,
};
use super::names::{LogLevel, NameError, NodeNames};
use super::sensing::{CloudIntegrator, CloudStats, Command, Endpoints, MapUpdate, Sensing};
use super::tracker::JointHistory;
use super::tracker::{Tracker, TrackerError};
use crate::map::OccupancyMap;

/// Where the node's DDS traffic may go, from the ROS 2 environment variables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DdsSettings {
    /// `ROS_DOMAIN_ID`, 0 when unset.
    pub domain_id: u16,
    /// `ROS_LOCALHOST_ONLY=1` or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`: loopback only.
    pub localhost_only: bool,
}

/// The largest domain id whose ports fit in UDP (RTPS port mapping with the default gains).
const MAX_DOMAIN_ID: u16 = 232;

impl DdsSettings {
    /// A ROS 2 context on its own DomainParticipant in the settings' domain and networks.
    pub(super) fn context(&self) -> Result<Context, NodeError> {
        let mut participant = DomainParticipantBuilder::new(self.domain_id);
        if self.localhost_only {
            participant = participant.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let participant = participant
            .build()
            .map_err(|e| NodeError::Dds(format!("domain participant: {e}")))?;
        Context::from_domain_participant(participant).map_err(dds_error("context"))
    }

    /// Reads `ROS_DOMAIN_ID`, `ROS_LOCALHOST_ONLY` and `ROS_AUTOMATIC_DISCOVERY_RANGE` through
    /// `var` (the caller owns the environment).
    pub fn from_environment(var: impl Fn(&str) -> Option<String>) -> Result<Self, NodeError> {
        let bad = |variable: &str, message: String| NodeError::Environment {
            variable: variable.into(),
            message,
        };
        let domain_id = match var("ROS_DOMAIN_ID").map(|v| v.trim().to_string()) {
            None => 0,
            Some(v) if v.is_empty() => 0,
            Some(v) => v
                .parse::<u16>()
                .ok()
                .filter(|&d| d <= MAX_DOMAIN_ID)
                .ok_or_else(|| {
                    bad(
                        "ROS_DOMAIN_ID",
                        format!("'{v}' is not a domain id (an integer from 0 to {MAX_DOMAIN_ID})"),
                    )
                })?,
        };
        let localhost_flag = match var("ROS_LOCALHOST_ONLY").as_deref().map(str::trim) {
            None | Some("") | Some("0") => false,
            Some("1") => true,
            Some(other) => {
                return Err(bad(
                    "ROS_LOCALHOST_ONLY",
                    format!("'{other}' is neither 0 nor 1"),
                ))
            }
        };
        let range = var("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|v| v.trim().to_ascii_uppercase());
        let localhost_range = match range.as_deref() {
            None | Some("") | Some("SUBNET") | Some("SYSTEM_DEFAULT") => false,
            // OFF allows no automatic discovery at all; loopback only is the nearest ODT offers.
            Some("LOCALHOST") | Some("OFF") => true,
            Some(other) => {
                return Err(bad(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    format!("'{other}' is not one of SUBNET, LOCALHOST, OFF, SYSTEM_DEFAULT"),
                ))
            }
        };
        Ok(Self {
            domain_id,
            localhost_only: localhost_flag || localhost_range,
        })
    }
}

/// How the node is started: its names, its DDS domain and its logging.
#[derive(Clone, Debug)]
pub struct NodeSettings {
    pub names: NodeNames,
    pub dds: DdsSettings,
    pub log_level: LogLevel,
    pub rosout_logs: bool,
    pub stdout_logs: bool,
}

/// Why the node could not start.
#[derive(Debug, Error)]
pub enum NodeError {
    #[error("environment variable {variable}: {message}")]
    Environment { variable: String, message: String },
    #[error("DDS: {0}")]
    Dds(String),
    #[error(transparent)]
    Name(#[from] NameError),
    #[error(transparent)]
    Tracker(#[from] TrackerError),
}

/// A ROS 2 node of `context` named by `names`, with or without /rosout.
pub(super) fn new_node(
    context: &Context,
    names: &NodeNames,
    rosout: bool,
) -> Result<ros2_client::dds::Node, NodeError> {
    let node_name = NodeName::new(&names.namespace, &names.node)
        .map_err(|e| NodeError::Dds(format!("node name '{}': {e}", names.fully_qualified())))?;
    context
        .new_node(node_name, NodeOptions::new().enable_rosout(rosout))
        .map_err(|e| NodeError::Dds(format!("node: {e}")))
}

/// Starts the node's spinner on a thread of its own: it keeps graph discovery
/// (ros_discovery_info) up to date.
pub(super) fn spin(node: &mut ros2_client::dds::Node) -> Result<(), NodeError> {
    let spinner = node.spinner().map_err(dds_error("spinner"))?;
    std::thread::spawn(move || smol::block_on(spinner.spin()));
    Ok(())
}

pub(super) fn dds_error(what: &str) -> impl Fn(ros2_client::CreateError) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e}"))
}

/// Repeated warnings are told at most this often, with the count of those not told.
const THROTTLE: Duration = Duration::from_secs(5);

/// Joint states taken at once before the distances are computed: bounds a batch when they arrive
/// faster than they are read.
const MAX_BATCH: usize = 1000;

/// Log lines to stderr and /rosout, repeated ones throttled.
struct Logger {
    rosout: Option<NodeLoggingHandle>,
    name: String,
    level: LogLevel,
    stdout: bool,
    throttled: HashMap<&'static str, (Instant, u64)>,
}

impl Logger {
    fn log(&self, level: LogLevel, text: &str) {
        if level < self.level {
            return;
        }
        if self.stdout {
            // A closed stderr (`odt run 2>&1 | head`) must not stop the node.
            let _ = writeln!(
                std::io::stderr().lock(),
                "[{}] [{}]: {text}",
                level.name(),
                self.name
            );
        }
        if let Some(handle) = &self.rosout {
            let ros_level = match level {
                LogLevel::Debug => ros2_client::log::LogLevel::Debug,
                LogLevel::Info => ros2_client::log::LogLevel::Info,
                LogLevel::Warn => ros2_client::log::LogLevel::Warn,
                LogLevel::Error => ros2_client::log::LogLevel::Error,
                LogLevel::Fatal => ros2_client::log::LogLevel::Fatal,
            };
            handle.rosout_raw(
                ros2_client::builtin_interfaces::Time::now(),
                ros_level,
                &self.name,
                text,
                file!(),
                "odt::ros::node",
                line!(),
            );
        }
    }

    /// Logs at most once per [`THROTTLE`] for each `key`.
    fn throttled(&mut self, key: &'static str, level: LogLevel, text: &str) {
        let now = Instant::now();
        match self.throttled.get_mut(key) {
            Some((last, suppressed)) if now.duration_since(*last) < THROTTLE => *suppressed += 1,
            entry => {
                let suppressed = entry.map_or(0, |(_, s)| *s);
                let text = if suppressed > 0 {
                    format!("{text} ({suppressed} more like it since the last report)")
                } else {
                    text.to_string()
                };
                self.log(level, &text);
                self.throttled.insert(key, (now, 0));
            }
        }
    }
}

pub(super) fn qos(reliability: Reliability, depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(reliability)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Reliable, and a publication that finds the window full fails at once: a subscriber that does
/// not acknowledge must never hold up the node (ros2-client's default waits up to 100 ms).
pub(super) fn reliable(depth: usize) -> QosProfile {
    qos(
        Reliability::Reliable {
            when_full: WhenFull::Fail,
        },
        depth,
    )
}

fn type_name<M: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

/// `name` resolved for this node (expanded, remapped), as ros2-client takes it.
fn resolved(names: &NodeNames, name: &str) -> Result<Name, NodeError> {
    let resolved = names.resolve(name)?;
    Name::parse(&resolved).map_err(|e| NodeError::Dds(format!("name '{resolved}': {e}")))
}

pub(super) fn publisher<M: RosMessage>(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    name: &str,
    qos: QosProfile,
) -> Result<ros2_client::dds::Publisher<M>, NodeError> {
    let topic = node
        .create_topic(&resolved(names, name)?, type_name::<M>(), &qos)
        .map_err(dds_error(name))?;
    node.create_publisher::<M>(&topic, Some(qos))
        .map_err(dds_error(name))
}

pub(super) fn subscription<M: RosMessage + 'static>(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    name: &str,
    qos: QosProfile,
) -> Result<ros2_client::dds::Subscription<M>, NodeError> {
    let topic = node
        .create_topic(&resolved(names, name)?, type_name::<M>(), &qos)
        .map_err(dds_error(name))?;
    node.create_subscription::<M>(&topic, Some(qos))
        .map_err(dds_error(name))
}

/// The distances and their markers, published together: after a joint state, and after a map
/// update with the last one.
struct Outputs {
    distances: ros2_client::dds::Publisher<DistanceArray>,
    markers: ros2_client::dds::Publisher<MarkerArray>,
    marker_period: Option<Duration>,
    last_markers: Option<Instant>,
    world_frame: String,
    /// The node's latencies since the last diagnostics report, s.
    latencies: Vec<f64>,
}

impl Outputs {
    /// Computes and publishes the distances at the last known positions, stamped `stamp`;
    /// `since` is when what they answer arrived (wall ns from DDS, or an instant).
    fn publish(&mut self, tracker: &mut Tracker, stamp: Time, since: Since, log: &mut Logger) {
        let header = Header {
            stamp,
            frame_id: self.world_frame.clone(),
        };
        let (mut message, placed, report) = tracker.distances(header);
        message.latency = match since {
            Since::Wall(at) => (wall_nanos() - at).max(0) as f64 * 1e-9,
            Since::Instant(at) => at.elapsed().as_secs_f64(),
        };
        let marker_header = message.header.clone();
        self.latencies.push(message.latency);
        match self.distances.publish(message) {
            Ok(()) => tracker.counters.distances_published += 1,
            Err(e) => {
                tracker.counters.distances_not_sent += 1;
                log.throttled(
                    "publish",
                    LogLevel::Error,
                    &format!("distances: could not publish: {e}"),
                );
            }
        }
        if let Some(period) = self.marker_period {
            if self.last_markers.is_none_or(|t| t.elapsed() >= period) {
                self.last_markers = Some(Instant::now());
                let array = tracker.markers(&marker_header, &placed, &report);
                if let Err(e) = self.markers.publish(array) {
                    log.throttled(
                        "markers",
                        LogLevel::Warn,
                        &format!("distance_markers: could not publish: {e}"),
                    );
                }
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Since {
    Wall(i64),
    Instant(Instant),
}

/// The node's end of the sensing thread.
struct SensingLink {
    commands: smol::channel::Sender<Command>,
    /// The maps replaced, back to the sensing thread: it reuses or frees them, off this loop.
    recycle: smol::channel::Sender<Arc<OccupancyMap>>,
    joints: Arc<Mutex<JointHistory>>,
    stats: Arc<Mutex<CloudStats>>,
    thread: std::thread::JoinHandle<()>,
}

/// Subscribes the cloud topics and TF and starts the sensing thread (none without cloud topics).
#[allow(clippy::too_many_arguments)]
fn start_sensing(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    config: &Config,
    tracker: &Tracker,
    updates: smol::channel::Sender<MapUpdate>,
    warnings: smol::channel::Sender<(&'static str, String)>,
) -> Result<Option<SensingLink>, NodeError> {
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
    let mut map = tracker
        .map_to_build_on()
        .map_err(|e| NodeError::Tracker(e.into()))?;
    map.set_insert_threads(config.clouds.threads);
    let (commands, command_receiver) = smol::channel::unbounded();
    let (recycle, recycled) = smol::channel::bounded(4);
    let joints = Arc::new(Mutex::new(JointHistory::default()));
    let stats = Arc::new(Mutex::new(CloudStats::default()));
    let sensing = Sensing {
        integrator: CloudIntegrator::new(config, tracker.robot().clone()),
        map,
        joints: joints.clone(),
        stats: stats.clone(),
        updates,
        recycled,
        commands: command_receiver,
        warnings,
    };
    let endpoints = Endpoints {
        clouds,
        tf,
        tf_static,
        occupied_voxels,
    };
    let thread = std::thread::Builder::new()
        .name("odt sensing".into())
        .spawn(move || sensing.run(endpoints))
        .map_err(|e| NodeError::Dds(format!("starting the sensing thread: {e}")))?;
    Ok(Some(SensingLink {
        commands,
        recycle,
        joints,
        stats,
        thread,
    }))
}

/// Runs the node until `shutdown` receives (or its sender is dropped).
pub fn run(
    config: &Config,
    settings: &NodeSettings,
    shutdown: smol::channel::Receiver<()>,
) -> Result<(), NodeError> {
    let names = &settings.names;
    let (mut tracker, map_warnings) = Tracker::load(config)?;

    let context = settings.dds.context()?;
    let mut node = new_node(&context, names, settings.rosout_logs)?;
    let mut log = Logger {
        rosout: settings.rosout_logs.then(|| node.logging_handle()),
        name: names.fully_qualified(),
        level: settings.log_level,
        stdout: settings.stdout_logs,
        throttled: HashMap::new(),
    };
    for warning in &map_warnings {
        log.log(LogLevel::Warn, &format!("map: {warning}"));
    }

    // Best effort asks nothing of the publisher: it matches reliable and best-effort ones alike.
    let joint_states = subscription::<JointState>(
        &mut node,
        names,
        "joint_states",
        qos(Reliability::BestEffort, 100),
    )?;
    let mut outputs = Outputs {
        distances: publisher(&mut node, names, "distances", reliable(10))?,
        markers: publisher(&mut node, names, "distance_markers", reliable(1))?,
        marker_period: (config.node.marker_rate > 0.0)
            .then(|| Duration::from_secs_f64((1.0 / config.node.marker_rate).min(1e6))),
        last_markers: None,
        world_frame: config.robot.world_frame.clone(),
        latencies: Vec::new(),
    };
    let (update_sender, map_updates) = smol::channel::bounded(1);
    let (warning_sender, sensing_warnings) = smol::channel::bounded(64);
    // The first block_on of the process spawns smol's "async-io" thread, which drives every timer
    // and I/O event when no block_on does, and a thread inherits its creator's scheduling policy:
    // spawned from here it keeps the default one, not the sensing thread's idle policy.
    smol::block_on(std::future::ready(()));
    let sensing = start_sensing(
        &mut node,
        names,
        config,
        &tracker,
        update_sender.clone(),
        warning_sender.clone(),
    )?;
    let diagnostics = publisher::<DiagnosticArray>(&mut node, names, "/diagnostics", reliable(10))?;

    let mapping = match config.node.service_mapping {
        RequestReplyMapping::FastRtps => ServiceMapping::Enhanced,
        RequestReplyMapping::CycloneDds => ServiceMapping::Cyclone,
    };
    let save_map = node
        .create_server::<SaveMapRequest, SaveMapResponse>(
            mapping,
            &resolved(names, "~/save_map")?,
            &ServiceTypeName::new("odt_msgs", "SaveMap"),
            reliable(10),
            reliable(10),
        )
        .map_err(dds_error("service ~/save_map"))?;
    let clear_map = node
        .create_server::<Empty, Empty>(
            mapping,
            &resolved(names, "~/clear_map")?,
            &ServiceTypeName::new("std_srvs", "Empty"),
            reliable(10),
            reliable(10),
        )
        .map_err(dds_error("service ~/clear_map"))?;

    let watch_dds = dds_threads() == DDS_THREADS;
    spin(&mut node)?;

    let robot = tracker.robot();
    log.log(
        LogLevel::Info,
        &format!(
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
            tracker.map().map_or(0, |m| m.revision),
        ),
    );
    let hardware_id = format!("{} {}", robot.brand, robot.model);
    let started = Instant::now();
    let mut dropped_at_last_report = 0;
    // The last joint state used: the stamp of the distances a map update publishes.
    let mut last_used: Option<(Time, Since)> = None;
    // +1 on every ~/clear_map: a map update made before it is stale.
    let mut generation = 0;

    let outcome = smol::block_on(async {
        let mut joint_stream = std::pin::pin!(joint_states.async_stream());
        let mut save_requests = std::pin::pin!(save_map.receive_request_stream());
        let mut clear_requests = std::pin::pin!(clear_map.receive_request_stream());
        let mut diagnostics_timer = smol::Timer::interval(Duration::from_secs(1));
        let mut pending_saves = FuturesUnordered::new();
        let outcome = loop {
            futures::select! {
                first = joint_stream.select_next_some() => {
                    let arrival = Instant::now();
                    let mut batch = vec![first];
                    while batch.len() < MAX_BATCH {
                        match joint_states.take() {
                            Ok(Some(sample)) => batch.push(Ok(sample)),
                            Ok(None) => break,
                            Err(e) => batch.push(Err(e)),
                        }
                    }
                    let mut newest: Option<Header> = None;
                    // When DDS received the newest used sample: its wait in the queue counts.
                    let mut received: Option<i64> = None;
                    let mut used = 0u64;
                    for sample in batch {
                        let (state, received_at) = match sample {
                            Ok((state, info)) => {
                                tracker.note_sequence(
                                    info.publisher_gid().as_bytes(),
                                    info.sequence_number(),
                                );
                                (state, info.received_timestamp().map(|t| t.to_nanos()))
                            }
                            Err(e) => {
                                tracker.count_undecodable();
                                log.throttled("undecodable", LogLevel::Warn,
                                    &format!("joint_states: a message could not be read, dropped: {e}"));
                                continue;
                            }
                        };
                        match tracker.apply(&state) {
                            Ok(accepted) => {
                                used += 1;
                                newest = Some(state.header);
                                received = received_at;
                                if !accepted.ignored.is_empty() {
                                    log.throttled("unknown_joints", LogLevel::Warn, &format!(
                                        "joint_states: names that are not movable joints of the robot ignored: {}",
                                        super::tracker::name_list(&accepted.ignored)));
                                }
                                for warning in &accepted.warnings {
                                    log.throttled("joint_warning", LogLevel::Warn,
                                        &format!("joint_states: {warning}"));
                                }
                            }
                            Err(rejection) => log.throttled(rejection.kind(), LogLevel::Warn,
                                &format!("joint_states: message dropped: {rejection}")),
                        }
                    }
                    let Some(header) = newest else { continue };
                    tracker.counters.joint_states_skipped += used - 1;
                    if let Some(link) = &sensing {
                        if let Ok(mut history) = link.joints.lock() {
                            history.push(header.stamp.nanos(), tracker.positions().clone());
                        }
                    }
                    let since = received.map_or(Since::Instant(arrival), Since::Wall);
                    last_used = Some((header.stamp, since));
                    outputs.publish(&mut tracker, header.stamp, since, &mut log);
                }
                update = map_updates.recv().fuse() => {
                    let Ok(update) = update else { continue };
                    if update.generation != generation {
                        continue;
                    }
                    let replaced = tracker.replace_map(update.map);
                    if let (Some(link), Some(old)) = (&sensing, replaced) {
                        let _ = link.recycle.try_send(old);
                    }
                    // A robot that stands still sees what arrived: the distances at the last
                    // positions, on the new map.
                    if let Some((stamp, since)) = last_used {
                        outputs.publish(&mut tracker, stamp, since, &mut log);
                    }
                    tracker.last_cloud_to_distance = Some(update.cloud_arrived.elapsed().as_secs_f64());
                }
                warning = sensing_warnings.recv().fuse() => {
                    if let Ok((kind, text)) = warning {
                        log.throttled(kind, LogLevel::Warn, &text);
                    }
                }
                request = save_requests.select_next_some() => match request {
                    // One save at a time: requests cannot pile up threads or race on a file.
                    Ok((id, request)) if !pending_saves.is_empty() => {
                        let busy = SaveMapResponse {
                            success: false,
                            message: format!("'{}': another save is in progress, try again", request.path),
                        };
                        if let Err(e) = save_map.send_response(id, busy) {
                            log.log(LogLevel::Warn, &format!("~/save_map: could not reply: {e:?}"));
                        }
                    }
                    Ok((id, request)) => {
                        let map = tracker.map().map(|m| m.map.clone());
                        pending_saves.push(save(id, request, map).boxed());
                    }
                    Err(e) => log.throttled("save_request", LogLevel::Warn,
                        &format!("~/save_map: a request could not be read: {e}")),
                },
                saved = pending_saves.select_next_some() => {
                    let (id, response): (RmwRequestId, SaveMapResponse) = saved;
                    log.log(if response.success { LogLevel::Info } else { LogLevel::Warn },
                        &format!("~/save_map: {}", response.message));
                    if let Err(e) = save_map.send_response(id, response) {
                        log.log(LogLevel::Warn, &format!("~/save_map: could not reply: {e:?}"));
                    }
                }
                request = clear_requests.select_next_some() => match request {
                    Ok((id, _)) => {
                        generation += 1;
                        if let Some(link) = &sensing {
                            let _ = link.commands.try_send(Command::Clear { generation });
                        }
                        match tracker.clear_map() {
                            Ok(()) => log.log(LogLevel::Info, &format!(
                                "~/clear_map: map cleared, revision {}: NO_MAP until it has data again",
                                tracker.map().map_or(0, |m| m.revision))),
                            Err(e) => log.log(LogLevel::Error, &format!("~/clear_map: {e}")),
                        }
                        if let Err(e) = clear_map.send_response(id, Empty::default()) {
                            log.log(LogLevel::Warn, &format!("~/clear_map: could not reply: {e:?}"));
                        }
                    }
                    Err(e) => log.throttled("clear_request", LogLevel::Warn,
                        &format!("~/clear_map: a request could not be read: {e}")),
                },
                _ = diagnostics_timer.next().fuse() => {
                    if watch_dds && dds_threads() < DDS_THREADS {
                        let message = "RustDDS's threads have ended (they end when a wait of \
                            theirs is interrupted, as after SIGSTOP and SIGCONT): the node can \
                            neither hear nor be heard, so it exits";
                        log.log(LogLevel::Fatal, message);
                        break Err(NodeError::Dds(message.into()));
                    }
                    let clouds = sensing.as_ref().and_then(|link| link.stats.lock().ok().map(|s| *s));
                    let status = diagnostic_status(&tracker, config, &outputs.latencies, clouds,
                        dropped_at_last_report, started, &names.node, &hardware_id);
                    dropped_at_last_report = tracker.counters.joint_states_dropped;
                    outputs.latencies.clear();
                    let array = DiagnosticArray {
                        header: Header { stamp: Time::now(), frame_id: String::new() },
                        status: vec![status],
                    };
                    if let Err(e) = diagnostics.publish(array) {
                        log.throttled("diagnostics", LogLevel::Warn,
                            &format!("/diagnostics: could not publish: {e}"));
                    }
                }
                _ = shutdown.recv().fuse() => break Ok(()),
            }
        };
        // A save in flight finishes (its file whole) and is answered before the node goes.
        while let Some((id, response)) = pending_saves.next().await {
            log.log(LogLevel::Info, &format!("~/save_map: {}", response.message));
            let _ = save_map.send_response(id, response);
        }
        outcome
    });
    log.log(LogLevel::Info, "shutting down");
    if let Some(link) = sensing {
        // Closing its command channel ends the sensing thread after the cloud in hand.
        drop(link.commands);
        let _ = link.thread.join();
    }
    node.stop_spinner();
    outcome
}

/// RustDDS's threads: its discovery and its participant's event loop.
const DDS_THREADS: usize = 2;

/// How many of this process's threads are RustDDS's (by the names it gives them, as Linux keeps
/// their first 15 bytes); 0 where that cannot be read.
fn dds_threads() -> usize {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    tasks
        .filter_map(|task| task.ok())
        .filter_map(|task| std::fs::read_to_string(task.path().join("comm")).ok())
        .filter(|name| name.starts_with("RustDDS"))
        .count()
}

/// Writes the map for `~/save_map` off the node's loop: distances go on meanwhile.
async fn save(
    id: RmwRequestId,
    request: SaveMapRequest,
    map: Option<std::sync::Arc<crate::map::OccupancyMap>>,
) -> (RmwRequestId, SaveMapResponse) {
    let path = PathBuf::from(&request.path);
    let failure = |message: String| SaveMapResponse {
        success: false,
        message,
    };
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let response = match (map, extension.as_deref()) {
        (None, _) => failure("there is no map to save".into()),
        (Some(map), Some("bt" | "ot")) => {
            let target = path.clone();
            match smol::unblock(move || map.write_file(&target)).await {
                Ok(()) => SaveMapResponse {
                    success: true,
                    message: format!("map written to {}", path.display()),
                },
                Err(e) => failure(e.to_string()),
            }
        }
        _ => failure(format!(
            "'{}': the path must end in .bt (occupied/free) or .ot (with log-odds)",
            request.path
        )),
    };
    (id, response)
}

/// The node's health for /diagnostics: ERROR when no distance can be computed, WARN when joint
/// states are late or dropped or some cylinders have no pose, OK otherwise.
#[allow(clippy::too_many_arguments)]
fn diagnostic_status(
    tracker: &Tracker,
    config: &Config,
    latencies: &[f64],
    clouds: Option<CloudStats>,
    dropped_before: u64,
    started: Instant,
    node: &str,
    hardware_id: &str,
) -> DiagnosticStatus {
    let counters = tracker.counters;
    let joint_age = tracker.last_joint_state.map(|t| t.elapsed().as_secs_f64());
    let map = tracker.map();
    let without_pose = tracker.cylinders_without_pose();
    let cylinders = tracker.robot().cylinders().len();
    let timeout = config.node.joint_state_timeout;
    let mut problems: Vec<(u8, String)> = Vec::new();
    if !map.is_some_and(|m| m.known) {
        problems.push((
            DiagnosticStatus::ERROR,
            "no map: every distance is NO_MAP".into(),
        ));
    }
    match joint_age {
        None if started.elapsed().as_secs_f64() > timeout => {
            problems.push((DiagnosticStatus::WARN, "no joint state received yet".into()))
        }
        Some(age) if age > timeout => problems.push((
            DiagnosticStatus::WARN,
            format!("no joint state for {age:.2} s (timeout {timeout} s)"),
        )),
        _ => {}
    }
    if joint_age.is_some() && without_pose == cylinders && cylinders > 0 {
        problems.push((
            DiagnosticStatus::ERROR,
            "no cylinder has a pose: the joint states name none of their joints".into(),
        ));
    } else if joint_age.is_some() && without_pose > 0 {
        problems.push((
            DiagnosticStatus::WARN,
            format!("{without_pose} of {cylinders} cylinders have no pose (NO_POSE)"),
        ));
    }
    if counters.joint_states_dropped > dropped_before {
        problems.push((
            DiagnosticStatus::WARN,
            format!(
                "{} joint states dropped in the last period",
                counters.joint_states_dropped - dropped_before
            ),
        ));
    }
    let level = problems
        .iter()
        .map(|(l, _)| *l)
        .max()
        .unwrap_or(DiagnosticStatus::OK);
    let message = if problems.is_empty() {
        "tracking".to_string()
    } else {
        problems
            .iter()
            .map(|(_, m)| m.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    };
    let seconds = |v: Option<f64>| v.map_or("never".to_string(), |s| format!("{s:.6}"));
    let max_latency = latencies
        .iter()
        .copied()
        .fold(None, |m: Option<f64>, l| Some(m.map_or(l, |m| m.max(l))));
    let values = [
        ("joint_state_age_s", seconds(joint_age)),
        (
            "map_age_s",
            seconds(map.map(|m| m.updated.elapsed().as_secs_f64())),
        ),
        ("map_revision", map.map_or(0, |m| m.revision).to_string()),
        (
            "joint_states_received",
            counters.joint_states_received.to_string(),
        ),
        (
            "joint_states_dropped",
            counters.joint_states_dropped.to_string(),
        ),
        (
            "joint_states_skipped",
            counters.joint_states_skipped.to_string(),
        ),
        ("joint_states_lost", counters.joint_states_lost.to_string()),
        (
            "joint_states_with_unknown_names",
            counters.joint_states_with_unknown_names.to_string(),
        ),
        (
            "distances_published",
            counters.distances_published.to_string(),
        ),
        (
            "distances_not_sent",
            counters.distances_not_sent.to_string(),
        ),
        ("distances_in_last_period", latencies.len().to_string()),
        ("max_latency_in_last_period_s", seconds(max_latency)),
        ("cylinders_without_pose", without_pose.to_string()),
        (
            "last_cloud_to_distance_s",
            seconds(tracker.last_cloud_to_distance),
        ),
    ]
    .into_iter()
    .chain(clouds.into_iter().flat_map(|c| {
        [
            ("clouds_received", c.received.to_string()),
            ("clouds_integrated", c.integrated.to_string()),
            ("clouds_skipped", c.skipped.to_string()),
            ("clouds_dropped", c.dropped.to_string()),
            ("clouds_without_transform", c.without_transform.to_string()),
            (
                "clouds_without_joint_state",
                c.without_joint_state.to_string(),
            ),
            (
                "last_cloud_integration_s",
                format!("{:.6}", c.last_integration),
            ),
            ("last_cloud_points", c.last_points.to_string()),
            ("bad_transforms", c.bad_transforms.to_string()),
        ]
    }))
    .map(|(key, value)| KeyValue {
        key: key.into(),
        value,
    })
    .collect();
    DiagnosticStatus {
        level,
        name: format!("{node}: distance tracker"),
        message,
        hardware_id: hardware_id.into(),
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(vars: &[(&str, &str)]) -> Result<DdsSettings, NodeError> {
        DdsSettings::from_environment(|name| {
            vars.iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.to_string())
        })
    }

    #[test]
    fn the_ros_environment_sets_domain_and_range() {
        let local = |domain_id, localhost_only| DdsSettings {
            domain_id,
            localhost_only,
        };
        assert_eq!(settings(&[]).unwrap(), local(0, false));
        assert_eq!(
            settings(&[("ROS_DOMAIN_ID", " 42 ")]).unwrap(),
            local(42, false)
        );
        assert_eq!(settings(&[("ROS_DOMAIN_ID", "")]).unwrap(), local(0, false));
        assert_eq!(
            settings(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap(),
            local(0, true)
        );
        assert_eq!(
            settings(&[("ROS_LOCALHOST_ONLY", "0")]).unwrap(),
            local(0, false)
        );
        for range in ["LOCALHOST", "localhost", "OFF"] {
            let got = settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", range)]).unwrap();
            assert_eq!(got, local(0, true), "{range}");
        }
        for range in ["SUBNET", "SYSTEM_DEFAULT", ""] {
            let got = settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", range)]).unwrap();
            assert_eq!(got, local(0, false), "{range}");
        }
        for (name, value) in [
            ("ROS_DOMAIN_ID", "233"),
            ("ROS_DOMAIN_ID", "-1"),
            ("ROS_DOMAIN_ID", "seven"),
            ("ROS_LOCALHOST_ONLY", "yes"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "GALAXY"),
        ] {
            let error = settings(&[(name, value)]).unwrap_err().to_string();
            assert!(error.contains(name) && error.contains(value), "{error}");
        }
    }
}
