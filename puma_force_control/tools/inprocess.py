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
the one the node computes; every object is built from the nodes' own parameter specs and
builders (puma_sim.config, controller_config, trajectory_config), so a default is the node's.
Lockstep runs through the nodes give the same trajectories (test/test_inprocess_equality.py).

    series = run_scenario(load_params("scenarios/line.yaml", algorithm="stiffness"),
                          {"force_controller": {"stiffness.k_f": 0.005}}).series
"""
import copy
from dataclasses import dataclass, replace

import numpy as np

from puma_force_control import scenario as scenario_file
from puma_force_control.analysis import RunSeries
from puma_force_control.controller_config import (
    controller_parameters,
    make_cycle,
    parse_axes,
    robot_defaults,
)
from puma_force_control.parameters import resolve
from puma_force_control.reference_buffer import ReferenceBuffer, Waypoint
from puma_force_control.robots import DEFAULT_ROBOT, load_robot
from puma_force_control.rotations import matrix_to_quaternion, quaternion_to_matrix
from puma_force_control.trajectory_config import TRAJECTORY_PARAMETERS, make_stream, task_parameters
from puma_sim.config import SIM_PARAMETERS, make_world
from puma_sim.world import PhysicsDivergence

NODES = scenario_file.NODES


def load_params(scenario, algorithm=None, robot=None) -> dict:
    """A scenario file composed as puma_launch composes it (scenario.compose), per node the flat
    parameters it reads."""
    return merged(scenario_file.load(scenario), algorithm, robot)


def merged(raw: dict, algorithm=None, robot=None) -> dict:
    """A ros2 params file's content as the nodes see it: per node, the flat parameters (the
    law's defaults, the ``/**`` values the node declares, its own section)."""
    return scenario_file.node_parameters(scenario_file.compose(raw, algorithm, robot))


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


SPECS = {"puma_sim": SIM_PARAMETERS, "force_controller": controller_parameters(),
         "trajectory": TRAJECTORY_PARAMETERS}
STANDARD_PARAMETERS = scenario_file.STANDARD_PARAMETERS


def node_config(node: str, section: dict, model) -> dict:
    """Every parameter of ``node`` as it declares them: the section's values over the robot's
    defaults over the specs' (parameters.resolve: checked, unknown names refused)."""
    specs = SPECS[node]
    defaults = {spec.name: spec.resolved_default(model) for spec in specs
                if spec.name != "robot"}
    if node == "force_controller":
        defaults.update(robot_defaults(model))
    values = {**defaults, "robot": model.name,
              **{k: v for k, v in section.items() if k not in STANDARD_PARAMETERS}}
    return resolve(specs, values, model, dof=model.dof)


def node_configs(params: dict, model=None):
    """(model, {node: full config}) of flat ``params`` (``load_params``)."""
    model = model or load_robot(robot_of(params))
    return model, {node: node_config(node, params.get(node, {}), model) for node in NODES}


def task_of(params: dict, model=None):
    """(model, TaskParameters, Task) of flat ``params``: what the trajectory node streams."""
    model, configs = node_configs(params, model)
    stream = make_stream(configs["trajectory"], model)
    return model, task_parameters(configs["trajectory"]), stream.task


def selection(controller: dict):
    return parse_axes(str(controller.get("selected_axes", "")))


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
    torque: np.ndarray        # (N, dof) commands, N m
    measured_force: np.ndarray  # (N, 3) F from the F/T reading
    ik_failures: int
    restarts: int
    divergences: int          # physics blow-ups, each followed by a reset (as puma_sim does)
    non_finite_outputs: int = 0   # cycles whose law gave NaN/inf (the gravity hold went out)


def run_scenario(params: dict, overrides: dict = None, duration=None, model=None,
                 labels=None, force_scale=None) -> InprocessRun:
    """Run the flat ``params`` (``load_params``) with ``overrides`` for ``duration`` s of sim time
    (default: the trajectory's end); ``model``: the robot model (default: the params' robot);
    ``force_scale(t)``: a factor on the desired force the controller gets (set-point changes the
    tasks do not have, e.g. 15 -> 200 -> 5 N)."""
    params = with_overrides(params, overrides)
    model, configs = node_configs(params, model)
    sim, controller, trajectory = (configs[n] for n in NODES)
    stream = make_stream(trajectory, model)
    task, task_params = stream.task, task_parameters(trajectory)
    buffer = ReferenceBuffer()
    cycle = make_cycle(controller, model)
    axes = selection(controller)
    end = task.end_time if duration is None else float(duration)
    clock_every = max(1, round(sim["rate_hz"] / sim["clock_rate_hz"]))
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
            if force_scale is not None:
                reference = replace(reference, force=reference.force * force_scale(t))
            tau = cycle.step(t, state.q, state.qd, state.ft_force, reference)
            rows["t"].append(t)
            rows["tip"].append(state.tip_position)
            rows["force"].append(state.contact_force)
            rows["reference"].append(reference.position)
            rows["desired"].append(reference.force)
            rows["torque"].append(tau)
            rows["measured"].append(cycle.force)
            rows["force_error"].append(cycle.force_error)
            max_speed = max(max_speed, max(map(abs, state.qd.tolist())))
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
                              "divergences": divergences, "max_joint_speed": max_speed,
                              "backoffs": cycle.backoffs})
    return InprocessRun(series, np.array(rows["torque"]), np.array(rows["measured"]),
                        cycle.inner.failures, cycle.restarts, divergences,
                        cycle.non_finite_outputs)


def feed(buffer: ReferenceBuffer, batch):
    """A trajectory batch into the buffer as the controller takes it: wrench samples, then the
    horizon."""
    if batch is None:
        return
    for t_ns, force in batch.forces:
        buffer.add_force(t_ns, tuple(float(v) for v in force))
    for points in batch.horizons():
        buffer.add_trajectory(waypoints(points))
