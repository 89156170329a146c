"""force_controller's parameters (one ParameterSpec each) and the ControlCycle they build,
ROS-free: the node and the in-process backend (tools.inprocess) build the same cycle from the
same values.

Every law's gains are parameters ``<law>.<gain>`` (control.base.Gain specs, their defaults the
thesis' or labelled as added here); a robot's model file may give its own defaults (its
``gains`` section, e.g. a softer inner loop for a light arm).
"""
import numpy as np

from puma_force_control.control import ALGORITHMS, ControlCycle
from puma_force_control.control.base import ERROR_MAPPINGS, INNER_LOOP_GAINS
from puma_force_control.parameters import ParameterError, ParameterSpec, robot_parameter

AXES = "xyz"
SUMMARY = ("force_controller: the position/force control laws behind one node; answers each "
           "/joint_states with one /effort_controller/commands from the F/T sample of the same "
           "stamp and the reference (/reference/trajectory, /reference/wrench); the law is the "
           "parameter `algorithm`, swapped live and bumplessly.")


def _gain_spec(name, gain) -> ParameterSpec:
    if gain.per_axis:
        return ParameterSpec(name, list(gain.default), gain.description, gain.low, gain.high,
                             sizes=(0, 3), kind="float_list")
    return ParameterSpec(name, float(gain.default), gain.description, float(gain.low),
                         float(gain.high))


def controller_parameters(algorithm="admittance") -> tuple:
    """The node's parameters, ``algorithm`` the default law (``<law>_controller`` executables)."""
    return (
        robot_parameter(),
        ParameterSpec("algorithm", algorithm, "active control law, switched bumplessly at the "
                      "next joint state", choices=tuple(ALGORITHMS)),
        *(_gain_spec(f"inner_loop.{key}", gain) for key, gain in INNER_LOOP_GAINS.items()),
        ParameterSpec("error_mapping", "ik", "Cartesian reference to joint space: ik (thesis) | "
                      "jacobian_inverse", choices=ERROR_MAPPINGS),
        ParameterSpec("selected_axes", "", "force-controlled world axes, e.g. 'x' or 'xy'; empty: "
                      "the non-zero axes of the desired force"),
        ParameterSpec("tool_inertia_compensation", True, "remove the tool's inertial force m_t a_c "
                      "from the F/T reading too, not only its weight"),
        ParameterSpec("max_contact_force", 100.0, "|F| above which the tool backs off along F, "
                      "and the bound of |F_D| (N)", 0.0, 1e4),
        ParameterSpec("ft_lowpass_hz", 0.0, "cut-off of the F/T sensor's own first-order low-pass "
                      "(Hz), e.g. puma_sim's ft_lowpass_hz: the tool compensation filters its model "
                      "term the same way; 0 = the sensor does not filter", 0.0, 1e5),
        ParameterSpec("tare_at_start", False, "zero the F/T reading automatically before the task: "
                      "the first tare_samples readings of the run, while at rest (force_sensing."
                      "ForceTare); ~/zero_ft_sensor tares on request"),
        ParameterSpec("tare_samples", 50, "readings at rest averaged by a tare (the newest ones; "
                      "at start, the first ones)", 1, 100000),
        ParameterSpec("tare_max_force", 10.0, "a tare is refused while the tared |F| exceeds this "
                      "(N): in contact (above a plausible sensor bias, below the contact forces "
                      "the laws hold)", 1e-6, 1e4),
        ParameterSpec("tare_max_speed", 0.01, "a tare is refused while some joint moves faster "
                      "(rad/s)", 1e-9, 100.0),
        ParameterSpec("ft_max_age", 0.0, "a joint state whose own F/T sample is late may be "
                      "answered with the newest earlier one at most this old (s of sim time); 0 = "
                      "only the sample with the joint state's stamp (deterministic, for lockstep)",
                      0.0, 1.0),
        ParameterSpec("input_wait_timeout", 0.5, "longest wall time an answer waits for its F/T "
                      "sample and reference (s)", 0.001, 60.0),
        ParameterSpec("stale_timeout", 0.1, "a sim-time gap between joint states longer than this "
                      "restarts the law (s)", 0.001, 3600.0),
        ParameterSpec("thread_priority", 0, "SCHED_FIFO priority of the input loop and the "
                      "process's other threads, the middleware's (1-99, needs CAP_SYS_NICE or an "
                      "rtprio limit); 0 = normal scheduling", 0, 99, read_only=True),
        *(_gain_spec(f"{law}.{key}", gain) for law, cls in ALGORITHMS.items()
          for key, gain in cls.GAINS.items()),
    )


def robot_defaults(model) -> dict:
    """The robot model file's gains as parameter defaults: {"<law>.<gain>": value}."""
    return {f"{law}.{key}": value for law, gains in (getattr(model, "gains", None) or {}).items()
            for key, value in gains.items()}


def parse_axes(text: str):
    """'xz' -> [1, 0, 1]; '' -> None (from the desired force); ParameterError otherwise."""
    text = text.strip().lower()
    if not text:
        return None
    if any(c not in AXES for c in text) or len(set(text)) != len(text):
        raise ParameterError(f"selected_axes must be letters of 'xyz' (each once) or empty, "
                             f"got {text!r}")
    return np.array([1.0 if a in text else 0.0 for a in AXES])


def gains_of(law: str, values: dict) -> dict:
    """The ``<law>.<gain>`` entries of ``values`` as {gain: value}."""
    prefix = law + "."
    return {name[len(prefix):]: value for name, value in values.items()
            if name.startswith(prefix)}


def check_values(values: dict, laws=None) -> str:
    """'' if ``values`` (a subset, each already checked against its spec) can be applied together
    on top of ``laws`` (the live laws; None: the defaults), else the reason."""
    if "selected_axes" in values:
        try:
            parse_axes(values["selected_axes"])
        except ParameterError as exc:
            return str(exc)
    for law, cls in ALGORITHMS.items():
        gains = gains_of(law, values)
        if gains:
            current = laws[law].gains if laws else None
            reason = cls.validate_gains(gains, current)
            if reason:
                return reason
    return ""


def make_cycle(config: dict, model, logger=None) -> ControlCycle:
    """The control cycle of a full config (every controller_parameters value) for ``model``."""
    reason = check_values(config)
    if reason:
        raise ParameterError(reason)
    return ControlCycle(
        model, config["algorithm"], law_gains={law: gains_of(law, config) for law in ALGORITHMS},
        wn=config["inner_loop.wn"], zeta=config["inner_loop.zeta"],
        error_mapping=config["error_mapping"],
        tool_inertia_compensation=config["tool_inertia_compensation"],
        max_contact_force=config["max_contact_force"], stale_timeout=config["stale_timeout"],
        ft_lowpass_hz=config["ft_lowpass_hz"], tare_samples=config["tare_samples"],
        tare_max_force=config["tare_max_force"], tare_max_speed=config["tare_max_speed"],
        tare_at_start=config["tare_at_start"], logger=logger)
