"""ros_common helpers that need no DDS traffic."""
import os
import signal
import threading

from puma_force_control.ros_common import set_thread_priority


class Logger:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))


def _in_thread(priority):
    """set_thread_priority in a fresh thread (it changes only the calling thread): its result,
    the thread's scheduling policy afterwards, and what it logged."""
    logger, out = Logger(), {}

    def body():
        out["result"] = set_thread_priority(priority, logger)
        out["policy"] = os.sched_getscheduler(0)

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    return out["result"], out["policy"], logger.lines


def test_priority_zero_leaves_the_thread_alone():
    result, policy, lines = _in_thread(0)
    assert result is False and policy == os.sched_getscheduler(0) and lines == []


def test_a_priority_is_applied_or_refused_with_a_warning():
    result, policy, lines = _in_thread(1)
    if result:  # permitted here (root or CAP_SYS_NICE): the thread runs SCHED_FIFO
        assert policy == os.SCHED_FIFO
        assert lines == [("info", "loop thread runs SCHED_FIFO at priority 1")]
    else:       # refused: a warning that names the remedy, the thread at normal priority
        assert policy == os.SCHED_OTHER
        assert lines[0][0] == "warning" and "CAP_SYS_NICE" in lines[0][1]
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # this thread was never touched


def test_the_whole_process_gets_the_priority_when_asked():
    """whole_process: the middleware's threads as well (they deliver the loop's messages); run in
    a child process, which it changes for good."""
    import subprocess
    import sys
    code = """
import os, threading, time
from puma_force_control.ros_common import set_thread_priority
class Log:
    def info(self, text): print("INFO", text)
    def warning(self, text): print("WARNING", text)
stop = threading.Event()
others = [threading.Thread(target=stop.wait) for _ in range(3)]
for thread in others: thread.start()
applied = set_thread_priority(1, Log(), whole_process=True)
policies = {os.sched_getscheduler(int(t)) for t in os.listdir("/proc/self/task")}
print("RESULT", applied, sorted(policies))
stop.set()
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60).stdout
    result = next(line for line in out.splitlines() if line.startswith("RESULT"))
    if "RESULT True" in result:
        assert result == f"RESULT True [{os.SCHED_FIFO}]"
        assert "and the process's" in out and "other threads" in out  # the 3 and rclpy's
    else:
        assert "WARNING" in out and "CAP_SYS_NICE" in out


def test_a_shutdown_racing_the_loop_ends_it_cleanly(ros_domain):
    """A signal shuts the context down while the loop waits, takes or publishes: the loop ends
    and run_with_spinner returns 0 (on main: RuntimeError from SubscriptionPoller.take, or
    RCLError from publish, with a traceback, in 2 of 20 stops)."""
    import pytest
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from puma_force_control.ros_common import (
        CONTROL_QOS,
        CallerPolled,
        SubscriptionPoller,
        polled_callback,
        run_with_spinner,
    )

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("shutdown_race", context=context)
    sub = node.create_subscription(String, "/race", polled_callback, CONTROL_QOS,
                                   callback_group=CallerPolled())
    pub = node.create_publisher(String, "/race", CONTROL_QOS)
    poller = SubscriptionPoller(node, [sub])
    reached = []

    def loop():
        rclpy.shutdown(context=context)  # what the signal handler does, mid-loop
        with pytest.raises(ExternalShutdownException):
            poller.wait(0.01)
        with pytest.raises(ExternalShutdownException):
            poller.take(sub)
        reached.append(True)
        pub.publish(String(data="late"))  # RCLError on the dead context

    handler = signal.getsignal(signal.SIGINT)
    assert run_with_spinner(node, loop) == 0
    assert reached
    # its exit ignores SIGINT only while it runs: later processes of this one (the tests' nodes)
    # must not inherit an ignored SIGINT
    assert signal.getsignal(signal.SIGINT) is handler
