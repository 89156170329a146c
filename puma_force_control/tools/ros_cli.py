"""`puma_ros`: the everyday `ros2 topic/node/param/bag` jobs, on rclpy's graph and parameter APIs.

A stand-in for where ros2cli is not installed. It reaches nodes the way ros2cli does (graph
queries, the standard parameter services, rosbag2 directories), so on a full ROS 2 install the
real `ros2` commands work against the same nodes and bags. ROS_DOMAIN_ID comes from the
environment; each command runs one short-lived hidden node `_puma_ros_<pid>` and exits non-zero
with a message on stderr on error.
"""
import argparse
import math
import os
import signal
import sys
import threading
import time
from collections import deque

import numpy as np
import rclpy
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import get_parameter_value, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.utilities import remove_ros_args
from rosbags.rosbag2 import ReaderError, WriterError

from puma_force_control.tools.introspection import (
    SETTLE_TIME,
    Settling,
    import_message_type,
    matching_qos,
    message_to_yaml,
    offered_qos,
    topic_type,
)
from puma_force_control.tools.player import DEFAULT_CLOCK_HZ, BagPlayer
from puma_force_control.tools.recorder import BagRecorder, bag_info, default_bag_name, reindex

VALUE_LABELS = {
    ParameterType.PARAMETER_BOOL: "Boolean value is",
    ParameterType.PARAMETER_INTEGER: "Integer value is",
    ParameterType.PARAMETER_DOUBLE: "Double value is",
    ParameterType.PARAMETER_STRING: "String value is",
    ParameterType.PARAMETER_BYTE_ARRAY: "Byte values are",
    ParameterType.PARAMETER_BOOL_ARRAY: "Boolean values are",
    ParameterType.PARAMETER_INTEGER_ARRAY: "Integer values are",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "Double values are",
    ParameterType.PARAMETER_STRING_ARRAY: "String values are",
}


class CliError(Exception):
    """A failure reported to the user as one line on stderr, exit code 1."""


RECORD_FAILED = 3   # bag record: a write error stopped the recording (the bag holds what it could)


class Session:
    """The command's node on its own context, spun on demand from the calling thread."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        # hidden (leading underscore, like ros2cli's own nodes): other commands running at the
        # same time neither list it nor take it for the graph they wait to discover
        self.node = rclpy.create_node(f"_puma_ros_{os.getpid()}", context=self.context,
                                      enable_rosout=False, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    def spin_for(self, seconds: float):
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.1))

    def settle(self, bound: float, settle: float = SETTLE_TIME):
        """Spin until the other nodes and the topics have not changed for ``settle`` s (with at
        least one other node), at most ``bound`` s: the graph discovery has settled."""
        settling, own = Settling(bound, settle), self.node.get_fully_qualified_name()
        while True:
            others = [n for n in graph_nodes(self.node) if n != own and not is_hidden(n)]
            state = (others, sorted(self.node.get_topic_names_and_types()))
            if settling.update(time.monotonic(), state, bool(others)):
                return
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for(self, predicate, timeout=math.inf):
        """Spin until predicate() is truthy (its value) or timeout passes (its last value)."""
        deadline = time.monotonic() + timeout
        while not (value := predicate()) and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return value


def absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def is_hidden(node_name: str) -> bool:
    return node_name.rsplit("/", 1)[-1].startswith("_")


def graph_nodes(node) -> list:
    return sorted(absolute(f"{ns.rstrip('/')}/{name}")
                  for name, ns in node.get_node_names_and_namespaces())


# ---- topic ---------------------------------------------------------------------------------------

def topic_list(args):
    with Session() as session:
        session.settle(args.spin_time, args.settle_time)
        for name, types in sorted(session.node.get_topic_names_and_types()):
            if not topic_or_service_is_hidden(name):
                print(f"{name} [{', '.join(types)}]" if args.show_types else name)


def subscribe_to(session, args, callback, raw=False):
    """Subscribe to args.topic once it is in the graph, with a QoS that matches its publishers."""
    topic = absolute(args.topic)
    type_name = session.wait_for(lambda: topic_type(session.node, topic), args.timeout)
    if not type_name:
        raise CliError(f"topic '{topic}' not found within {args.timeout} s")
    try:
        msg_type = import_message_type(type_name)
    except ValueError as err:
        raise CliError(str(err)) from None
    # the graph can show the topic before its publishers (measured: 9 `echo --once` of 25 of a
    # latched topic saw none, subscribed volatile and missed its one message): wait for them
    offered = session.wait_for(lambda: offered_qos(session.node, topic), args.timeout)
    qos = matching_qos(offered)
    if args.qos_reliability:
        qos.reliability = ReliabilityPolicy[args.qos_reliability.upper()]
    session.node.create_subscription(msg_type, topic, callback, qos, raw=raw)


def topic_echo(args):
    shown = []

    def show(msg):
        print(message_to_yaml(msg), end="---\n", flush=True)
        shown.append(True)

    with Session() as session:
        subscribe_to(session, args, show)
        session.wait_for(lambda: args.once and shown)


def topic_hz(args):
    stamps = deque(maxlen=args.window)

    with Session() as session:
        subscribe_to(session, args, lambda _: stamps.append(time.monotonic_ns()), raw=True)
        end = time.monotonic() + (args.duration or math.inf)
        reported = None
        while time.monotonic() < end:
            session.spin_for(min(1.0, end - time.monotonic()))
            latest = stamps[-1] if stamps else None
            print(rate_report(stamps) if latest != reported else "no new messages", flush=True)
            reported = latest


def rate_report(stamps) -> str:
    """ros2-topic-hz style statistics over the receive times (ns) in the window."""
    if len(stamps) < 2:
        return "no new messages"
    intervals = np.diff(np.asarray(stamps)) * 1e-9
    return (f"average rate: {1.0 / intervals.mean():.3f}\n"
            f"\tmin: {intervals.min():.6f}s max: {intervals.max():.6f}s "
            f"std dev: {intervals.std():.6f}s window: {len(stamps)}")


# ---- node ----------------------------------------------------------------------------------------

def node_list(args):
    with Session() as session:
        session.settle(args.spin_time, args.settle_time)
        own = session.node.get_fully_qualified_name()
        for name in graph_nodes(session.node):
            if name != own and (args.all or not is_hidden(name)):
                print(name)


# ---- param ---------------------------------------------------------------------------------------

def parameter_client(session, args) -> AsyncParameterClient:
    name = absolute(args.node)
    client = AsyncParameterClient(session.node, name)
    if not session.wait_for(client.services_are_ready, args.timeout):
        if name in graph_nodes(session.node):
            raise CliError(f"node '{name}' offers no parameter services")
        raise CliError(f"node '{name}' not found within {args.timeout} s")
    return client


def call(session, future, timeout):
    if not session.wait_for(future.done, timeout):
        raise CliError(f"no answer from the node within {timeout} s")
    return future.result()


def param_list(args):
    with Session() as session:
        client = parameter_client(session, args)
        response = call(session, client.list_parameters(), args.timeout)
    for name in sorted(response.result.names):
        print(name)


def param_get(args):
    with Session() as session:
        client = parameter_client(session, args)
        response = call(session, client.get_parameters([args.name]), args.timeout)
    value = response.values[0] if response.values else None
    if value is None or value.type == ParameterType.PARAMETER_NOT_SET:
        raise CliError(f"parameter '{args.name}' is not set on '{absolute(args.node)}'")
    print(f"{VALUE_LABELS[value.type]}: {parameter_value_to_python(value)}")


TYPE_WORDS = {  # ParameterType -> (the type in words, how to write a value of it)
    ParameterType.PARAMETER_BOOL: ("a boolean", "true or false"),
    ParameterType.PARAMETER_INTEGER: ("an integer", "a whole number, e.g. 3"),
    ParameterType.PARAMETER_DOUBLE: ("a double", "a number, e.g. 0.5, 2.0 or 1.0e-3 (YAML: .nan, "
                                                 ".inf)"),
    ParameterType.PARAMETER_STRING: ("a string", "text; quote it ('...') where YAML would read "
                                                 "a number or a boolean"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("a byte array", "a list of bytes"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("a boolean array", "a list, e.g. [true, false]"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("an integer array", "a list, e.g. [1, 2, 3]"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("a double array", "a list, e.g. [0.5, 1.0, 2.0]"),
    ParameterType.PARAMETER_STRING_ARRAY: ("a string array", "a list, e.g. [a, b]"),
}


def param_set(args):
    value = get_parameter_value(args.value)
    parameter = ParameterMsg(name=args.name, value=value)
    with Session() as session:
        client = parameter_client(session, args)
        response = call(session, client.set_parameters([parameter]), args.timeout)
        result = response.results[0]
        if not result.successful:
            raise CliError("Set parameter failed: " + refusal(session, client, args, value.type,
                                                              result.reason))
    print("Set parameter successful")


def refusal(session, client, args, sent_type, reason) -> str:
    """The node's reason for refusing a value, in words: the types of a type mismatch and how to
    write the value, the parameter's name if it is not declared."""
    node = absolute(args.node)
    if "undeclared" in reason or "not declared" in reason:
        return (f"'{node}' has no parameter '{args.name}' (puma_ros param list {node} lists "
                "them)")
    if not reason.startswith("Wrong parameter type"):
        return reason or "(no reason given)"
    response = call(session, client.describe_parameters([args.name]), args.timeout)
    declared = response.descriptors[0].type if response.descriptors else None
    if declared not in TYPE_WORDS:
        return reason
    declared_words, how = TYPE_WORDS[declared]
    sent_words = TYPE_WORDS.get(sent_type, ("a value of another type",))[0]
    text = f"'{args.name}' is {declared_words}; '{args.value}' reads as {sent_words}"
    if declared == ParameterType.PARAMETER_DOUBLE and sent_type == ParameterType.PARAMETER_STRING:
        try:  # '1e9', 'nan', 'inf': numbers to Python, strings to YAML (a 1.1 parser)
            spelled = yaml.safe_dump(float(args.value)).split("\n")[0]
        except ValueError:
            spelled = None
        if spelled:
            return f"{text}: write it as {spelled}"
    return f"{text}: write {how}"


# ---- bag -----------------------------------------------------------------------------------------

def bag_record(args):
    if not args.topics and not args.all:
        raise CliError("give the topics to record, or --all")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    recorder = BagRecorder(args.output or default_bag_name(), args.topics, all_topics=args.all,
                           use_sim_time=args.use_sim_time,
                           node_name=args.node_name or f"puma_ros_{os.getpid()}",
                           ready_for=args.ready_for, ros_args=args.ros_args,
                           thread_priority=args.thread_priority,
                           log=lambda line: print(line, flush=True))
    try:
        recorder.start()
    except (WriterError, FileNotFoundError, ValueError) as err:  # the bag exists, a bad robot
        raise CliError(str(err)) from None
    while not stop.wait(0.2) and not recorder.failed.is_set():
        pass
    counts = recorder.stop()
    print(f"Recorded {sum(counts.values())} messages to {recorder.output}")
    for topic, count in sorted(counts.items()):
        print(f"  {topic}: {count}")
    if recorder.failure:   # a write error (a full disk): not a recording of the whole run
        print(f"puma_ros bag record: {recorder.failure}", file=sys.stderr, flush=True)
        return RECORD_FAILED


def bag_play(args):
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with Session() as session:
        try:
            player = BagPlayer(session.node, args.path, [absolute(t) for t in args.topics],
                               rate=args.rate, clock_hz=args.clock,
                               log=lambda line: print(line, flush=True))
        except (FileNotFoundError, ReaderError, ValueError) as err:
            raise CliError(str(err)) from None
        if not player.topics:
            raise CliError(f"nothing to play in {args.path}")
        if args.wait_for_subscribers and not player.wait_for_subscribers(
                args.timeout, SETTLE_TIME, sleep=stop.wait):
            print(f"No subscriber within {args.timeout:g} s: playing anyway", flush=True)
        if args.delay > 0.0:
            stop.wait(args.delay)
        print(f"Playing {args.path} at rate {args.rate:g}: {', '.join(player.topics)}"
              + (f", {args.clock:g} Hz /clock" if args.clock else ""), flush=True)
        counts = player.play(stop)
    print(f"Played {sum(counts.values())} messages")
    for topic, count in sorted(counts.items()):
        print(f"  {topic}: {count}")


def bag_info_command(args):
    try:
        print(bag_info(args.path))
    except (FileNotFoundError, ReaderError) as err:
        raise CliError(str(err)) from None


def bag_reindex(args):
    try:
        counts = reindex(args.path, log=lambda line: print(line, flush=True))
    except (FileNotFoundError, ValueError, WriterError) as err:
        raise CliError(str(err)) from None
    print(f"Rewrote {args.path} from {sum(counts.values())} readable messages")
    for topic, count in sorted(counts.items()):
        print(f"  {topic}: {count}")


# ---- command line --------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="puma_ros", description=__doc__.splitlines()[0])
    groups = parser.add_subparsers(dest="group", required=True)
    add_topic_commands(groups.add_parser("topic", help="list, echo, hz"))
    node = groups.add_parser("node", help="list").add_subparsers(dest="command", required=True)
    listing = with_spin_time(node.add_parser("list"))
    listing.add_argument("-a", "--all", action="store_true",
                         help="also the hidden nodes (names starting with '_')")
    listing.set_defaults(func=node_list)
    add_param_commands(groups.add_parser("param", help="list, get, set"))
    add_bag_commands(groups.add_parser("bag", help="record, play, info, reindex"))
    return parser


def with_spin_time(parser):
    parser.add_argument("--spin-time", type=float, default=5.0,
                        help="at most this many seconds to collect the graph (default: 5)")
    parser.add_argument("--settle-time", type=float, default=SETTLE_TIME,
                        help="the graph has settled once unchanged this long (default: "
                             f"{SETTLE_TIME:g} s)")
    return parser


def with_timeout(parser):
    parser.add_argument("--timeout", type=float, default=5.0,
                        help="seconds to wait for the topic or node to appear (default: 5)")
    return parser


def add_topic_commands(group):
    commands = group.add_subparsers(dest="command", required=True)
    listing = with_spin_time(commands.add_parser("list", help="topics in the graph"))
    listing.add_argument("-t", "--show-types", action="store_true", help="also print the types")
    listing.set_defaults(func=topic_list)
    echo = with_timeout(commands.add_parser("echo", help="print messages as YAML"))
    echo.add_argument("--once", action="store_true", help="exit after the first message")
    hz = with_timeout(commands.add_parser("hz", help="print the publishing rate"))
    hz.add_argument("--window", type=int, default=10000, help="messages in the statistics")
    hz.add_argument("--duration", type=float, default=0.0, help="seconds, 0: until Ctrl-C")
    for command, func in ((echo, topic_echo), (hz, topic_hz)):
        command.add_argument("topic")
        command.add_argument("--qos-reliability", choices=["reliable", "best_effort"],
                             help="default: match the publishers")
        command.set_defaults(func=func)


def add_param_commands(group):
    commands = group.add_subparsers(dest="command", required=True)
    for name, func in (("list", param_list), ("get", param_get), ("set", param_set)):
        command = with_timeout(commands.add_parser(name))
        command.add_argument("node")
        if name != "list":
            command.add_argument("name")
        if name == "set":
            command.add_argument("value", help="YAML scalar or list, as for `ros2 param set`")
        command.set_defaults(func=func)


def add_bag_commands(group):
    commands = group.add_subparsers(dest="command", required=True)
    record = commands.add_parser("record", help="record topics into a rosbag2 directory (MCAP)")
    record.add_argument("topics", nargs="*")
    record.add_argument("-a", "--all", action="store_true", help="every topic, also later ones")
    record.add_argument("-o", "--output", help="bag directory (default: rosbag2_<date-time>)")
    record.add_argument("--use-sim-time", action="store_true", help="log time from /clock")
    record.add_argument("--node-name", help="the recorder's node name (default puma_ros_<pid>)")
    record.add_argument("--ready-for", action="append", default=[], metavar="NODE",
                        help="announce ~/ready once every topic of NODE is recorded (a lockstep "
                             "puma_sim can wait for it); repeatable")
    record.add_argument("--thread-priority", type=int, default=0, metavar="N",
                        help="run the recorder SCHED_FIFO at N (1-99), as a real-time run's "
                             "nodes (their thread_priority), so that they do not starve it")
    record.set_defaults(func=bag_record, ros_args=None)
    play = with_timeout(commands.add_parser(
        "play", help="republish a bag at its recorded timing"))
    play.add_argument("path")
    play.add_argument("-r", "--rate", type=float, default=1.0,
                      help="speed: 2 plays twice as fast (default: 1)")
    play.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                      help="only these topics (default: every topic of the bag)")
    play.add_argument("--clock", type=float, nargs="?", const=DEFAULT_CLOCK_HZ, metavar="HZ",
                      help=f"publish /clock with the bag time (default {DEFAULT_CLOCK_HZ:g} Hz)")
    play.add_argument("--delay", type=float, default=0.0, help="seconds to wait before playing")
    play.add_argument("--wait-for-subscribers", action="store_true",
                      help="wait until the subscribers have settled: at least one, none new "
                           f"for {SETTLE_TIME:g} s (at most --timeout s)")
    play.set_defaults(func=bag_play)
    info = commands.add_parser("info", help="summary of a bag")
    info.add_argument("path")
    info.set_defaults(func=bag_info_command)
    fix = commands.add_parser("reindex", help="rewrite the summary and metadata.yaml of a bag "
                                              "whose recorder was killed")
    fix.add_argument("path")
    fix.set_defaults(func=bag_reindex)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ros_args = None
    if "--ros-args" in argv:  # e.g. bag record ... --ros-args -p robot:=xarm6
        try:
            ros_args, argv = ["puma_ros", *argv], remove_ros_args(["puma_ros", *argv])[1:]
        except Exception as err:  # noqa: BLE001 - rclpy's parse error, as one line
            print(f"puma_ros: {err}", file=sys.stderr)
            return 1
    args = build_parser().parse_args(argv)
    if ros_args is not None:
        args.ros_args = ros_args
    try:
        code = args.func(args)
    except CliError as err:
        print(f"puma_ros: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    else:
        return code or 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
