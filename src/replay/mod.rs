//! `odt replay`: a recorded motion verified offline. The recording's messages (joint states, and
//! depth clouds and transforms where recorded) go in time order through the node's own tracker
//! and cloud integration, so every distance is the one the node would have published; the
//! distances are then checked against each cylinder's warning and stop thresholds.

mod bag;
mod plot;
mod report;

use std::sync::Arc;

use thiserror::Error;

use crate::config::Config;
use crate::map::OccupancyMap;
use crate::robot::{JointTrajectory, RobotModel, TrajectoryError};
use crate::ros::msg::{DistanceArray, Header, JointState, PointCloud2, TFMessage, Time};
use crate::ros::names::{NameError, NodeNames, RosArgs};
use crate::ros::sensing::{CloudContext, CloudIntegrator, Integration};
use crate::ros::tf::TfBuffer;
use crate::ros::tracker::{JointHistory, Rejection, Tracker, TrackerError};

pub use bag::{BagError, BagReader, BagTopics};
pub use plot::svg_plot;
pub use report::{CylinderSummary, Report, Violation};

/// One message of a recording, at the time it was recorded (ns).
#[derive(Clone, Debug)]
pub enum Event {
    Joints {
        time_ns: i64,
        state: JointState,
    },
    Cloud {
        time_ns: i64,
        topic: String,
        cloud: PointCloud2,
    },
    Transforms {
        time_ns: i64,
        message: TFMessage,
        is_static: bool,
    },
}

impl Event {
    pub fn time_ns(&self) -> i64 {
        match self {
            Event::Joints { time_ns, .. }
            | Event::Cloud { time_ns, .. }
            | Event::Transforms { time_ns, .. } => *time_ns,
        }
    }
}

/// The distances the node would have published, and when (ns: the joint state's stamp, or the
/// recording's time when the map changed under a robot standing still).
#[derive(Clone, Debug)]
pub struct Sample {
    pub time_ns: i64,
    pub distances: DistanceArray,
}

#[derive(Debug, Error)]
pub enum ReplayError {
    #[error(transparent)]
    Tracker(#[from] TrackerError),
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error(transparent)]
    Name(#[from] NameError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("{source_name}: the joint state recorded at {time:.9} s cannot be used: {message}")]
    JointState {
        source_name: String,
        time: f64,
        message: String,
    },
}

/// What became of the recording's clouds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CloudCounts {
    pub integrated: u64,
    /// Not inserted (no transform or joint state at their stamp, malformed, superseded).
    pub skipped: Remarks,
    /// Transforms on /tf and /tf_static that were refused (the node warns about them too).
    pub bad_transforms: Remarks,
}

/// Remarks of one kind: how many, and the first few in full (a long recording may hold
/// thousands).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Remarks {
    pub count: u64,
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

/// The node's logic, fed from a recording instead of DDS.
pub struct Replayer {
    tracker: Tracker,
    integrator: CloudIntegrator,
    /// The map clouds go into; the tracker computes on a copy of it.
    map: OccupancyMap,
    tf: TfBuffer,
    history: JointHistory,
    /// A cloud whose transform or joint state has not come yet, with its arrival time.
    pending: Option<(i64, String, PointCloud2)>,
    /// The stamp of the last joint state used.
    last_stamp: Option<Time>,
    /// Where the messages come from, for errors.
    source_name: String,
    pub clouds: CloudCounts,
    /// Joint states that name none of the robot's joints (another robot's on the same topic).
    pub joint_states_ignored: u64,
}

impl Replayer {
    pub fn new(config: &Config, source_name: &str) -> Result<Self, ReplayError> {
        let (tracker, _) = Tracker::load(config)?;
        config
            .safety
            .check_cylinders(tracker.robot().cylinders().iter().map(|c| c.name.as_str()))?;
        let map = tracker.map_to_build_on().map_err(TrackerError::from)?;
        Ok(Self {
            integrator: CloudIntegrator::new(config, tracker.robot().clone()),
            tracker,
            map,
            tf: TfBuffer::default(),
            history: JointHistory::default(),
            pending: None,
            last_stamp: None,
            source_name: source_name.to_string(),
            clouds: CloudCounts::default(),
            joint_states_ignored: 0,
        })
    }

    pub fn robot(&self) -> &RobotModel {
        self.tracker.robot()
    }

    /// The revision of the map the distances are computed on.
    pub fn map_revision(&self) -> u64 {
        self.tracker.map().map_or(0, |m| m.revision)
    }

    /// Applies one event; pushes the distances it gives rise to onto `samples`.
    pub fn apply(&mut self, event: Event, samples: &mut Vec<Sample>) -> Result<(), ReplayError> {
        let now_ns = event.time_ns();
        match event {
            Event::Joints { time_ns, state } => {
                match self.tracker.apply(&state) {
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
                // An unstamped joint state stands at the time it was recorded.
                let stamp = if state.header.stamp == Time::default() {
                    Time::from_nanos(time_ns)
                } else {
                    state.header.stamp
                };
                self.history
                    .push(stamp.nanos(), self.tracker.positions().clone());
                self.last_stamp = Some(stamp);
                samples.push(self.answer(stamp, stamp.nanos()));
            }
            Event::Cloud {
                time_ns,
                topic,
                cloud,
            } => {
                if let Some((_, topic, _)) = self.pending.take() {
                    self.clouds
                        .skipped
                        .push(format!("{topic}: a cloud superseded by a newer one"));
                }
                self.pending = Some((time_ns, topic, cloud));
            }
            Event::Transforms {
                message, is_static, ..
            } => {
                for transform in &message.transforms {
                    if let Err(e) = self.tf.insert(transform, is_static) {
                        let topic = if is_static { "/tf_static" } else { "/tf" };
                        self.clouds
                            .bad_transforms
                            .push(format!("{topic}: transform ignored: {e}"));
                    }
                }
            }
        }
        self.integrate_pending(now_ns, false, samples);
        Ok(())
    }

    /// The distances at the last known positions, stamped `stamp`, as a sample at `time_ns`.
    fn answer(&mut self, stamp: Time, time_ns: i64) -> Sample {
        let header = Header {
            stamp,
            frame_id: self.robot().world_frame.clone(),
        };
        let (distances, _, _) = self.tracker.distances(header);
        Sample { time_ns, distances }
    }

    /// The end of the recording: a cloud still waiting for its transform gets none.
    pub fn finish(&mut self, now_ns: i64, samples: &mut Vec<Sample>) {
        self.integrate_pending(now_ns, true, samples);
    }

    fn integrate_pending(&mut self, now_ns: i64, at_end: bool, samples: &mut Vec<Sample>) {
        let Some((arrived, topic, cloud)) = self.pending.take() else {
            return;
        };
        let waited_out =
            at_end || (now_ns.saturating_sub(arrived)) as f64 * 1e-9 > self.integrator.config.wait;
        let history = &self.history;
        let outcome = self.integrator.integrate(
            &mut self.map,
            &cloud,
            &topic,
            &CloudContext {
                now_ns: arrived,
                waited_out,
                tf: &self.tf,
                joints: &|stamp, tolerance| history.at(stamp, tolerance),
            },
        );
        match outcome {
            Integration::Inserted { .. } => {
                self.clouds.integrated += 1;
                self.tracker.replace_map(Arc::new(self.map.clone()));
                // As the node does: the new map is answered with the last joint state.
                if let Some(stamp) = self.last_stamp {
                    samples.push(self.answer(stamp, now_ns.max(stamp.nanos())));
                }
            }
            Integration::Wait => self.pending = Some((arrived, topic, cloud)),
            Integration::Skipped(skip) => self.clouds.skipped.push(skip.message),
        }
    }
}

/// The topics a recording is read for: the joint states', and the configured clouds' with the
/// transforms they need.
pub fn bag_topics(config: &Config, joint_topic: &str) -> Result<BagTopics, ReplayError> {
    let names = NodeNames::new(crate::config::NODE_NAME, &RosArgs::default())?;
    let clouds = config
        .clouds
        .topics
        .iter()
        .map(|t| names.resolve(t))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(BagTopics {
        joint_states: names.resolve(joint_topic)?,
        clouds,
    })
}

/// A CSV trajectory as the joint states a recording of it would hold, stamped with its times.
pub fn trajectory_events(trajectory: &JointTrajectory) -> impl Iterator<Item = Event> + '_ {
    trajectory.samples.iter().map(|(time, values)| {
        let time_ns = (time * 1e9).round() as i64;
        Event::Joints {
            time_ns,
            state: JointState {
                header: Header {
                    stamp: Time::from_nanos(time_ns),
                    frame_id: String::new(),
                },
                name: trajectory.joints.clone(),
                position: values.clone(),
                velocity: Vec::new(),
                effort: Vec::new(),
            },
        }
    })
}
