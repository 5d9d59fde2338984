//! The node's log: lines to stderr and /rosout, repeated ones throttled.

use std::collections::HashMap;
use std::io::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ros2_client::dds::{NodeLoggingHandle, RosoutRaw};

use super::names::LogLevel;

/// Repeated warnings are told at most this often, with the count of those not told.
const THROTTLE: Duration = Duration::from_secs(5);

/// Where log lines go: a level and a text.
pub type LogSink = Box<dyn FnMut(LogLevel, &str) + Send>;

/// Log lines at or above a level, repeated ones throttled by kind.
pub struct Logger {
    sink: LogSink,
    level: LogLevel,
    throttled: HashMap<String, (Instant, u64)>,
}

impl Logger {
    /// Lines at or above `level` to `sink`.
    pub fn new(sink: LogSink, level: LogLevel) -> Self {
        Self {
            sink,
            level,
            throttled: HashMap::new(),
        }
    }

    /// The node's sink: stderr (`[LEVEL] [NAME]: text`) and/or /rosout.
    pub fn node_sink(name: String, stderr: bool, rosout: Option<NodeLoggingHandle>) -> LogSink {
        Box::new(move |level, text| {
            if stderr {
                // A closed stderr (`odt run 2>&1 | head`) must not stop the node.
                let _ = writeln!(
                    std::io::stderr().lock(),
                    "[{}] [{name}]: {text}",
                    level.name()
                );
            }
            if let Some(handle) = &rosout {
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
                    &name,
                    text,
                    file!(),
                    "odt::ros::node",
                    line!(),
                );
            }
        })
    }

    /// Lines go to `sink` from now on (the node rebuilt its DDS, and with it /rosout).
    pub fn set_sink(&mut self, sink: LogSink) {
        self.sink = sink;
    }

    /// Logs `text`, if `level` is at or above the logger's.
    pub fn log(&mut self, level: LogLevel, text: &str) {
        if level >= self.level {
            (self.sink)(level, text);
        }
    }

    /// Logs at most once per 5 s (`THROTTLE`) for each `key`.
    pub fn throttled(&mut self, key: &str, level: LogLevel, text: &str) {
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
                self.throttled.insert(key.to_string(), (now, 0));
            }
        }
    }
}

/// A line a dependency (RustDDS, ros2-client) logged through the `log` facade.
pub struct DependencyLine {
    /// The node's level for it (a library's INFO and DEBUG are the node's DEBUG).
    pub level: LogLevel,
    /// Where it was logged (the module path, `rustdds::discovery::...`).
    pub target: String,
    /// What it says.
    pub text: String,
}

/// The dependencies' lines, as the node's loop takes them.
pub struct DependencyLines {
    /// The lines, in the order logged.
    pub lines: smol::channel::Receiver<DependencyLine>,
    /// Lines dropped because the loop did not take them in time, since it last took this count.
    pub dropped: Arc<AtomicU64>,
}

/// Lines waiting for the node's loop at most: a dependency that logs in a burst loses the rest
/// (counted), it never waits.
const QUEUED_LINES: usize = 256;

/// The process's `log` backend: each record at or above the node's level is queued for the
/// node's loop, which logs it with its own lines (stderr, /rosout), throttled. Queued rather than
/// written at once: RustDDS logs on its own threads, and also while the node publishes on
/// /rosout, which would then call DDS from within DDS.
struct Forwarder {
    lines: smol::channel::Sender<DependencyLine>,
    dropped: Arc<AtomicU64>,
    /// The node's level: lines below it are not queued.
    level: LogLevel,
}

/// Lines a dependency logs at a level they do not deserve, told at DEBUG: (target, words in the text).
/// RustDDS warns of every datagram over 1500 bytes (an Ethernet frame) although it sends it whole,
/// fragmented by IP where needed: every distance message of a robot with a few cylinders is one.
const DEMOTED: &[(&str, &str)] = &[("rustdds::network::udp_sender", "Message size = ")];

impl log::Log for Forwarder {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let text = record.args().to_string();
        let demoted = DEMOTED
            .iter()
            .any(|(target, words)| record.target() == *target && text.contains(words));
        // A library's INFO is the node's DEBUG: DDS's matching and discovery are detail for finding a
        // fault (as Fast DDS logs only warnings and errors by default), not the node's course.
        let level = match record.level() {
            _ if demoted => LogLevel::Debug,
            log::Level::Error => LogLevel::Error,
            log::Level::Warn => LogLevel::Warn,
            log::Level::Info | log::Level::Debug | log::Level::Trace => LogLevel::Debug,
        };
        if level < self.level {
            return;
        }
        let line = DependencyLine {
            level,
            target: record.target().to_string(),
            text,
        };
        if self.lines.try_send(line).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn flush(&self) {}
}

/// Installs the process's `log` backend at `level`; `None` if the process has one already (the
/// node was started twice in one process: the first node hears the dependencies).
pub fn forward_dependency_logs(level: LogLevel) -> Option<DependencyLines> {
    let (sender, lines) = smol::channel::bounded(QUEUED_LINES);
    let dropped = Arc::new(AtomicU64::new(0));
    let forwarder = Forwarder {
        lines: sender,
        dropped: dropped.clone(),
        level,
    };
    log::set_boxed_logger(Box::new(forwarder)).ok()?;
    log::set_max_level(match level {
        LogLevel::Debug => log::LevelFilter::Debug,
        LogLevel::Info | LogLevel::Warn => log::LevelFilter::Warn,
        LogLevel::Error | LogLevel::Fatal => log::LevelFilter::Error,
    });
    Some(DependencyLines { lines, dropped })
}
