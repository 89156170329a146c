"""The closed loop without DDS: the controller's core wired directly to SimWorld.

One step runs ``control.ControlCycle.step``, the very code force_controller runs for each joint
state it answers (inner.observe -> ToolCompensation: tool centre-of-mass acceleration and F from
the F/T reading -> Measurement -> the law; restart, discontinuity and over-force handling), minus
ROS and the ReferenceBuffer, whose streamed horizons are replaced by sampling the Task directly:

    reference = Reference(task.sample(t), task.force(t))
    tau       = cycle.step(t, q, qd, state.ft_force, reference)
    state     = world.step(tau)

    from benchmarks.inprocess import run_inprocess, scenario_setup
    setup = scenario_setup("scenarios/circle_admittance.yaml")
    sim_s, wall_s, samples = run_inprocess(setup.task_params, setup.algorithm, setup.gains,
                                           setup.duration, setup.surface, inner=setup.inner)

``python benchmarks/inprocess.py [SCENARIO]`` runs one scenario and prints the real-time factor
and the steady contact force.
"""
import argparse
import json
import sys
import time
from dataclasses import dataclass

import numpy as np
import yaml

from puma_force_control import geometry
from puma_force_control.control import ControlCycle, Reference
from puma_force_control.paths import config_dir, config_file
from puma_force_control.robot import PumaModel
from puma_force_control.tools.inprocess import flatten, task_parameters
from puma_force_control.trajectory import TaskParameters, task_from_parameters
from puma_sim.world import SimWorld

DEFAULT_SCENARIO = "scenarios/circle_admittance.yaml"


def node_parameters(params: dict, node: str) -> dict:
    return flatten((params.get(node) or {}).get("ros__parameters") or {})


@dataclass
class Setup:
    """What the three nodes of a scenario would run with."""

    task_params: TaskParameters
    algorithm: str
    gains: dict            # the law's gains (without the "<law>." prefix)
    inner: dict            # wn, zeta, error_mapping
    surface: str
    duration: float        # s: the trajectory's end (the launcher stops the run on done)


def scenario_setup(scenario=DEFAULT_SCENARIO, params: dict = None) -> Setup:
    """A scenario's task, law, gains and surface, merged as puma_launch merges them (the law's
    config/controller_<law>.yaml first, the scenario's own values over it)."""
    if params is None:
        with open(config_file(scenario), encoding="utf-8") as f:
            params = yaml.safe_load(f)
    controller = node_parameters(params, "force_controller")
    algorithm = controller.get("algorithm", "admittance")
    defaults = config_dir() / f"controller_{algorithm}.yaml"
    if defaults.is_file():
        with open(defaults, encoding="utf-8") as f:
            controller = {**node_parameters(yaml.safe_load(f), "force_controller"), **controller}
    prefix = algorithm + "."
    gains = {k[len(prefix):]: v for k, v in controller.items() if k.startswith(prefix)}
    inner = {"wn": float(controller.get("inner_loop.wn", 50.0)),
             "zeta": float(controller.get("inner_loop.zeta", 0.8)),
             "error_mapping": controller.get("error_mapping", "ik")}
    sim = node_parameters(params, "puma_sim")
    task_params = task_parameters(node_parameters(params, "trajectory"))
    task = task_from_parameters(task_params)
    return Setup(task_params, algorithm, gains, inner, sim.get("surface", "planar"),
                 task.end_time)


def reference_at(task, t, selection=None) -> Reference:
    point = task.sample(t)
    return Reference(point.position, point.rotation, point.linear_velocity,
                     point.linear_acceleration, point.angular_velocity,
                     point.angular_acceleration, task.force(t), selection)


def run_inprocess(task_params: TaskParameters, algorithm="admittance", gains=None, duration=None,
                  surface="planar", *, inner=None, rate_hz=1000.0, inertia_compensation=True,
                  model=None):
    """Run the closed loop for ``duration`` s of sim time (default: the task's end).

    ``inner``: wn, zeta, error_mapping of the joint loop (default 50, 0.8, ik). Returns
    (sim_seconds, wall_seconds, samples): the wall time covers the loop only (not the set-up of
    the world and the model); ``samples`` holds per-step arrays ``t`` (s), ``force``
    (ground-truth F, world, N), ``measured_force`` (F from the F/T reading, N), ``tip`` (m),
    ``reference_force`` (N), ``torque`` (N m), and ``setup_seconds``, ``ik_failures``,
    ``restarts``.
    """
    setup_start = time.perf_counter()
    task = task_from_parameters(task_params)
    duration = task.end_time if duration is None else float(duration)
    cycle = ControlCycle(model or PumaModel(), algorithm, gains, **(inner or {}),
                         tool_inertia_compensation=inertia_compensation)
    world = SimWorld(rate_hz=rate_hz, surfaces=geometry.surfaces_for(surface),
                     initial_joint_positions=task_params.initial_joint_positions)
    steps = int(round(duration * rate_hz))
    t_out = np.empty(steps)
    force = np.empty((steps, 3))
    measured = np.empty((steps, 3))
    tip = np.empty((steps, 3))
    reference_force = np.empty((steps, 3))
    torque = np.empty((steps, 6))
    setup_seconds = time.perf_counter() - setup_start
    try:
        state = world.state
        start = time.perf_counter()
        for k in range(steps):
            t = state.time
            reference = reference_at(task, t)
            tau = cycle.step(t, state.q, state.qd, state.ft_force, reference)
            t_out[k] = t
            force[k] = state.contact_force
            measured[k] = cycle.force
            tip[k] = state.tip_position
            reference_force[k] = reference.force
            torque[k] = tau
            state = world.step(tau)
        wall = time.perf_counter() - start
    finally:
        world.close()
    samples = {"t": t_out, "force": force, "measured_force": measured, "tip": tip,
               "reference_force": reference_force, "torque": torque,
               "setup_seconds": setup_seconds, "ik_failures": cycle.inner.failures,
               "restarts": cycle.restarts}
    return steps / rate_hz, wall, samples


def steady_force(task_params: TaskParameters, samples, axis=0, settle=1.0) -> dict:
    """Mean, std, min, max of F along ``axis`` on the path, from ``settle`` s after the approach
    to the path's end (the part of the run a force law is judged on)."""
    task = task_from_parameters(task_params)
    t = samples["t"]
    window = (t >= task_params.approach_time + settle) & (t <= task.path_end_time)
    f = samples["force"][window, axis]
    if not f.size:
        return {}
    return {"mean_N": float(f.mean()), "std_N": float(f.std()), "min_N": float(f.min()),
            "max_N": float(f.max()), "from_s": float(task_params.approach_time + settle),
            "to_s": float(task.path_end_time)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO)
    args = parser.parse_args(argv)
    setup = scenario_setup(args.scenario)
    sim, wall, samples = run_inprocess(setup.task_params, setup.algorithm, setup.gains,
                                       setup.duration, setup.surface, inner=setup.inner)
    print(json.dumps({"scenario": args.scenario, "sim_seconds": sim, "wall_seconds": wall,
                      "real_time_factor": sim / wall, "setup_seconds": samples["setup_seconds"],
                      "steady_force": steady_force(setup.task_params, samples)}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
