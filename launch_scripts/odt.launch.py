"""ROS 2 launch file for ODT's node (`odt run`), for a machine with ROS 2 installed:

    ros2 launch launch_scripts/odt.launch.py [params_file:=F] [namespace:=/NS] [odt:=BINARY] [log_level:=LEVEL]

or, built with colcon (the package `odt`), `ros2 launch odt odt.launch.py [ARGUMENTS]`: starts
`ODT run --ros-args --params-file F [-r __ns:=/NS] --log-level LEVEL` as a process (a plain executable: it needs
no ROS libraries; output on the screen).

Arguments:
  params_file  the parameters file; default: config/params.yaml beside this file's directory (the repository's,
               or the installed package's share/odt/config/params.yaml)
  namespace    the node's namespace ("" or "/": the root namespace; "cell1" is taken as "/cell1")
  odt          the odt binary; default: installed, the package's PREFIX/lib/odt/odt; in the repository, its
               target/release/odt when it exists, else `odt` on PATH
  log_level    debug, info, warn, error or fatal; default info

Only the standard `launch` API is used (no launch_ros): the arguments are resolved in an OpaqueFunction,
which builds the command line.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration

# The directory above this file's: the repository (launch_scripts/odt.launch.py), or, installed by colcon, the
# package's share directory (PREFIX/share/odt/launch/odt.launch.py). Both hold config/.
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOG_LEVELS = ("debug", "info", "warn", "error", "fatal")


def default_odt():
    """Installed (REPO is PREFIX/share/odt): the package's PREFIX/lib/odt/odt. In the repository: its release
    build when it exists, else `odt` (found on PATH when started)."""
    share = os.path.dirname(REPO)
    if os.path.basename(share) == "share":
        return os.path.join(os.path.dirname(share), "lib", "odt", "odt")
    built = os.path.join(REPO, "target", "release", "odt")
    if os.path.isfile(built) and os.access(built, os.X_OK):
        return built
    return "odt"


def namespace_remap(namespace):
    """The `-r __ns:=/NS` arguments for `namespace`; none for the root namespace."""
    parts = [part for part in namespace.strip().split("/") if part]
    if not parts:
        return []
    return ["-r", "__ns:=/" + "/".join(parts)]


def odt_command(odt, params_file, namespace, log_level):
    """The command line of the node, as a list of arguments."""
    return [odt, "run", "--ros-args", "--params-file", params_file, *namespace_remap(namespace),
            "--log-level", log_level]


def _start_node(context):
    def value(name):
        return LaunchConfiguration(name).perform(context)

    level = value("log_level").strip().lower()
    if level not in LOG_LEVELS:
        raise ValueError(f"log_level '{level}': expected one of {', '.join(LOG_LEVELS)}")
    cmd = odt_command(value("odt"), value("params_file"), value("namespace"), level)
    return [ExecuteProcess(cmd=cmd, name="odt", output="screen")]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file", default_value=os.path.join(REPO, "config", "params.yaml"),
            description="ODT's parameters file (ROS 2 parameters YAML)"),
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="namespace of the node ('' or '/': the root namespace)"),
        DeclareLaunchArgument(
            "odt", default_value=default_odt(),
            description="the odt binary (default: installed, PREFIX/lib/odt/odt; in the repository, its "
                        "target/release/odt if built, else odt on PATH)"),
        DeclareLaunchArgument(
            "log_level", default_value="info",
            description="log level: " + ", ".join(LOG_LEVELS)),
        OpaqueFunction(function=_start_node),
    ])
