//! The demo's other half: a joint trajectory played as `joint_states` over DDS at a fixed rate,
//! in a loop, as a robot driver would publish them; the node's `distances` received back, each
//! with the positions it answers and the node's safety verdict of it.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use futures::{FutureExt, StreamExt};

use crate::robot::JointTrajectory;

use super::dds::{new_node, publisher, reliable, spin, subscription, DdsSettings};
use super::msg::{DistanceArray, Header, JointState, SafetyState, Time};
use super::names::{NodeNames, RosArgs};
use super::security::Security;
use super::NodeError;

/// How the trajectory is played.
#[derive(Clone, Copy, Debug)]
pub struct PlayerSettings<'a> {
    /// The DDS domain and networks of the player's own node.
    pub dds: DdsSettings,
    /// Its DDS Security: the node's (the enclave must allow publishing the joint states).
    pub security: &'a Security,
    /// Joint states per second.
    pub rate: f64,
    /// Stop after this long, s; `None`: until told to stop.
    pub duration: Option<f64>,
    /// Per robot, its joint-state topic and the prefix of its joints in the trajectory (`""`:
    /// all of them): each driver publishes its robot's joints without the prefix.
    pub drivers: &'a [(String, String)],
}

/// A distance array from the node, and what it answers.
pub struct Answer<'a> {
    /// The distance array received.
    pub distances: &'a DistanceArray,
    /// The trajectory's time and the positions published with the distances' stamp; `None`
    /// when the stamp is not one of the recent joint states (another publisher's).
    pub played: Option<(f64, &'a [f64])>,
    /// The node's verdict of the same joint state (published just after the distances, on
    /// another topic), if it came before the next distances.
    pub verdict: Option<&'a SafetyState>,
}

/// `distances` with the joint state of its stamp among those `sent` (stamp, trajectory time,
/// positions), and its `verdict`.
fn answer_to<'a>(
    sent: &'a VecDeque<(Time, f64, Vec<f64>)>,
    distances: &'a DistanceArray,
    verdict: Option<&'a SafetyState>,
) -> Answer<'a> {
    let played = sent
        .iter()
        .find(|(stamp, _, _)| *stamp == distances.header.stamp)
        .map(|(_, time, positions)| (*time, positions.as_slice()));
    Answer {
        distances,
        played,
        verdict,
    }
}

/// Joint states remembered for matching answers to them.
const REMEMBERED: usize = 256;

/// Plays `trajectory` until `stop` receives or the duration is over; calls `on_answer` for every
/// distance array received.
pub fn play(
    trajectory: &JointTrajectory,
    settings: &PlayerSettings<'_>,
    stop: smol::channel::Receiver<()>,
    mut on_answer: impl FnMut(Answer),
) -> Result<(), NodeError> {
    let names = NodeNames::new("odt_demo", &RosArgs::default())?;
    let (context, _) = settings.dds.context(settings.security)?;
    let mut node = new_node(&context, &names, false)?;
    // Per driver: its publisher, and which of the trajectory's joints it publishes, by what name.
    let mut drivers = Vec::with_capacity(settings.drivers.len());
    for (topic, prefix) in settings.drivers {
        let joints: Vec<(usize, String)> = trajectory
            .joints
            .iter()
            .enumerate()
            .filter_map(|(i, name)| {
                name.strip_prefix(prefix.as_str())
                    .map(|n| (i, n.to_string()))
            })
            .collect();
        drivers.push((
            publisher::<JointState>(&mut node, &names, topic, reliable(10))?,
            joints,
        ));
    }
    let distances = subscription::<DistanceArray>(&mut node, &names, "distances", reliable(10))?;
    let safety = subscription::<SafetyState>(&mut node, &names, "safety", reliable(10))?;
    spin(&mut node)?;

    let (first, last) = trajectory.span();
    let period = last - first;
    let started = Instant::now();
    let mut sent: VecDeque<(Time, f64, Vec<f64>)> = VecDeque::with_capacity(REMEMBERED);
    let mut verdicts: VecDeque<SafetyState> = VecDeque::with_capacity(REMEMBERED);
    let tick = Duration::from_secs_f64(1.0 / settings.rate.max(1e-3));
    let mut pending: Option<DistanceArray> = None;
    smol::block_on(async {
        let mut timer = smol::Timer::interval(tick);
        let mut answers = std::pin::pin!(distances.async_stream());
        let mut states = std::pin::pin!(safety.async_stream());
        loop {
            futures::select! {
                _ = timer.next().fuse() => {
                    let elapsed = started.elapsed().as_secs_f64();
                    if settings.duration.is_some_and(|d| elapsed >= d) {
                        break;
                    }
                    let time = if period > 0.0 { first + elapsed % period } else { first };
                    let positions = trajectory.at(time);
                    let stamp = Time::now();
                    for (publisher, joints) in &drivers {
                        let message = JointState {
                            header: Header { stamp, frame_id: String::new() },
                            name: joints.iter().map(|(_, name)| name.clone()).collect(),
                            position: joints.iter().map(|&(i, _)| positions[i]).collect(),
                            velocity: Vec::new(),
                            effort: Vec::new(),
                        };
                        // A node not yet matched or slow to acknowledge loses this one, as a real
                        // driver's subscriber would: the next comes a tick later.
                        let _ = publisher.publish(message);
                    }
                    if sent.len() == REMEMBERED {
                        sent.pop_front();
                    }
                    sent.push_back((stamp, time, positions));
                }
                answer = answers.select_next_some() => {
                    if let Ok((array, _)) = answer {
                        // The node publishes the verdict just after the distances: they wait for it,
                        // until the next distances come.
                        let verdict = verdicts.iter().find(|v| v.header.stamp == array.header.stamp).cloned();
                        match verdict {
                            Some(v) => on_answer(answer_to(&sent, &array, Some(&v))),
                            None => {
                                if let Some(previous) = pending.replace(array) {
                                    on_answer(answer_to(&sent, &previous, None));
                                }
                            }
                        }
                    }
                }
                state = states.select_next_some() => {
                    if let Ok((state, _)) = state {
                        if let Some(array) = pending.take_if(|a| a.header.stamp == state.header.stamp) {
                            on_answer(answer_to(&sent, &array, Some(&state)));
                        }
                        if verdicts.len() == REMEMBERED {
                            verdicts.pop_front();
                        }
                        verdicts.push_back(state);
                    }
                }
                _ = stop.recv().fuse() => break,
            }
        }
    });
    Ok(())
}
