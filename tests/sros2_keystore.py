#!/usr/bin/env python3
"""An SROS2 keystore made with the openssl command line, for a machine without ROS 2 (where ROS 2 is installed,
`ros2 security create_keystore` and `ros2 security create_enclave` make the same layout).

    python3 tests/sros2_keystore.py KEYSTORE --enclave /odt [--enclave /monitor:readonly] [--enclave /arm:driver]
        [--namespace /cell1]

The layout is SROS2's: `public/ca.cert.pem` with `identity_ca.cert.pem` and `permissions_ca.cert.pem` beside it,
`private/ca.key.pem` (one CA in both roles, as `ros2 security create_keystore` makes it), `enclaves/governance.xml`
and its signature `governance.p7s`, and per enclave `cert.pem`, `key.pem` (its identity, signed by the identity CA),
`identity_ca.cert.pem`, `permissions_ca.cert.pem`, `governance.p7s`, `permissions.xml` and `permissions.p7s`. Keys
are ECDSA on prime256v1 in unencrypted PKCS#8, as SROS2 writes them; the XML files are signed as S/MIME by the
permissions CA.

An enclave's permissions name ODT's DDS topics (`rt/...`, services as `rq/...Request` and `rr/...Reply`): the
node's own (`odt`: every topic and service it uses), a client's that only reads ODT's outputs (`:readonly`) and
may call its services, or a robot driver's that publishes the joint states and reads the outputs (`:driver`); each
also has what every ROS 2 node of ros2-client uses (`ros_discovery_info`, `rosout`, `parameter_events`, `clock`).
The governance enforces join access control, encrypts discovery, liveliness and every submessage, signs every
message, and encrypts every topic's payload but the services' (see `governance`)."""
import argparse
import datetime
import pathlib
import secrets
import subprocess
import sys

CURVE = "prime256v1"
DAYS = 3650
# ODT's topics and services, relative to the node's namespace (`~/` ones under the node's name).
OUTPUTS = ["distances", "pair_distances", "safety", "distance_markers", "occupied_voxels"]
ROOT_OUTPUTS = ["diagnostics"]
INPUTS = ["joint_states"]
ROOT_INPUTS = ["tf", "tf_static"]
SERVICES = ["save_map", "clear_map", "describe_parameters", "get_parameter_types", "get_parameters",
            "list_parameters", "set_parameters", "set_parameters_atomically", "get_type_description"]


def openssl(*args, stdin=None):
    subprocess.run(["openssl", *map(str, args)], check=True, input=stdin, capture_output=True)


def joined(namespace, name):
    return "/".join(part for part in (namespace.strip("/"), name) if part)


TOPIC_RULE = """        <topic_rule>
          <topic_expression>{expression}</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>{data}</data_protection_kind>
        </topic_rule>
"""


def governance():
    # The services' requests and replies (rq/*, rr/*) are encrypted as whole submessages (metadata) but not
    # again as payloads: RustDDS 0.15 does not decode a service's protected payload, and such a service never
    # answers (docs/node.md, "DDS Security"). Every other topic's payload is encrypted too.
    rules = "".join(TOPIC_RULE.format(expression=expression, data=data)
                    for expression, data in (("rq/*", "NONE"), ("rr/*", "NONE"), ("*", "ENCRYPT")))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
{rules}      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"""


def topics(namespace, node, role):
    """(published, subscribed) DDS topic names of the enclave: ODT's own (`node`), a reader's of ODT's outputs
    that may call its services (`readonly`), or a robot driver's that publishes the joint states and reads the
    outputs (`driver`)."""
    outputs = [f"rt/{joined(namespace, t)}" for t in OUTPUTS] + [f"rt/{t}" for t in ROOT_OUTPUTS]
    inputs = [f"rt/{joined(namespace, t)}" for t in INPUTS] + [f"rt/{t}" for t in ROOT_INPUTS]
    requests = [f"rq/{joined(namespace, node)}/{s}Request" for s in SERVICES]
    replies = [f"rr/{joined(namespace, node)}/{s}Reply" for s in SERVICES]
    # Every ROS 2 participant publishes and reads its nodes' entities on `ros_discovery_info`; every node
    # logs and announces its parameters, and ros2-client's nodes read the clock.
    published = ["ros_discovery_info", "rt/rosout", "rt/parameter_events"]
    subscribed = ["ros_discovery_info", "rt/clock"]
    if role == "readonly":
        return published + requests, subscribed + outputs + replies
    if role == "driver":
        return published + [f"rt/{joined(namespace, 'joint_states')}"], subscribed + outputs
    return published + outputs + replies, subscribed + inputs + requests


def permissions(enclave, namespace, node, role):
    now = datetime.datetime.now(datetime.timezone.utc)
    start = now.strftime("%Y-%m-%dT%H:%M:%S")
    end = (now + datetime.timedelta(days=DAYS)).strftime("%Y-%m-%dT%H:%M:%S")
    published, subscribed = topics(namespace, node, role)

    def block(kind, names):
        return (f"        <{kind}>\n          <topics>\n"
                + "".join(f"            <topic>{name}</topic>\n" for name in names)
                + f"          </topics>\n        </{kind}>\n")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{enclave}">
      <subject_name>CN={enclave}</subject_name>
      <validity><not_before>{start}</not_before><not_after>{end}</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
{block("publish", published)}{block("subscribe", subscribed)}      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"""


def new_key(out):
    """An ECDSA key on prime256v1 in unencrypted PKCS#8 (`BEGIN PRIVATE KEY`), as SROS2 writes them."""
    openssl("genpkey", "-algorithm", "EC", "-pkeyopt", f"ec_paramgen_curve:{CURVE}", "-out", out)


def sign(ca, xml, out):
    """`xml` signed as S/MIME by the CA (its certificate and key), into `out`."""
    openssl("smime", "-sign", "-text", "-in", xml, "-out", out, "-signer", ca / "public" / "ca.cert.pem",
            "-inkey", ca / "private" / "ca.key.pem")


def create_keystore(root):
    for directory in ("public", "private", "enclaves"):
        (root / directory).mkdir(parents=True, exist_ok=True)
    key, cert = root / "private" / "ca.key.pem", root / "public" / "ca.cert.pem"
    new_key(key)
    openssl("req", "-new", "-x509", "-key", key, "-out", cert, "-days", DAYS, "-subj", "/CN=sros2testCA",
            "-addext", "basicConstraints=critical,CA:TRUE,pathlen:1")
    for role in ("identity_ca", "permissions_ca"):
        for directory, suffix in (("public", "cert"), ("private", "key")):
            link = root / directory / f"{role}.{suffix}.pem"
            if not link.exists():
                link.symlink_to(f"ca.{suffix}.pem")
    (root / "enclaves" / "governance.xml").write_text(governance())
    sign(root, root / "enclaves" / "governance.xml", root / "enclaves" / "governance.p7s")


def create_enclave(root, enclave, namespace, node, role):
    directory = root / "enclaves" / enclave.strip("/")
    directory.mkdir(parents=True, exist_ok=True)
    key, request, cert = directory / "key.pem", directory / "req.pem", directory / "cert.pem"
    new_key(key)
    # (A slash separates the parts of -subj: the enclave's own are escaped.)
    subject = enclave.replace("/", "\\/")
    openssl("req", "-new", "-key", key, "-out", request, "-subj", f"/CN={subject}")
    openssl("x509", "-req", "-in", request, "-CA", root / "public" / "identity_ca.cert.pem", "-CAkey",
            root / "private" / "identity_ca.key.pem", "-set_serial", secrets.randbits(63), "-out", cert,
            "-days", DAYS)
    request.unlink()
    for name in ("identity_ca.cert.pem", "permissions_ca.cert.pem"):
        (directory / name).write_bytes((root / "public" / name).read_bytes())
    (directory / "governance.p7s").write_bytes((root / "enclaves" / "governance.p7s").read_bytes())
    (directory / "permissions.xml").write_text(permissions(enclave, namespace, node, role))
    sign(root, directory / "permissions.xml", directory / "permissions.p7s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("keystore", type=pathlib.Path)
    ap.add_argument("--enclave", action="append", required=True,
                    help="an enclave, /NAME[/...]; with ':readonly' a client that reads ODT's outputs and calls "
                         "its services, with ':driver' one that publishes the joint states and reads the outputs")
    ap.add_argument("--namespace", default="/", help="the node's namespace (default /)")
    ap.add_argument("--node", default="odt", help="the node's name (default odt)")
    args = ap.parse_args(argv)
    if not (args.keystore / "public" / "ca.cert.pem").exists():
        create_keystore(args.keystore)
    for entry in args.enclave:
        enclave, _, mode = entry.partition(":")
        if not enclave.startswith("/") or mode not in ("", "readonly", "driver"):
            sys.exit(f"--enclave {entry}: give /NAME[/...], /NAME:readonly or /NAME:driver")
        create_enclave(args.keystore, enclave, args.namespace, args.node, mode or "node")


if __name__ == "__main__":
    main()
