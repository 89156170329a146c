"""The control laws by name: the one list the node, the executables, the experiments and the
tests read (the role pluginlib plays for ros2_controllers).

This module imports nothing of the package, so that setup.py reads ``BUILTIN_LAWS`` to make one
``<law>_controller`` executable per law. Other packages add laws through the entry-point group
``puma_force_control.laws`` (``name = "module:Class"``, the class a control.base.ControlLaw);
``ros2 run puma_force_control force_controller --ros-args -p algorithm:=<name>`` then runs them.

A new law here is one file (a ControlLaw subclass) plus its line below and its tests.
"""
from importlib import import_module
from importlib.metadata import entry_points

ENTRY_POINT_GROUP = "puma_force_control.laws"

BUILTIN_LAWS = {
    "stiffness": "puma_force_control.control.stiffness:StiffnessControl",
    "impedance": "puma_force_control.control.impedance:ImpedanceControl",
    "admittance": "puma_force_control.control.admittance:AdmittanceControl",
    "hybrid": "puma_force_control.control.hybrid:HybridControl",
    "hybrid_impedance": "puma_force_control.control.hybrid_impedance:HybridImpedanceControl",
    "explicit_force": "puma_force_control.control.explicit_force:ExplicitForceControl",
    "implicit_force": "puma_force_control.control.implicit_force:ImplicitForceControl",
    "first_order_impedance":
        "puma_force_control.control.first_order_impedance:FirstOrderImpedanceControl",
    "adaptive_admittance":
        "puma_force_control.control.adaptive_admittance:AdaptiveAdmittanceControl",
}


def _load(target: str):
    module, _, attribute = target.partition(":")
    return getattr(import_module(module), attribute)


def load_laws() -> dict:
    """{name: law class}: the built-in laws, then those of installed plugins (a plugin may not
    replace a built-in law: its name must be new)."""
    laws = {name: _load(target) for name, target in BUILTIN_LAWS.items()}
    for point in entry_points(group=ENTRY_POINT_GROUP):
        if point.name in laws:
            raise ValueError(f"law plugin {point.value!r}: the name {point.name!r} is taken")
        laws[point.name] = point.load()
    for name, law in laws.items():
        if law.name != name:
            raise ValueError(f"law {name!r}: its class {law.__name__} calls itself {law.name!r}")
    return laws
