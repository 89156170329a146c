"""The trajectory node's parameters (one ParameterSpec per field of trajectory.TaskParameters and
trajectory.StreamSettings) and the ReferenceStream they build, ROS-free: the node and the
in-process backend build the same stream from the same values.

The task placement (wall_x, centre_y, centre_z, seam_y, tool_roll_deg) and the start pose default
to the robot's model file, as puma_sim's surfaces do.
"""
from dataclasses import fields

from puma_force_control.parameters import FromRobot, ParameterError, ParameterSpec, robot_parameter
from puma_force_control.trajectory import (
    FORCE_PROFILES,
    PROFILES,
    TASKS,
    ReferenceStream,
    StreamSettings,
    TaskParameters,
    task_from_parameters,
)

SUMMARY = ("trajectory: streams the task's reference in sim time (/clock): /reference/trajectory "
           "(horizons of time-stamped tip poses) and /reference/wrench (the desired force); "
           "~/done (latched) when the task ends.")

PLACEMENT = ("wall_x", "centre_y", "centre_z", "seam_y", "tool_roll_deg")

# name: (description, low, high); the defaults are the dataclasses'
_DESCRIPTIONS = {
    "task": ("the task (thesis chapter 5)", None, None),
    "profile": ("thesis (the path runs from t = 0, clock-driven) | smooth (approach, path and "
                "hold, minimum-jerk: added here)", None, None),
    "duration": ("end of the task (s); 0: hold_time after the path's end", 0.0, 1e6),
    "approach_time": ("smooth profile: duration of the approach to the path (s)", 0.0, 1e3),
    "hold_time": ("hold after the path's end when duration is 0 (s)", 0.0, 1e3),
    "speed": ("mean speed along the line and the circle (m/s)", 1e-4, 10.0),
    "switch_time": ("discontinuous circle: time of the second seam crossing; circles: half a "
                    "circle per switch_time in the thesis profile (s)", 1e-3, 1e3),
    "line_length": ("length of the line (m)", 1e-3, 2.0),
    "radius": ("radius of the circles (m)", 1e-3, 1.0),
    "desired_force": ("desired force F_D along the surface normal, into the surface (N; the "
                      "controller clamps it to its max_contact_force)", 0.0, 1e9),
    "force_profile": ("the desired force over time (step: the set-point change of chapter 6)",
                      None, None),
    "force_ramp_time": ("ramp profile: rise time from 0 to desired_force (s)", 1e-6, 1e3),
    "force_amplitude": ("sine profile: amplitude about desired_force (N)", 0.0, 1e9),
    "force_frequency": ("sine profile: frequency (Hz)", 0.0, 1e3),
    "force_step_time": ("step profile: time of the step (s)", 0.0, 1e6),
    "force_step_value": ("step profile: F_D after the step (N)", 0.0, 1e9),
    "surface_offset": ("the path lies this far behind the surface(s), along their normal (m)",
                       -0.1, 0.1),
    "align_during_approach": ("smooth profile: turn the tool to the task's orientation during "
                              "the approach (else hold it from t = 0)", None, None),
    "initial_joint_positions": ("the robot's start pose, where the reference starts from (rad, "
                                "one per joint; the simulator's)", None, None),
    "wall_x": ("the wall's position along u1 (m), as puma_sim's", -2.0, 2.0),
    "centre_y": ("the paths' centre along u2 (m)", -2.0, 2.0),
    "centre_z": ("the paths' centre along u3 (m)", -2.0, 2.0),
    "seam_y": ("discontinuous surface: the corner wall's plane y = seam_y (m)", -2.0, 2.0),
    "tool_roll_deg": ("roll of the tool about its axis in the task's orientation (deg)", -180.0,
                      180.0),
    "publish_period": ("a horizon is published every publish_period of sim time (s)", 1e-3,
                       10.0),
    "point_spacing": ("time between the points of a horizon (s)", 1e-4, 1.0),
    "horizon": ("time covered by one horizon (s)", 1e-3, 100.0),
}
_CHOICES = {"task": TASKS, "profile": PROFILES, "force_profile": FORCE_PROFILES}


def _spec(field) -> ParameterSpec:
    description, low, high = _DESCRIPTIONS[field.name]
    default = field.default
    if field.name == "initial_joint_positions":
        return ParameterSpec(field.name, FromRobot("start pose (model file: start)",
                                                   lambda m: m.initial_joint_positions),
                             description, sizes=("dof",), kind="float_list", read_only=True)
    if field.name in PLACEMENT:
        default = FromRobot(f"task.{field.name} (model file)",
                            lambda m, name=field.name: getattr(m.task, name))
    return ParameterSpec(field.name, default, description, low, high,
                         choices=_CHOICES.get(field.name, ()), read_only=True)


TRAJECTORY_PARAMETERS = (
    robot_parameter(),
    *(_spec(f) for f in fields(TaskParameters)),
    *(_spec(f) for f in fields(StreamSettings)),
)


def task_parameters(config: dict) -> TaskParameters:
    names = {f.name for f in fields(TaskParameters)}
    return TaskParameters(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in config.items() if k in names})


def stream_settings(config: dict) -> StreamSettings:
    names = {f.name for f in fields(StreamSettings)}
    return StreamSettings(**{k: v for k, v in config.items() if k in names})


def make_stream(config: dict, model) -> ReferenceStream:
    """The reference stream of a full config (every TRAJECTORY_PARAMETERS value)."""
    try:
        task = task_from_parameters(task_parameters(config), model)
        return ReferenceStream(task, stream_settings(config))
    except ValueError as exc:
        raise ParameterError(str(exc)) from exc
