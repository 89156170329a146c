"""What both robot models share: the model file's tool, limits and start, Pinocchio dynamics."""
from pathlib import Path

import numpy as np

from puma_force_control.dynamics import RobotDynamics
from puma_force_control.robots import RobotSpec

TIP_LINK = "tool_tip"
SENSOR_LINK = "ft_sensor"


class ArmModel:
    """Base of PumaModel and UrdfModel (robots/__init__.py has the contract); subclasses set
    ``urdf`` before calling this and provide fk, jacobian, ik."""

    tip_link = TIP_LINK
    sensor_link = SENSOR_LINK

    def __init__(self, spec: RobotSpec, urdf: Path):
        self.spec = spec
        self.name = spec.name
        self.joint_names = spec.joint_names
        self.dof = spec.dof
        self.urdf = Path(urdf)
        self.tool_mass = spec.tool_mass
        # the sensor sits on the flange with the hand's axes; tool CoM and tip in its frame
        self.tool_com = np.array([0.0, 0.0, spec.tool_com - spec.sensor_offset])
        self.tip_offset = np.array([0.0, 0.0, spec.tool_length - spec.sensor_offset])
        self.gravity = np.array([0.0, 0.0, -spec.gravity])
        self.torque_limits = spec.torque_limits.copy()
        self.task = spec.task
        self.gains = spec.gains
        self._dynamics = RobotDynamics(self.urdf, spec.joint_names, spec.gravity)
        self.initial_joint_positions = self.start_pose(spec.start_position, spec.start_rotation,
                                                       spec.start_near)

    def start_pose(self, p, R, near):
        """The start's joint angles: the IK from the model file's seed."""
        return self.ik(p, R, near)

    def tip_position(self, q) -> tuple:
        """The tip's position alone (a tuple of floats), where a caller needs no orientation: the
        simulator's physics substep. A model with a cheaper closed form overrides it."""
        return tuple(self.fk(np.asarray(q, float))[0].tolist())

    def sensor_pose(self, q):
        """The F/T sensor frame: origin ``tip_offset`` behind the tip along the tool axis."""
        p, R = self.fk(q)
        return p - R @ self.tip_offset, R

    def mass_matrix(self, q):
        return self._dynamics.mass_matrix(q)

    def mass_matrix_diagonal(self, q):
        return self._dynamics.mass_matrix_diagonal(q)

    def gravity_torque(self, q):
        return self._dynamics.gravity_torque(q)

    def coriolis_torque(self, q, qd):
        return self._dynamics.coriolis_torque(q, qd)

    def nonlinear_torque(self, q, qd):
        return self._dynamics.nonlinear_torque(q, qd)

    def forward_dynamics(self, q, qd, tau):
        return self._dynamics.forward_dynamics(q, qd, tau)

    def inverse_dynamics(self, q, qd, qdd):
        return self._dynamics.inverse_dynamics(q, qd, qdd)
