//! `odt-dev secure-client`: a ROS 2 client of the node in an SROS2 enclave, on ros2-client and
//! RustDDS's DDS Security, as a Rust user of ROS 2 writes one: the security tests' secured peer and
//! the security benchmark's load. It reads the ROS 2 security environment as the node does.
//!
//! It publishes joint states on `/joint_states` and times the node's answer to each on
//! `/distances` (each answer kept as its CDR sample), keeps the stamp of every distance array it
//! receives, and may call `/odt/save_map`. What it was refused (a publisher its permissions do not grant, a service that never answered) is
//! reported, not fatal: the tests assert on it.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use clap::Args;
use futures::{FutureExt, StreamExt};
use ros2_client::{ServiceMapping, ServiceTypeName};
use serde_json::json;

use odt::cli::args::parse_joints;
use odt::ros::dds::{self, DdsSettings};
use odt::ros::msg::{DistanceArray, Header, JointState, SaveMapRequest, SaveMapResponse, Time};
use odt::ros::names::{NodeNames, RosArgs};
use odt::ros::security::{self, Security};

use crate::stats;

/// What the client does.
#[derive(Args)]
pub struct SecureClientArgs {
    /// The client's enclave, as `--ros-args --enclave` gives a ROS 2 program's
    /// (`ROS_SECURITY_ENCLAVE_OVERRIDE` wins).
    #[arg(long, value_name = "NAME")]
    enclave: Option<String>,
    /// The joints and their positions, `NAME=RAD,...`: the joint states published.
    #[arg(long, value_name = "NAME=RAD,...", default_value = "")]
    joints: String,
    /// Answers to wait for: joint states are published at `--rate` until this many were
    /// answered or `--timeout` is over (0: publish none).
    #[arg(long, default_value_t = 0)]
    answers: usize,
    /// Joint states per second.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// Seconds to wait for discovery, the answers and the service, s.
    #[arg(long, default_value_t = 20.0)]
    timeout: f64,
    /// Call `/odt/save_map` (ROS 2's default request/reply mapping) once, to write the map to
    /// this file.
    #[arg(long, value_name = "FILE")]
    save_map: Option<PathBuf>,
    /// Where to write what happened (JSON).
    #[arg(long, value_name = "OUT")]
    json: PathBuf,
}

/// Runs the client and writes its report.
pub fn run(args: &SecureClientArgs) -> Result<()> {
    if !(args.rate > 0.0 && args.rate.is_finite()) {
        bail!("--rate {}: give joint states per second above 0", args.rate);
    }
    let joints = parse_joints(&args.joints)?;
    let requested = security::from_environment(|v| std::env::var(v).ok(), args.enclave.as_deref())?;
    let dds_settings = DdsSettings::from_environment(|v| std::env::var(v).ok())?;
    let (context, security) = dds_settings.context(&requested)?;
    let names = NodeNames::new("odt_secure_client", &RosArgs::default())?;
    let mut node = dds::new_node(&context, &names, false)?;

    let mut refused = Vec::new();
    let joint_states = if args.answers > 0 {
        match dds::publisher::<JointState>(&mut node, &names, "/joint_states", dds::reliable(10)) {
            Ok(publisher) => Some(publisher),
            Err(e) => {
                refused.push(format!("joint_states publisher: {e}"));
                None
            }
        }
    } else {
        None
    };
    let distances =
        dds::subscription::<DistanceArray>(&mut node, &names, "/distances", dds::reliable(100))
            .map_err(|e| refused.push(format!("distances subscription: {e}")))
            .ok();
    let save_map = match &args.save_map {
        Some(path) => node
            .create_client::<SaveMapRequest, SaveMapResponse>(
                ServiceMapping::Enhanced,
                &dds::resolved(&names, "/odt/save_map")?,
                &ServiceTypeName::new("odt_msgs", "SaveMap"),
                dds::reliable(10),
                dds::reliable(10),
            )
            .map_err(|e| refused.push(format!("save_map client: {e}")))
            .ok()
            .map(|client| (client, path.to_string_lossy().to_string())),
        None => None,
    };
    dds::spin(&mut node)?;

    let timeout = Duration::from_secs_f64(args.timeout);
    let started = Instant::now();
    let mut service = serde_json::Value::Null;
    if let Some((client, path)) = &save_map {
        service = smol::block_on(async {
            let call = async {
                client.wait_for_service(&node).await;
                client
                    .async_call_service(SaveMapRequest { path: path.clone() })
                    .await
            };
            futures::select! {
                result = call.fuse() => match result {
                    Ok(response) => json!({"success": response.success, "message": response.message}),
                    Err(e) => json!(format!("failed: {e:?}")),
                },
                _ = FutureExt::fuse(smol::Timer::after(timeout)) => json!("no answer"),
            }
        });
    }

    // Each published stamp with when it went out; the answers to them, and every array seen.
    let mut sent: HashMap<(i32, u32), Instant> = HashMap::new();
    let mut latencies = Vec::new();
    let mut answered = Vec::new();
    let mut received = Vec::new();
    let mut published = 0usize;
    let mut failed_publications = 0usize;
    let deadline = started + timeout;
    smol::block_on(async {
        let mut timer = smol::Timer::interval(Duration::from_secs_f64(1.0 / args.rate));
        let mut stream = distances.as_ref().map(|d| Box::pin(d.async_stream()));
        let publishing = joint_states.is_some();
        // Without joint states to publish, it listens until the timeout.
        while Instant::now() < deadline && (!publishing || answered.len() < args.answers) {
            let next_answer = async {
                match stream.as_mut() {
                    Some(s) => s.next().await,
                    None => futures::future::pending().await,
                }
            };
            futures::select! {
                _ = timer.next().fuse() => {
                    if let Some(publisher) = &joint_states {
                        let stamp = Time::now();
                        let message = JointState {
                            header: Header { stamp, frame_id: String::new() },
                            name: joints.iter().map(|(n, _)| n.clone()).collect(),
                            position: joints.iter().map(|&(_, p)| p).collect(),
                            velocity: Vec::new(),
                            effort: Vec::new(),
                        };
                        published += 1;
                        match publisher.publish(message) {
                            Ok(()) => { sent.insert((stamp.sec, stamp.nanosec), Instant::now()); }
                            Err(_) => failed_publications += 1,
                        }
                    }
                }
                answer = next_answer.fuse() => {
                    if let Some(Ok((array, _))) = answer {
                        let stamp = (array.header.stamp.sec, array.header.stamp.nanosec);
                        received.push(stamp);
                        if let Some(at) = sent.remove(&stamp) {
                            latencies.push(at.elapsed().as_secs_f64());
                            answered.push(array);
                        }
                    }
                }
            }
        }
    });

    let security = match &security {
        Security::Off => json!("off"),
        Security::Unsecured(warning) => json!(format!("unsecured: {warning}")),
        #[cfg(feature = "security")]
        Security::Secured(enclave) => json!(format!("secured: {}", enclave.name)),
    };
    // Each answer as its CDR sample (encapsulation first, as on the wire): the tests decode it.
    let answers = answered
        .iter()
        .map(|a| Ok(hex(&odt::ros::cdr::encode(a)?)))
        .collect::<Result<Vec<_>>>()?;
    let report = json!({
        "security": security,
        "refused": refused,
        "published": published,
        "failed_publications": failed_publications,
        "received": received.len(),
        "received_stamps": received,
        "answers_cdr": answers,
        "latency_s": latencies,
        "latency_p50_s": stats::percentile(&latencies, 0.5),
        "latency_p99_s": stats::percentile(&latencies, 0.99),
        "save_map": service,
    });
    stats::write_json(&args.json, &report)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
