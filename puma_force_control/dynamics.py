"""Rigid-body dynamics of the thesis PUMA 560 from the same URDF as the simulator (Pinocchio).

    M(q) qdd + C(q, qd) qd + G(q) = tau
``gravity_torque`` is G(q) (the torque that holds the arm still), ``coriolis_torque`` is C(q, qd) qd.
Pinocchio's recursive algorithms take a few microseconds per call.
"""
import math
from functools import lru_cache

import numpy as np
import pinocchio as pin

from puma_force_control.model import load_robot_parameters, urdf_path


def _check(name, value):
    arr = np.asarray(value, dtype=float)
    if arr.shape != (6,):
        raise ValueError(f"{name} must have shape (6,), got {arr.shape}")
    if not math.isfinite(float(arr.sum())):  # a NaN or inf anywhere makes the sum non-finite
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


class RobotDynamics:
    """Pinocchio model and data of one URDF (one instance per thread: data is scratch space)."""

    def __init__(self, urdf=None, gravity=None):
        self.model = pin.buildModelFromUrdf(str(urdf or urdf_path()))
        g = load_robot_parameters().gravity if gravity is None else gravity
        self.model.gravity.linear = np.array([0.0, 0.0, -g])
        self.data = self.model.createData()
        self._zero = np.zeros(self.model.nv)
        if self.model.nq != 6:
            raise ValueError(f"expected a 6-joint arm, the URDF has nq = {self.model.nq}")

    def mass_matrix(self, q):
        M = pin.crba(self.model, self.data, _check("q", q))
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only

    def mass_matrix_diagonal(self, q):
        """diag M(q): what the thesis' gains Kp = wn^2 M, Kv = 2 zeta wn M use (section 5.1)."""
        return pin.crba(self.model, self.data, _check("q", q)).diagonal().copy()

    def gravity_torque(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, _check("q", q)).copy()

    def coriolis_torque(self, q, qd):
        q, qd = _check("q", q), _check("qd", qd)
        return pin.rnea(self.model, self.data, q, qd, self._zero) - pin.computeGeneralizedGravity(
            self.model, self.data, q)

    def nonlinear_torque(self, q, qd):
        """G(q) + C(q, qd) qd: the feedforward N of the thesis (fig. 3.1)."""
        return pin.nonLinearEffects(self.model, self.data, _check("q", q), _check("qd", qd)).copy()

    def inverse_dynamics(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, _check("q", q), _check("qd", qd), _check("qdd", qdd)).copy()

    def forward_dynamics(self, q, qd, tau):
        """Joint accelerations for applied torques (ABA)."""
        return pin.aba(self.model, self.data, _check("q", q), _check("qd", qd), _check("tau", tau)).copy()


@lru_cache(maxsize=1)
def default_dynamics() -> RobotDynamics:
    return RobotDynamics()


def mass_matrix(q):
    return default_dynamics().mass_matrix(q)


def gravity_torque(q):
    return default_dynamics().gravity_torque(q)


def coriolis_torque(q, qd):
    return default_dynamics().coriolis_torque(q, qd)


def inverse_dynamics(q, qd, qdd):
    return default_dynamics().inverse_dynamics(q, qd, qdd)
