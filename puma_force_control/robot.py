"""Transition shim: the thesis PUMA's model now lives in puma_force_control.robots (any robot by
its model file). Removed once every node takes the ``robot`` parameter."""
from puma_force_control.robots.puma import PumaModel  # noqa: F401

DEFAULT_INITIAL_JOINT_POSITIONS = PumaModel().initial_joint_positions
INITIAL_TOOL_ORIENTATION = PumaModel().spec.start_rotation
