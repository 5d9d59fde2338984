//! `odt-dev`: the developers' tools, kept out of the user's `odt` binary: the distance and map
//! benchmarks on a peer scenario file, and the CDR round trip the wire tests use.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use odt::cli::args::ParamsArgs;

mod distance_bench;
mod map_bench;
mod pairs_bench;
mod scenario;
mod secure_client;
mod snapshot_bench;
mod stats;

/// ODT's developer tools.
#[derive(Parser)]
#[command(name = "odt-dev", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The configuration and the peer scenario a benchmark runs on.
#[derive(Args)]
struct ScenarioArgs {
    #[command(flatten)]
    params: ParamsArgs,
    /// The scenario file (`odt_scenario 1`).
    #[arg(long, value_name = "FILE")]
    scenario: PathBuf,
    /// A resolution to measure, m; repeatable (default: the scenario's).
    #[arg(long = "resolution", value_name = "M")]
    resolutions: Vec<f64>,
}

#[derive(Subcommand)]
enum Command {
    /// A ROS 2 client of the node in an SROS2 enclave (the ROS_SECURITY_* environment): publishes
    /// joint states, times the answers, may call a service; reports what it got and was refused.
    SecureClient(secure_client::SecureClientArgs),
    /// Time the distance engine (search and the paper's bounding_box method) on a peer scenario
    /// file, its map built from the CAD samples as the peer builds it.
    Bench {
        #[command(flatten)]
        input: ScenarioArgs,
        /// The margin d, m (default: the scenario's).
        #[arg(long, value_name = "D")]
        margin: Option<f64>,
        /// Repetitions of each configuration's queries.
        #[arg(long, default_value_t = 9)]
        reps: usize,
        /// Trajectory steps between two consecutive configurations.
        #[arg(long, default_value_t = 100)]
        steps: usize,
        /// Search a snapshot of the map (its nodes in published chunks), as the node does once
        /// clouds come in, instead of the map being written.
        #[arg(long)]
        snapshot: bool,
        /// Where to write the results (JSON).
        #[arg(long, value_name = "OUT")]
        json: PathBuf,
    },
    /// Time what robot and self pairs add to the map distances, in a cell of two arms on a peer
    /// scenario (its arm, and its mirror image reaching in from the other side); writes the
    /// steps' cylinders and pairs for FCL's distance of the same pairs.
    PairsBench {
        #[command(flatten)]
        input: ScenarioArgs,
        /// Repetitions of each step, interleaved.
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// Trajectory steps between two consecutive configurations.
        #[arg(long, default_value_t = 50)]
        steps: usize,
        /// Where to write the results (JSON).
        #[arg(long, value_name = "OUT")]
        json: PathBuf,
        /// Where to write the steps' cylinders and the pairs (text).
        #[arg(long, value_name = "OUT")]
        poses: PathBuf,
        /// How far the second arm stands from the first along x, m.
        #[arg(long, value_name = "M", default_value_t = 0.8)]
        offset: f64,
    },
    /// Time the CAD map build and the depth-cloud insertion on a peer scenario file, as the
    /// OctoMap peer times them (medians, fresh map each repetition); one JSON line per resolution.
    MapBench {
        #[command(flatten)]
        input: ScenarioArgs,
        /// Repetitions of each measurement.
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// Also write all results to this JSON file.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
    },
    /// Time what handing each new map to the distances costs, cloud after cloud, as the node's
    /// threads do it (the scenario's cloud, shifted for each integration); one JSON line per
    /// resolution.
    SnapshotBench {
        #[command(flatten)]
        input: ScenarioArgs,
        /// Clouds integrated one after another into one map.
        #[arg(long, default_value_t = 30)]
        clouds: usize,
        /// The sensor's max range, m (default: the scenario's).
        #[arg(long, value_name = "M")]
        max_range: Option<f64>,
        /// Also write all results to this JSON file.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
    },
    /// Decode a CDR sample of a message type the node uses and encode it again (for the wire
    /// tests): prints the value as JSON, writes the re-encoded bytes.
    Cdr {
        /// The ROS 2 type, e.g. sensor_msgs/msg/JointState.
        #[arg(long = "type")]
        type_name: String,
        #[arg(long)]
        input: PathBuf,
        #[arg(long)]
        output: PathBuf,
    },
    /// Write the parameters' documentation from the schema: config/params.yaml's comments (its
    /// values kept) and docs/configuration.md's table.
    Docs {
        /// The repository's root.
        #[arg(long, value_name = "DIR", default_value = ".")]
        root: PathBuf,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("odt-dev: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Bench {
            input,
            margin,
            reps,
            steps,
            snapshot,
            json,
        } => distance_bench::bench(
            &input.params.load()?,
            &distance_bench::BenchRequest {
                scenario: &input.scenario,
                resolutions: input.resolutions,
                margin,
                reps,
                steps,
                snapshot,
                json: &json,
            },
        ),
        Command::PairsBench {
            input,
            reps,
            steps,
            json,
            poses,
            offset,
        } => pairs_bench::bench(
            &input.params.load()?,
            &pairs_bench::BenchRequest {
                scenario: &input.scenario,
                resolutions: input.resolutions,
                reps,
                steps,
                json: &json,
                poses: &poses,
                offset,
            },
        ),
        Command::MapBench { input, reps, json } => map_bench::bench(
            &input.params.load()?,
            &map_bench::BenchRequest {
                scenario: &input.scenario,
                resolutions: input.resolutions,
                reps,
                json: json.as_deref(),
            },
        ),
        Command::SnapshotBench {
            input,
            clouds,
            max_range,
            json,
        } => snapshot_bench::bench(
            &input.params.load()?,
            &snapshot_bench::SnapshotRequest {
                scenario: &input.scenario,
                resolutions: input.resolutions,
                clouds,
                max_range,
                json: json.as_deref(),
            },
        ),
        Command::Cdr {
            type_name,
            input,
            output,
        } => {
            let bytes = std::fs::read(&input).with_context(|| format!("{}", input.display()))?;
            let (value, encoded) = odt::ros::cdr::roundtrip(&type_name, &bytes)
                .with_context(|| format!("{}", input.display()))?;
            std::fs::write(&output, encoded).with_context(|| format!("{}", output.display()))?;
            println!("{}", serde_json::to_string(&value)?);
            Ok(())
        }
        Command::Docs { root } => write_docs(&root),
        Command::SecureClient(args) => secure_client::run(&args),
    }
}

fn write_docs(root: &std::path::Path) -> Result<()> {
    use odt::config::{docs, Parameters, NODE_NAME};
    let params = root.join("config/params.yaml");
    let mut values = Parameters::default();
    values.read_file(&params, NODE_NAME)?;
    std::fs::write(&params, docs::params_file(&values))
        .with_context(|| format!("{}", params.display()))?;
    let page = root.join("docs/configuration.md");
    let text = std::fs::read_to_string(&page).with_context(|| format!("{}", page.display()))?;
    let text = docs::with_table(&text).with_context(|| {
        format!(
            "{}: no generated table between its marker lines",
            page.display()
        )
    })?;
    std::fs::write(&page, text).with_context(|| format!("{}", page.display()))?;
    println!("wrote {} and {}", params.display(), page.display());
    Ok(())
}
