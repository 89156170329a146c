"""The closed loop of a scenario without ROS: the nodes' core objects wired in one process.

What puma_sim, force_controller and trajectory run for a lockstep scenario, minus the messages:

    world  = SimWorld(...)                   # puma_sim: physics, contact, F/T sensor
    stream = ReferenceStream(task)           # trajectory: horizons on the sim-time grid
    buffer = ReferenceBuffer()               # force_controller: merged horizons, sampled at t
    cycle  = ControlCycle(model, law, ...)   # force_controller: F/T -> F -> law -> torque
    every control period: the horizons due at t (stream.tick) -> buffer;
                          tau = cycle.step(t, q, qd, ft_force, buffer.sample(t));
                          state = world.step_control(tau)   # zero-order hold

The reference goes through the same quaternion conversion as the messages, so a sample at t is
the one the node computes. Used where only the numbers matter (the stability bisections of the
reproduction campaign); the campaign's runs go through the real nodes.

    series = run_scenario(load_params("scenarios/line_stiffness.yaml"),
                          {"force_controller": {"stiffness.k_f": 0.005}})
"""
import copy
from dataclasses import dataclass, fields

import numpy as np
import yaml

from puma_force_control import geometry
from puma_force_control.analysis import RunSeries
from puma_force_control.control import ControlCycle
from puma_force_control.paths import config_dir, config_file
from puma_force_control.reference_buffer import ReferenceBuffer, Waypoint
from puma_force_control.robots import DEFAULT_ROBOT, load_robot
from puma_force_control.rotations import matrix_to_quaternion, quaternion_to_matrix
from puma_force_control.trajectory import (ReferenceStream, StreamSettings, TaskParameters,
                                           task_from_parameters)
from puma_sim.world import ContactParameters, PhysicsDivergence, SensorParameters, SimWorld

NODES = ("puma_sim", "force_controller", "trajectory")
AXES = "xyz"


def flatten(section, prefix="") -> dict:
    """A ros2 params section with nested dicts -> {'inner_loop.wn': 50.0, ...}."""
    out = {}
    for key, value in (section or {}).items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def load_params(scenario) -> dict:
    """A scenario file merged as puma_launch merges it (``merged``)."""
    with open(config_file(scenario), encoding="utf-8") as f:
        return merged(yaml.safe_load(f) or {})


def merged(raw: dict) -> dict:
    """A ros2 params file's content as the nodes see it: per node, the flat parameters; the
    controller's config/controller_<algorithm>.yaml first, the file's values over it."""
    params = {node: flatten((raw.get(node) or {}).get("ros__parameters")) for node in NODES}
    algorithm = params["force_controller"].get("algorithm")
    gains = config_dir() / f"controller_{algorithm}.yaml"
    if algorithm and gains.is_file():
        with open(gains, encoding="utf-8") as f:
            defaults = flatten(((yaml.safe_load(f) or {}).get("force_controller") or {})
                               .get("ros__parameters"))
        params["force_controller"] = {**defaults, **params["force_controller"]}
    return params


def with_overrides(params: dict, overrides: dict) -> dict:
    """A copy of flat ``params`` with {node: {parameter: value}} set."""
    out = copy.deepcopy(params)
    for node, values in (overrides or {}).items():
        out.setdefault(node, {}).update(values)
    return out


def robot_of(params: dict) -> str:
    """The robot a scenario runs (every node's ``robot`` parameter; the thesis PUMA's default)."""
    names = {(params.get(node) or {}).get("robot") for node in NODES} - {None}
    if len(names) > 1:
        raise ValueError(f"the nodes name different robots: {', '.join(sorted(names))}")
    return names.pop() if names else DEFAULT_ROBOT


def placement(model, section: dict) -> geometry.TaskPlacement:
    """The robot's task placement, with the section's own values over it."""
    fields_ = {f.name for f in fields(geometry.TaskPlacement)}
    return geometry.TaskPlacement(**{**{f: getattr(model.task, f) for f in fields_},
                                     **{k: float(v) for k, v in section.items() if k in fields_}})


def task_parameters(trajectory: dict, model=None) -> TaskParameters:
    """The trajectory node's TaskParameters: its section over the robot's task placement."""
    names = {f.name for f in fields(TaskParameters)}
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in trajectory.items()
              if k in names}
    if model is not None:
        place = placement(model, trajectory)
        values.update({f.name: getattr(place, f.name) for f in fields(geometry.TaskPlacement)})
    return TaskParameters(**values)


def stream_settings(trajectory: dict) -> StreamSettings:
    names = {f.name for f in fields(StreamSettings)}
    return StreamSettings(**{k: float(v) for k, v in trajectory.items() if k in names})


def make_world(sim: dict, model) -> SimWorld:
    """The SimWorld puma_sim builds from these parameters (defaults: the node's)."""
    surfaces = geometry.surfaces_for(sim.get("surface", "planar"), placement(model, sim))
    contact = ContactParameters(
        sensor_stiffness=float(sim.get("sensor_stiffness", geometry.SENSOR_STIFFNESS)),
        environment_stiffness=float(sim.get("environment_stiffness",
                                            geometry.ENVIRONMENT_STIFFNESS)),
        damping=float(sim.get("contact_damping", 0.0)),
        friction_coefficient=float(sim.get("friction_coefficient", 0.0)))
    sensor = SensorParameters(noise_std=float(sim.get("ft_noise_std", 0.0)),
                              lowpass_hz=float(sim.get("ft_lowpass_hz", 0.0)),
                              seed=int(sim.get("ft_noise_seed", 0)))
    return SimWorld(model, rate_hz=float(sim.get("rate_hz", 1000.0)),
                    control_period=float(sim.get("control_period", 0.0)) or None,
                    surfaces=surfaces, contact=contact, sensor=sensor,
                    torque_limits=sim.get("torque_limits"),
                    initial_joint_positions=sim.get("initial_joint_positions"))


def make_cycle(controller: dict, model) -> ControlCycle:
    """The ControlCycle force_controller builds from these parameters."""
    from puma_force_control.control import ALGORITHMS
    law_gains = {law: dict(gains) for law, gains in (getattr(model, "gains", None) or {}).items()}
    for name, value in controller.items():
        law, _, key = name.partition(".")
        if law in ALGORITHMS and key:
            law_gains.setdefault(law, {})[key] = value
    return ControlCycle(
        model, controller.get("algorithm", "admittance"), law_gains=law_gains,
        wn=float(controller.get("inner_loop.wn", 50.0)),
        zeta=float(controller.get("inner_loop.zeta", 0.8)),
        error_mapping=controller.get("error_mapping", "ik"),
        tool_inertia_compensation=bool(controller.get("tool_inertia_compensation", True)),
        max_contact_force=float(controller.get("max_contact_force", 100.0)),
        stale_timeout=float(controller.get("stale_timeout", 0.1)), tip_offset=model.tip_offset,
        ft_lowpass_hz=float(controller.get("ft_lowpass_hz", 0.0)))


def selection(controller: dict):
    text = str(controller.get("selected_axes", "")).strip().lower()
    return np.array([1.0 if a in text else 0.0 for a in AXES]) if text else None


def waypoints(points) -> list:
    """The trajectory node's ReferencePoints as the controller's Waypoints, through the same
    rotation -> quaternion -> rotation round trip as the messages."""
    out = []
    for t_ns, p in points:
        q = tuple(float(v) for v in matrix_to_quaternion(p.rotation))
        out.append(Waypoint(t_ns, tuple(float(v) for v in p.position), quaternion_to_matrix(q),
                            p.linear_velocity, p.angular_velocity, p.linear_acceleration,
                            p.angular_acceleration))
    return out


@dataclass
class InprocessRun:
    """A run's series (as ``run_data.load_run`` reads them from a bag) and loop diagnostics."""

    series: RunSeries
    torque: np.ndarray        # (N, 6) commands, N m
    measured_force: np.ndarray  # (N, 3) F from the F/T reading
    ik_failures: int
    restarts: int
    divergences: int          # physics blow-ups, each followed by a reset (as puma_sim does)


def run_scenario(params: dict, overrides: dict = None, duration=None, model=None,
                 labels=None) -> InprocessRun:
    """Run the flat ``params`` (``load_params``) with ``overrides`` for ``duration`` s of sim time
    (default: the trajectory's end); ``model``: the robot model (default: the params' robot)."""
    params = with_overrides(params, overrides)
    sim, controller, trajectory = (params.get(n, {}) for n in NODES)
    model = model or load_robot(robot_of(params))
    task_params = task_parameters(trajectory, model)
    task = task_from_parameters(task_params, model)
    stream = ReferenceStream(task, stream_settings(trajectory))
    buffer = ReferenceBuffer()
    cycle = make_cycle(controller, model)
    axes = selection(controller)
    end = task.end_time if duration is None else float(duration)
    clock_every = max(1, round(float(sim.get("rate_hz", 1000.0))
                               / float(sim.get("clock_rate_hz", 100.0))))
    rows = {k: [] for k in ("t", "tip", "force", "reference", "desired", "torque", "measured",
                            "force_error")}
    world = make_world(sim, model)
    try:
        state = world.state
        next_clock, divergences, max_speed = 0, 0, 0.0
        feed(buffer, stream.tick(0))
        while state.time < end - 0.5 * world.dt:
            if state.step >= next_clock:  # puma_sim's /clock, which ticks the trajectory node
                feed(buffer, stream.tick(round(state.time * 1e9)))
                next_clock = (state.step // clock_every + 1) * clock_every
            # the controller's time is the stamp's: integer nanoseconds (ros_common)
            t = round(state.time * 1e9) * 1e-9
            reference = buffer.sample(t, axes)
            tau = cycle.step(t, state.q, state.qd, state.ft_force, reference)
            rows["t"].append(t)
            rows["tip"].append(state.tip_position)
            rows["force"].append(state.contact_force)
            rows["reference"].append(reference.position)
            rows["desired"].append(reference.force)
            rows["torque"].append(tau)
            rows["measured"].append(cycle.force)
            rows["force_error"].append(cycle.force_error)
            max_speed = max(max_speed, float(np.max(np.abs(state.qd))))
            buffer.prune(t)
            try:
                state = world.step_control(tau)
            except PhysicsDivergence:
                # puma_sim resets the arm in place of the step; the controller sees the jump
                divergences += 1
                state = world.reset(next_step=True)
    finally:
        world.close()
    series = RunSeries(t=np.array(rows["t"]), tip=np.array(rows["tip"]),
                       force=np.array(rows["force"]), reference=np.array(rows["reference"]),
                       desired_force=np.array(rows["desired"]),
                       path_start=task.path_start_time, path_end=task.path_end_time,
                       switch_time=(task_params.switch_time
                                    if task_params.task == "discontinuous_circle" else None),
                       labels=labels or {},
                       extra={"force_error": np.array(rows["force_error"]),
                              "divergences": divergences, "max_joint_speed": max_speed})
    return InprocessRun(series, np.array(rows["torque"]), np.array(rows["measured"]),
                        cycle.inner.failures, cycle.restarts, divergences)


def feed(buffer: ReferenceBuffer, batch):
    """A trajectory batch into the buffer as the controller takes it: wrench samples, then the
    horizon."""
    if batch is None:
        return
    for t_ns, force in batch.forces:
        buffer.add_force(t_ns, tuple(float(v) for v in force))
    buffer.add_trajectory(waypoints(batch.points))
