//! The `odt` command line: wires files and parameters to the core.

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use odt::cli::{
    self,
    args::{parse_joints, parse_point, ConfigArgs, ParamsArgs},
};

/// ODT, the online distance tracker.
#[derive(Parser)]
#[command(name = "odt", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The shipped arm in its cell: a trajectory played as joint states, the real node over
    /// DDS, its distances as a live table (the ROS 2 topics are there for anyone who listens).
    /// Without --params-file: the shipped files built into the binary.
    Demo {
        #[command(flatten)]
        params: ParamsArgs,
        /// The joint trajectory to play in a loop: a `time` column (s) and one per joint.
        /// Default: the shipped one (needed with --params-file).
        #[arg(long, value_name = "FILE.csv")]
        trajectory: Option<PathBuf>,
        /// Plain lines instead of the table (also when stdout is not a terminal).
        #[arg(long)]
        headless: bool,
        /// Stop after this long, s (default: at Ctrl-C).
        #[arg(long, value_name = "S")]
        duration: Option<f64>,
        /// Joint states per second.
        #[arg(long, value_name = "HZ", default_value_t = 50.0)]
        rate: f64,
        /// The shipped cell of two arms (config/cell), each driver on its own joint-state topic.
        #[arg(long, conflicts_with_all = ["params_file", "trajectory"])]
        cell: bool,
    },
    /// The ROS 2 node: joint states in, per-cylinder distances out (`--ros-args ...` as rclcpp
    /// nodes take them: -r __ns:=/NS, -r __node:=NAME, -r FROM:=TO, -p NAME:=VALUE,
    /// --params-file FILE, --log-level LEVEL). DDS domain from ROS_DOMAIN_ID; ROS_LOCALHOST_ONLY=1
    /// or ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keep it on loopback.
    Run {
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// The robot model: poses from joint values, cylinders derived from a URDF.
    #[command(subcommand)]
    Robot(RobotCommand),
    /// The occupancy map: build it from CAD models, insert depth clouds, inspect map files.
    #[command(subcommand)]
    Map(MapCommand),
    /// The distance of every cylinder to the map for one set of joint values.
    Query {
        #[command(flatten)]
        config: ConfigArgs,
        /// Joint values, `NAME=VALUE,...` in rad or m; cylinders moved by joints not given have
        /// no pose (NO_POSE).
        #[arg(long, value_name = "J=V,...", allow_hyphen_values = true)]
        joints: String,
        /// Print the fields of `odt_msgs/DistanceArray` as JSON (points as [x, y, z], +inf and
        /// NaN as null) instead of a table.
        #[arg(long)]
        json: bool,
        /// The self pairs' distances instead (`odt_msgs/PairDistanceArray` with --json).
        #[arg(long)]
        pairs: bool,
    },
    /// Verify a recorded motion: a rosbag2 recording (MCAP storage) or a CSV joint trajectory
    /// through the node's logic; the distances as CSV, a summary against the safety.*
    /// thresholds, a plot. Exit status 0: no threshold violated; 2: one was; 1: an error.
    Replay {
        #[command(flatten)]
        params: ParamsArgs,
        /// A rosbag2 recording in MCAP storage: its directory (metadata.yaml) or one .mcap file.
        /// sensor_msgs/JointState on --topic; the PointCloud2 of clouds.topics with /tf and
        /// /tf_static where recorded.
        #[arg(
            long,
            value_name = "DIR",
            required_unless_present = "csv",
            conflicts_with = "csv"
        )]
        bag: Option<PathBuf>,
        /// A CSV joint trajectory: a `time` column (s) and one column per joint (rad or m).
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// The joint states' topic in the recording (one robot; by default /joint_states). A cell's
        /// robots are read on their robots.NAME.joint_states.
        #[arg(long)]
        topic: Option<String>,
        /// The distances: a `time` column (s) and one column per cylinder (m), description order.
        #[arg(long, value_name = "FILE")]
        out_csv: PathBuf,
        /// Each cylinder's minimum distance (when, which voxel) and threshold violations, as JSON.
        #[arg(long, value_name = "FILE")]
        summary_json: Option<PathBuf>,
        /// Distance over time per cylinder with the thresholds, as SVG.
        #[arg(long, value_name = "FILE.svg")]
        plot: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum MapCommand {
    /// Build the map of the params file (map.file, then the CAD models of map.cad.models) and
    /// write it as .bt or .ot.
    Build {
        #[command(flatten)]
        params: ParamsArgs,
        /// Where to write the map (.bt: occupied/free; .ot: with log-odds).
        #[arg(long, value_name = "map.bt|map.ot")]
        out: PathBuf,
    },
    /// Insert one depth cloud (PCD file) seen from a sensor origin, with OctoMap's ray clearing.
    Insert {
        #[command(flatten)]
        params: ParamsArgs,
        /// The map to start from; an empty map when not given.
        #[arg(long, value_name = "in.bt|in.ot", conflicts_with = "build")]
        map: Option<PathBuf>,
        /// Start from the map the params file describes (map.file and the CAD models, static
        /// cells included) instead of an empty one.
        #[arg(long)]
        build: bool,
        /// Insert the points as hits only, without ray clearing (as CAD samples are inserted).
        #[arg(long)]
        hits_only: bool,
        /// Drop the points on the robot at these joint values (`NAME=VALUE,...`, rad or m): its
        /// cylinders grown by map.self_filter_padding. Needs the robot of the params file.
        #[arg(long, value_name = "J=V,...", allow_hyphen_values = true)]
        self_filter: Option<String>,
        /// Resolution of the new map, m (default map.resolution).
        #[arg(long, value_name = "M")]
        resolution: Option<f64>,
        /// The point cloud (ascii, binary or binary_compressed PCD), in the map's frame.
        #[arg(long, value_name = "cloud.pcd")]
        pcd: PathBuf,
        /// The sensor origin x,y,z in the map's frame, m.
        #[arg(
            long,
            value_name = "X,Y,Z",
            allow_hyphen_values = true,
            default_value = "0,0,0"
        )]
        origin: String,
        /// Rays longer than this are cleared up to it and give no hit, m (default: unlimited).
        #[arg(long, value_name = "M")]
        max_range: Option<f64>,
        /// Where to write the map (.bt or .ot).
        #[arg(long, value_name = "out.bt|out.ot")]
        out: PathBuf,
    },
    /// Convert between .bt and .ot (or rewrite one): the format by each file's extension.
    Convert {
        #[command(flatten)]
        params: ParamsArgs,
        /// The map to read.
        input: PathBuf,
        /// The map to write.
        output: PathBuf,
    },
    /// Resolution, leaves, occupied leaves, bounds and memory of a .bt or .ot file.
    Info {
        #[command(flatten)]
        params: ParamsArgs,
        /// The map file.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum RobotCommand {
    /// Every link's and cylinder's pose in the world frame for one set of joint values.
    Poses {
        #[command(flatten)]
        config: ConfigArgs,
        /// Joint values, `NAME=VALUE,...` in rad or m; joints not given stay unknown.
        #[arg(long, value_name = "J=V,...", allow_hyphen_values = true)]
        joints: String,
        /// Print JSON (`{"links": {...}, "cylinders": [...]}`) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Every pair of the robot's cylinders: whether its distance counts as a self pair, and if
    /// not, why (one body, adjacent bodies, the SRDF's reason, listed in pairs.disabled).
    Pairs {
        #[command(flatten)]
        config: ConfigArgs,
        /// Print JSON (`[{"cylinders": [A, B], "links": [A, B], "counted": true, "why": ""}]`)
        /// instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Derive one conservative cylinder per URDF collision element and write them as a robot
    /// description (XML).
    Cylinders {
        #[command(flatten)]
        config: ConfigArgs,
        /// Where to write the description.
        #[arg(long, value_name = "robot.xml")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    // `--ros-args ...` is ROS 2's own syntax (rcl's), not clap's: split it off first.
    let (args, ros_args) = split_ros_args(std::env::args_os().collect());
    let result = ros_args
        .map(|list| {
            list.into_iter()
                .map(|arg| {
                    arg.into_string().map_err(|arg| {
                        anyhow::anyhow!("--ros-args: argument {arg:?} is not valid UTF-8")
                    })
                })
                .collect::<Result<Vec<String>>>()
        })
        .transpose()
        .and_then(|ros_args| run(Cli::parse_from(args).command, ros_args));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) if error.is::<cli::replay::ThresholdsViolated>() => {
            eprintln!("odt: {error}");
            ExitCode::from(2)
        }
        // A reader that stopped early (`odt ... | head`) is not an error of ours.
        Err(error)
            if error
                .downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("odt: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// The command line without its `--ros-args` sections, and those sections' arguments (`None`
/// when there is none). A section ends at `--`; what follows belongs to the program again.
fn split_ros_args(args: Vec<OsString>) -> (Vec<OsString>, Option<Vec<OsString>>) {
    let mut program = Vec::new();
    let mut ros: Option<Vec<OsString>> = None;
    let mut in_section = false;
    for arg in args {
        match arg.to_str() {
            Some("--ros-args") => {
                in_section = true;
                ros.get_or_insert_with(Vec::new);
            }
            Some("--") if in_section => in_section = false,
            _ if in_section => ros.get_or_insert_with(Vec::new).push(arg),
            _ => program.push(arg),
        }
    }
    (program, ros)
}

fn run(command: Command, ros_args: Option<Vec<String>>) -> Result<()> {
    if ros_args.is_some() && !matches!(command, Command::Run { .. }) {
        anyhow::bail!("--ros-args is only taken by `odt run`");
    }
    match command {
        Command::Run { params } => cli::node::run(&params, &ros_args.unwrap_or_default()),
        Command::Demo {
            params,
            trajectory,
            headless,
            duration,
            rate,
            cell,
        } => cli::demo::demo(
            &params,
            &cli::demo::DemoRequest {
                headless,
                duration,
                rate,
                trajectory,
                cell,
            },
        ),
        Command::Robot(RobotCommand::Poses {
            config,
            joints,
            json,
        }) => cli::robot::poses(&config.load()?, &joints, json),
        Command::Robot(RobotCommand::Pairs { config, json }) => {
            cli::robot::pairs(&config.load()?, json)
        }
        Command::Robot(RobotCommand::Cylinders { config, out }) => {
            cli::robot::cylinders(&config.load()?, &out)
        }
        Command::Query {
            config,
            joints,
            json,
            pairs,
        } => cli::distance::query(&config.load()?, &parse_joints(&joints)?, json, pairs),
        Command::Replay {
            params,
            bag,
            csv,
            topic,
            out_csv,
            summary_json,
            plot,
        } => cli::replay::replay(
            &params.load()?,
            &cli::replay::ReplayRequest {
                recording: match (bag, csv) {
                    (Some(path), _) => cli::replay::Recording::Bag { path, topic },
                    (None, Some(path)) => cli::replay::Recording::Csv(path),
                    (None, None) => anyhow::bail!("give --bag DIR or --csv FILE"),
                },
                out_csv: &out_csv,
                summary_json: summary_json.as_deref(),
                plot: plot.as_deref(),
            },
        ),
        Command::Map(MapCommand::Build { params, out }) => cli::map::build(&params.load()?, &out),
        Command::Map(MapCommand::Insert {
            params,
            map,
            build,
            hits_only,
            self_filter,
            resolution,
            pcd,
            origin,
            max_range,
            out,
        }) => {
            let origin = parse_point(&origin).context("--origin")?;
            let start = match (map, build) {
                (Some(path), _) => cli::map::Start::File(path),
                (None, true) => cli::map::Start::Config,
                (None, false) => cli::map::Start::Empty,
            };
            cli::map::insert(
                &params.load()?,
                &cli::map::InsertRequest {
                    start,
                    hits_only,
                    self_filter: self_filter.as_deref().map(parse_joints).transpose()?,
                    resolution,
                    pcd: &pcd,
                    origin,
                    max_range,
                    out: &out,
                },
            )
        }
        Command::Map(MapCommand::Convert {
            params,
            input,
            output,
        }) => cli::map::convert(&params.load()?, &input, &output),
        Command::Map(MapCommand::Info { params, file, json }) => {
            cli::map::info(&params.load()?, &file, json)
        }
    }
}
