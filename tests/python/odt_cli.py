"""Runs the odt binary's subcommands (no DDS): what the command-line tests share."""
import subprocess


def run_odt(odt_bin, *args, check=True):
    result = subprocess.run([str(odt_bin), *map(str, args)], capture_output=True, text=True)
    if check and result.returncode != 0:
        raise AssertionError(f"odt {' '.join(map(str, args))} failed:\n{result.stderr}")
    return result
