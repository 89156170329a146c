"""The trajectory node as a real process, driven by a probe that publishes /clock."""
import threading

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool
from trajectory_msgs.msg import MultiDOFJointTrajectory

from puma_force_control.ros_common import (
    LATCHED_QOS,
    REFERENCE_QOS,
    seconds_to_stamp,
    stamp_to_seconds,
)
from puma_force_control.trajectory import TaskParameters, task_from_parameters

from ros_helpers import Probe, node_command, start_process, stop_process

TASK = dict(task="line", approach_time=0.2, line_length=0.03, speed=0.1, duration=0.6)


class ReferenceListener:
    def __init__(self, probe):
        self.lock = threading.Lock()
        self.horizons, self.wrenches, self.done = [], [], []
        node = probe.node
        node.create_subscription(MultiDOFJointTrajectory, "/reference/trajectory",
                                 self._store(self.horizons), REFERENCE_QOS)
        node.create_subscription(WrenchStamped, "/reference/wrench", self._store(self.wrenches),
                                 REFERENCE_QOS)
        node.create_subscription(Bool, "/trajectory/done", self._store(self.done), LATCHED_QOS)
        self.clock = node.create_publisher(Clock, "/clock", 10)

    def _store(self, into):
        def callback(msg):
            with self.lock:
                into.append(msg)
        return callback

    def horizon_at(self, t):
        with self.lock:
            return next((h for h in self.horizons
                         if stamp_to_seconds(h.header.stamp) == pytest.approx(t)), None)

    def publish_clock(self, t):
        self.clock.publish(Clock(clock=seconds_to_stamp(t)))


@pytest.fixture
def trajectory_node(ros_env):
    args = [f"{name}:={value}" for name, value in TASK.items()]
    proc = start_process(node_command("trajectory", *sum((["-p", a] for a in args), [])),
                         ros_env, name="trajectory")
    yield proc
    code, output = stop_process(proc)
    assert code == 0, output


def test_streams_horizons_on_sim_time_and_latches_done(trajectory_node, ros_domain):
    task = task_from_parameters(TaskParameters(**TASK))
    probe = Probe(ros_domain)
    try:
        listener = ReferenceListener(probe)
        # the t = 0 horizon is sent again when the probe's subscription matches
        assert probe.wait_for(lambda: listener.horizon_at(0.0) is not None, 15), (
            "".join(trajectory_node.output_lines))

        assert probe.wait_for(lambda: (listener.publish_clock(0.0537),
                                       listener.horizon_at(0.05))[1] is not None, 5)
        horizon = listener.horizon_at(0.05)
        assert horizon.header.frame_id == "world" and horizon.joint_names == ["tool_tip"]
        assert len(horizon.points) == 21
        for point in horizon.points:
            t = 0.05 + point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
            expected = task.sample(t)
            translation = point.transforms[0].translation
            np.testing.assert_allclose([translation.x, translation.y, translation.z],
                                       expected.position, atol=1e-12)
            velocity = point.velocities[0].linear
            np.testing.assert_allclose([velocity.x, velocity.y, velocity.z],
                                       expected.linear_velocity, atol=1e-12)
        def stamps():
            with listener.lock:
                return sorted({round(stamp_to_seconds(w.header.stamp), 6)
                               for w in listener.wrenches})
        # the batch's wrench samples may still be on their way when its horizon is in (seen
        # on a loaded machine): wait for them
        expected = [round(0.01 * k, 6) for k in range(26)]
        assert probe.wait_for(lambda: stamps() == expected, 30), stamps()
        assert listener.wrenches[0].wrench.force.x == pytest.approx(15.0)

        assert probe.wait_for(lambda: (listener.publish_clock(0.7), bool(listener.done)
                                       and listener.done[-1].data)[1], 5)
        final = listener.horizon_at(0.6)
        assert final is not None and len(final.points) == 1

        late = []
        probe.node.create_subscription(Bool, "/trajectory/done", late.append, LATCHED_QOS)
        assert probe.wait_for(lambda: late and late[-1].data, 5), "done is not latched"
    finally:
        probe.close()
