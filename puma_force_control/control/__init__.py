"""The position/force control laws (ROS-free), by the name the node's `algorithm` takes."""
from puma_force_control.control.admittance import AdmittanceControl
from puma_force_control.control.base import JointSpaceInnerLoop, Measurement, Reference
from puma_force_control.control.cycle import ControlCycle
from puma_force_control.control.explicit_force import ExplicitForceControl
from puma_force_control.control.first_order_impedance import FirstOrderImpedanceControl
from puma_force_control.control.hybrid import HybridControl
from puma_force_control.control.hybrid_impedance import HybridImpedanceControl
from puma_force_control.control.impedance import ImpedanceControl
from puma_force_control.control.implicit_force import ImplicitForceControl
from puma_force_control.control.stiffness import StiffnessControl

ALGORITHMS = {
    law.name: law
    for law in (StiffnessControl, ImpedanceControl, AdmittanceControl, HybridControl,
                HybridImpedanceControl, ExplicitForceControl, ImplicitForceControl,
                FirstOrderImpedanceControl)
}

__all__ = ["ALGORITHMS", "ControlCycle", "JointSpaceInnerLoop", "Measurement", "Reference",
           *(law.__name__ for law in ALGORITHMS.values())]
