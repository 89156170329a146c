"""First-order impedance control (thesis section 3.2, fig. 3.2, eq. 3.5).

    X_D*  = X_D - K_F1 F                                        (fig. 3.2: position modification)
    X_D*' = -K_F2 F                                             (fig. 3.2: velocity modification)
    tau   = K_p (IK(X_D*) - theta) + K_v (J^-1 X_D*' - theta_dot) + N      (3.5, in joint space)

Fig. 3.2 modifies both the position and the velocity command by the sensed force, K_F1 with the
role of the stiffness law's K_F and K_F2 on the velocity, and eq. 3.5 closes the loop as
J^T (K_p dX + K_v dX'): "the control loop has the effect of modifying the damping constant of the
manipulator when it is in contact". As for every law here the position error is compared in joint
space through the IK (eq. 5.3); a velocity has no such closed form, so the velocity modification
reaches joint space through J^-1 (zero where J is singular). The other laws' inner loop damps
toward zero velocity; this one damps toward the yielding velocity -K_F2 F. In a static contact the
velocity term acts as an extra compliance 2 zeta K_F2 / wn, so the force settles where the servo,
K_F1 + 2 zeta K_F2 / wn and the environment balance; like stiffness control it has no force
set-point and no internal state (a switch to it is not bumpless).
"""
import numpy as np

from puma_force_control.control.base import ControlLaw, Gain, task_to_joints

_NONE = "the thesis does not simulate this law (section 3.2 only)"


class FirstOrderImpedanceControl(ControlLaw):
    name = "first_order_impedance"
    GAINS = {
        "k_f1": Gain(1e-4, "position compliance K_F1 (m/N): X_D* = X_D - K_F1 F", 0.0, 0.1,
                     note=_NONE + "; the stiffness law's K_F"),
        "k_f2": Gain(0.005, "velocity compliance K_F2 (m/(N s)): X_D*' = -K_F2 F", 0.0, 10.0,
                     note=_NONE + "; yields 75 mm/s at 15 N"),
    }

    def _step(self, state, measurement, reference, dt):
        target = reference.position - self.gains["k_f1"] * measurement.force  # fig. 3.2
        self.modified_position = target
        tau = self.inner.torque(state, target, reference.rotation)
        yielding = -self.gains["k_f2"] * measurement.force  # fig. 3.2: velocity modification
        if yielding.any():
            try:
                qd_target = task_to_joints(state.jacobian, np.concatenate((yielding, np.zeros(3))))
            except np.linalg.LinAlgError:
                qd_target = np.zeros_like(state.q)
            tau = tau + state.kv * qd_target  # K_v (J^-1 X_D*' - theta_dot), eq. 3.5
        return tau
