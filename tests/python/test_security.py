"""DDS Security (SROS2) of the real `odt run`: the tests' keystore (tests/sros2_keystore.py, checked by openssl
itself), ROS 2's switches (ROS_SECURITY_*, --enclave), and a secured node among secured, unsecured and foreign
peers. The secured peers are `odt-dev secure-client` (ros2-client on RustDDS's DDS Security): neither DDS of the
PyPI builds has DDS Security (the cyclonedds wheel ships no security plugins, the ros-jazzy Fast DDS is built
without it), and Debian's Cyclone DDS 0.10, which has them, fails RustDDS's handshake (docs/node.md). The
unsecured peer is Cyclone DDS (the `cyclonedds` wheel). The secured distances are checked against the certified
reference over the map the secured node saved. Runs inside tests/netns-run (loopback only)."""
import json
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET

import pytest
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication

import ros_wire as w
from distance_checks import SHIPPED_MARGIN, DistanceCheck, check_distances
from distance_reference import occupied_voxels_from_bt
from node_harness import REPO, SHIPPED_JOINTS, Client, LoggedProcess, OdtNode, wait_until

# The README's configuration: the flange near the cell's structure.
POSITIONS = dict(zip(SHIPPED_JOINTS, [0.1, 0.05, 0.6, 0.2, 0.8, 0.0]))
ENFORCE = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce"}
# Stamps no secured peer uses: the unsecured peer's joint states.
INTRUDER_SEC = 424_242


def sros2_keystore(root, *enclaves):
    """A keystore as SROS2 lays it out, made by the tests' script with openssl."""
    subprocess.run([sys.executable, str(REPO / "tests" / "sros2_keystore.py"), str(root),
                    *(a for e in enclaves for a in ("--enclave", e))], check=True, capture_output=True)
    return root


def openssl_ok(*args):
    return subprocess.run(["openssl", *map(str, args)], capture_output=True, text=True)


def test_the_tests_keystore_is_laid_out_and_signed_as_sros2_makes_it(tmp_path):
    """Checked by openssl itself: each identity chains to the identity CA, its key is PKCS#8 (as SROS2 writes
    it), the governance and each enclave's permissions are S/MIME signed by the permissions CA; the permissions
    grant the enclave's subject ODT's own topics (it subscribes to joint_states), read-only its outputs (it may
    not publish joint_states), or a driver's (it publishes joint_states, calls no service)."""
    keystore = sros2_keystore(tmp_path / "keystore", "/cell/odt", "/monitor:readonly", "/arm:driver")
    public = keystore / "public"
    assert {p.name for p in public.iterdir()} == {"ca.cert.pem", "identity_ca.cert.pem", "permissions_ca.cert.pem"}
    assert (keystore / "private" / "ca.key.pem").is_file()
    grants = {}
    for enclave in ("cell/odt", "monitor", "arm"):
        directory = keystore / "enclaves" / enclave
        assert {p.name for p in directory.iterdir()} == {"cert.pem", "key.pem", "identity_ca.cert.pem",
                                                         "permissions_ca.cert.pem", "governance.p7s",
                                                         "permissions.xml", "permissions.p7s"}
        verified = openssl_ok("verify", "-CAfile", public / "identity_ca.cert.pem", directory / "cert.pem")
        assert verified.returncode == 0, verified.stderr
        subject = openssl_ok("x509", "-in", directory / "cert.pem", "-noout", "-subject", "-nameopt", "RFC2253")
        assert subject.stdout.strip() == f"subject=CN=/{enclave}", subject.stdout
        assert (directory / "key.pem").read_text().startswith("-----BEGIN PRIVATE KEY-----")
        assert openssl_ok("pkey", "-in", directory / "key.pem", "-noout").returncode == 0
        for signed in ("permissions.p7s", "governance.p7s"):
            content = openssl_ok("smime", "-verify", "-in", directory / signed, "-CAfile",
                                 directory / "permissions_ca.cert.pem", "-text")
            assert content.returncode == 0 and "Verification successful" in content.stderr, content.stderr
        grant = ET.fromstring((directory / "permissions.xml").read_text()).find("permissions/grant")
        assert grant.findtext("subject_name") == f"CN=/{enclave}" and grant.findtext("default") == "DENY"
        grants[enclave] = {kind: {t.text for t in grant.iter(kind) for t in t.iter("topic")}
                           for kind in ("publish", "subscribe")}
        assert {"ros_discovery_info", "rt/clock"} <= grants[enclave]["subscribe"]
    assert "rt/joint_states" in grants["cell/odt"]["subscribe"] and "rt/distances" in grants["cell/odt"]["publish"]
    assert "rq/odt/save_mapRequest" in grants["cell/odt"]["subscribe"]
    assert "rt/joint_states" not in grants["monitor"]["publish"] | grants["monitor"]["subscribe"]
    assert "rt/distances" in grants["monitor"]["subscribe"] and "rq/odt/save_mapRequest" in grants["monitor"]["publish"]
    assert "rt/joint_states" in grants["arm"]["publish"] and not any(t.startswith("rq/") for t in grants["arm"]["publish"])
    # The services' payloads are not encrypted again inside their encrypted submessages (RustDDS, docs/node.md).
    rules = ET.fromstring((keystore / "enclaves" / "governance.xml").read_text()).iter("topic_rule")
    assert [(r.findtext("topic_expression"), r.findtext("metadata_protection_kind"), r.findtext("data_protection_kind"))
            for r in rules] == [("rq/*", "ENCRYPT", "NONE"), ("rr/*", "ENCRYPT", "NONE"), ("*", "ENCRYPT", "ENCRYPT")]


def sec1_key(keystore, directory):
    """The enclave's key rewritten as SEC1 (`BEGIN EC PRIVATE KEY`, what `openssl ecparam -genkey` writes)."""
    key = directory / "key.pem"
    converted = openssl_ok("ec", "-in", key, "-out", key)
    assert converted.returncode == 0, converted.stderr
    return f"{key}: not an unencrypted PKCS#8 key"


def foreign_identity(keystore, directory):
    """The enclave's identity replaced by one of another keystore's CA: RustDDS refuses it."""
    foreign = sros2_keystore(keystore.parent / "foreign", "/cell/odt")
    for name in ("cert.pem", "key.pem"):
        (directory / name).write_bytes((foreign / "enclaves" / "cell" / "odt" / name).read_bytes())
    return "does not verify against identity CA"


def missing_permissions(keystore, directory):
    (directory / "permissions.p7s").unlink()
    return f"{directory}/permissions.p7s: missing"


@pytest.mark.parametrize("spoil", [missing_permissions, sec1_key, foreign_identity])
def test_enforced_dds_security_with_a_bad_enclave_exits_naming_it(odt_bin, tmp_path, spoil):
    """ROS_SECURITY_STRATEGY=Enforce: a file missing or not of its format is named before DDS starts; an identity
    DDS Security refuses is named with its reason; the node exits 1 and never runs unsecured."""
    keystore = sros2_keystore(tmp_path / "keystore", "/cell/odt")
    expected = spoil(keystore, keystore / "enclaves" / "cell" / "odt")
    env = {**ENFORCE, "ROS_SECURITY_KEYSTORE": str(keystore)}
    node = OdtNode(odt_bin, tmp_path / "node.log", ros_args=["--enclave", "/cell/odt"], env=env)
    wait_until(lambda: not node.running())
    assert node.proc.returncode == 1
    assert expected in node.output() and "does not run unsecured" in node.output(), node.output()


@pytest.mark.parametrize("spoil", [missing_permissions, foreign_identity])
def test_permissive_dds_security_with_a_bad_enclave_runs_unsecured_and_says_so(odt_bin, tmp_path, spoil):
    """Any other strategy: a file missing (found before DDS starts) or an identity DDS Security refuses (the
    participant then made again without it) leaves the node running unsecured, with a WARN that says why."""
    keystore = sros2_keystore(tmp_path / "keystore", "/cell/odt")
    expected = spoil(keystore, keystore / "enclaves" / "cell" / "odt")
    env = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Permissive", "ROS_SECURITY_KEYSTORE": str(keystore)}
    node = OdtNode(odt_bin, tmp_path / "node.log", ros_args=["--enclave", "/cell/odt"], env=env)
    try:
        dds = w.Dds()
        publications = BuiltinDataReader(dds.participant, BuiltinTopicDcpsPublication)
        client = Client(dds)
        client.wait_for_node()
        client.ask(SHIPPED_JOINTS, [0.0] * 6)
        # Unsecured, the node's endpoints are discovered (the secured test's control).
        assert "rt/distances" in {s.topic_name for s in publications.take(N=1000)}
        output = node.output()
        assert "[WARN]" in output and "running UNSECURED" in output and expected in output, output
    finally:
        assert node.stop() == 0


def secure_client(odt_dev_bin, tmp_path, name, keystore, enclave, *args):
    """`odt-dev secure-client` in `enclave` of `keystore`, started; returns (process, its report's path)."""
    report = tmp_path / f"{name}.json"
    env = {**ENFORCE, "ROS_SECURITY_KEYSTORE": str(keystore)}
    joints = ",".join(f"{j}={p}" for j, p in POSITIONS.items())
    proc = LoggedProcess([odt_dev_bin, "secure-client", "--enclave", enclave, "--joints", joints, *args, "--json",
                          str(report)],
                         tmp_path / f"{name}.log", env)
    return proc, report


def finished(proc, report):
    wait_until(lambda: not proc.running(), timeout=60)
    assert proc.proc.returncode == 0, proc.output()
    return json.loads(report.read_text())


def test_a_secured_node_serves_authenticated_permitted_peers_only(odt_bin, odt_dev_bin, tmp_path):
    """A node enforcing DDS Security in its enclave, and at once: a secured driver publishing joint states (its
    answers are checked against the reference), a secured read-only monitor that reads the distances and calls
    ~/save_map but is refused a joint-state publisher, a driver of another keystore's CA, and an unsecured Cyclone
    DDS participant that reads and writes the same topics. Only the secured, permitted peers are served: the
    others receive no distance, discover no endpoint of the node, and their joint states are never answered."""
    keystore = sros2_keystore(tmp_path / "keystore", "/odt", "/monitor:readonly", "/driver:driver")
    foreign = sros2_keystore(tmp_path / "foreign", "/driver:driver")
    node = OdtNode(odt_bin, tmp_path / "node.log", ros_args=["--enclave", "/odt"],
                   env={**ENFORCE, "ROS_SECURITY_KEYSTORE": str(keystore)}, service_mapping=None)
    try:
        # The unsecured participant: the node's topics as any ROS 2 program would use them.
        dds = w.Dds()
        intruder_reader = w.reader(dds, "rt/distances", w.DistanceArray, depth=1000)
        intruder_writer = w.writer(dds, "rt/joint_states", w.JointState)
        publications = BuiltinDataReader(dds.participant, BuiltinTopicDcpsPublication)
        driver = secure_client(odt_dev_bin, tmp_path, "driver", keystore, "/driver", "--answers", "300",
                               "--rate", "50", "--timeout", "40")
        monitor = secure_client(odt_dev_bin, tmp_path, "monitor", keystore, "/monitor", "--answers", "1",
                                "--save-map", str(tmp_path / "map.bt"), "--timeout", "8")
        stranger = secure_client(odt_dev_bin, tmp_path, "stranger", foreign, "/driver", "--answers", "20",
                                 "--timeout", "8")
        intruded = 0
        deadline = time.monotonic() + 8
        while time.monotonic() < deadline:
            intruded += 1
            intruder_writer.write(w.JointState(header=w.Header(stamp=w.Time(sec=INTRUDER_SEC, nanosec=intruded)),
                                               name=list(POSITIONS), position=list(POSITIONS.values())))
            time.sleep(0.05)
        reports = {name: finished(*proc) for name, proc in
                   (("driver", driver), ("monitor", monitor), ("stranger", stranger))}
        # The node answered every one of the driver's joint states it decoded, each checked against the reference.
        report = reports["driver"]
        assert report["security"] == "secured: /driver" and report["refused"] == []
        assert len(report["answers_cdr"]) == 300, report["received"]
        assert reports["monitor"]["save_map"]["success"], reports["monitor"]["save_map"]
        voxels = occupied_voxels_from_bt(tmp_path / "map.bt")
        checked = DistanceCheck()
        for sample in report["answers_cdr"][::100]:
            checked += check_distances(w.DistanceArray.deserialize(bytes.fromhex(sample)), POSITIONS, voxels,
                                       SHIPPED_MARGIN)
        assert checked.ok >= 3 and checked.ambiguous == 0, checked
        # The monitor reads the outputs but may not publish joint states: its own DDS refuses the publisher.
        report = reports["monitor"]
        assert report["security"] == "secured: /monitor" and report["received"] > 0
        assert len(report["refused"]) == 1 and report["refused"][0].startswith("joint_states publisher"), report
        # The stranger's identity is of another CA: nothing reaches it, nothing of it is answered.
        report = reports["stranger"]
        assert report["security"] == "secured: /driver" and report["published"] > 100
        assert report["received"] == 0 and report["answers_cdr"] == []
        # The unsecured participant: no sample, no endpoint of the node discovered, no joint state answered.
        assert intruded > 100
        assert [s for s in intruder_reader.take(N=1000) if not isinstance(s, w.InvalidSample)] == []
        topics = {s.topic_name for s in publications.take(N=1000)}
        assert not any(t.startswith(("rt/distances", "rt/safety", "rq/", "rr/")) for t in topics), topics
        answered = {tuple(s) for r in reports.values() for s in r["received_stamps"]}
        assert not any(sec == INTRUDER_SEC for sec, _ in answered)
        assert "DDS Security (enforced): enclave '/odt'" in node.output()
    finally:
        assert node.stop() == 0, node.output()
