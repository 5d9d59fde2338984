//! `odt run`: the parameters, names and DDS domain of the node from its command line and the
//! ROS 2 environment variables, then the node until SIGINT or SIGTERM.

use anyhow::{Context, Result};

use crate::config::schema::declared;
use crate::config::{Config, ParamOrigin, NODE_NAME};
use crate::ros::names::{NodeNames, RosArgs};
use crate::ros::{DdsSettings, NodeSettings};

use super::args::ParamsArgs;

/// `odt run`: the node with `params` and the arguments after `--ros-args`, until SIGINT or
/// SIGTERM (a second one exits at once, status 130).
pub fn run(params: &ParamsArgs, ros_args: &[String]) -> Result<()> {
    let ros = RosArgs::parse(ros_args)?;
    let names = NodeNames::new(NODE_NAME, &ros)?;
    // As rcl applies them: the program's own file and -p, then the --ros-args files, then
    // the --ros-args -p (those for another node are not ours).
    let node = names.fully_qualified();
    let mut parameters = params.parameters_of(&node)?;
    for file in &ros.params_files {
        parameters.read_file(file, &node)?;
    }
    for (node, assignment) in &ros.params {
        if node.as_ref().is_none_or(|n| *n == names.node) {
            parameters.set_from_assignment(assignment, ParamOrigin::RosArgs)?;
        }
    }
    let declared = declared(&parameters);
    let config = Config::from_parameters(parameters)?;
    let dds = DdsSettings::from_environment(|name| std::env::var(name).ok())?;
    let security = crate::ros::security::from_environment(
        |name| std::env::var(name).ok(),
        ros.enclave.as_deref(),
    )?;

    let (stop, stopped) = smol::channel::bounded(1);
    let mut signals = 0u32;
    ctrlc::set_handler(move || {
        signals += 1;
        if signals > 1 {
            // A second signal while shutting down: the user wants out now.
            std::process::exit(130);
        }
        let _ = stop.try_send(());
    })
    .context("installing the SIGINT/SIGTERM handler")?;

    let settings = NodeSettings {
        names,
        dds,
        log_level: ros.log_level,
        rosout_logs: ros.rosout_logs,
        stdout_logs: ros.stdout_logs,
        parameters: declared,
        security,
    };
    crate::ros::run(&config, &settings, stopped)?;
    Ok(())
}
