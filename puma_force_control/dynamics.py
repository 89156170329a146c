"""Rigid-body dynamics of a robot from its URDF (Pinocchio), in the model file's joint order.

    M(q) qdd + C(q, qd) qd + G(q) = tau
``gravity_torque`` is G(q) (the torque that holds the arm still), ``coriolis_torque`` is C(q, qd) qd.
Pinocchio's recursive algorithms take a few microseconds per call.
"""
import math

import numpy as np
import pinocchio as pin


class RobotDynamics:
    """Pinocchio model and data of one URDF (one instance per thread: data is scratch space)."""

    def __init__(self, urdf, joint_names, gravity=9.81):
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
        self.data = self.model.createData()
        self.dof = len(joint_names)
        self._zero = np.zeros(self.model.nv)
        names = tuple(self.model.names[1:])
        if names != tuple(joint_names) or self.model.nq != self.dof:
            raise ValueError(f"{urdf}: movable joints {names} (nq = {self.model.nq}), the model "
                             f"file names {tuple(joint_names)}")

    def _check(self, name, value):
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.dof,):
            raise ValueError(f"{name} must have shape ({self.dof},), got {arr.shape}")
        if not math.isfinite(float(arr.sum())):  # a NaN or inf anywhere makes the sum non-finite
            raise ValueError(f"{name} must be finite, got {arr.tolist()}")
        return arr

    def mass_matrix(self, q):
        M = pin.crba(self.model, self.data, self._check("q", q))
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only

    def mass_matrix_diagonal(self, q):
        """diag M(q): what the thesis' gains Kp = wn^2 M, Kv = 2 zeta wn M use (section 5.1)."""
        return pin.crba(self.model, self.data, self._check("q", q)).diagonal().copy()

    def gravity_torque(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self._check("q", q)).copy()

    def coriolis_torque(self, q, qd):
        q, qd = self._check("q", q), self._check("qd", qd)
        return pin.rnea(self.model, self.data, q, qd, self._zero) - pin.computeGeneralizedGravity(
            self.model, self.data, q)

    def nonlinear_torque(self, q, qd):
        """G(q) + C(q, qd) qd: the feedforward N of the thesis (fig. 3.1)."""
        return pin.nonLinearEffects(self.model, self.data, self._check("q", q),
                                    self._check("qd", qd)).copy()

    def inverse_dynamics(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, self._check("q", q), self._check("qd", qd),
                        self._check("qdd", qdd)).copy()

    def forward_dynamics(self, q, qd, tau):
        """Joint accelerations for applied torques (ABA)."""
        return pin.aba(self.model, self.data, self._check("q", q), self._check("qd", qd),
                       self._check("tau", tau)).copy()
