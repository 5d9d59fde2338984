"""CDR conformance of ODT's own Rust message types: every type the node sends or receives, filled with
random values, serialised by rosbags (the ROS 2 Jazzy type store and the files in msg/), decoded and
encoded again by `odt cdr` (the serde structs and the serializer the node publishes with). The bytes must
come back identical and the decoded value must hold rosbags' values under the .msg field names."""
import dataclasses
import json
import math
import random

import pytest

import ros_wire as w
from odt_cli import run_odt
from wire_reference import random_struct, rosbags_name, store, to_rosbags

# The types of `odt cdr` (those the node uses on the wire; their nested types come with them).
TYPES = [w.JointState, w.CylinderDistance, w.DistanceArray, w.PairDistance, w.PairDistanceArray, w.SafetyState,
         w.MarkerArray, w.DiagnosticArray, w.PointCloud2, w.TFMessage, w.ParameterValue, w.ParameterDescriptor, w.SetParametersResult,
         w.ParameterEvent, *w.SERVICE_HALVES]


def expected_json(value):
    """A cyclonedds message as the JSON serde_json gives for the Rust struct: field names as keys,
    NaN and infinities as null, byte arrays as lists of numbers."""
    if dataclasses.is_dataclass(value):
        return {f.name: expected_json(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != "request_header"}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, list):
        return [expected_json(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def same_json(mine, theirs, where="message"):
    if isinstance(theirs, dict):
        assert isinstance(mine, dict) and sorted(mine) == sorted(theirs), (where, mine, theirs)
        for key in theirs:
            same_json(mine[key], theirs[key], f"{where}.{key}")
    elif isinstance(theirs, list):
        assert isinstance(mine, list) and len(mine) == len(theirs), where
        for i, (a, b) in enumerate(zip(mine, theirs)):
            same_json(a, b, f"{where}[{i}]")
    elif isinstance(theirs, float):
        # float32 fields print as their shortest float32 decimal; the bytes are compared exactly elsewhere.
        assert isinstance(mine, (int, float)) and math.isclose(mine, theirs, rel_tol=1e-7, abs_tol=0), where
    elif isinstance(theirs, bool):
        assert mine is theirs, where
    else:
        assert mine == theirs, (where, mine, theirs)


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.ROS_TYPE)
def test_rust_types_decode_and_encode_as_rosbags(cls, odt_dev_bin, tmp_path):
    name = rosbags_name(cls)
    for seed in range(12):
        value = random_struct(random.Random(f"odt-{cls.__name__}-{seed}"), cls)
        theirs = bytes(store().serialize_cdr(to_rosbags(name, value), name))
        source, back = tmp_path / "in.cdr", tmp_path / "out.cdr"
        source.write_bytes(theirs)
        result = run_odt(odt_dev_bin, "cdr", "--type", cls.ROS_TYPE, "--input", source, "--output", back)
        same_json(json.loads(result.stdout), expected_json(value), cls.ROS_TYPE)
        assert back.read_bytes() == theirs, (cls.ROS_TYPE, seed)


def test_truncated_and_foreign_samples_are_errors_naming_the_file(odt_dev_bin, tmp_path):
    value = random_struct(random.Random("truncated"), w.JointState)
    value.name = ["joint_1", "joint_2"]
    value.position = [0.5, -0.5]
    good = bytes(store().serialize_cdr(to_rosbags(rosbags_name(w.JointState), value),
                                       rosbags_name(w.JointState)))
    source, back = tmp_path / "in.cdr", tmp_path / "out.cdr"
    for bad, message in [(good[:len(good) // 2], "cannot decode sensor_msgs/msg/JointState"),
                         (b"\x00\x07" + good[2:], "is not CDR"),
                         (good + bytes(8), "bytes after the message")]:
        source.write_bytes(bad)
        result = run_odt(odt_dev_bin, "cdr", "--type", "sensor_msgs/msg/JointState", "--input", source,
                         "--output", back, check=False)
        assert result.returncode == 1 and message in result.stderr and str(source) in result.stderr, \
            result.stderr
