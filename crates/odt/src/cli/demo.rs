//! `odt demo`: the shipped arm in the shipped cell, a trajectory played as joint states, the real
//! node over DDS, and its distances as a live table (or plain lines). The shipped files are built
//! into the binary, so the demo runs from anywhere with nothing else installed.

use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use crate::config::{Config, Level, SafetyConfig, NODE_NAME};
use crate::distance::Status;
use crate::robot::{JointTrajectory, RobotModel};
use crate::ros::msg::{CylinderDistance, DistanceArray, SafetyState};
use crate::ros::names::{NodeNames, RosArgs};
use crate::ros::player::{play, Answer, PlayerSettings};
use crate::ros::{DdsSettings, NodeSettings};
use crate::tracking::SafetyState as State;

use super::args::ParamsArgs;

/// The shipped default, as the repository has it under `config/`.
const EMBEDDED: &[(&str, &str)] = &[
    (
        "params.yaml",
        include_str!("../../../../config/params.yaml"),
    ),
    (
        "robots/kr210/kr210.urdf",
        include_str!("../../../../config/robots/kr210/kr210.urdf"),
    ),
    (
        "robots/kr210/kr210.xml",
        include_str!("../../../../config/robots/kr210/kr210.xml"),
    ),
    (
        "scenes/cell.obj",
        include_str!("../../../../config/scenes/cell.obj"),
    ),
    (
        "trajectories/demo.csv",
        include_str!("../../../../config/trajectories/demo.csv"),
    ),
    (
        "cell/params.yaml",
        include_str!("../../../../config/cell/params.yaml"),
    ),
    (
        "cell/demo.csv",
        include_str!("../../../../config/cell/demo.csv"),
    ),
];

/// How `odt demo` runs, beyond the params file.
pub struct DemoRequest {
    /// Plain lines instead of the live table (also when stdout is not a terminal).
    pub headless: bool,
    /// Stop after this long, s; `None`: at SIGINT or SIGTERM.
    pub duration: Option<f64>,
    /// Joint states played per second, in (0, 1000].
    pub rate: f64,
    /// The CSV joint trajectory played in a loop; `None`: the shipped one (only without a
    /// params file).
    pub trajectory: Option<PathBuf>,
    /// The shipped cell of two arms and its motion instead of the one arm's.
    pub cell: bool,
}

/// How often the table is redrawn, and plain lines printed.
const TABLE_PERIOD: Duration = Duration::from_millis(100);
const LINE_PERIOD: Duration = Duration::from_millis(200);

/// `odt demo`: the node and the player over DDS until the duration is over or a signal comes;
/// without a params file on the shipped files, written to a temporary directory.
pub fn demo(params: &ParamsArgs, request: &DemoRequest) -> Result<()> {
    if !(request.rate > 0.0 && request.rate <= 1000.0) {
        bail!(
            "--rate {}: give joint states per second in (0, 1000]",
            request.rate
        );
    }
    // Without a params file: the embedded default, written to a directory of its own (kept
    // until the demo ends).
    let (_embedded, params_file, trajectory_file) = match (&params.params_file, &request.trajectory) {
        (Some(file), Some(trajectory)) => (None, file.clone(), trajectory.clone()),
        (Some(file), None) => bail!(
            "--params-file {} needs --trajectory FILE.csv (a time column and one per joint of its robot)",
            file.display()
        ),
        (None, trajectory) => {
            let dir = write_embedded()?;
            let (params, motion) = if request.cell {
                ("cell/params.yaml", "cell/demo.csv")
            } else {
                ("params.yaml", "trajectories/demo.csv")
            };
            let params_file = dir.path().join(params);
            let trajectory = trajectory
                .clone()
                .unwrap_or_else(|| dir.path().join(motion));
            (Some(dir), params_file, trajectory)
        }
    };
    let with_file = ParamsArgs {
        params_file: Some(params_file),
        params: params.params.clone(),
    };
    let parameters = with_file.parameters()?;
    let declared = crate::config::schema::declared(&parameters);
    let config = Config::from_parameters(parameters)?;
    let robot = config.robots.model()?;
    config
        .safety
        .check_cylinders(robot.cylinders().iter().map(|c| c.name.as_str()))?;
    let trajectory = JointTrajectory::read_csv(&trajectory_file, &robot)?;
    let dds = DdsSettings::from_environment(|name| std::env::var(name).ok())?;
    let security = crate::ros::security::from_environment(|name| std::env::var(name).ok(), None)?;
    let table = !request.headless && std::io::stdout().is_terminal();

    let (node_stop, node_stopped) = smol::channel::bounded(1);
    let (player_stop, player_stopped) = smol::channel::bounded(2);
    {
        let (node_stop, player_stop) = (node_stop.clone(), player_stop.clone());
        ctrlc::set_handler(move || {
            let _ = player_stop.try_send(());
            let _ = node_stop.try_send(());
        })
        .context("installing the SIGINT/SIGTERM handler")?;
    }
    let settings = NodeSettings {
        names: NodeNames::new(NODE_NAME, &RosArgs::default())?,
        dds,
        log_level: crate::ros::names::LogLevel::Info,
        rosout_logs: true,
        // The node's log would tear the table apart.
        stdout_logs: !table,
        parameters: declared,
        security: security.clone(),
    };
    let node_config = config.clone();
    let node_done = player_stop.clone();
    let node = std::thread::Builder::new()
        .name("odt node".into())
        .spawn(move || {
            let result = crate::ros::run(&node_config, &settings, node_stopped);
            // A node that ends (an error at start-up) ends the demo.
            let _ = node_done.try_send(());
            result
        })
        .context("starting the node's thread")?;

    let mut view = View::new(&robot, &config, table);
    // Each robot's driver publishes its own joints, named as its URDF names them.
    let drivers: Vec<(String, String)> = config
        .robots
        .robots
        .iter()
        .zip(robot.parts())
        .map(|(entry, part)| (entry.joint_states.clone(), part.prefix()))
        .collect();
    let player = PlayerSettings {
        dds,
        security: &security,
        rate: request.rate,
        duration: request.duration,
        drivers: &drivers,
    };
    let played = play(&trajectory, &player, player_stopped, |answer| {
        view.show(&answer)
    });
    view.finish();
    let _ = node_stop.try_send(());
    let node_result = node
        .join()
        .map_err(|_| anyhow::anyhow!("the node's thread panicked"))?;
    node_result?;
    played?;
    if view.answers == 0 {
        bail!("no distances came back from the node over DDS (is multicast on the loopback interface allowed?)");
    }
    Ok(())
}

/// The embedded files in a new temporary directory, removed when it is dropped.
fn write_embedded() -> Result<tempfile::TempDir> {
    let dir = tempfile::Builder::new()
        .prefix("odt-demo-")
        .tempdir()
        .context("a temporary directory for the demo's files")?;
    for (name, text) in EMBEDDED {
        let path = dir.path().join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).with_context(|| format!("{}", parent.display()))?;
        }
        write_file(&path, text)?;
    }
    Ok(dir)
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}", path.display()))
}

/// The name of an `odt_msgs/SafetyState.state` (an unknown value is UNKNOWN).
fn state_name(state: u8) -> &'static str {
    State::from_value(state).unwrap_or(State::Unknown).name()
}

/// A cylinder's distance against its thresholds.
fn level(result: &CylinderDistance, safety: &SafetyConfig) -> &'static str {
    match result.status {
        s if s == Status::Ok as u8 => {
            match safety
                .thresholds(&result.cylinder)
                .violated(result.distance)
            {
                Some(Level::Stop) => "STOP",
                Some(Level::Warning) => "warning",
                None => "ok",
            }
        }
        s if s == Status::OutOfRange as u8 => "ok",
        s if s == Status::NoPose as u8 => "no pose",
        _ => "no map",
    }
}

/// The shortest text that reads back to the same distance; `inf` beyond the margin.
fn distance_text(value: f64) -> String {
    if value.is_finite() {
        format!("{value:?}")
    } else {
        format!("{value}")
    }
}

/// The distances on the terminal: a table redrawn in place, or plain lines.
struct View {
    safety: SafetyConfig,
    title: String,
    table: bool,
    lines_drawn: usize,
    last_drawn: Option<Instant>,
    started: Instant,
    answers: u64,
}

impl View {
    fn new(robot: &RobotModel, config: &Config, table: bool) -> Self {
        if table {
            // The cursor would flicker over the table.
            print!("\x1b[?25l");
        }
        Self {
            safety: config.safety.clone(),
            title: format!(
                "ODT demo: {} {} in the cell, distances from the node over DDS (/distances), margin {} m",
                robot.brand, robot.model, config.distance.margin
            ),
            table,
            lines_drawn: 0,
            last_drawn: None,
            started: Instant::now(),
            answers: 0,
        }
    }

    fn show(&mut self, answer: &Answer) {
        self.answers += 1;
        let period = if self.table {
            TABLE_PERIOD
        } else {
            LINE_PERIOD
        };
        if self.last_drawn.is_some_and(|t| t.elapsed() < period) {
            return;
        }
        self.last_drawn = Some(Instant::now());
        let text = if self.table {
            self.table_text(answer.distances, answer.verdict, answer.played.map(|p| p.0))
        } else {
            self.line_text(answer.distances, answer.verdict, answer.played.map(|p| p.0))
        };
        let mut out = std::io::stdout().lock();
        // A closed stdout (`odt demo | head`) ends nothing here: the demo runs its course.
        let _ = out.write_all(text.as_bytes());
        let _ = out.flush();
    }

    fn line_text(
        &self,
        array: &DistanceArray,
        verdict: Option<&SafetyState>,
        time: Option<f64>,
    ) -> String {
        let mut line = format!(
            "stamp={}.{:09} t={} revision={} closest={} min_distance={} verdict={} |",
            array.header.stamp.sec,
            array.header.stamp.nanosec,
            time.map_or("-".into(), |t| format!("{t:.3}")),
            array.map_revision,
            if array.closest_cylinder.is_empty() {
                "-"
            } else {
                &array.closest_cylinder
            },
            distance_text(array.min_distance),
            verdict.map_or("-", |v| state_name(v.state)),
        );
        for c in &array.cylinders {
            line.push_str(&format!(
                " {}={}:{}",
                c.cylinder,
                distance_text(c.distance),
                level(c, &self.safety).replace(' ', "_")
            ));
        }
        line.push('\n');
        line
    }

    fn table_text(
        &mut self,
        array: &DistanceArray,
        verdict: Option<&SafetyState>,
        time: Option<f64>,
    ) -> String {
        let mut text = String::new();
        // Back to the top of the last table, each line cleared as it is rewritten.
        if self.lines_drawn > 0 {
            text.push_str(&format!("\x1b[{}A", self.lines_drawn));
        }
        let mut lines = vec![
            self.title.clone(),
            format!(
                "running {:.1} s, trajectory t = {}, map revision {}, node latency {:.3} ms",
                self.started.elapsed().as_secs_f64(),
                time.map_or("-".into(), |t| format!("{t:.2} s")),
                array.map_revision,
                array.latency * 1e3
            ),
            String::new(),
            format!(
                "{:<14} {:<12} {:>12} {:>9} {:>7}  {}",
                "cylinder", "link", "distance", "warning", "stop", "state"
            ),
        ];
        for c in &array.cylinders {
            let thresholds = self.safety.thresholds(&c.cylinder);
            let distance = match c.status {
                s if s == Status::OutOfRange as u8 => {
                    format!("> {:.3} m", array.max_distance)
                }
                s if s == Status::Ok as u8 => format!("{:.4} m", c.distance),
                _ => "-".into(),
            };
            let state = level(c, &self.safety);
            let colour = match state {
                "STOP" => "\x1b[31m",
                "warning" => "\x1b[33m",
                "ok" => "\x1b[32m",
                _ => "\x1b[2m",
            };
            let closest = c.cylinder == array.closest_cylinder;
            lines.push(format!(
                "{}{:<14} {:<12} {:>12} {:>7.3} m {:>5.3} m  {colour}{state}{}\x1b[0m",
                if closest { "\x1b[1;7m" } else { "" },
                c.cylinder,
                c.link,
                distance,
                thresholds.warning,
                thresholds.stop,
                if closest { "  <- closest" } else { "" },
            ));
        }
        lines.push(String::new());
        if let Some(v) = verdict {
            let colour = match State::from_value(v.state) {
                Some(State::Ok) => "\x1b[32m",
                Some(State::Warning) => "\x1b[33m",
                Some(State::ProtectiveStop) => "\x1b[31m",
                _ => "\x1b[35m",
            };
            let decided = if v.cylinder.is_empty() {
                String::new()
            } else {
                format!(
                    " ({} at {:.3} m, threshold {:.3} m)",
                    v.cylinder, v.distance, v.threshold
                )
            };
            lines.push(format!(
                "verdict (/safety): {colour}{}\x1b[0m{decided}",
                state_name(v.state)
            ));
            lines.extend(v.reasons.iter().take(3).map(|r| format!("  {r}")));
        }
        lines.push("Ctrl-C to stop".into());
        for line in &lines {
            text.push_str("\x1b[2K");
            text.push_str(line);
            text.push('\n');
        }
        self.lines_drawn = lines.len();
        text
    }

    fn finish(&self) {
        if self.table {
            print!("\x1b[?25h");
            let _ = std::io::stdout().flush();
        }
    }
}
