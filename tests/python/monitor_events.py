"""What a ROSMonitoring monitor and its temporal-logic oracle make of ODT's `distances`, rebuilt from their
documented behaviour (no ROSMonitoring code; reelay is the real engine): the JSON event of a message, the property
module of docs/integrations.md read from the docs themselves, and the TL oracle's dense-time verdicts. Used by
test_runtime_monitor."""
import json
import pathlib
import re
import types

import reelay

REPO = pathlib.Path(__file__).resolve().parents[2]
INTEGRATIONS = REPO / "docs" / "integrations.md"
# The file name the docs give the property module (the first line of its code block).
PROPERTY_MODULE = "odt_clearance.py"


def message_fields(value):
    """An rclpy message as JSON data: its fields by name (nested messages likewise), arrays as lists.
    The fields are the message type's own (get_fields_and_field_types); a generated monitor, which walks the
    message's slots, also carries rclpy's `check_fields` flag on Jazzy, which no property reads."""
    if hasattr(value, "get_fields_and_field_types"):
        return {name: message_fields(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    if hasattr(value, "tolist"):  # array.array, numpy arrays and scalars: plain Python values
        return value.tolist()
    return [message_fields(item) for item in value]  # sequences of messages, lists, tuples


def stamp_seconds(stamp):
    """A builtin_interfaces/Time in seconds, as the monitor reads header.stamp."""
    return float(stamp.sec) + float(stamp.nanosec) / 1e9


def topic_event(message, topic):
    """The event a monitor makes of one message of a topic: the message's fields, `topic` (the monitor's
    `name:` as written in its YAML) and `time` (header.stamp in seconds: the joint state's stamp for ODT)."""
    event = message_fields(message)
    event["topic"] = topic
    event["time"] = stamp_seconds(message.header.stamp)
    return event


def log_line(event):
    """One line of the monitor's JSON Lines log, which is also the text it sends its oracle. Python's json
    writes +inf and NaN (min_distance with no distance, the points of a cylinder without one) as Infinity
    and NaN, which Python's json reads back."""
    return json.dumps(event, sort_keys=True)


def property_module_from_docs(path=INTEGRATIONS):
    """The example property module of the docs, executed as a module: the test judges the documented text
    itself, so a change to it is tested, not a copy kept here."""
    text = pathlib.Path(path).read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    found = [b for b in blocks if PROPERTY_MODULE in b.splitlines()[0]]
    if len(found) != 1:
        raise AssertionError(f"{path}: expected one python block starting with a comment naming "
                             f"{PROPERTY_MODULE}, found {len(found)}")
    module = types.ModuleType(PROPERTY_MODULE.removesuffix(".py"))
    exec(compile(found[0], f"{path}:{PROPERTY_MODULE}", "exec"), module.__dict__)
    return module


class DenseOracle:
    """ROSMonitoring's TL oracle in dense mode (`--dense`), one event at a time as it gets them online:
    times are taken relative to the first event; the property module abstracts each event into predicates;
    reelay's dense-time monitor gets them. An update closes the interval from the previous event's time up to
    this one's, and reelay answers with the times in it where the property's value changes (the first interval's
    value is always listed): the verdict is false when any value listed is false, and stays as it was when none
    is listed. Before any interval is closed the verdict is true."""

    def __init__(self, property_module):
        self.property = property_module
        self.monitor = reelay.dense_timed_monitor(pattern=property_module.PROPERTY)
        self.start = None
        self.holds = True
        self.segments = []  # every (time, value) reelay reported, relative times
        self.predicates = []  # what reelay got for each event (a copy: the module may reuse one dict)

    def judge(self, line):
        """The verdict on one event (its JSON text): "currently_true" or "currently_false"."""
        event = json.loads(line)
        if self.start is None:
            self.start = event["time"]
        event["time"] = event["time"] - self.start
        predicates = self.property.abstract_message(event)
        self.predicates.append(dict(predicates))
        changes = self.monitor.update(predicates)
        if changes:
            self.segments += [(c["time"], c["value"]) for c in changes]
            self.holds = all(c["value"] for c in changes)
        return "currently_true" if self.holds else "currently_false"
