//! `odt replay`: a recorded motion verified offline. The recording's messages (joint states, and
//! depth clouds and transforms where recorded) go in time order through the tracking the node
//! drives, with the recording's clock, so every distance is the one the node would have
//! published; the distances are then checked against each cylinder's warning and stop
//! thresholds. Only the message decoders come from `ros`.

mod bag;
mod plot;
mod report;

use std::sync::Arc;

use thiserror::Error;

use crate::config::Config;
use crate::robot::{JointTrajectory, RobotModel, TrajectoryError};
use crate::ros::msg::{Header, JointState, PointCloud2, TFMessage, Time};
use crate::ros::names::{NameError, NodeNames, RosArgs};
use crate::tracking::{Distances, Integration, MapUpdater, Now, Rejection, Tracker, TrackerError};

pub use bag::{BagError, BagReader, BagTopics};
pub use plot::svg_plot;
pub use report::{CylinderSummary, Report, VerdictSpan, Violation, WorstMargin};

/// One message of a recording, at the time it was recorded (ns).
#[derive(Clone, Debug)]
pub enum Event {
    /// A joint state of the robots.
    Joints {
        /// When it was recorded, ns.
        time_ns: i64,
        /// The joint-state topic it came on, by index in the configuration's
        /// ([`crate::config::RobotsConfig::joint_state_topics`]): its names are its robots' own;
        /// `None`: named as the model names the joints (a CSV trajectory's columns).
        topic: Option<usize>,
        /// The message.
        state: JointState,
    },
    /// A depth cloud of one of the configured cloud topics.
    Cloud {
        /// When it was recorded, ns.
        time_ns: i64,
        /// The topic it came on (fully qualified).
        topic: String,
        /// The message, decoded only when its turn comes.
        cloud: PointCloud2,
    },
    /// Transforms of /tf or /tf_static.
    Transforms {
        /// When they were recorded, ns.
        time_ns: i64,
        /// The message.
        message: TFMessage,
        /// From /tf_static: they hold at every time.
        is_static: bool,
    },
}

impl Event {
    /// When the message was recorded, ns.
    pub fn time_ns(&self) -> i64 {
        match self {
            Event::Joints { time_ns, .. }
            | Event::Cloud { time_ns, .. }
            | Event::Transforms { time_ns, .. } => *time_ns,
        }
    }
}

/// The distances the node would have published, and when (ns: the joint state's stamp; the
/// recording's time where it has no stamp, or when the map changed under a robot standing still).
#[derive(Clone, Debug)]
pub struct Sample {
    /// When, ns (see above).
    pub time_ns: i64,
    /// The distances.
    pub distances: Distances,
}

/// Why a replay cannot go on.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// The robot or the map cannot be loaded.
    #[error(transparent)]
    Tracker(#[from] TrackerError),
    /// A CSV trajectory cannot be read, or does not fit the robot.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The recording cannot be read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A topic to read (the joint states' or a cloud topic) is not a valid ROS 2 name.
    #[error(transparent)]
    Name(#[from] NameError),
    /// `--topic` names the one robot's joint-state topic; a cell's robots each have their own.
    #[error("--topic replaces the joint-state topic of the one robot of robot.*; the {robots} robots of robots.names are read on their robots.NAME.joint_states")]
    TopicOfCell {
        /// How many robots the cell has.
        robots: usize,
    },
    /// The configuration does not fit the robot: thresholds for a cylinder it does not have.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A recorded joint state the node would drop (arrays of different lengths, a joint named
    /// twice, NaN); one that names none of the robot's joints is only counted.
    #[error("{source_name}: the joint state recorded at {time:.9} s cannot be used: {message}")]
    JointState {
        /// The recording.
        source_name: String,
        /// When it was recorded, s.
        time: f64,
        /// Why it cannot be used.
        message: String,
    },
}

/// What became of the recording's clouds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CloudCounts {
    /// Inserted into the map.
    pub integrated: u64,
    /// Rays of the integrated clouds whose free cells were skipped (no direction in single
    /// precision: OctoMap's walk never ends on them).
    pub degenerate_rays: u64,
    /// Not inserted (no transform or joint state at their stamp, malformed, superseded).
    pub skipped: Remarks,
    /// Transforms on /tf and /tf_static that were refused (the node warns about them too).
    pub bad_transforms: Remarks,
}

/// Remarks of one kind: how many, and the first few in full (a long recording may hold
/// thousands).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Remarks {
    /// How many there were.
    pub count: u64,
    /// The first ones (at most 20), in full.
    pub first: Vec<String>,
}

impl Remarks {
    const KEPT: usize = 20;

    fn push(&mut self, remark: String) {
        self.count += 1;
        if self.first.len() < Self::KEPT {
            self.first.push(remark);
        }
    }
}

/// The node's logic, fed from a recording instead of DDS: the same tracking, with the
/// recording's clock.
pub struct Replayer {
    tracker: Tracker,
    updater: MapUpdater<PointCloud2>,
    /// Where the messages come from, for errors.
    source_name: String,
    /// What became of the clouds and transforms so far.
    pub clouds: CloudCounts,
    /// Joint states that name none of the robot's joints (another robot's on the same topic).
    pub joint_states_ignored: u64,
    /// Each joint-state topic and the robots (by index) whose joint states it carries.
    joint_topics: Vec<(String, Vec<usize>)>,
    /// An event has been applied (the recording's clock has started).
    started: bool,
}

impl Replayer {
    /// The tracking of `config`, its robot and map loaded; `source_name` names the recording in
    /// errors. Fails as well when a cylinder with thresholds of its own is not the robot's.
    pub fn new(config: &Config, source_name: &str) -> Result<Self, ReplayError> {
        let (tracker, _) = config.tracker(Now::at(0))?;
        config
            .safety
            .check_cylinders(tracker.robot().cylinders().iter().map(|c| c.name.as_str()))?;
        let integrator = config.cloud_integrator(tracker.robot().clone());
        Ok(Self {
            updater: MapUpdater::new(integrator, tracker.map_to_build_on()),
            tracker,
            source_name: source_name.to_string(),
            clouds: CloudCounts::default(),
            joint_states_ignored: 0,
            joint_topics: config.robots.joint_state_topics(),
            started: false,
        })
    }

    /// The robot tracked.
    pub fn robot(&self) -> &RobotModel {
        self.tracker.robot()
    }

    /// The revision of the map the distances are computed on.
    pub fn map_revision(&self) -> u64 {
        self.tracker.map().revision
    }

    /// Applies one event; pushes the distances it gives rise to onto `samples`.
    pub fn apply(&mut self, event: Event, samples: &mut Vec<Sample>) -> Result<(), ReplayError> {
        let now = Now::at(event.time_ns());
        if !self.started {
            // The map the replay starts from is as old as the recording, not as the epoch.
            self.started = true;
            self.tracker.map_made_at(now);
        }
        match event {
            Event::Joints {
                time_ns,
                topic,
                state,
            } => {
                let taken = match topic.and_then(|t| self.joint_topics.get(t)) {
                    Some((_, robots)) => self.tracker.joint_state_of(robots, &state.input(), now),
                    None => self.tracker.joint_state(&state.input(), now),
                };
                match taken {
                    Ok(_) => {}
                    Err(Rejection::NoKnownJoint(_)) => {
                        self.joint_states_ignored += 1;
                        return Ok(());
                    }
                    Err(rejection) => {
                        return Err(ReplayError::JointState {
                            source_name: self.source_name.clone(),
                            time: time_ns as f64 * 1e-9,
                            message: rejection.to_string(),
                        })
                    }
                }
                let mut distances = self.tracker.answer(1, state.header.stamp.nanos());
                self.tracker.judge(&mut distances, now);
                // The report's time: the stamp, or where there is none, the recording's time.
                let time_ns = if distances.stamp_ns == 0 {
                    time_ns
                } else {
                    distances.stamp_ns
                };
                samples.push(Sample { time_ns, distances });
            }
            Event::Cloud { topic, cloud, .. } => {
                if let Some(remark) = self.updater.cloud(&topic, cloud, now) {
                    self.clouds.skipped.push(remark.text);
                }
            }
            Event::Transforms {
                message, is_static, ..
            } => {
                for transform in &message.transforms {
                    if let Some(remark) = self.updater.transform(&transform.stamped(), is_static) {
                        self.clouds.bad_transforms.push(remark.text);
                    }
                }
            }
        }
        self.integrate_pending(now, false, samples);
        Ok(())
    }

    /// The end of the recording: a cloud still waiting for its transform gets none.
    pub fn finish(&mut self, now_ns: i64, samples: &mut Vec<Sample>) {
        self.integrate_pending(Now::at(now_ns), true, samples);
    }

    fn integrate_pending(&mut self, now: Now, at_end: bool, samples: &mut Vec<Sample>) {
        let joints = self.tracker.joint_history();
        match self.updater.integrate(now, &*joints, at_end) {
            Some(Integration::Inserted {
                degenerate_rays, ..
            }) => {
                self.clouds.integrated += 1;
                self.clouds.degenerate_rays += degenerate_rays as u64;
                let map = Arc::new(self.updater.snapshot());
                // As the node does: the new map is answered with the last joint state.
                let (replaced, answer) = self.tracker.map_changed(map, now);
                self.updater.reclaim(replaced);
                if let Some(mut distances) = answer {
                    self.tracker.judge(&mut distances, now);
                    let time_ns = now.steady_ns.max(distances.stamp_ns);
                    samples.push(Sample { time_ns, distances });
                }
            }
            Some(Integration::Skipped { remark, .. }) => self.clouds.skipped.push(remark.text),
            Some(Integration::Wait) | None => {}
        }
    }
}

/// The topics a recording is read for: the robots' joint states' (`joint_topic` in place of the
/// one robot's), and the configured clouds' with the transforms they need.
pub fn bag_topics(config: &Config, joint_topic: Option<&str>) -> Result<BagTopics, ReplayError> {
    let names = NodeNames::new(crate::config::NODE_NAME, &RosArgs::default())?;
    let clouds = config
        .clouds
        .topics
        .iter()
        .map(|t| names.resolve(t))
        .collect::<Result<Vec<_>, _>>()?;
    let joint_states = match (joint_topic, config.robots.robots.len()) {
        (Some(topic), 1) => vec![names.resolve(topic)?],
        (Some(_), robots) => return Err(ReplayError::TopicOfCell { robots }),
        (None, _) => config
            .robots
            .joint_state_topics()
            .iter()
            .map(|(topic, _)| names.resolve(topic))
            .collect::<Result<_, _>>()?,
    };
    Ok(BagTopics {
        joint_states,
        clouds,
    })
}

/// A CSV trajectory as the joint states a recording of it would hold, stamped with its times; the
/// velocities are the trajectory's own, by central differences of its samples (one-sided at its
/// ends), as a controller that logs positions would report them.
pub fn trajectory_events(trajectory: &JointTrajectory) -> impl Iterator<Item = Event> + '_ {
    let samples = &trajectory.samples;
    samples.iter().enumerate().map(move |(k, (time, values))| {
        let before = &samples[k.saturating_sub(1)];
        let after = &samples[(k + 1).min(samples.len() - 1)];
        let span = after.0 - before.0;
        let velocity = if span > 0.0 {
            after
                .1
                .iter()
                .zip(&before.1)
                .map(|(a, b)| (a - b) / span)
                .collect()
        } else {
            Vec::new()
        };
        let time_ns = (time * 1e9).round() as i64;
        Event::Joints {
            time_ns,
            topic: None,
            state: JointState {
                header: Header {
                    stamp: Time::from_nanos(time_ns),
                    frame_id: String::new(),
                },
                name: trajectory.joints.clone(),
                position: values.clone(),
                velocity,
                effort: Vec::new(),
            },
        }
    })
}
