//! rosbag2 recordings in MCAP storage (the ROS 2 default since Iron): the bag directory's
//! `metadata.yaml` names the files, each file's channels name the topic, the type and the
//! encoding (CDR), and the messages are read in the order of the time they were recorded.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::io::Read;
use std::path::{Path, PathBuf};

use thiserror::Error;
use yaml_rust2::{Yaml, YamlLoader};

use crate::ros::cdr;
use crate::ros::msg::{JointState, PointCloud2, TFMessage};

use super::Event;

/// A recording that cannot be read; names the file, and the topic and time where it can.
#[derive(Debug, Error)]
pub enum BagError {
    /// A file of the recording (or its `metadata.yaml`) cannot be opened or read.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The bag's `metadata.yaml` is not YAML, lists no files, or names a storage other than
    /// MCAP.
    #[error("{path}: {message}")]
    Metadata {
        /// The `metadata.yaml`.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An MCAP file ends early or holds a record that cannot be read.
    #[error("{path}: truncated or corrupt MCAP after {messages} messages: {message}")]
    Mcap {
        /// The MCAP file.
        path: PathBuf,
        /// The messages read before, over all files.
        messages: u64,
        /// What the MCAP reader says.
        message: String,
    },
    /// A topic read has another message type than the one ODT reads it as.
    #[error("{path}: topic {topic} has type {found}, not {expected}")]
    Type {
        /// The MCAP file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its type in the recording (empty without a schema).
        found: String,
        /// The type ODT reads it as.
        expected: &'static str,
    },
    /// A topic read is recorded in an encoding other than CDR.
    #[error("{path}: topic {topic} is encoded as '{encoding}', not CDR")]
    Encoding {
        /// The MCAP file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its message encoding.
        encoding: String,
    },
    /// A message of a topic read is not a valid CDR encoding of its type.
    #[error(
        "{path}: topic {topic}: the message recorded at {time:.9} s cannot be decoded: {message}"
    )]
    Decode {
        /// The MCAP file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// When the message was recorded, s.
        time: f64,
        /// Why it cannot be decoded.
        message: String,
    },
    /// The recording holds no joint state on the joint states' topic: nothing to verify.
    #[error("{path}: no message on {topic}; the recording has: {topics}")]
    NoMessages {
        /// The bag.
        path: PathBuf,
        /// The joint states' topic.
        topic: String,
        /// The topics the recording has, with their types.
        topics: String,
    },
    /// A message was recorded more than the reordering window (1 s) before one already handed
    /// out: the time order cannot be restored.
    #[error("{path}: topic {topic}: a message recorded at {time:.9} s comes after one at {later:.9} s, more than {window} s out of time order")]
    OutOfOrder {
        /// The bag.
        path: PathBuf,
        /// The late message's topic.
        topic: String,
        /// When the late message was recorded, s.
        time: f64,
        /// When the message already handed out was recorded, s.
        later: f64,
        /// The reordering window, s.
        window: f64,
    },
}

/// The topics a replay reads.
#[derive(Clone, Debug, PartialEq)]
pub struct BagTopics {
    /// The robots' joint states (fully qualified), one topic per entry.
    pub joint_states: Vec<String>,
    /// Depth clouds; with any, `/tf` and `/tf_static` are read too.
    pub clouds: Vec<String>,
}

/// What a topic is read as.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// Of the joint-state topic of this index.
    Joints(usize),
    Cloud,
    Tf {
        is_static: bool,
    },
}

impl Kind {
    fn type_name(self) -> &'static str {
        match self {
            Kind::Joints(_) => "sensor_msgs/msg/JointState",
            Kind::Cloud => "sensor_msgs/msg/PointCloud2",
            Kind::Tf { .. } => "tf2_msgs/msg/TFMessage",
        }
    }
}

/// The longest record a recording may hold beyond its file's size (in a compressed chunk), bytes.
const MAX_RECORD: usize = 64 << 20;

/// Messages within this much of the newest recorded time are held back and sorted: a recorder's
/// threads may write them slightly out of order.
const REORDER_WINDOW_NS: u64 = 1_000_000_000;

/// An event with its place in the recording: by recorded time, then by file order.
struct Queued {
    key: (u64, u64),
    topic: String,
    event: Event,
}

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.cmp(&other.key)
    }
}

type Source = Box<dyn Read>;

/// The events of a recording in time order; an error ends it.
pub struct BagReader {
    /// The bag (directory or file), for errors about the whole recording.
    path: PathBuf,
    files: std::vec::IntoIter<PathBuf>,
    total_bytes: u64,
    current: Option<(PathBuf, mcap::io::MessageReader<Source>)>,
    open: Box<dyn FnMut(std::fs::File) -> Source>,
    topics: BTreeMap<String, Kind>,
    joint_topics: Vec<String>,
    queue: BinaryHeap<Reverse<Queued>>,
    newest: u64,
    /// The recorded time of the last message handed out, ns.
    released: Option<u64>,
    order: u64,
    messages: u64,
    /// Every topic seen, with its type, for the error when the joint states' is not among them.
    seen: BTreeMap<String, String>,
    /// Per joint-state topic, the messages read.
    joint_messages: Vec<u64>,
    done: bool,
}

impl BagReader {
    /// Opens a bag directory (its `metadata.yaml` lists the files) or one `.mcap` file. `open`
    /// wraps each file as it is read (a progress bar counts its bytes).
    pub fn open(
        path: &Path,
        topics: &BagTopics,
        open: Box<dyn FnMut(std::fs::File) -> Source>,
    ) -> Result<Self, BagError> {
        let files = bag_files(path)?;
        let mut total_bytes = 0;
        for file in &files {
            total_bytes += std::fs::metadata(file)
                .map_err(|error| BagError::Io {
                    path: file.clone(),
                    error,
                })?
                .len();
        }
        let mut kinds = BTreeMap::new();
        for (index, topic) in topics.joint_states.iter().enumerate() {
            kinds.insert(topic.clone(), Kind::Joints(index));
        }
        for cloud in &topics.clouds {
            kinds.insert(cloud.clone(), Kind::Cloud);
        }
        if !topics.clouds.is_empty() {
            kinds.insert("/tf".into(), Kind::Tf { is_static: false });
            kinds.insert("/tf_static".into(), Kind::Tf { is_static: true });
        }
        Ok(Self {
            path: path.to_path_buf(),
            files: files.into_iter(),
            total_bytes,
            current: None,
            open,
            topics: kinds,
            joint_topics: topics.joint_states.clone(),
            queue: BinaryHeap::new(),
            newest: 0,
            released: None,
            order: 0,
            messages: 0,
            seen: BTreeMap::new(),
            joint_messages: vec![0; topics.joint_states.len()],
            done: false,
        })
    }

    /// The bytes of every file of the recording.
    pub fn total_bytes(&self) -> u64 {
        self.total_bytes
    }

    /// The next message of a topic read, in file order; `None` at the end of the last file.
    fn read_next(&mut self) -> Result<Option<Queued>, BagError> {
        loop {
            let Some((file, reader)) = &mut self.current else {
                let Some(file) = self.files.next() else {
                    return Ok(None);
                };
                let handle = std::fs::File::open(&file).map_err(|error| BagError::Io {
                    path: file.clone(),
                    error,
                })?;
                let size = handle.metadata().map_or(0, |m| m.len());
                // The reader sizes its buffer by the length a record claims: a damaged length
                // would be an allocation of any size (or a capacity overflow, a panic). No record
                // is longer than its file, except one in a compressed chunk: those up to 64 MiB.
                let limit = usize::try_from(size).unwrap_or(usize::MAX).max(MAX_RECORD);
                let options =
                    mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit);
                let reader =
                    mcap::io::MessageReader::new_with_options((self.open)(handle), options);
                self.current = Some((file, reader));
                continue;
            };
            // mcap subtracts lengths a damaged file gives it: its panic is this file's error
            // (the reader is dropped with the recording).
            let next =
                crate::caught::caught(|| reader.next()).map_err(|message| BagError::Mcap {
                    path: file.clone(),
                    messages: self.messages,
                    message,
                })?;
            let Some(message) = next else {
                self.current = None;
                continue;
            };
            let message = message.map_err(|e| BagError::Mcap {
                path: file.clone(),
                messages: self.messages,
                message: e.to_string(),
            })?;
            self.messages += 1;
            let channel = &message.channel;
            let type_name = channel
                .schema
                .as_ref()
                .map_or_else(String::new, |s| s.name.clone());
            if !self.seen.contains_key(&channel.topic) {
                self.seen.insert(channel.topic.clone(), type_name.clone());
            }
            let Some(&kind) = self.topics.get(&channel.topic) else {
                continue;
            };
            if type_name != kind.type_name() {
                return Err(BagError::Type {
                    path: file.clone(),
                    topic: channel.topic.clone(),
                    found: type_name,
                    expected: kind.type_name(),
                });
            }
            if channel.message_encoding != "cdr" {
                return Err(BagError::Encoding {
                    path: file.clone(),
                    topic: channel.topic.clone(),
                    encoding: channel.message_encoding.clone(),
                });
            }
            let time_ns = i64::try_from(message.log_time).unwrap_or(i64::MAX);
            let decode_error = |e: cdr::CdrError| BagError::Decode {
                path: file.clone(),
                topic: channel.topic.clone(),
                time: time_ns as f64 * 1e-9,
                message: e.to_string(),
            };
            let data = &message.data;
            let event = match kind {
                Kind::Joints(topic) => {
                    if let Some(count) = self.joint_messages.get_mut(topic) {
                        *count += 1;
                    }
                    Event::Joints {
                        time_ns,
                        topic: Some(topic),
                        state: cdr::decode::<JointState>(data, kind.type_name())
                            .map_err(decode_error)?,
                    }
                }
                Kind::Cloud => Event::Cloud {
                    time_ns,
                    topic: channel.topic.clone(),
                    cloud: cdr::decode::<PointCloud2>(data, kind.type_name())
                        .map_err(decode_error)?,
                },
                Kind::Tf { is_static } => Event::Transforms {
                    time_ns,
                    message: cdr::decode::<TFMessage>(data, kind.type_name())
                        .map_err(decode_error)?,
                    is_static,
                },
            };
            self.order += 1;
            return Ok(Some(Queued {
                key: (message.log_time, self.order),
                topic: channel.topic.clone(),
                event,
            }));
        }
    }

    fn next_event(&mut self) -> Result<Option<Event>, BagError> {
        loop {
            let ready = self
                .queue
                .peek()
                .is_some_and(|q| q.0.key.0.saturating_add(REORDER_WINDOW_NS) <= self.newest);
            if ready {
                break;
            }
            match self.read_next()? {
                Some(queued) => {
                    self.newest = self.newest.max(queued.key.0);
                    if let Some(released) = self.released {
                        if queued.key.0 < released {
                            return Err(BagError::OutOfOrder {
                                path: self.path.clone(),
                                topic: queued.topic,
                                time: queued.key.0 as f64 * 1e-9,
                                later: released as f64 * 1e-9,
                                window: REORDER_WINDOW_NS as f64 * 1e-9,
                            });
                        }
                    }
                    self.queue.push(Reverse(queued));
                }
                None => break,
            }
        }
        match self.queue.pop() {
            Some(Reverse(queued)) => {
                self.released = Some(queued.key.0);
                Ok(Some(queued.event))
            }
            None if self.joint_messages.contains(&0) => Err(BagError::NoMessages {
                path: self.path.clone(),
                topic: self
                    .joint_topics
                    .iter()
                    .zip(&self.joint_messages)
                    .find(|(_, &count)| count == 0)
                    .map_or(String::new(), |(topic, _)| topic.clone()),
                topics: if self.seen.is_empty() {
                    "no messages at all".into()
                } else {
                    self.seen
                        .iter()
                        .map(|(topic, type_name)| format!("{topic} ({type_name})"))
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            }),
            None => Ok(None),
        }
    }
}

impl Iterator for BagReader {
    type Item = Result<Event, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let next = self.next_event().transpose();
        if !matches!(next, Some(Ok(_))) {
            self.done = true;
        }
        next
    }
}

/// The MCAP files of a bag: those `metadata.yaml` lists, in order; or the file itself.
fn bag_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    if !path.is_dir() {
        std::fs::metadata(path).map_err(|error| BagError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        return Ok(vec![path.to_path_buf()]);
    }
    let metadata_path = path.join("metadata.yaml");
    let metadata_error = |message: String| BagError::Metadata {
        path: metadata_path.clone(),
        message,
    };
    let text = std::fs::read_to_string(&metadata_path).map_err(|error| BagError::Io {
        path: metadata_path.clone(),
        error,
    })?;
    let documents =
        YamlLoader::load_from_str(&text).map_err(|e| metadata_error(format!("not YAML: {e}")))?;
    let info = documents
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .filter(|i| !i.is_badvalue())
        .ok_or_else(|| metadata_error("no rosbag2_bagfile_information".into()))?;
    let storage = info["storage_identifier"].as_str().unwrap_or("");
    if storage != "mcap" {
        return Err(metadata_error(format!(
            "storage '{storage}' is not read; only MCAP ('mcap') is (convert with `ros2 bag convert`)"
        )));
    }
    let files: Vec<PathBuf> = match &info["relative_file_paths"] {
        Yaml::Array(entries) => entries
            .iter()
            .map(|e| {
                e.as_str()
                    .map(|name| path.join(name))
                    .ok_or_else(|| metadata_error(format!("relative_file_paths entry {e:?}")))
            })
            .collect::<Result<_, _>>()?,
        _ => return Err(metadata_error("no relative_file_paths list".into())),
    };
    if files.is_empty() {
        return Err(metadata_error("relative_file_paths is empty".into()));
    }
    Ok(files)
}
