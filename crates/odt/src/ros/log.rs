//! The node's log: lines to stderr and /rosout, repeated ones throttled.

use std::collections::HashMap;
use std::io::Write as _;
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
    throttled: HashMap<&'static str, (Instant, u64)>,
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

    /// Logs `text`, if `level` is at or above the logger's.
    pub fn log(&mut self, level: LogLevel, text: &str) {
        if level >= self.level {
            (self.sink)(level, text);
        }
    }

    /// Logs at most once per 5 s (`THROTTLE`) for each `key`.
    pub fn throttled(&mut self, key: &'static str, level: LogLevel, text: &str) {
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
