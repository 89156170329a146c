"""The one parameter schema: specs, checks, composition of scenarios, --help and the README's
tables (ROS-free, plus one real executable per node for --help)."""
import re
import subprocess
from pathlib import Path

import pytest

from puma_force_control.controller_config import controller_parameters
from puma_force_control.parameters import (
    FromRobot,
    ParameterError,
    ParameterSpec,
    resolve,
    wants_help,
)
from puma_force_control.robots import load_robot
from puma_force_control.trajectory_config import TRAJECTORY_PARAMETERS
from puma_sim.config import SIM_PARAMETERS

from ros_helpers import node_command

REPO = Path(__file__).resolve().parent.parent
NODE_SPECS = {"puma_sim": SIM_PARAMETERS, "force_controller": controller_parameters(),
              "trajectory": TRAJECTORY_PARAMETERS}


@pytest.mark.parametrize("spec, value, reason", [
    (ParameterSpec("k", 1.0, "a gain", 0.0, 2.0), 3.0, "3.0 is outside [0, 2]"),
    (ParameterSpec("k", 1.0, "a gain"), "fast", "must be a number"),
    (ParameterSpec("k", 1.0, "a gain"), float("nan"), "must not be NaN"),
    (ParameterSpec("n", 3, "a count", 0, 5), 2.5, "must be an integer"),
    (ParameterSpec("on", True, "a switch"), 1, "must be true or false"),
    (ParameterSpec("mode", "a", "a mode", choices=("a", "b")), "c", "'c' is not one of a, b"),
    (ParameterSpec("q", [0.0, 0.0], "angles", sizes=("dof",)), [1.0], "needs 6 values, got 1"),
    (ParameterSpec("v", [], "axes", 0.0, 1.0, sizes=(0, 3), kind="float_list"), [0.5, 2.0, 0.1],
     "2.0 is outside [0, 1]"),
    (ParameterSpec("v", [], "axes", sizes=(0, 3), kind="float_list"), [1.0, 2.0],
     "needs 0 or 3 values"),
    (ParameterSpec("names", [], "nodes", kind="str_list"), [1], "must be a list of strings"),
])
def test_a_spec_refuses_what_it_does_not_allow_and_says_why(spec, value, reason):
    assert reason in spec.check(spec.coerce(value), dof=6)


def test_a_spec_takes_integers_for_doubles_and_tuples_for_lists():
    assert ParameterSpec("k", 1.0, "").coerce(2) == 2.0
    assert ParameterSpec("q", [0.0], "").coerce((1, 2)) == [1.0, 2.0]
    assert ParameterSpec("v", [], "", kind="float_list").coerce(b"") == []   # rclpy's empty array
    assert ParameterSpec("n", 3, "").coerce(2.0) == 2.0   # not silently truncated...
    assert ParameterSpec("n", 3, "").check(2.0)            # ...but refused


def test_resolve_fills_the_defaults_from_the_robot_and_refuses_unknown_names():
    panda = load_robot("panda")
    config = resolve(SIM_PARAMETERS, {"robot": "panda", "rate_hz": 500}, panda, dof=panda.dof)
    assert config["rate_hz"] == 500.0 and config["wall_x"] == panda.task.wall_x
    assert config["initial_joint_positions"] == list(panda.initial_joint_positions)
    assert len(config["torque_limits"]) == 7
    with pytest.raises(ParameterError, match="unknown parameter"):
        resolve(SIM_PARAMETERS, {"rate": 500.0}, panda, dof=7)
    with pytest.raises(ParameterError, match="initial_joint_positions: needs 7 values, got 6"):
        resolve(SIM_PARAMETERS, {"initial_joint_positions": [0.0] * 6}, panda, dof=7)


@pytest.mark.parametrize("node", NODE_SPECS)
def test_every_parameter_has_a_description_a_type_and_a_valid_default(node):
    puma = load_robot()
    names = set()
    for spec in NODE_SPECS[node]:
        assert spec.description and spec.type, spec.name
        assert spec.name not in names, spec.name
        names.add(spec.name)
        assert spec.check(spec.resolved_default(puma), dof=puma.dof) is None, spec.name
    assert "robot" in names


def test_robot_defaults_are_named_in_the_help_not_guessed():
    spec = next(s for s in SIM_PARAMETERS if s.name == "wall_x")
    assert isinstance(spec.default, FromRobot)
    assert spec.default_text() == "the robot's task.wall_x (model file)"
    assert spec.resolved_default(load_robot("xarm6")) == load_robot("xarm6").task.wall_x


def test_help_is_asked_before_any_ros_arguments_only():
    assert wants_help(["puma_sim", "--help"]) and wants_help(["x", "-h"])
    assert not wants_help(["x", "--ros-args", "-p", "a:=--help"])
    assert not wants_help(["x"])


@pytest.mark.parametrize("executable, node", [
    ("puma_sim", "puma_sim"), ("force_controller", "force_controller"),
    ("hybrid_controller", "force_controller"), ("trajectory", "trajectory")])
def test_each_executable_prints_its_parameters_and_starts_no_node(executable, node, ros_env):
    """`ros2 run puma_force_control trajectory --help` used to start a second /trajectory."""
    done = subprocess.run(node_command(executable) + ["--help"], env=ros_env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: {executable} ")
    for spec in NODE_SPECS[node]:
        assert f"\n  {spec.name} ({spec.type}, default " in done.stdout, spec.name
    assert "[INFO]" not in done.stdout + done.stderr   # no node came up and logged


README_TABLE = re.compile(r"<!-- parameters: (\w+) -->\n((?:(?!<!--).)*?)\n<!-- /parameters -->", re.S)


def test_the_readme_parameter_tables_are_the_specs():
    from puma_force_control.parameters_doc import tables
    in_readme = dict(README_TABLE.findall((REPO / "README.md").read_text()))
    generated = tables()
    assert set(in_readme) == set(generated)
    for name, table in generated.items():
        assert in_readme[name] == table, \
            f"README's {name} table is stale: python -m puma_force_control.parameters_doc --write"
    from puma_force_control.view.config import VIEW_PARAMETERS
    rows = sum(table.count("\n| `") for table in generated.values())
    assert rows == sum(len(specs) for specs in NODE_SPECS.values()) + len(VIEW_PARAMETERS)
