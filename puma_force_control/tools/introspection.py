"""Graph and message introspection shared by `puma_ros` and the recorder.

Type names are the graph's ('sensor_msgs/msg/JointState'); the Python classes come from the
installed rosidl packages. Messages turn into plain dicts (field order kept) for YAML output.
"""
import importlib

import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SETTLE_TIME = 1.5  # s: a graph unchanged this long has settled (discovering one more
# participant takes 0.1-1 s on a quiet machine)


def import_message_type(type_name: str):
    """'pkg/msg/Name' (or 'pkg/Name') -> the message class; ValueError if not installed."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"not a message type name: '{type_name}'")
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type '{type_name}' is not installed") from None


def message_to_dict(msg) -> dict:
    """Fields in declaration order; nested messages as dicts, arrays as lists."""
    return {field: _plain(getattr(msg, field)) for field in msg.get_fields_and_field_types()}


def _plain(value):
    if hasattr(value, "get_fields_and_field_types"):
        return message_to_dict(value)
    if isinstance(value, bytes):  # a `byte` field: one byte in a bytes object
        return ord(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):  # array.array, numpy arrays and scalars
        return value.tolist()
    return value


def message_to_yaml(msg) -> str:
    return yaml.safe_dump(message_to_dict(msg), sort_keys=False, allow_unicode=True)


def topic_type(node, topic: str):
    """The topic's type name in the graph, or None if the topic is unknown."""
    types = dict(node.get_topic_names_and_types()).get(topic)
    return types[0] if types else None


def offered_qos(node, topic: str) -> list[QoSProfile]:
    """QoS profiles of the topic's current publishers."""
    return [info.qos_profile for info in node.get_publishers_info_by_topic(topic)]


def matching_qos(offered: list[QoSProfile], depth: int = 10) -> QoSProfile:
    """A subscription QoS that connects to every offered profile and gets the most out of them.

    Reliable only if every publisher is reliable (a reliable reader does not match a best-effort
    writer); transient-local only if every publisher is (same rule), like `ros2 bag record`.
    Without publishers: best effort, volatile, which connects to whatever publisher comes later.
    """
    reliable = bool(offered) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Settling:
    """Whether discovery has settled: ``update(t, state, found)`` with the time, what the graph
    shows (e.g. the other nodes and topics) and whether it shows anything of others is True once
    something was found and the state stayed the same for ``settle`` s, or ``bound`` s after the
    first update (an empty graph waits that long)."""

    def __init__(self, bound: float, settle: float = SETTLE_TIME):
        self.bound, self.settle = bound, settle
        self._start = self._since = self._state = None

    def update(self, t: float, state, found: bool) -> bool:
        if self._start is None:
            self._start = t
        if self._since is None or state != self._state:
            self._since, self._state = t, state
        return (found and t - self._since >= self.settle) or t - self._start >= self.bound
