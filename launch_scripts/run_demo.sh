#!/usr/bin/env bash
# Runs ODT's demo (`odt demo`) from this repository, from any working directory: see --help.
set -euo pipefail

usage() {
    cat <<'TEXT'
Usage: launch_scripts/run_demo.sh [DEMO_ARGS...]
       launch_scripts/run_demo.sh --help

Runs `target/release/odt demo DEMO_ARGS...` in the repository root, whatever the working directory,
building target/release/odt first (cargo build --release) when it is missing. The arguments are
passed on as they are; relative paths in them are taken from the repository root. `odt demo`'s
flags (`target/release/odt demo --help` tells what they do):

  --headless  --duration SECONDS  --rate HZ  --params-file F  -p NAME:=VALUE  --trajectory F.csv

Environment:
  ODT  the odt binary to run instead of target/release/odt (never built by this script); a relative
       path is taken from the directory the script is called from
TEXT
}

if [ "${1:-}" = "--help" ] || [ "${1:-}" = "-h" ]; then
    usage
    exit 0
fi

source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
exec "$odt" demo "$@"
