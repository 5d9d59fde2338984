"""The repository as ROS 2 users build it: a clean copy in a colcon workspace's src/, `colcon build` with the
ros-jazzy-* wheels as the underlay (colcon-ros-cargo and cargo-ament-build for the odt package, colcon-cmake and
rosidl for odt_msgs), and the install tree checked where `ros2 run` and `ros2 launch` look: the ament index, the
installed binary answering a joint state, the installed launch file resolving to the installed binary and params.
The workspace's cargo build directory is the repository's target directory, so nothing is built twice from
scratch. Runs inside tests/netns-run (loopback only)."""
import os
import pathlib
import subprocess
import sys

import pytest

import ros_wire as w
from node_harness import REPO, SHIPPED_JOINTS, TIMEOUT, Client, LoggedProcess
from test_launch import NEAR_STRUCTURE, check_answer, launch

VENV = pathlib.Path(sys.prefix)
# Where tests/run installs cargo-ament-build.
CARGO_TOOLS = REPO / "target" / "tools" / "bin"
DOMAIN = 61  # none of the other tests' nodes


def source_files():
    """The repository's files as a clean clone has them (tracked, and new files not ignored), as in the work tree."""
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                            check=True, capture_output=True).stdout
    return [name for name in listed.decode().split("\0") if name and os.path.lexists(REPO / name)]


def copy_tree(destination):
    for name in source_files():
        source, target = REPO / name, destination / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():
            target.symlink_to(os.readlink(source))
        else:
            target.write_bytes(source.read_bytes())
            target.chmod(source.stat().st_mode)


def environment():
    """The underlay as the README sets it up without a ROS installation: the venv's wheels are the prefix."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "AMENT_", "COLCON_"))}
    env["PATH"] = os.pathsep.join([str(VENV / "bin"), str(CARGO_TOOLS), env.get("PATH", "")])
    env["AMENT_PREFIX_PATH"] = env["CMAKE_PREFIX_PATH"] = str(VENV)
    return env


def sourced(workspace, script):
    """Runs python `script` after `source install/setup.bash`, as a user's shell would; its output lines."""
    command = f'source install/setup.bash && "{VENV / "bin" / "python"}" -c "$0"'
    done = subprocess.run(["bash", "-c", command, script], cwd=workspace, env=environment(), capture_output=True,
                          text=True, timeout=TIMEOUT)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout.split()


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    assert (CARGO_TOOLS / "cargo-ament-build").is_file(), "cargo-ament-build is missing: tests/run installs it"
    ws = tmp_path_factory.mktemp("colcon") / "ws"
    copy_tree(ws / "src" / "odt")
    # colcon gives each package the build directory build/NAME; the odt package's is cargo's target directory.
    (ws / "build").mkdir()
    (ws / "build" / "odt").symlink_to(REPO / "target")
    listed = subprocess.run(["colcon", "list"], cwd=ws, env=environment(), capture_output=True, text=True)
    assert listed.returncode == 0, listed.stderr
    packages = sorted(tuple(line.split("\t")) for line in listed.stdout.splitlines())
    assert packages == [("odt", "src/odt/crates/odt", "(ament_cargo)"),
                        ("odt_msgs", "src/odt/msg", "(ros.ament_cmake)")], listed.stdout
    built = subprocess.run(
        ["colcon", "build", "--event-handlers", "console_direct-", "--cmake-args",
         f"-DCMAKE_PROJECT_INCLUDE={ws / 'src/odt/ros-wheels/python-include-dirs.cmake'}",
         f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python'}", "-DBUILD_TESTING=OFF"],
        cwd=ws, env=environment(), capture_output=True, text=True)
    assert built.returncode == 0, built.stdout[-5000:] + built.stderr[-5000:]
    return ws


def test_the_ament_index_resolves_both_packages_to_the_install_tree(workspace):
    install = workspace / "install"
    odt, share, msgs, module = sourced(workspace, "\n".join([
        "from ament_index_python import get_package_prefix, get_package_share_directory",
        "import odt_msgs",
        "print(get_package_prefix('odt'), get_package_share_directory('odt'), get_package_prefix('odt_msgs'))",
        "print(odt_msgs.__file__)",
    ]))
    assert (odt, share, msgs) == (str(install / "odt"), str(install / "odt" / "share" / "odt"),
                                  str(install / "odt_msgs"))
    # The workspace's odt_msgs, not the venv's: the sourced workspace comes first.
    assert module.startswith(str(install / "odt_msgs")), module
    for path in ["lib/odt/odt", "share/odt/package.xml", "share/odt/launch/odt.launch.py",
                 "share/odt/config/params.yaml", "share/ament_index/resource_index/packages/odt"]:
        assert (install / "odt" / path).is_file(), path


def test_rclpy_uses_the_workspace_odt_msgs(workspace):
    """Its type support libraries load (colcon's hooks put their directory on the library path)."""
    w.require_loopback_only()
    out = sourced(workspace, "\n".join([
        "import rclpy",
        "from odt_msgs.msg import DistanceArray",
        "rclpy.init()",
        "node = rclpy.create_node('colcon_probe')",
        "node.create_publisher(DistanceArray, 'distances', 10).publish(DistanceArray(min_distance=1.5))",
        "print('published')",
    ]))
    assert out == ["published"]


def test_the_installed_binary_answers_with_its_installed_params(workspace, tmp_path):
    prefix = workspace / "install" / "odt"
    dds = w.Dds(domain_id=DOMAIN)
    node = LoggedProcess([prefix / "lib/odt/odt", "run", "--params-file", prefix / "share/odt/config/params.yaml"],
                         tmp_path / "node.log", env={"ROS_DOMAIN_ID": str(DOMAIN)}, cwd=tmp_path)
    try:
        client = Client(dds)
        client.wait_for_node()
        answer = client.ask(SHIPPED_JOINTS, NEAR_STRUCTURE)
        check_answer(answer, answer.header.stamp, 0.5)
    except Exception as error:
        raise AssertionError(f"{error}\nnode output:\n{node.output()}") from error
    finally:
        rc = node.stop()
    assert rc == 0, node.output()


def test_the_installed_launch_file_starts_the_installed_binary_and_params(workspace, monkeypatch):
    prefix = workspace / "install" / "odt"
    cmd = launch(monkeypatch, prefix / "share/odt/launch/odt.launch.py").command
    odt, params = pathlib.Path(cmd[0]), pathlib.Path(cmd[cmd.index("--params-file") + 1])
    assert odt.resolve() == (prefix / "lib/odt/odt").resolve(), cmd
    assert params.resolve() == (prefix / "share/odt/config/params.yaml").resolve(), cmd
    for path in (odt, params):
        assert not path.resolve().is_relative_to(workspace / "src") and not path.resolve().is_relative_to(REPO)
