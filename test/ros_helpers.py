"""Helpers for integration tests: real node processes and an in-test rclpy probe node."""
import os
import signal
import subprocess
import sys
import threading
import time

from puma_force_control.ros_common import BackgroundNode


def start_process(args, env, name=None):
    """Start a console script (or module) as its own process group, output collected."""
    proc = subprocess.Popen(
        args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True)
    proc.name = name or args[0]
    proc.output_lines = []

    def pump():
        for line in proc.stdout:
            proc.output_lines.append(line)

    proc.pump = threading.Thread(target=pump, daemon=True)
    proc.pump.start()
    return proc


def node_command(executable, *ros_args):
    """Run an installed console script; falls back to the venv's bin next to sys.executable."""
    exe = os.path.join(os.path.dirname(sys.executable), executable)
    cmd = [exe if os.path.exists(exe) else executable]
    if ros_args:
        cmd += ["--ros-args", *ros_args]
    return cmd


def stop_process(proc, timeout=10.0):
    """SIGINT, then SIGKILL; returns the exit code and the output."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    proc.pump.join(2)
    return proc.returncode, "".join(proc.output_lines)


class Probe(BackgroundNode):
    """An rclpy node in the test process, on its own context and domain, spun in a thread."""

    def __init__(self, domain_id, name="test_probe"):
        super().__init__(name, domain_id, spin_period=0.05)

    def wait_for(self, predicate, timeout=10.0, period=0.02):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(period)
        return predicate()
