"""The command line of the benchmarks that run a peer beside ODT on one scenario file."""
import argparse
import pathlib


def parse(default_reps):
    """The arguments and the output directory (created). Without --tables-only, --peer and
    --scenario are required."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--peer", help="the peer's odt_peer binary")
    ap.add_argument("--scenario")
    ap.add_argument("--tables-only", action="store_true", help="only print the tables of --out")
    ap.add_argument("--odt-dev", default=str(pathlib.Path(__file__).resolve().parent.parent / "target/release/odt-dev"),
                    help="the developers' binary (odt-dev), whose bench and map-bench are timed")
    ap.add_argument("--reps", type=int, default=default_reps)
    ap.add_argument("--out", default="target/bench")
    args = ap.parse_args()
    if not args.tables_only and not (args.peer and args.scenario):
        ap.error("--peer and --scenario are needed to run")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return args, out
