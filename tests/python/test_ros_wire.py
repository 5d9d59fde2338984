"""Tests of ros_wire (the tests' ROS 2 wire format, spoken with Cyclone DDS) against independent references:
rosbags' CDR serialiser with the ROS 2 Jazzy type store (and ODT's own .msg/.srv files parsed by rosbags),
and Cyclone-to-Cyclone traffic between this process and a child process (run through tests/netns-run).

Run as a script (`python test_ros_wire.py publish|serve ...`) this file is the peer process of those tests.
"""
import dataclasses
import math
import random
import struct
import subprocess
import sys
import time

import ros_wire as w
from wire_reference import random_struct, rosbags_name, same, store, to_rosbags

TIMEOUT = 20.0  # s; only for giving up


def test_field_names_and_order_match_jazzy_and_odt_msgs():
    for cls in w.MESSAGE_TYPES + w.SERVICE_HALVES:
        mine = [f.name for f in dataclasses.fields(cls)]
        if cls in w.SERVICE_HALVES:
            assert mine[0] == "request_header"
            mine = mine[1:]
            assert mine == w.payload_fields(cls)
        theirs = [n for n, _ in store().fielddefs[rosbags_name(cls)][1]]
        assert mine == theirs, cls.ROS_TYPE


def test_dds_type_names_are_rosidls():
    for cls in w.MESSAGE_TYPES + w.SERVICE_HALVES:
        package, kind, name = cls.ROS_TYPE.split("/")
        assert cls.__idl_typename__ == f"{package}::{kind}::dds_::{name}_"
    assert w.JointState.__idl_typename__ == "sensor_msgs::msg::dds_::JointState_"
    assert w.SaveMap_Request.__idl_typename__ == "odt_msgs::srv::dds_::SaveMap_Request_"
    assert w.Empty_Response.__idl_typename__ == "std_srvs::srv::dds_::Empty_Response_"


def test_constants_match_the_definitions():
    for cls in w.MESSAGE_TYPES:
        for cname, _ctype, value in store().fielddefs[rosbags_name(cls)][0]:
            assert getattr(cls, cname) == value, (cls.ROS_TYPE, cname)


def test_messages_serialise_as_rosbags_does():
    n_seeds = 16
    for cls in w.MESSAGE_TYPES:
        name = rosbags_name(cls)
        for seed in range(n_seeds):
            msg = random_struct(random.Random(f"{cls.__name__}-{seed}"), cls)
            mine = msg.serialize(use_version_2=False)
            theirs = bytes(store().serialize_cdr(to_rosbags(name, msg), name))
            assert mine[:4] == b"\x00\x01\x00\x00"  # CDR_LE encapsulation (XCDR1, final)
            assert mine == theirs, (cls.ROS_TYPE, seed, msg)
            assert same(cls.deserialize(theirs), msg), (cls.ROS_TYPE, seed)
            assert same(store().deserialize_cdr(mine, name), to_rosbags(name, msg)), (cls.ROS_TYPE, seed)


def test_service_halves_are_the_rmw_header_then_rosbags_payload():
    for cls in w.SERVICE_HALVES:
        name = rosbags_name(cls)
        for seed in range(16):
            msg = random_struct(random.Random(f"{cls.__name__}-{seed}"), cls)
            mine = msg.serialize(use_version_2=False)
            theirs = bytes(store().serialize_cdr(to_rosbags(name, msg), name))
            header = msg.request_header
            assert mine[:4] == theirs[:4] == b"\x00\x01\x00\x00"
            # rmw_cyclonedds: uint64 guid then int64 seq, native (little endian) order.
            assert mine[4:20] == bytes(header.client_guid) + struct.pack("<q", header.sequence_number)
            assert mine[4:20] == header.wire()
            # The payload starts 16 bytes in, a multiple of 8: its CDR padding is that of the plain message.
            assert mine[20:] == theirs[4:], (cls.ROS_TYPE, seed, msg)
            back = cls.deserialize(mine)
            assert back.request_header.wire() == header.wire() and same(back, msg)
            assert same(store().deserialize_cdr(theirs, name), to_rosbags(name, msg))


def test_empty_halves_carry_rosidls_single_member():
    req = w.Empty_Request(request_header=w.RequestHeader(client_guid=bytes(range(1, 9)), sequence_number=3))
    assert req.serialize(use_version_2=False) == (
        b"\x00\x01\x00\x00" + bytes(range(1, 9)) + b"\x03" + bytes(7) + b"\x00")


def test_header_reads_as_ros2_clients_cyclone_wrapper():
    """ros2-client's server reads the 16 bytes as ([u8; 8], i32, u32) in CDR little endian: no padding, so it
    echoes exactly the bytes it got, whatever it makes of the sequence number."""
    header = w.RequestHeader(client_guid=bytes(range(8)), sequence_number=0x0000000100000002)
    guid, high, low = struct.unpack("<8siI", header.wire())
    assert struct.calcsize("<8siI") == 16
    assert struct.pack("<8siI", guid, high, low) == header.wire()


def test_names():
    assert w.topic_name("/joint_states") == "rt/joint_states"
    assert w.topic_name("/odt/distances") == "rt/odt/distances"
    assert w.service_topics("/odt/save_map") == ("rq/odt/save_mapRequest", "rr/odt/save_mapReply")


# ---------------------------------------------------------------- traffic with a child process

CHATTER = "/odt_test/chatter"


def chatter(i, mode):
    return w.JointState(
        header=w.Header(stamp=w.Time(sec=i, nanosec=999_999_999), frame_id=f"{mode}:{i}"),
        name=["shoulder_pan_joint", "épaule", "関節"][: i % 4],
        position=[float(i), math.nan, math.inf, -0.0][: (i + 1) % 5],
        velocity=[],
        effort=[-1.5e-300] * (i % 3),
    )


def child(*args):
    return subprocess.Popen([sys.executable, __file__, *map(str, args)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc, timeout=TIMEOUT):
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


def take_raw(rd, count, timeout=TIMEOUT):
    """The serialised payloads (encapsulation header included) of the next `count` valid samples of `rd`,
    as they came off the wire: through the binding's C layer (`ddspy_take`, not public API)."""
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState
    got = []
    deadline = time.monotonic() + timeout
    while len(got) < count:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{len(got)} of {count} samples")
        got += [bytes(d) for d, info in ddspy_take(rd._ref, SampleState.Any | ViewState.Any | InstanceState.Any,
                                                   64) if info.valid_data]
        time.sleep(0.01)
    return got


def test_reliable_pubsub_with_another_process():
    dds = w.Dds()
    rd = w.reader(dds, w.topic_name(CHATTER), w.JointState, reliable=True)
    raw = w.reader(dds, w.topic_name(CHATTER), w.JointState, reliable=True)
    count = 25
    proc = child("publish", CHATTER, "reliable", count)
    try:
        got = w.take_until(rd, lambda s: len(s) >= count, TIMEOUT)
        wire = take_raw(raw, count)
    finally:
        rc, _out, err = finish(proc)
    assert rc == 0, err
    assert [s.header.frame_id for s in got] == [f"reliable:{i}" for i in range(count)]
    assert all(same(s, chatter(i, "reliable")) for i, s in enumerate(got))
    # On the wire: XCDR1 little endian, as rosbags serialises it, then zeros up to a multiple of 4 (the
    # DataWriter pads; the encapsulation options stay 0).
    for i, payload in enumerate(wire):
        ref = bytes(store().serialize_cdr(to_rosbags("sensor_msgs/msg/JointState", chatter(i, "reliable")),
                                          "sensor_msgs/msg/JointState"))
        assert payload == ref + bytes(-len(ref) % 4), i


def test_best_effort_pubsub_with_another_process():
    dds = w.Dds()
    rd = w.reader(dds, w.topic_name(CHATTER), w.JointState, reliable=False)
    proc = child("publish", CHATTER, "best_effort", 500)
    try:
        got = w.take_until(rd, lambda s: len(s) >= 5, TIMEOUT)
    finally:
        proc.kill()
        finish(proc)
    indices = [int(s.header.frame_id.split(":")[1]) for s in got]
    assert all(s.header.frame_id.startswith("best_effort:") for s in got)
    assert indices == sorted(set(indices))
    assert all(same(s, chatter(i, "best_effort")) for i, s in zip(indices, got))


def test_transient_local_reaches_a_late_reader():
    a, b = w.Dds(), w.Dds()
    topic = w.topic_name("/odt_test/latched")
    wr = w.writer(a, topic, w.DiagnosticArray, transient_local=True, depth=1)
    msg = w.DiagnosticArray(status=[w.DiagnosticStatus(level=w.DiagnosticStatus.WARN, name="ödt",
                                                       values=[w.KeyValue("k", "v")])])
    wr.write(msg)
    rd = w.reader(b, topic, w.DiagnosticArray, transient_local=True)
    got = w.take_until(rd, lambda s: len(s) >= 1, TIMEOUT)
    assert same(got[0], msg)


def test_services_with_another_process():
    dds = w.Dds()
    proc = child("serve", 4)
    try:
        a = w.ServiceClient(dds, "/odt/save_map", w.SaveMap_Request, w.SaveMap_Response)
        b = w.ServiceClient(dds, "/odt/save_map", w.SaveMap_Request, w.SaveMap_Response)
        c = w.ServiceClient(dds, "/odt_test/empty", w.Empty_Request, w.Empty_Response)
        r1 = a.call("/tmp/a.bt", timeout=TIMEOUT)
        r2 = b.call(path="/tmp/b.ot", timeout=TIMEOUT)  # b's reader also holds a's reply: dropped
        r3 = a.call("/tmp/ü.txt", timeout=TIMEOUT)  # a's reader holds b's reply: dropped
        r4 = c.call(timeout=TIMEOUT)
    finally:
        rc, _out, err = finish(proc)
    assert rc == 0, err
    assert (r1.success, r1.message) == (True, "saved /tmp/a.bt")
    assert (r2.success, r2.message) == (True, "saved /tmp/b.ot")
    assert (r3.success, r3.message) == (False, "not a .bt or .ot path: /tmp/ü.txt")
    assert (r1.request_header.client_guid, r1.request_header.sequence_number) == (a.client_guid, 1)
    assert (r2.request_header.client_guid, r2.request_header.sequence_number) == (b.client_guid, 1)
    assert (r3.request_header.client_guid, r3.request_header.sequence_number) == (a.client_guid, 2)
    assert r4.request_header.client_guid == c.client_guid and isinstance(r4, w.Empty_Response)


# ---------------------------------------------------------------- the child process


def _publish(ros_topic, mode, count):
    dds = w.Dds()
    wr = w.writer(dds, w.topic_name(ros_topic), w.JointState, reliable=(mode == "reliable"))
    w.wait_matched(wr, TIMEOUT)
    for i in range(count):
        wr.write(chatter(i, mode))
        if mode != "reliable":
            time.sleep(0.02)
    if mode == "reliable" and not wr.wait_for_acks(w.duration(seconds=TIMEOUT)):
        sys.exit("samples not acknowledged")


def _serve(n_requests):
    """A tiny rmw_cyclonedds-style server for /odt/save_map (SaveMap) and /odt_test/empty (Empty)."""
    dds = w.Dds()
    services = []
    for ros_service, req_type, resp_type in [("/odt/save_map", w.SaveMap_Request, w.SaveMap_Response),
                                             ("/odt_test/empty", w.Empty_Request, w.Empty_Response)]:
        rq, rr = w.service_topics(ros_service)
        services.append((w.reader(dds, rq, req_type), w.writer(dds, rr, resp_type), resp_type))
    handled = 0
    deadline = time.monotonic() + TIMEOUT
    while handled < n_requests:
        if time.monotonic() > deadline:
            sys.exit(f"only {handled} of {n_requests} requests came")
        for rd, wr, resp_type in services:
            for req in rd.take(N=16):
                if isinstance(req, w.InvalidSample):
                    continue
                if resp_type is w.SaveMap_Response:
                    ok = req.path.endswith((".bt", ".ot"))
                    reply = resp_type(request_header=req.request_header, success=ok,
                                      message=("saved " if ok else "not a .bt or .ot path: ") + req.path)
                else:
                    reply = resp_type(request_header=req.request_header)
                wr.write(reply)
                handled += 1
        time.sleep(0.01)
    # Let the last reply be delivered before this participant goes away.
    for _rd, wr, _resp in services:
        wr.wait_for_acks(w.duration(seconds=TIMEOUT))


if __name__ == "__main__":
    if sys.argv[1] == "publish":
        _publish(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    elif sys.argv[1] == "serve":
        _serve(int(sys.argv[2]))
    else:
        sys.exit(f"unknown mode {sys.argv[1]}")
