//! The safety verdict: from the distances of one joint state (or, between them, from the clock
//! alone) to OK, WARNING, PROTECTIVE_STOP or UNKNOWN, with the cylinder that decided it and every
//! cause. Thresholds are constant per cylinder, or the protective separation distance of
//! ISO/TS 15066 (5.5.4) speed and separation monitoring. Entering a state is immediate; leaving
//! one needs the distance above the threshold plus the hysteresis for the hold time. What cannot
//! be verified from current data is UNKNOWN, never OK.

use crate::distance::{CylinderDistance, Status};

/// The verdict's states, with their values in `odt_msgs/SafetyState.state`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafetyState {
    /// Every cylinder is verified clear of its thresholds.
    Ok = 0,
    /// Some cylinder is at or below its warning threshold.
    Warning = 1,
    /// Some cylinder is at or below its stop threshold: the cell should stop.
    ProtectiveStop = 2,
    /// Something could not be verified from current data.
    Unknown = 3,
}

impl SafetyState {
    /// The constant's name in `odt_msgs/SafetyState`, such as `PROTECTIVE_STOP`.
    pub fn name(self) -> &'static str {
        match self {
            SafetyState::Ok => "OK",
            SafetyState::Warning => "WARNING",
            SafetyState::ProtectiveStop => "PROTECTIVE_STOP",
            SafetyState::Unknown => "UNKNOWN",
        }
    }

    /// The state whose `odt_msgs/SafetyState.state` value is `value`.
    pub fn from_value(value: u8) -> Option<Self> {
        [
            SafetyState::Ok,
            SafetyState::Warning,
            SafetyState::ProtectiveStop,
            SafetyState::Unknown,
        ]
        .into_iter()
        .find(|s| *s as u8 == value)
    }

    /// Which of two states wins across cylinders: PROTECTIVE_STOP > UNKNOWN > WARNING > OK.
    pub fn precedence(self) -> u8 {
        match self {
            SafetyState::Ok => 0,
            SafetyState::Warning => 1,
            SafetyState::Unknown => 2,
            SafetyState::ProtectiveStop => 3,
        }
    }

    fn worst(self, other: Self) -> Self {
        if other.precedence() > self.precedence() {
            other
        } else {
            self
        }
    }
}

/// Which threshold a distance is at or below.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// At or below [`Thresholds::warning`].
    Warning,
    /// At or below [`Thresholds::stop`]: a protective stop.
    Stop,
}

impl Level {
    /// Every level, the milder first.
    pub const ALL: [Level; 2] = [Level::Warning, Level::Stop];

    /// The level's name in reports and plots: `warning` or `stop`.
    pub fn name(self) -> &'static str {
        match self {
            Level::Warning => "warning",
            Level::Stop => "stop",
        }
    }

    fn state(self) -> SafetyState {
        match self {
            Level::Warning => SafetyState::Warning,
            Level::Stop => SafetyState::ProtectiveStop,
        }
    }
}

/// The separation distances a cylinder must keep: a distance at or below one violates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// m; at or below: a warning.
    pub warning: f64,
    /// m, at most `warning`; at or below: a protective stop.
    pub stop: f64,
}

impl Thresholds {
    /// The threshold of `level`, m.
    pub fn distance(&self, level: Level) -> f64 {
        match level {
            Level::Warning => self.warning,
            Level::Stop => self.stop,
        }
    }

    /// A distance at or below the threshold of `level` violates it.
    pub fn violates(&self, level: Level, distance: f64) -> bool {
        distance <= self.distance(level)
    }

    /// The most severe level `distance` violates, if any.
    pub fn violated(&self, distance: f64) -> Option<Level> {
        Level::ALL
            .into_iter()
            .rev()
            .find(|&level| self.violates(level, distance))
    }

    fn raised(&self, by: f64) -> Self {
        Self {
            warning: self.warning + by,
            stop: self.stop + by,
        }
    }
}

/// Where an obstacle came from, for the separation distance: configured structure does not
/// move and needs no sensor allowance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Obstacle {
    /// Any occupied cell: constant thresholds do not tell obstacles apart.
    Any,
    /// A cell of a CAD model or of `map.file`.
    Static,
    /// A cell a depth cloud put in (possibly a person).
    Sensed,
    /// A cylinder of another robot: it moves at that robot's speed, and its pose comes from
    /// joint states, as the robot's own.
    Robot,
}

impl Obstacle {
    /// `any`, `static` or `sensed`, as `odt_msgs/SafetyState.obstacle` names it.
    pub fn name(self) -> &'static str {
        match self {
            Obstacle::Any => "any",
            Obstacle::Static => "static",
            Obstacle::Sensed => "sensed",
            Obstacle::Robot => "robot",
        }
    }
}

/// ISO/TS 15066 (5.5.4) speed and separation monitoring: the parameters of the protective
/// separation distance `S_p = S_h + S_r + S_s + C + Z_d + Z_r`.
#[derive(Clone, Debug, PartialEq)]
pub struct Ssm {
    /// The robot's reaction time `T_r` without ODT's own delay, s.
    pub reaction_time: f64,
    /// The robot's stopping time `T_s`, s.
    pub stopping_time: f64,
    /// The stopping distance by speed, (m/s, m) by increasing speed from 0, linearly
    /// interpolated (beyond the last speed the last segment goes on); empty: `S_s = v_r T_s`.
    pub stopping_distances: Vec<(f64, f64)>,
    /// The assumed human speed `v_h`, m/s.
    pub human_speed: f64,
    /// ISO 13855's 2.0 m/s where `S_p` with it is at most 0.5 m, else `human_speed`.
    pub iso13855_speed: bool,
    /// The intrusion distance `C`, m (sensed obstacles only).
    pub intrusion_distance: f64,
    /// The sensor's position uncertainty `Z_d`, m (sensed obstacles only).
    pub sensor_uncertainty: f64,
    /// The robot's position uncertainty `Z_r`, m.
    pub robot_uncertainty: f64,
    /// A warning at or below `S_p` plus this, m.
    pub warning_margin: f64,
}

/// The terms of one protective separation distance, m (and the speeds and times used).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Separation {
    /// `S_h = v_h (T_r + T_s)`: the human's approach meanwhile.
    pub human: f64,
    /// `S_r = v_r T_r`: the robot's approach during its reaction time.
    pub reaction: f64,
    /// `S_s`: the robot's approach while it stops.
    pub stopping: f64,
    /// `C`: intrusion distance.
    pub intrusion: f64,
    /// `Z_d`: sensor uncertainty.
    pub sensor: f64,
    /// `Z_r`: robot uncertainty.
    pub robot: f64,
    /// `v_h` used, m/s.
    pub human_speed: f64,
    /// `T_r` used (the configured one plus ODT's delay), s.
    pub reaction_time: f64,
}

impl Separation {
    /// `S_p`, m.
    pub fn total(&self) -> f64 {
        self.human + self.reaction + self.stopping + self.intrusion + self.sensor + self.robot
    }
}

/// Above this, ISO 13855's 2.0 m/s gives way to the configured human speed, m.
const ISO13855_LIMIT: f64 = 0.5;
/// ISO 13855's approach speed for distances up to [`ISO13855_LIMIT`], m/s.
const ISO13855_SPEED: f64 = 2.0;

impl Ssm {
    /// The protective separation distance for a robot approaching at `approach_speed` (m/s,
    /// >= 0) an obstacle of `obstacle` (any: as sensed), with ODT's own `delay` (s) added to the reaction time.
    pub fn separation(&self, approach_speed: f64, delay: f64, obstacle: Obstacle) -> Separation {
        let with = |human_speed: f64| self.terms(approach_speed, delay, obstacle, human_speed);
        if self.iso13855_speed {
            let fast = with(ISO13855_SPEED);
            if fast.total() <= ISO13855_LIMIT {
                return fast;
            }
        }
        with(self.human_speed)
    }

    /// The protective separation distance between a robot approaching at `approach_speed` and
    /// another robot's cylinder approaching at `obstacle_speed` (m/s, >= 0): the other robot's
    /// speed in place of the human's (no ISO 13855 speed: it is no person), no intrusion and no
    /// sensor allowance (both poses come from joint states), each robot's position uncertainty;
    /// ODT's own `delay` (s) added to the reaction time.
    pub fn robot_separation(
        &self,
        approach_speed: f64,
        obstacle_speed: f64,
        delay: f64,
    ) -> Separation {
        self.terms(approach_speed, delay, Obstacle::Robot, obstacle_speed)
    }

    /// The terms of `S_p` towards `obstacle` approaching at `obstacle_speed` (a human's, or
    /// another robot's): `C` and `Z_d` for sensed obstacles only, `Z_r` for each robot.
    fn terms(
        &self,
        approach_speed: f64,
        delay: f64,
        obstacle: Obstacle,
        obstacle_speed: f64,
    ) -> Separation {
        let reaction_time = self.reaction_time + delay.max(0.0);
        let sensed = matches!(obstacle, Obstacle::Sensed | Obstacle::Any);
        let robots = if obstacle == Obstacle::Robot {
            2.0
        } else {
            1.0
        };
        Separation {
            human: obstacle_speed * (reaction_time + self.stopping_time),
            reaction: approach_speed * reaction_time,
            stopping: self.stopping_distance(approach_speed),
            intrusion: if sensed { self.intrusion_distance } else { 0.0 },
            sensor: if sensed { self.sensor_uncertainty } else { 0.0 },
            robot: robots * self.robot_uncertainty,
            human_speed: obstacle_speed,
            reaction_time,
        }
    }

    /// `S_s` at `speed`, m.
    fn stopping_distance(&self, speed: f64) -> f64 {
        let table = &self.stopping_distances;
        if table.len() < 2 {
            return speed * self.stopping_time;
        }
        let segment = table
            .windows(2)
            .find(|w| speed <= w[1].0)
            .unwrap_or(&table[table.len() - 2..]);
        let ((v0, s0), (v1, s1)) = (segment[0], segment[1]);
        s0 + (s1 - s0) * (speed - v0) / (v1 - v0)
    }
}

/// How the verdict is reached.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyPolicy {
    /// Per cylinder in description order, the constant thresholds (used without `ssm`).
    pub thresholds: Vec<Thresholds>,
    /// Speed and separation monitoring instead of the constant thresholds.
    pub ssm: Option<Ssm>,
    /// Leaving a state needs the distance above its threshold plus this, m.
    pub hysteresis: f64,
    /// ... for this long, s.
    pub hold_time: f64,
    /// No joint state for longer than this is UNKNOWN, s.
    pub joint_state_timeout: f64,
    /// With clouds: a map older than this is UNKNOWN, s.
    pub max_map_age: Option<f64>,
    /// A distance computation running longer than this is UNKNOWN, s.
    pub watchdog: f64,
    /// The search margin (`distance.max_distance`): out of range means farther than this, m.
    pub margin: f64,
}

/// What one cylinder's distance to one class of obstacles says, for the verdict.
#[derive(Clone, Copy, Debug)]
pub struct Observation {
    /// The class (constant thresholds: any).
    pub obstacle: Obstacle,
    /// The distance found (its status, its closest pair).
    pub distance: CylinderDistance,
    /// The speed of the cylinder's closest point towards the obstacle, clamped at 0, m/s; for
    /// OUT_OF_RANGE an upper bound of the cylinder's speed. `None`: not known yet.
    pub approach_speed: Option<f64>,
    /// Another robot's: the speed of its closest point towards the cylinder, clamped at 0 (for
    /// OUT_OF_RANGE a bound of its cylinders' speeds), m/s. `None`: not known yet, or no robot.
    pub obstacle_speed: Option<f64>,
}

/// The situation of one joint state's distances.
#[derive(Clone, Debug)]
pub struct Situation<'a> {
    /// The joint state's stamp, ns.
    pub stamp_ns: i64,
    /// Its age now, at publication, s.
    pub joint_state_age: f64,
    /// The map's age, s (since it last changed).
    pub map_age: f64,
    /// Per cylinder in description order, its name and its observations (one per class).
    pub cylinders: &'a [(&'a str, Vec<Observation>)],
    /// Why, per cylinder without a pose (joints never received, a robot's joint states stale),
    /// for the reasons; empty where not known.
    pub no_pose: &'a [String],
}

/// A verdict, as `odt_msgs/SafetyState` carries it.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The state.
    pub state: SafetyState,
    /// The joint state's stamp (a timer's verdict: the node's clock), ns.
    pub stamp_ns: i64,
    /// The cylinder that decided it (its index), if one did.
    pub cylinder: Option<usize>,
    /// The class of the obstacle that decided it.
    pub obstacle: Option<Obstacle>,
    /// That cylinder's distance to it, m (NaN without one, +inf out of range).
    pub distance: f64,
    /// The threshold in force that decided it, m (NaN without one).
    pub threshold: f64,
    /// The age of the last joint state at publication, s (NaN before any).
    pub joint_state_age: f64,
    /// The map's age at publication (since it last changed), s.
    pub map_age: f64,
    /// Every cause of a state other than OK.
    pub reasons: Vec<String>,
}

impl Verdict {
    /// UNKNOWN, decided by no cylinder, with no reason yet (see [`Self::add_unknown`]).
    pub fn unknown(stamp_ns: i64) -> Self {
        Self {
            state: SafetyState::Unknown,
            stamp_ns,
            cylinder: None,
            obstacle: None,
            distance: f64::NAN,
            threshold: f64::NAN,
            joint_state_age: f64::NAN,
            map_age: f64::NAN,
            reasons: Vec::new(),
        }
    }

    /// Adds a cause of UNKNOWN: the state becomes UNKNOWN unless it is a protective stop.
    pub fn add_unknown(&mut self, reason: String) {
        self.state = self.state.worst(SafetyState::Unknown);
        self.reasons.push(reason);
    }
}

/// A cylinder's level kept after its distance went back up (hysteresis).
#[derive(Clone, Copy, Debug, Default)]
struct Held {
    level: Option<Level>,
    /// Since when (steady ns) the distance has been clear of the held level's threshold plus
    /// the hysteresis.
    clear_since: Option<i64>,
}

/// One class's part of a cylinder's verdict.
#[derive(Clone, Copy, Debug)]
struct ClassVerdict {
    state: SafetyState,
    obstacle: Obstacle,
    distance: f64,
    thresholds: Thresholds,
}

/// The verdicts of a run: the policy and each cylinder's hysteresis.
#[derive(Clone, Debug)]
pub struct SafetyMonitor {
    policy: SafetyPolicy,
    held: Vec<Held>,
}

impl SafetyMonitor {
    /// A monitor of `policy`, nothing held.
    pub fn new(policy: SafetyPolicy) -> Self {
        Self {
            held: vec![Held::default(); policy.thresholds.len()],
            policy,
        }
    }

    /// The policy.
    pub fn policy(&self) -> &SafetyPolicy {
        &self.policy
    }

    /// The verdict of one joint state's distances, at steady time `steady_ns`.
    pub fn assess(&mut self, situation: &Situation, steady_ns: i64) -> Verdict {
        let mut verdict = Verdict {
            state: SafetyState::Ok,
            stamp_ns: situation.stamp_ns,
            cylinder: None,
            obstacle: None,
            distance: f64::NAN,
            threshold: f64::NAN,
            joint_state_age: situation.joint_state_age,
            map_age: situation.map_age,
            reasons: Vec::new(),
        };
        if self.held.len() < situation.cylinders.len() {
            self.held.resize(situation.cylinders.len(), Held::default());
        }
        // The deciding cylinder: the worst state, then the least distance above its threshold.
        let mut decider: Option<(SafetyState, f64)> = None;
        for (index, (name, observations)) in situation.cylinders.iter().enumerate() {
            let mut unknown = Vec::new();
            let mut classes = Vec::with_capacity(observations.len());
            for observation in observations {
                match self.class_verdict(index, observation, situation) {
                    Ok(class) => classes.push(class),
                    Err(reason) => unknown.push(reason),
                }
            }
            let held = self.hold(index, &classes, unknown.is_empty(), steady_ns);
            let mut state = classes
                .iter()
                .map(|c| c.state)
                .fold(SafetyState::Ok, SafetyState::worst);
            if let Some(level) = held {
                state = state.worst(level.state());
            }
            if !unknown.is_empty() {
                state = state.worst(SafetyState::Unknown);
            }
            let why = situation.no_pose.get(index).filter(|m| !m.is_empty());
            for reason in unknown {
                verdict.reasons.push(match (reason, why) {
                    (Unverified::NoPose, Some(why)) => format!("{name}: no pose ({why})"),
                    (reason, _) => format!("{name}: {}", reason.text(&self.policy)),
                });
            }
            // The threshold that decides the cylinder, and its class: the worst, then the least
            // above that threshold.
            let level = match state {
                SafetyState::ProtectiveStop => Level::Stop,
                _ => Level::Warning,
            };
            let above = |c: &ClassVerdict| c.distance - c.thresholds.distance(level);
            let deciding = classes.iter().min_by(|a, b| {
                b.state
                    .precedence()
                    .cmp(&a.state.precedence())
                    .then(above(a).total_cmp(&above(b)))
            });
            if let Some(class) = deciding.filter(|_| state != SafetyState::Unknown) {
                let threshold = class.thresholds.distance(level);
                if state != SafetyState::Ok {
                    let at = if class.distance.is_finite() {
                        format!(
                            "{:.3} m to {} obstacles",
                            class.distance,
                            class.obstacle.name()
                        )
                    } else {
                        format!("no {} obstacle within the margin", class.obstacle.name())
                    };
                    verdict.reasons.push(if class.state == state {
                        format!(
                            "{name}: {at}, at or below the {} threshold {threshold:.3} m",
                            level.name(),
                        )
                    } else {
                        format!(
                            "{name}: {} held: {at}, not yet above {:.3} m (the {} threshold plus \
                            safety.hysteresis) for safety.hold_time {} s",
                            state.name(),
                            threshold + self.policy.hysteresis,
                            level.name(),
                            self.policy.hold_time
                        )
                    });
                }
            }
            // An UNKNOWN cylinder decides with no class (and before any other UNKNOWN one).
            let decided = deciding
                .filter(|_| state != SafetyState::Unknown)
                .map(|class| (class, class.thresholds.distance(level)));
            let rank = (
                state,
                decided.map_or(f64::NEG_INFINITY, |(c, t)| c.distance - t),
            );
            let decides = decided.is_some() || state == SafetyState::Unknown;
            if decides && decider.is_none_or(|d| outranks(rank, d)) {
                decider = Some(rank);
                verdict.cylinder = Some(index);
                verdict.obstacle = decided.map(|(c, _)| c.obstacle);
                verdict.distance = decided.map_or(f64::NAN, |(c, _)| c.distance);
                verdict.threshold = decided.map_or(f64::NAN, |(_, t)| t);
            }
            verdict.state = verdict.state.worst(state);
        }
        if let Some(max) = self.policy.max_map_age {
            if situation.map_age > max {
                verdict.add_unknown(stale_map(situation.map_age, max));
            }
        }
        verdict
    }

    /// The thresholds in force for one observation and where its distance stands.
    fn class_verdict(
        &self,
        cylinder: usize,
        observation: &Observation,
        situation: &Situation,
    ) -> Result<ClassVerdict, Unverified> {
        let distance = match observation.distance.status {
            Status::NoPose => return Err(Unverified::NoPose),
            Status::NoMap => return Err(Unverified::NoMap),
            Status::Ok => observation.distance.distance,
            Status::OutOfRange => f64::INFINITY,
        };
        let thresholds = match &self.policy.ssm {
            None => self.policy.thresholds[cylinder],
            Some(ssm) => {
                let speed = observation.approach_speed.ok_or(Unverified::NoVelocity)?;
                let delay = situation.joint_state_age
                    + match observation.obstacle {
                        Obstacle::Static | Obstacle::Robot => 0.0,
                        Obstacle::Sensed | Obstacle::Any => situation.map_age,
                    };
                let stop = match observation.obstacle {
                    Obstacle::Robot => {
                        let theirs = observation.obstacle_speed.ok_or(Unverified::NoVelocity)?;
                        ssm.robot_separation(speed, theirs, delay)
                    }
                    obstacle => ssm.separation(speed, delay, obstacle),
                }
                .total();
                Thresholds {
                    warning: stop + ssm.warning_margin,
                    stop,
                }
            }
        };
        // Beyond the margin nothing was looked at: a threshold there cannot be verified.
        if distance.is_infinite() && thresholds.warning >= self.policy.margin {
            return Err(Unverified::BeyondMargin {
                obstacle: observation.obstacle,
                threshold: thresholds.warning,
            });
        }
        let state = thresholds
            .violated(distance)
            .map_or(SafetyState::Ok, Level::state);
        Ok(ClassVerdict {
            state,
            obstacle: observation.obstacle,
            distance,
            thresholds,
        })
    }

    /// The level cylinder `index` is held at after this joint state: raised at once to what its
    /// classes violate, lowered only when every class has been above the held level's threshold
    /// plus the hysteresis for the hold time. `verified`: no observation was left unverified (with
    /// no class at all, nothing is anywhere: clear).
    fn hold(
        &mut self,
        index: usize,
        classes: &[ClassVerdict],
        verified: bool,
        steady_ns: i64,
    ) -> Option<Level> {
        let hysteresis = self.policy.hysteresis;
        let hold_ns = (self.policy.hold_time * 1e9).clamp(0.0, i64::MAX as f64) as i64;
        let held = &mut self.held[index];
        let violated = classes
            .iter()
            .filter_map(|c| c.thresholds.violated(c.distance))
            .max();
        if violated >= held.level {
            held.level = violated;
            held.clear_since = None;
            return held.level;
        }
        // With the hysteresis, where the distances stand; out of range beyond a raised threshold
        // proves nothing, so it keeps the held level.
        let sticky = classes
            .iter()
            .map(|c| {
                let raised = c.thresholds.raised(hysteresis);
                if c.distance.is_infinite() && raised.warning >= self.policy.margin {
                    held.level
                } else {
                    raised.violated(c.distance)
                }
            })
            .max()
            .flatten();
        if sticky >= held.level || (classes.is_empty() && !verified) {
            held.clear_since = None;
            return held.level;
        }
        let since = *held.clear_since.get_or_insert(steady_ns);
        if steady_ns.saturating_sub(since) >= hold_ns {
            held.level = sticky;
            held.clear_since = None;
        }
        held.level
    }
}

/// Whether a (state, distance above its threshold) is worse than another: the state by
/// precedence, then the lesser margin. How a cylinder decides a verdict, and how a replay finds
/// its worst margin.
pub fn outranks(a: (SafetyState, f64), b: (SafetyState, f64)) -> bool {
    a.0.precedence() > b.0.precedence() || (a.0 == b.0 && a.1 < b.1)
}

/// Why one observation could not be verified.
#[derive(Clone, Copy, Debug)]
enum Unverified {
    NoPose,
    NoMap,
    NoVelocity,
    BeyondMargin { obstacle: Obstacle, threshold: f64 },
}

impl Unverified {
    fn text(self, policy: &SafetyPolicy) -> String {
        match self {
            Unverified::NoPose => "no pose (a joint it depends on was never received)".into(),
            Unverified::NoMap => "no map yet".into(),
            Unverified::NoVelocity => "no velocity yet for a joint that moves it (no \
                JointState velocity and no earlier stamped position)"
                .into(),
            Unverified::BeyondMargin {
                obstacle,
                threshold,
            } => format!(
                "nothing {} within distance.max_distance {} m, but the threshold in force is \
                {threshold:.3} m: out of range proves nothing",
                obstacle.name(),
                policy.margin
            ),
        }
    }
}

/// How the cause begins when the map is older than allowed (the timer adds it only once).
const STALE_MAP: &str = "the map is";

/// The cause when the map is older than allowed.
fn stale_map(age: f64, max: f64) -> String {
    format!(
        "{STALE_MAP} {age:.3} s old, more than safety.max_map_age {max} s: sensed obstacles are \
        not current"
    )
}

/// What the verdict between joint states starts from: the last one, and the times it depends
/// on (shared by the distance path and the timer, so it is small and copied under a lock).
#[derive(Clone, Debug, Default)]
pub struct LastVerdict {
    /// The verdict of the last distances (none before any).
    pub verdict: Option<Verdict>,
    /// Its joint state's stamp, ns.
    pub joint_state_stamp_ns: Option<i64>,
    /// Steady time the last joint state was used, ns.
    pub joint_state_ns: Option<i64>,
    /// Steady time the distance computation in progress started, ns.
    pub computing_since_ns: Option<i64>,
    /// Steady time the map last changed, ns.
    pub map_updated_ns: i64,
}

impl SafetyPolicy {
    /// The verdict at `now` from the clock alone: the last one, UNKNOWN when no joint state
    /// came for the joint state timeout, when a distance computation has run past the watchdog,
    /// or when the map is too old (a protective stop stays one, with these causes added).
    pub fn verdict_between(&self, last: &LastVerdict, now: super::Now) -> Verdict {
        let mut verdict = last
            .verdict
            .clone()
            .unwrap_or_else(|| Verdict::unknown(now.stamp_ns));
        verdict.stamp_ns = now.stamp_ns;
        verdict.joint_state_age = last.joint_state_stamp_ns.map_or(f64::NAN, |s| {
            (now.stamp_ns.saturating_sub(s) as f64 * 1e-9).max(0.0)
        });
        match last.joint_state_ns {
            None => verdict.add_unknown("no joint state received yet".into()),
            Some(at) => {
                let waited = now.seconds_since(at);
                if waited > self.joint_state_timeout {
                    verdict.add_unknown(format!(
                        "no joint state for {waited:.3} s, more than node.joint_state_timeout {} s",
                        self.joint_state_timeout
                    ));
                }
            }
        }
        if let Some(since) = last.computing_since_ns {
            let running = now.seconds_since(since);
            if running > self.watchdog {
                verdict.add_unknown(format!(
                    "the distance computation has run for {running:.3} s, more than \
                    safety.watchdog {} s",
                    self.watchdog
                ));
            }
        }
        let age = now.seconds_since(last.map_updated_ns);
        verdict.map_age = age;
        if let Some(max) = self.max_map_age {
            if age > max && !verdict.reasons.iter().any(|r| r.starts_with(STALE_MAP)) {
                verdict.add_unknown(stale_map(age, max));
            }
        }
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::Now;

    fn ssm() -> Ssm {
        Ssm {
            reaction_time: 0.1,
            stopping_time: 0.3,
            stopping_distances: Vec::new(),
            human_speed: 1.6,
            iso13855_speed: false,
            intrusion_distance: 0.1,
            sensor_uncertainty: 0.05,
            robot_uncertainty: 0.02,
            warning_margin: 0.2,
        }
    }

    fn policy(ssm: Option<Ssm>) -> SafetyPolicy {
        SafetyPolicy {
            thresholds: vec![
                Thresholds {
                    warning: 0.3,
                    stop: 0.1,
                };
                2
            ],
            ssm,
            hysteresis: 0.05,
            hold_time: 0.5,
            joint_state_timeout: 0.5,
            max_map_age: None,
            watchdog: 0.25,
            margin: 1.0,
        }
    }

    fn at(status: Status, distance: f64) -> CylinderDistance {
        CylinderDistance {
            status,
            distance,
            in_collision: false,
            closest: None,
        }
    }

    fn observe(obstacle: Obstacle, distance: CylinderDistance, speed: f64) -> Observation {
        Observation {
            obstacle,
            distance,
            approach_speed: Some(speed),
            obstacle_speed: None,
        }
    }

    /// The verdict of `cylinders` for a fresh joint state and map, at `at_s`.
    fn judged(
        monitor: &mut SafetyMonitor,
        cylinders: &[(&str, Vec<Observation>)],
        at_s: f64,
    ) -> Verdict {
        let situation = Situation {
            stamp_ns: 7,
            joint_state_age: 0.0,
            map_age: 0.0,
            cylinders,
            no_pose: &[],
        };
        monitor.assess(&situation, (at_s * 1e9) as i64)
    }

    /// The verdict of two cylinders at these distances (any obstacle, at rest).
    fn assess(monitor: &mut SafetyMonitor, distances: [CylinderDistance; 2], at_s: f64) -> Verdict {
        let cylinders = [
            ("a", vec![observe(Obstacle::Any, distances[0], 0.0)]),
            ("b", vec![observe(Obstacle::Any, distances[1], 0.0)]),
        ];
        judged(monitor, &cylinders, at_s)
    }

    #[test]
    fn the_separation_distance_adds_the_terms_of_iso_ts_15066() {
        let s = ssm().separation(1.0, 0.05, Obstacle::Sensed);
        // T_r = 0.1 + 0.05; S_h = 1.6 (0.15 + 0.3), S_r = 1.0 * 0.15, S_s = 1.0 * 0.3.
        assert!((s.human - 0.72).abs() < 1e-12);
        assert!((s.reaction - 0.15).abs() < 1e-12);
        assert!((s.stopping - 0.3).abs() < 1e-12);
        assert!((s.total() - (0.72 + 0.15 + 0.3 + 0.1 + 0.05 + 0.02)).abs() < 1e-12);
        // Static obstacles need neither C nor Z_d.
        let s = ssm().separation(1.0, 0.05, Obstacle::Static);
        assert!((s.total() - (0.72 + 0.15 + 0.3 + 0.02)).abs() < 1e-12);
        // A stopping table is interpolated, and extended past its last speed.
        let table = Ssm {
            stopping_distances: vec![(0.0, 0.0), (1.0, 0.2), (2.0, 0.6)],
            ..ssm()
        };
        assert!((table.stopping_distance(0.5) - 0.1).abs() < 1e-12);
        assert!((table.stopping_distance(1.5) - 0.4).abs() < 1e-12);
        assert!((table.stopping_distance(3.0) - 1.0).abs() < 1e-12);
        // ISO 13855: 2.0 m/s while the result is at most 0.5 m, the configured speed above.
        let iso = Ssm {
            iso13855_speed: true,
            reaction_time: 0.0,
            stopping_time: 0.1,
            intrusion_distance: 0.0,
            sensor_uncertainty: 0.0,
            robot_uncertainty: 0.0,
            ..ssm()
        };
        assert_eq!(iso.separation(0.0, 0.0, Obstacle::Sensed).human_speed, 2.0);
        assert_eq!(iso.separation(4.0, 0.0, Obstacle::Sensed).human_speed, 1.6);
        // Another robot: its speed in place of the human's, even where ISO 13855's would apply;
        // no C nor Z_d, both robots' Z_r.
        let s = iso.robot_separation(0.0, 0.5, 0.05);
        assert_eq!(s.human_speed, 0.5);
        assert!((s.human - 0.5 * (0.05 + 0.1)).abs() < 1e-12);
        let s = ssm().robot_separation(1.0, 0.5, 0.05);
        assert!((s.total() - (0.5 * 0.45 + 0.15 + 0.3 + 2.0 * 0.02)).abs() < 1e-12);
    }

    #[test]
    fn another_robot_counts_as_an_obstacle_at_its_own_speed() {
        let mut monitor = SafetyMonitor::new(policy(Some(ssm())));
        let robot = |distance: f64, theirs: Option<f64>| Observation {
            obstacle_speed: theirs,
            ..observe(Obstacle::Robot, at(Status::Ok, distance), 0.5)
        };
        let judge = |monitor: &mut SafetyMonitor, observation: Observation| {
            judged(monitor, &[("a", vec![observation])], 0.0)
        };
        // Both at 0.5 m/s: S_p = 0.5 * 0.4 + 0.5 * 0.1 + 0.5 * 0.3 + 0.04 = 0.44.
        let v = judge(&mut monitor, robot(0.43, Some(0.5)));
        assert_eq!(v.state, SafetyState::ProtectiveStop, "{v:?}");
        assert_eq!(v.obstacle, Some(Obstacle::Robot));
        assert!((v.threshold - 0.44).abs() < 1e-12, "{v:?}");
        assert!(
            v.reasons[0].contains("to robot obstacles"),
            "{:?}",
            v.reasons
        );
        let mut monitor = SafetyMonitor::new(policy(Some(ssm())));
        // The other robot standing still: S_p = 0.24, and 0.45 m is clear of the warning (0.44).
        let v = judge(&mut monitor, robot(0.45, Some(0.0)));
        assert_eq!(v.state, SafetyState::Ok, "{v:?}");
        // Its speed not known: not verified.
        let v = judge(&mut monitor, robot(0.43, None));
        assert_eq!(v.state, SafetyState::Unknown, "{v:?}");
        assert!(v.reasons.iter().any(|r| r.contains("no velocity")), "{v:?}");
    }

    #[test]
    fn a_stop_is_entered_at_once_and_left_only_after_the_hysteresis_held() {
        let mut monitor = SafetyMonitor::new(policy(None));
        let clear = at(Status::OutOfRange, f64::INFINITY);
        let v = assess(&mut monitor, [at(Status::Ok, 0.5), clear], 0.0);
        assert_eq!(v.state, SafetyState::Ok);
        assert_eq!((v.cylinder, v.distance, v.threshold), (Some(0), 0.5, 0.3));
        let v = assess(&mut monitor, [at(Status::Ok, 0.08), clear], 0.1);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        assert_eq!((v.cylinder, v.threshold), (Some(0), 0.1));
        // Above the stop distance but within the hysteresis: still a stop.
        let v = assess(&mut monitor, [at(Status::Ok, 0.12), clear], 1.0);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        assert!(v.reasons[0].contains("held"), "{:?}", v.reasons);
        // Above it, but not yet for the hold time.
        let v = assess(&mut monitor, [at(Status::Ok, 0.2), clear], 2.0);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        let v = assess(&mut monitor, [at(Status::Ok, 0.2), clear], 2.4);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        // Back within the hysteresis restarts the hold.
        let v = assess(&mut monitor, [at(Status::Ok, 0.14), clear], 2.45);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        let v = assess(&mut monitor, [at(Status::Ok, 0.2), clear], 2.6);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        let v = assess(&mut monitor, [at(Status::Ok, 0.2), clear], 3.1);
        assert_eq!(v.state, SafetyState::Warning);
        // The warning is held the same way.
        let v = assess(&mut monitor, [at(Status::Ok, 0.34), clear], 3.2);
        assert_eq!(v.state, SafetyState::Warning);
        let v = assess(&mut monitor, [at(Status::Ok, 0.36), clear], 3.3);
        assert_eq!(v.state, SafetyState::Warning);
        let v = assess(&mut monitor, [at(Status::Ok, 0.36), clear], 3.8);
        assert_eq!(v.state, SafetyState::Ok);
    }

    #[test]
    fn with_nothing_anywhere_a_held_stop_is_left_after_the_hold_time() {
        let mut monitor = SafetyMonitor::new(policy(None));
        let clear = at(Status::OutOfRange, f64::INFINITY);
        let v = assess(&mut monitor, [at(Status::Ok, 0.05), clear], 0.0);
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        let empty = [("a", Vec::new()), ("b", Vec::new())];
        let situation = Situation {
            stamp_ns: 0,
            joint_state_age: 0.0,
            map_age: 0.0,
            cylinders: &empty,
            no_pose: &[],
        };
        assert_eq!(
            monitor.assess(&situation, 100_000_000).state,
            SafetyState::ProtectiveStop
        );
        assert_eq!(
            monitor.assess(&situation, 700_000_000).state,
            SafetyState::Ok
        );
    }

    #[test]
    fn a_stop_outranks_unknown_which_outranks_a_warning() {
        let mut monitor = SafetyMonitor::new(policy(None));
        let v = assess(
            &mut monitor,
            [at(Status::Ok, 0.2), at(Status::NoPose, f64::NAN)],
            0.0,
        );
        assert_eq!(v.state, SafetyState::Unknown);
        assert_eq!(v.cylinder, Some(1));
        assert_eq!(v.reasons.len(), 2, "{:?}", v.reasons);
        let mut monitor = SafetyMonitor::new(policy(None));
        let v = assess(
            &mut monitor,
            [at(Status::Ok, 0.05), at(Status::NoMap, f64::NAN)],
            0.0,
        );
        assert_eq!(v.state, SafetyState::ProtectiveStop);
        assert_eq!(v.cylinder, Some(0));
        assert!(
            v.reasons.iter().any(|r| r.contains("no map")),
            "{:?}",
            v.reasons
        );
    }

    #[test]
    fn with_ssm_each_class_has_its_own_separation_and_out_of_range_beyond_it_proves_nothing() {
        let mut monitor = SafetyMonitor::new(policy(Some(ssm())));
        let cylinders = [(
            "a",
            vec![
                observe(Obstacle::Static, at(Status::Ok, 0.9), 0.0),
                observe(Obstacle::Sensed, at(Status::OutOfRange, f64::INFINITY), 0.0),
            ],
        )];
        let situation = Situation {
            stamp_ns: 0,
            joint_state_age: 0.0,
            map_age: 0.0,
            cylinders: &cylinders,
            no_pose: &[],
        };
        // At rest: S_p = 1.6 * 0.4 + Z_r = 0.66 static (warning 0.86: 0.9 is OK), sensed
        // 0.81 + 0.2 = 1.01 >= the margin 1.0: out of range proves nothing.
        let v = monitor.assess(&situation, 0);
        assert_eq!(v.state, SafetyState::Unknown, "{v:?}");
        assert!(v.reasons[0].contains("proves nothing"), "{:?}", v.reasons);
        let cylinders = [(
            "a",
            vec![
                observe(Obstacle::Static, at(Status::Ok, 0.9), 0.5),
                Observation {
                    approach_speed: None,
                    ..observe(Obstacle::Sensed, at(Status::Ok, 0.2), 0.0)
                },
            ],
        )];
        let situation = Situation {
            cylinders: &cylinders,
            ..situation
        };
        // 0.5 m/s towards the static obstacle: S_p = 0.66 + 0.5 * 0.1 + 0.5 * 0.3 = 0.86.
        let v = monitor.assess(&situation, 0);
        assert_eq!(v.state, SafetyState::Unknown, "{v:?}");
        assert!(v.reasons.iter().any(|r| r.contains("no velocity")));
        let cylinders = [(
            "a",
            vec![observe(Obstacle::Static, at(Status::Ok, 0.9), 0.5)],
        )];
        let v = monitor.assess(
            &Situation {
                cylinders: &cylinders,
                ..situation
            },
            0,
        );
        assert_eq!(v.state, SafetyState::Warning, "{v:?}");
        assert!((v.threshold - 1.06).abs() < 1e-12, "{v:?}");
        assert_eq!(v.obstacle, Some(Obstacle::Static));
    }

    #[test]
    fn between_joint_states_the_clock_alone_makes_it_unknown() {
        let policy = SafetyPolicy {
            max_map_age: Some(1.0),
            ..policy(None)
        };
        let s = 1_000_000_000;
        let ok = Verdict {
            state: SafetyState::Ok,
            reasons: Vec::new(),
            ..Verdict::unknown(0)
        };
        let mut last = LastVerdict {
            verdict: Some(ok),
            joint_state_stamp_ns: Some(10 * s),
            joint_state_ns: Some(0),
            computing_since_ns: None,
            map_updated_ns: 0,
        };
        let now = |steady_ns: i64| Now {
            stamp_ns: 10 * s + steady_ns,
            steady_ns,
        };
        assert_eq!(
            policy.verdict_between(&last, now(s / 10)).state,
            SafetyState::Ok
        );
        let late = policy.verdict_between(&last, now(s * 6 / 10));
        assert_eq!(late.state, SafetyState::Unknown);
        assert!((late.joint_state_age - 0.6).abs() < 1e-9);
        assert!(late.reasons[0].contains("no joint state for"));
        last.joint_state_ns = Some(s);
        last.computing_since_ns = Some(s);
        let hung = policy.verdict_between(&last, now(s + s * 3 / 10));
        assert_eq!(hung.state, SafetyState::Unknown);
        assert!(
            hung.reasons[0].contains("safety.watchdog"),
            "{:?}",
            hung.reasons
        );
        last.computing_since_ns = None;
        let stale = policy.verdict_between(&last, now(s + s / 10));
        assert!(
            stale.reasons[0].contains("safety.max_map_age"),
            "{:?}",
            stale.reasons
        );
        // A protective stop stays one.
        last.verdict.as_mut().unwrap().state = SafetyState::ProtectiveStop;
        last.map_updated_ns = s;
        let stop = policy.verdict_between(&last, now(2 * s));
        assert_eq!(stop.state, SafetyState::ProtectiveStop);
        assert!(stop.reasons[0].contains("no joint state for"));
        let never = LastVerdict {
            verdict: None,
            joint_state_stamp_ns: None,
            joint_state_ns: None,
            ..last
        };
        let v = policy.verdict_between(&never, now(0));
        assert_eq!(v.state, SafetyState::Unknown);
        assert_eq!(v.reasons, vec!["no joint state received yet".to_string()]);
    }
}
