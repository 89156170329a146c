"""PumaModel: kinematics and dynamics of the thesis PUMA 560 behind one object.

The control laws take any object with this protocol (a point-mass model in the tests has it too):
fk, ik, jacobian, mass_matrix, mass_matrix_diagonal, gravity_torque, coriolis_torque,
nonlinear_torque, plus the tool's
mass properties for the F/T sensor's gravity compensation.
"""
import numpy as np

from puma_force_control import kinematics
from puma_force_control.dynamics import RobotDynamics
# the tasks' start pose, re-exported: it lives in kinematics (no Pinocchio needed to get it)
from puma_force_control.kinematics import (  # noqa: F401
    DEFAULT_INITIAL_JOINT_POSITIONS, INITIAL_TIP_POSITION, INITIAL_TOOL_ORIENTATION)
from puma_force_control.model import load_robot_parameters


class PumaModel:
    """The model the controllers use: analytic kinematics + Pinocchio dynamics on one URDF."""

    dof = 6

    def __init__(self, urdf=None):
        params = load_robot_parameters()
        self._dynamics = RobotDynamics(urdf)
        self.tool_mass = params.tool_mass
        # tool CoM in the F/T sensor frame (the sensor sits on the flange, axes of frame 6)
        self.tool_com = np.array([0.0, 0.0, params.tool_com - params.ft_sensor_offset])
        self.gravity = np.array([0.0, 0.0, -params.gravity])
        self.torque_limits = params.torque_limits.copy()

    fk = staticmethod(kinematics.forward_kinematics)
    ik = staticmethod(kinematics.inverse_kinematics)
    jacobian = staticmethod(kinematics.jacobian)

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
