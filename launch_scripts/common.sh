# Sourced by run_node.sh and run_demo.sh: the caller's directory, the repository root, and the odt
# binary to run (ODT, or target/release/odt built when missing). Leaves the shell in the root.

caller=$(pwd)
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
script=$(basename "$0")

# A path given by the caller, made absolute against the caller's directory.
from_caller() {
    case "$1" in
        /*) printf '%s\n' "$1" ;;
        *) printf '%s\n' "$caller/$1" ;;
    esac
}

cd "$root"
if [ -n "${ODT:-}" ]; then
    odt=$(from_caller "$ODT")
    if [ ! -x "$odt" ]; then
        echo "$script: ODT=$ODT is not an executable file" >&2
        exit 2
    fi
else
    odt=target/release/odt
    if [ ! -x "$odt" ]; then
        echo "$script: $odt is missing: cargo build --release" >&2
        cargo build --release
    fi
fi
