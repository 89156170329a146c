"""Robot models: one contract, two implementations, chosen by a model file in config/.

The contract, ``RobotModel``, is everything the simulator, the laws, the tasks and the tools ask of
a robot (units SI, vectors in ``world``, joint vectors in ``joint_names`` order):

* ``name``, ``dof``, ``joint_names``; ``urdf`` (the description the simulator loads and the
  dynamics are computed from: one source), ``tip_link`` and ``sensor_link`` in it;
* ``fk(q) -> (p, R)``: tool-tip position and hand orientation (the tool axis is R's z column);
  ``sensor_pose(q) -> (p, R)``: the wrist F/T sensor frame (the hand's axes);
* ``jacobian(q) -> (6, dof)``: tip twist = J qd, linear rows first, world axes;
* ``ik(p, R, q_near) -> q``: a configuration with that tip pose near ``q_near`` (ValueError if
  unreachable): closed form for the thesis PUMA, damped least squares otherwise;
* ``mass_matrix(q)``, ``mass_matrix_diagonal(q)`` (what the thesis' gains use), ``gravity_torque(q)``,
  ``coriolis_torque(q, qd)``, ``nonlinear_torque(q, qd)`` (G + C qd), ``forward_dynamics``;
* the tool: ``tool_mass`` (kg), ``tool_com`` and ``tip_offset`` (sensor frame, m), ``gravity``
  (world, m/s^2); ``torque_limits`` (N m); ``initial_joint_positions`` (the start pose);
  ``task`` (where the tasks go in this robot's workspace) and ``gains`` (the laws' defaults for
  this robot, {law: {gain: value}}).

Implementations: ``robots.puma.PumaModel`` (the thesis' analytic kinematics, eqs. 4.7-4.15, and
Pinocchio dynamics on its URDF) and ``robots.urdf.UrdfModel`` (Pinocchio on any URDF, with a wrist
F/T sensor frame and the tool added). ``load_robot("xarm6")`` reads ``config/xarm6.yaml``; see
``ROBOTS`` for the shipped ones.
"""
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import yaml

from puma_force_control.geometry import TaskPlacement
from puma_force_control.paths import locate_config
from puma_force_control.rotations import rot_x, rot_y, rot_z

ROBOTS = ("puma560_thesis", "xarm6", "panda")
DEFAULT_ROBOT = "puma560_thesis"


@dataclass(frozen=True)
class RobotSpec:
    """A model file (config/<name>.yaml), as read; ``RobotModel``s are built from it."""

    name: str
    kind: str                       # "puma_analytic" or "urdf"
    path: Path                      # the model file
    urdf: str                       # a file under config/, or "pybullet_data:<path>"
    joint_names: tuple
    tool_mass: float
    tool_com: float                 # along the tool axis from the flange (m)
    tool_length: float              # tip along the tool axis from the flange (m)
    sensor_offset: float            # sensor origin along the tool axis from the flange (m)
    torque_limits: np.ndarray
    gravity: float
    start_position: np.ndarray      # the start's tip position (world)
    start_rotation: np.ndarray      # and hand orientation
    start_near: np.ndarray          # the IK seed that picks the start's branch
    task: TaskPlacement
    gains: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def dof(self) -> int:
        return len(self.joint_names)


def model_file(name) -> Path:
    """A robot's model file: a path, or a name under config/ ('xarm6' -> config/xarm6.yaml, the
    current directory's config/ first)."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path
    try:  # like the scenarios: the current directory's config/ first, then the installed share
        return locate_config(f"{name}.yaml")[0]
    except FileNotFoundError:
        pass
    raise FileNotFoundError(f"no robot model {name!r}: expected a model file or one of "
                            f"{', '.join(ROBOTS)} (config/<name>.yaml)")


def rotation_from_rpy_deg(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention, from degrees."""
    roll, pitch, yaw = np.radians(np.asarray(rpy, float))
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def load_spec(name=DEFAULT_ROBOT) -> RobotSpec:
    path = model_file(name)
    raw = yaml.safe_load(path.read_text()) or {}
    model, tool, start = raw["model"], raw["tool"], raw["start"]
    joints = tuple(raw["joint_names"])
    limits = np.asarray(raw["torque_limits"], float)
    if limits.shape != (len(joints),) or not (limits > 0).all():
        raise ValueError(f"{path}: torque_limits must be {len(joints)} positive values")
    return RobotSpec(
        name=str(raw.get("name", path.stem)), kind=str(model["kind"]), path=path,
        urdf=str(model["urdf"]), joint_names=joints, tool_mass=float(tool["mass"]),
        tool_com=float(tool["com_along_tool_axis"]), tool_length=float(tool["length"]),
        sensor_offset=float(raw.get("ft_sensor_offset", 0.0)), torque_limits=limits,
        gravity=float(raw.get("gravity", 9.81)),
        start_position=np.asarray(start["position"], float),
        start_rotation=rotation_from_rpy_deg(start["rpy_deg"]),
        start_near=np.asarray(start["near"], float),
        task=TaskPlacement(**(raw.get("task") or {})), gains=dict(raw.get("gains") or {}),
        raw=raw)


class RobotModel(Protocol):
    """The contract of the module docstring (a typing.Protocol: any object with these members)."""

    name: str
    dof: int
    joint_names: tuple
    urdf: Path
    tip_link: str
    sensor_link: str
    tool_mass: float
    tool_com: np.ndarray
    tip_offset: np.ndarray
    gravity: np.ndarray
    torque_limits: np.ndarray
    initial_joint_positions: np.ndarray
    task: TaskPlacement
    gains: dict

    def fk(self, q) -> tuple: ...
    def tip_position(self, q) -> tuple: ...
    def sensor_pose(self, q) -> tuple: ...
    def jacobian(self, q) -> np.ndarray: ...
    def ik(self, p, R, q_near) -> np.ndarray: ...
    def mass_matrix(self, q) -> np.ndarray: ...
    def mass_matrix_diagonal(self, q) -> np.ndarray: ...
    def gravity_torque(self, q) -> np.ndarray: ...
    def coriolis_torque(self, q, qd) -> np.ndarray: ...
    def nonlinear_torque(self, q, qd) -> np.ndarray: ...


def load_robot(name=DEFAULT_ROBOT) -> "RobotModel":
    """The model of a model file (its ``model.kind`` picks the implementation)."""
    spec = load_spec(name)
    if spec.kind == "puma_analytic":
        from puma_force_control.robots.puma import PumaModel
        return PumaModel(spec)
    if spec.kind == "urdf":
        from puma_force_control.robots.urdf import UrdfModel
        return UrdfModel(spec)
    raise ValueError(f"{spec.path}: unknown model kind {spec.kind!r} (puma_analytic, urdf)")
