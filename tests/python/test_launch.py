"""The launch scripts (launch_scripts/): the ROS 2 launch file, run here without ROS 2 through stand-ins for the
`launch` modules that record what generate_launch_description() returns and resolve its launch arguments as
`ros2 launch` does; the command line it resolves to is then run, and a Cyclone DDS client (the rclpy script's
stand-in) sees the node in its namespace and gets the distances of a joint state. run_node.sh starts a node that
answers, from another working directory; run_node.sh and run_demo.sh, in a copy of their directory beside a
stand-in `cargo` and `odt` that record how they are called, build only when the binary is missing and pass their
arguments on. Runs inside tests/netns-run (loopback only)."""
import importlib.util
import itertools
import os
import shutil
import signal
import subprocess
import sys
import types

import pytest

import ros_wire as w
from geometry import read_description
from node_harness import (REPO, SHIPPED_DESCRIPTION, SHIPPED_JOINTS, SHIPPED_PARAMS, TIMEOUT, Client,
                          LoggedProcess)

LAUNCH_FILE = REPO / "launch_scripts" / "odt.launch.py"
RUN_NODE = REPO / "launch_scripts" / "run_node.sh"
RUN_DEMO = REPO / "launch_scripts" / "run_demo.sh"
ARGUMENTS = {"params_file", "namespace", "odt", "log_level"}
# The README's configuration: the flange near the cell's structure, so some cylinders have a distance.
NEAR_STRUCTURE = [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]
DOMAINS = itertools.count(40)


# ---------------------------------------------------------------- stand-ins for ROS 2's `launch`


class Substitution:
    def perform(self, context):
        raise NotImplementedError


def perform(value, context):
    """A launch value as `launch` resolves it: text, a substitution, or a list of them joined."""
    if isinstance(value, str):
        return value
    if isinstance(value, Substitution):
        return value.perform(context)
    if isinstance(value, (list, tuple)):
        return "".join(perform(v, context) for v in value)
    raise TypeError(f"not a launch substitution: {value!r}")


class LaunchConfiguration(Substitution):
    def __init__(self, variable_name, *, default=None):
        self.variable_name = variable_name
        self.default = default

    def perform(self, context):
        if self.variable_name in context.launch_configurations:
            return context.launch_configurations[self.variable_name]
        if self.default is not None:
            return perform(self.default, context)
        raise LookupError(f"launch configuration '{self.variable_name}' is not set")


class LaunchContext:
    def __init__(self, arguments):
        self.launch_configurations = dict(arguments)

    def perform_substitution(self, substitution):
        return substitution.perform(self)


class LaunchDescription:
    def __init__(self, initial_entities=None):
        self.entities = list(initial_entities or [])


class DeclareLaunchArgument:
    def __init__(self, name, *, default_value=None, description=None, choices=None):
        self.name, self.default_value, self.description, self.choices = name, default_value, description, choices

    def execute(self, context):
        if self.name not in context.launch_configurations:
            if self.default_value is None:
                raise LookupError(f"launch argument '{self.name}' is required")
            context.launch_configurations[self.name] = perform(self.default_value, context)
        value = context.launch_configurations[self.name]
        if self.choices is not None and value not in self.choices:
            raise ValueError(f"launch argument '{self.name}': '{value}' is not one of {self.choices}")


class ExecuteProcess:
    # The keyword arguments of launch.actions.ExecuteProcess that a launch file may use.
    KEYWORDS = {"prefix", "name", "cwd", "env", "additional_env", "shell", "sigterm_timeout", "sigkill_timeout",
                "emulate_tty", "output", "output_format", "cached_output", "log_cmd", "on_exit", "respawn",
                "respawn_delay", "respawn_max_retries"}

    def __init__(self, *, cmd, **kwargs):
        unknown = set(kwargs) - self.KEYWORDS
        if unknown:
            raise TypeError(f"ExecuteProcess: unexpected keyword arguments {sorted(unknown)}")
        self.cmd, self.kwargs = cmd, kwargs

    def execute(self, context):
        context.processes.append((perform_all(self.cmd, context), self.kwargs))


def perform_all(values, context):
    return [perform(v, context) for v in values]


class OpaqueFunction:
    def __init__(self, *, function, args=None, kwargs=None):
        self.function, self.args, self.kwargs = function, args or [], kwargs or {}

    def execute(self, context):
        return self.function(context, *self.args, **self.kwargs)


def stand_in_modules():
    launch = types.ModuleType("launch")
    actions = types.ModuleType("launch.actions")
    substitutions = types.ModuleType("launch.substitutions")
    launch.LaunchDescription, launch.LaunchContext = LaunchDescription, LaunchContext
    launch.actions, launch.substitutions = actions, substitutions
    actions.DeclareLaunchArgument, actions.ExecuteProcess = DeclareLaunchArgument, ExecuteProcess
    actions.OpaqueFunction = OpaqueFunction
    substitutions.LaunchConfiguration = LaunchConfiguration
    return {"launch": launch, "launch.actions": actions, "launch.substitutions": substitutions}


class Launched:
    """What a launch file's description comes to: its declared arguments (by name) and the processes it
    starts (command line, keyword arguments), for the given launch arguments."""

    def __init__(self, declared, processes):
        self.declared = declared
        self.processes = processes

    @property
    def command(self):
        assert len(self.processes) == 1, self.processes
        return self.processes[0][0]


def launch(monkeypatch, launch_file, **arguments):
    """Loads `launch_file` with the stand-in modules and visits its description as `ros2 launch
    FILE NAME:=VALUE...` does: entities in order, each action's returned actions right after it."""
    for name, module in stand_in_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(f"launch_file_{abs(hash(str(launch_file)))}", launch_file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert isinstance(description, LaunchDescription)
    context = LaunchContext(arguments)
    context.processes = []
    declared = {}
    pending = list(description.entities)
    while pending:
        entity = pending.pop(0)
        if isinstance(entity, DeclareLaunchArgument):
            declared[entity.name] = entity
        pending[0:0] = entity.execute(context) or []
    assert set(arguments) <= set(declared), (sorted(arguments), sorted(declared))
    return Launched(declared, context.processes)


# ---------------------------------------------------------------- helpers


def fake_repo(tmp_path, *scripts):
    """A directory laid out as the repository with copies of `scripts` (from launch_scripts/) and the
    common.sh they source, for checking what they do with their own repository."""
    repo = tmp_path / "repo"
    (repo / "launch_scripts").mkdir(parents=True)
    (repo / "config").mkdir()
    for script in (*scripts, RUN_NODE.parent / "common.sh"):
        shutil.copy2(script, repo / "launch_scripts" / script.name)
    return repo


def stand_in_tools(tmp_path):
    """A `cargo` that records its working directory and arguments and "builds" target/release/odt: an
    `odt` that records its own and exits. Returns (bin dir, record dir)."""
    bin_dir, records = tmp_path / "bin", tmp_path / "records"
    bin_dir.mkdir()
    records.mkdir()
    (bin_dir / "cargo").write_text(f"""#!/bin/sh
{{ pwd; printf '%s\\n' "$@"; }} > '{records}/cargo'
mkdir -p target/release
cat > target/release/odt <<'ODT'
#!/bin/sh
{{ pwd; printf '%s\\n' "$@"; }} > '{records}/odt'
ODT
chmod +x target/release/odt
""")
    (bin_dir / "cargo").chmod(0o755)
    return bin_dir, records


def run_script(script, args, cwd, env):
    full_env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_") and k not in ("ODT", "PARAMS")}
    full_env.update(env)
    return subprocess.run([str(script), *args], cwd=cwd, env=full_env, capture_output=True, text=True,
                          timeout=TIMEOUT)


def recorded(records, tool):
    """(working directory, arguments) of the last call of a stand-in tool; None if it was not called."""
    path = records / tool
    if not path.exists():
        return None
    lines = path.read_text().splitlines()
    return lines[0], lines[1:]


def graph_entry(dds, name, namespace, process):
    """The ROS graph's entry for node `namespace`/`name` (rmw's ros_discovery_info, what `ros2 node list`
    reads), once it lists the node's readers and writers; fails at once if `process` exits first."""
    graph = w.reader(dds, "ros_discovery_info", w.ParticipantEntitiesInfo, transient_local=True)

    def entries(samples):
        assert process.running(), f"exited with {process.proc.returncode}"
        return [n for s in samples for n in s.node_entities_info_seq
                if n.node_name == name and n.node_namespace == namespace and n.reader_gid_seq
                and n.writer_gid_seq]

    return entries(w.take_until(graph, entries, TIMEOUT))[0]


def check_answer(message, stamp, max_distance):
    """A DistanceArray for the shipped robot at NEAR_STRUCTURE on the shipped cell."""
    _root, cylinders = read_description(SHIPPED_DESCRIPTION)
    assert message.header.stamp == stamp
    assert message.header.frame_id == "world"
    assert [c.cylinder for c in message.cylinders] == [c["name"] for c in cylinders]
    assert message.max_distance == max_distance
    assert message.map_revision == 1
    ok = [c.distance for c in message.cylinders if c.status == w.CylinderDistance.OK]
    assert ok and all(0 <= d <= max_distance for d in ok), message.cylinders
    assert message.min_distance == min(ok)


# ---------------------------------------------------------------- the launch file


def test_launch_file_declares_its_arguments_with_the_repository_defaults(monkeypatch):
    launched = launch(monkeypatch, LAUNCH_FILE)
    assert set(launched.declared) == ARGUMENTS
    assert all(a.description for a in launched.declared.values())
    (cmd, kwargs), = launched.processes
    assert kwargs["output"] == "screen"
    built = REPO / "target" / "release" / "odt"
    odt = str(built) if built.is_file() else "odt"
    assert cmd == [odt, "run", "--ros-args", "--params-file", str(SHIPPED_PARAMS), "--log-level", "info"]


def test_launch_file_takes_the_release_build_of_its_repository_else_odt_on_path(monkeypatch, tmp_path):
    repo = fake_repo(tmp_path, LAUNCH_FILE)
    copy = repo / "launch_scripts" / LAUNCH_FILE.name
    assert launch(monkeypatch, copy).command == [
        "odt", "run", "--ros-args", "--params-file", str(repo / "config" / "params.yaml"), "--log-level", "info"]
    built = repo / "target" / "release" / "odt"
    built.parent.mkdir(parents=True)
    built.write_text("#!/bin/sh\n")
    built.chmod(0o755)
    assert launch(monkeypatch, copy).command[0] == str(built)
    # A given binary wins over both.
    assert launch(monkeypatch, copy, odt="/nonexistent/odt").command[0] == "/nonexistent/odt"


@pytest.mark.parametrize("namespace, remap", [
    ("/cell1", ["-r", "__ns:=/cell1"]),
    ("cell1", ["-r", "__ns:=/cell1"]),
    ("/plant/cell1/", ["-r", "__ns:=/plant/cell1"]),
    ("/", []),
    ("", []),
])
def test_launch_file_namespace(monkeypatch, namespace, remap):
    cmd = launch(monkeypatch, LAUNCH_FILE, namespace=namespace, odt="odt", params_file="p.yaml",
                 log_level="debug").command
    assert cmd == ["odt", "run", "--ros-args", "--params-file", "p.yaml", *remap, "--log-level", "debug"]


def test_launch_file_refuses_an_unknown_log_level(monkeypatch):
    with pytest.raises(ValueError, match="log_level 'loud'"):
        launch(monkeypatch, LAUNCH_FILE, log_level="loud")


def test_launched_node_appears_in_its_namespace_and_answers(monkeypatch, odt_bin, tmp_path):
    cmd = launch(monkeypatch, LAUNCH_FILE, namespace="/cell1", odt=str(odt_bin), log_level="warn").command
    domain = next(DOMAINS)
    dds = w.Dds(domain_id=domain)
    node = LoggedProcess(cmd, tmp_path / "node.log", env={"ROS_DOMAIN_ID": str(domain)}, cwd=tmp_path)
    try:
        client = Client(dds, joint_states="/cell1/joint_states", distances="/cell1/distances")
        # The ROS graph knows the node as /cell1/odt.
        graph_entry(dds, "odt", "/cell1", node)
        client.wait_for_node()
        stamp = client.send(SHIPPED_JOINTS, NEAR_STRUCTURE)
        check_answer(client.answer(stamp), stamp, 0.5)
    except Exception as error:
        raise AssertionError(f"{error}\nnode output:\n{node.output()}") from error
    finally:
        # ros2 launch stops its processes with SIGINT.
        rc = node.stop(signal.SIGINT)
    assert rc == 0, node.output()
    # --log-level warn reached the node: its start-up line (INFO) is not printed.
    assert "tracking 7 cylinders" not in node.output()


# ---------------------------------------------------------------- run_node.sh and run_demo.sh


def test_run_node_starts_a_node_that_answers_from_any_directory(odt_bin, tmp_path):
    domain = next(DOMAINS)
    dds = w.Dds(domain_id=domain)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    node = LoggedProcess([RUN_NODE, "-r", "__ns:=/cell2", "-p", "distance.max_distance:=0.3"],
                         tmp_path / "node.log", env={"ODT": str(odt_bin), "ROS_DOMAIN_ID": str(domain)},
                         cwd=elsewhere)
    try:
        client = Client(dds, joint_states="/cell2/joint_states", distances="/cell2/distances")
        graph_entry(dds, "odt", "/cell2", node)
        client.wait_for_node()
        stamp = client.send(SHIPPED_JOINTS, NEAR_STRUCTURE)
        check_answer(client.answer(stamp), stamp, 0.3)
    except Exception as error:
        raise AssertionError(f"{error}\nnode output:\n{node.output()}") from error
    finally:
        # The script execs the node: the signal reaches it.
        rc = node.stop(signal.SIGTERM)
    assert rc == 0, node.output()
    assert "[INFO] [/cell2/odt]: tracking 7 cylinders" in node.output()


@pytest.mark.parametrize("script", [RUN_NODE, RUN_DEMO])
def test_scripts_help_tells_usage_and_runs_nothing(tmp_path, script):
    repo = fake_repo(tmp_path, script)
    bin_dir, records = stand_in_tools(tmp_path)
    for flag in ("--help", "-h"):
        result = run_script(repo / "launch_scripts" / script.name, [flag, "-r", "__ns:=/x"], tmp_path,
                            {"PATH": f"{bin_dir}:{os.environ['PATH']}"})
        assert result.returncode == 0, result.stderr
        assert result.stdout.startswith(f"Usage: launch_scripts/{script.name}")
        assert "ODT" in result.stdout and "cargo build --release" in result.stdout
    assert recorded(records, "cargo") is None and recorded(records, "odt") is None
    assert not (repo / "target").exists()


def test_run_node_builds_when_missing_then_runs_from_the_repository_root(tmp_path):
    repo = fake_repo(tmp_path, RUN_NODE)
    bin_dir, records = stand_in_tools(tmp_path)
    caller = tmp_path / "caller"
    caller.mkdir()
    env = {"PATH": f"{bin_dir}:{os.environ['PATH']}"}
    script = repo / "launch_scripts" / "run_node.sh"

    result = run_script(script, ["-r", "__ns:=/cell1", "-p", "distance.max_distance:=0.3"], caller, env)
    assert result.returncode == 0, result.stderr
    assert recorded(records, "cargo") == (str(repo), ["build", "--release"])
    assert recorded(records, "odt") == (str(repo), ["run", "--ros-args", "--params-file", "config/params.yaml",
                                                    "-r", "__ns:=/cell1", "-p", "distance.max_distance:=0.3"])

    # Built now: no second build. PARAMS, relative, is the caller's file.
    (records / "cargo").unlink()
    result = run_script(script, [], caller, {**env, "PARAMS": "cell.yaml"})
    assert result.returncode == 0, result.stderr
    assert recorded(records, "cargo") is None
    assert recorded(records, "odt") == (str(repo), ["run", "--ros-args", "--params-file", str(caller / "cell.yaml")])
    result = run_script(script, [], caller, {**env, "PARAMS": "/nonexistent/cell.yaml"})
    assert result.returncode == 0, result.stderr
    assert recorded(records, "odt")[1][3] == "/nonexistent/cell.yaml"


def test_run_demo_builds_when_missing_and_passes_its_arguments_on(tmp_path):
    repo = fake_repo(tmp_path, RUN_DEMO)
    bin_dir, records = stand_in_tools(tmp_path)
    args = ["--headless", "--duration", "2.5", "--params-file", "config/params.yaml", "--trajectory", "a b.csv"]
    result = run_script(repo / "launch_scripts" / "run_demo.sh", args, tmp_path,
                        {"PATH": f"{bin_dir}:{os.environ['PATH']}"})
    assert result.returncode == 0, result.stderr
    assert recorded(records, "cargo") == (str(repo), ["build", "--release"])
    assert recorded(records, "odt") == (str(repo), ["demo", *args])


@pytest.mark.parametrize("script", [RUN_NODE, RUN_DEMO])
def test_scripts_refuse_a_missing_odt_and_build_nothing(tmp_path, script):
    repo = fake_repo(tmp_path, script)
    bin_dir, records = stand_in_tools(tmp_path)
    result = run_script(repo / "launch_scripts" / script.name, [], tmp_path,
                        {"PATH": f"{bin_dir}:{os.environ['PATH']}", "ODT": "no/such/odt"})
    assert result.returncode == 2
    assert "ODT=no/such/odt is not an executable file" in result.stderr
    assert recorded(records, "cargo") is None and recorded(records, "odt") is None


def test_scripts_take_odt_relative_to_the_caller(tmp_path):
    repo = fake_repo(tmp_path, RUN_NODE, RUN_DEMO)
    bin_dir, records = stand_in_tools(tmp_path)
    # The stand-in cargo's build, moved to the caller's directory, is the ODT to run.
    subprocess.run([str(bin_dir / "cargo")], cwd=tmp_path, check=True)
    (records / "cargo").unlink()
    for script, first in (("run_node.sh", "run"), ("run_demo.sh", "demo")):
        result = run_script(repo / "launch_scripts" / script, ["x"], tmp_path,
                            {"PATH": f"{bin_dir}:{os.environ['PATH']}", "ODT": "target/release/odt"})
        assert result.returncode == 0, result.stderr
        assert recorded(records, "odt")[0] == str(repo)
        assert recorded(records, "odt")[1][0] == first and recorded(records, "odt")[1][-1] == "x"
    assert recorded(records, "cargo") is None
    assert not (repo / "target").exists()
