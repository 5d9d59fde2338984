"""The independent reference for ODT's wire format: random message values from the cyclonedds types of
ros_wire, and rosbags' CDR serialiser with the ROS 2 Jazzy type store plus ODT's own .msg/.srv files."""
import dataclasses
import math
import pathlib
import struct
import typing

import ros_wire as w

MSG_DIR = pathlib.Path(__file__).resolve().parents[2] / "msg"

# ---------------------------------------------------------------- random values from the IDL annotations

INT_RANGES = {
    "int8": (-2**7, 2**7 - 1), "int16": (-2**15, 2**15 - 1), "int32": (-2**31, 2**31 - 1),
    "int64": (-2**63, 2**63 - 1), "uint8": (0, 255), "byte": (0, 255), "uint16": (0, 2**16 - 1),
    "uint32": (0, 2**32 - 1), "uint64": (0, 2**64 - 1),
}
SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, -0.0, 0.0]
ALPHABET = "abcXYZ09 _/.-éßøΩж日本語🚀\u00a0\t"


def _f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def random_value(rng, annotation, depth=0):
    if isinstance(annotation, type) and issubclass(annotation, w.IdlStruct):
        return random_struct(rng, annotation, depth + 1)
    if annotation is str:
        return "".join(rng.choice(ALPHABET) for _ in range(rng.choice([0, 1, 5, 17])))
    if annotation is bool:
        return rng.random() < 0.5
    # cyclonedds' annotations are typing.Annotated[python type, IDL kind], the kind a name or a
    # sequence/array descriptor.
    kind = typing.get_args(annotation)[1]
    if isinstance(kind, w.t.sequence):
        n = rng.choice([0, 0, 1, 2, 3] if depth < 2 else [0, 1, 2])
        if kind.subtype in (w.t.uint8, w.t.byte):
            n = rng.choice([0, 1, 7, 64])
        if kind.max_length is not None:
            n = min(n, kind.max_length)
        return [random_value(rng, kind.subtype, depth) for _ in range(n)]
    if isinstance(kind, w.t.array):
        if kind.subtype in (w.t.uint8, w.t.byte):
            return bytes(rng.randrange(256) for _ in range(kind.length))
        return [random_value(rng, kind.subtype, depth) for _ in range(kind.length)]
    if kind in INT_RANGES:
        lo, hi = INT_RANGES[kind]
        return rng.choice([lo, hi, 0, rng.randint(lo, hi), rng.randint(lo, hi)])
    if kind in ("float32", "float64"):
        x = rng.choice(SPECIAL_FLOATS + [rng.uniform(-1e3, 1e3), rng.uniform(-1e-3, 1e-3)] * 3
                       + ([5e-324, 1.7976931348623157e308] if kind == "float64" else []))
        return _f32(x) if kind == "float32" else x
    raise TypeError(f"no random value for {annotation!r}")


def random_struct(rng, cls, depth=0):
    return cls(**{f.name: random_value(rng, cls.__annotations__[f.name], depth) for f in dataclasses.fields(cls)})


def same(a, b):
    """Deep equality of messages (cyclonedds or rosbags dataclasses, lists, numpy arrays) where NaN equals
    NaN and -0.0 differs from 0.0."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        # rosbags' messages also carry their type name and constants (upper case in ROS) as fields.
        fa = [f.name for f in dataclasses.fields(a) if f.name != "__msgtype__" and not f.name.isupper()]
        fb = [f.name for f in dataclasses.fields(b) if f.name != "__msgtype__" and not f.name.isupper()]
        if fa != fb:
            # A service half against its rosbags twin: rosbags has no rmw request header.
            fa = [n for n in fa if n != "request_header"]
            fb = [n for n in fb if n != "request_header"]
        return fa == fb and all(same(getattr(a, n), getattr(b, n)) for n in fa)
    # rosbags reads `byte` (an octet in ROS 2) as int8: the same bytes.
    a, b = (x.view("uint8") if getattr(x, "dtype", None) == "int8" else x for x in (a, b))
    if hasattr(a, "tolist"):
        a = a.tolist()
    if hasattr(b, "tolist"):
        b = b.tolist()
    if isinstance(a, (bytes, bytearray)):
        a = list(a)
    if isinstance(b, (bytes, bytearray)):
        b = list(b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(a), float(b)
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
    return a == b


# ---------------------------------------------------------------- the rosbags reference


def rosbags_name(cls):
    """rosbags keeps only msg/ (and action/) types: a .srv half is registered as pkg/msg/Name_Request."""
    return cls.ROS_TYPE.replace("/srv/", "/msg/")


def reference_store():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((MSG_DIR / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"odt_msgs/msg/{path.stem}"))
    for path in sorted((MSG_DIR / "srv").glob("*.srv")):
        request, response = path.read_text().split("\n---\n")
        types.update(get_types_from_msg(request, f"odt_msgs/msg/{path.stem}_Request"))
        types.update(get_types_from_msg(response, f"odt_msgs/msg/{path.stem}_Response"))
    # std_srvs/srv/Empty: both halves are empty, as std_msgs/msg/Empty, whose Jazzy definition (from
    # rosidl's generated IDL) holds the one member rosidl adds to field-less messages.
    empty = store.fielddefs["std_msgs/msg/Empty"]
    types["std_srvs/msg/Empty_Request"] = empty
    types["std_srvs/msg/Empty_Response"] = empty
    store.register(types)
    return store


_STORE = None


def store():
    global _STORE
    if _STORE is None:
        _STORE = reference_store()
    return _STORE


def to_rosbags(name, obj):
    """A rosbags message of type `name` with the values of the cyclonedds message `obj`, built from
    rosbags' own field definitions."""
    import numpy as np
    from rosbags.typesys.base import Nodetype
    dtypes = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
              "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
              "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64}

    def conv(node, value):
        kind, desc = node
        if kind == Nodetype.NAME:
            return to_rosbags(desc, value)
        if kind == Nodetype.BASE:
            # rosbags holds `byte` (IDL octet, 0..255 for cyclonedds and rosidl) as a signed int8.
            return value - 256 if desc[0] == "byte" and value > 127 else value
        (subkind, subdesc), _bound = desc
        if subkind == Nodetype.BASE and subdesc[0] != "string":
            return np.array(list(value), dtype=dtypes[subdesc[0]])
        return [conv((subkind, subdesc), v) for v in value]

    _consts, fields = store().fielddefs[name]
    return store().types[name](**{fname: conv(node, getattr(obj, fname)) for fname, node in fields})
