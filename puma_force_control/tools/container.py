"""puma_container: puma_sim, force_controller and trajectory as nodes of one process.

    puma_container --ros-args --params-file RUN.yaml      (what ``puma_launch --compose`` runs)

The role of a ROS 2 component container: the same three nodes, their topics, parameters and
services unchanged and visible to every outside tool (puma_ros, the real ros2 CLI, the recorder,
the view), the runtime swap of the law included; only the process boundary goes. rclpy has no
intra-process transport, so the messages still pass through the middleware, but inside one
participant: no cross-process hop, no context switch between processes. The loops keep taking
their inputs themselves (no executor in the 1 kHz path), and in one thread: the simulator's loop
runs in the main thread and, where it waits for a command, serves the controller
(``SimNode.peer = ForceController.serve``): the state goes out, the controller takes it from its
own wait set and answers, the command is taken, without a thread switch or a GIL handoff in the
step. One executor in a second thread serves what is callback-driven (the trajectory node's
/clock ticks, every node's parameter services, the sim's ~/reset); a parameter change and a
control cycle still exclude each other (the controller's lock).

Exit: when the simulator's loop ends (its ``duration``, or SIGINT / SIGTERM), the others stop too;
the exit code is the simulator's.
"""
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from puma_force_control.controller_config import SUMMARY as CONTROLLER_SUMMARY
from puma_force_control.controller_config import controller_parameters
from puma_force_control.parameters import ParameterError, help_text, wants_help
from puma_force_control.ros_common import interrupts_ignored
from puma_force_control.trajectory_config import SUMMARY as TRAJECTORY_SUMMARY
from puma_force_control.trajectory_config import TRAJECTORY_PARAMETERS
from puma_sim.config import SIM_PARAMETERS
from puma_sim.config import SUMMARY as SIM_SUMMARY

USAGE = __doc__.split("\n\n")[1].strip()


def _help() -> str:
    return "\n\n".join([
        f"usage: {USAGE}", __doc__.splitlines()[0],
        help_text("puma_sim", SIM_SUMMARY, SIM_PARAMETERS),
        help_text("force_controller", CONTROLLER_SUMMARY, controller_parameters()),
        help_text("trajectory", TRAJECTORY_SUMMARY, TRAJECTORY_PARAMETERS)])


def _loop(target, failures):
    try:
        target()
    except ExternalShutdownException:
        pass
    except Exception as exc:  # noqa: BLE001 - reported, and the process then stops
        failures.append(exc)
        rclpy.try_shutdown()


def main(args=None) -> int:
    from puma_force_control.nodes.force_controller import ForceController
    from puma_force_control.nodes.trajectory import TrajectoryNode
    from puma_sim.node import AnotherSimulator, SimNode, report_and_close

    if wants_help(args if args is not None else sys.argv):
        print(_help())
        return 0
    rclpy.init(args=args)
    nodes = []
    try:
        nodes.append(SimNode())
        nodes.append(ForceController())
        nodes.append(TrajectoryNode())
    except (ParameterError, ValueError, AnotherSimulator) as exc:
        rclpy.logging.get_logger("puma_container").error(f"cannot start: {exc}")
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2 if not isinstance(exc, AnotherSimulator) else 1
    sim, controller, trajectory = nodes
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    failures = []
    # the controller is served by the simulator's loop while it waits for a command: the state
    # goes out, the controller takes it and answers, the command is there, in one thread
    sim.peer = controller.serve
    threads = [threading.Thread(target=_loop, args=(executor.spin, failures), daemon=True)]
    for thread in threads:
        thread.start()
    code = 0
    try:
        code = sim.run() or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        with interrupts_ignored():
            report_and_close(sim)
            rclpy.try_shutdown()      # ends the controller's loop and the executor
            for thread in threads:
                thread.join(timeout=2.0)
            executor.shutdown(timeout_sec=1.0)
            for node in nodes:
                node.destroy_node()
    for exc in failures:
        rclpy.logging.get_logger("puma_container").error(f"a loop failed: {exc!r}")
    return 1 if failures and not code else code


if __name__ == "__main__":
    sys.exit(main())
