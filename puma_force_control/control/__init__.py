"""The position/force control laws (ROS-free), by the name the node's `algorithm` takes
(registry.py lists them)."""
from puma_force_control.control.base import JointSpaceInnerLoop, Measurement, Reference
from puma_force_control.control.cycle import ControlCycle
from puma_force_control.control.registry import load_laws

ALGORITHMS = load_laws()

__all__ = ["ALGORITHMS", "ControlCycle", "JointSpaceInnerLoop", "Measurement", "Reference"]
