#!/usr/bin/env bash
# Runs ODT's ROS 2 node from this repository, from any working directory: see --help.
set -euo pipefail

usage() {
    cat <<'TEXT'
Usage: launch_scripts/run_node.sh [ROS_ARGS...]
       launch_scripts/run_node.sh --help

Runs ODT's ROS 2 node in the repository root, whatever the working directory:

    target/release/odt run --ros-args --params-file "${PARAMS:-config/params.yaml}" ROS_ARGS...

building target/release/odt first (cargo build --release) when it is missing. ROS_ARGS continue the
--ros-args section, e.g. -r __ns:=/cell1, -r joint_states:=/arm/joint_states,
-p distance.max_distance:=0.3, --log-level debug; relative paths in them are taken from the
repository root. Stop the node with Ctrl-C (SIGINT) or SIGTERM (it exits with 0).

Environment:
  PARAMS  the parameters file (default: the repository's config/params.yaml); a relative path is
          taken from the directory the script is called from
  ODT     the odt binary to run instead of target/release/odt (never built by this script); a
          relative path is taken from the directory the script is called from
  ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY, ROS_AUTOMATIC_DISCOVERY_RANGE: as for every ROS 2 node
TEXT
}

if [ "${1:-}" = "--help" ] || [ "${1:-}" = "-h" ]; then
    usage
    exit 0
fi

source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

params=config/params.yaml
if [ -n "${PARAMS:-}" ]; then
    params=$(from_caller "$PARAMS")
fi
exec "$odt" run --ros-args --params-file "$params" "$@"
