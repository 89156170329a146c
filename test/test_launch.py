"""puma_launch: scenario files, process management (stand-in nodes) and a real short run."""
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

from puma_force_control.paths import config_dir
from puma_force_control.tools import launch
from puma_force_control.trajectory import TASKS, TaskParameters, build_task
from ros_helpers import node_command, start_process, stop_process

REPO = Path(__file__).resolve().parent.parent
ALGORITHMS = ("stiffness", "impedance", "admittance", "hybrid", "hybrid_impedance",
              "explicit_force", "implicit_force")
REAL_NODES = (REPO / "puma_sim" / "node.py", REPO / "puma_force_control" / "nodes" /
              "force_controller.py")

SLEEPER = "import time\nprint('ready', flush=True)\ntime.sleep(60)\n"
# Leaves a grandchild that ignores SIGINT and SIGTERM: only SIGKILL of the group stops it.
PARENT = """import subprocess, sys, time
code = "import signal, time; [signal.signal(s, signal.SIG_IGN) for s in (2, 15)]; time.sleep(60)"
child = subprocess.Popen([sys.executable, "-c", code])
print(f"grandchild {child.pid}", flush=True)
time.sleep(60)
"""
# A simulator stand-in: /clock at wall-clock rate, nothing else.
CLOCK = """import time, rclpy
from rosgraph_msgs.msg import Clock
from puma_force_control.ros_common import seconds_to_stamp
rclpy.init()
publisher = rclpy.create_node("puma_sim").create_publisher(Clock, "/clock", 10)
step = 0
try:
    while True:
        publisher.publish(Clock(clock=seconds_to_stamp(step * 0.01)))
        step += 1
        time.sleep(0.01)
except KeyboardInterrupt:
    pass
"""
SHORT_TRAJECTORY = node_command("trajectory", "-p", "approach_time:=0.2", "-p", "line_length:=0.02",
                                "-p", "duration:=0.5")
DRIVER = """import json, sys
from puma_force_control.tools import launch
commands = [launch.NodeCommand(name, argv) for name, argv in json.loads(sys.argv[1])]
sys.exit(launch.run(commands, grace=0.5, timeout=float(sys.argv[2]) or None))
"""


def process_states():
    """{pid: (state, process group)} of every process (/proc scan; no psutil)."""
    states = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        states[int(stat.parent.name)] = (fields[0], int(fields[2]))
    return states


def live_pids_in_group(pgid):
    """Processes of a group that are not zombies."""
    return [pid for pid, (state, group) in process_states().items()
            if group == pgid and state != "Z"]


def started_pids(output):
    return {name: int(pid) for name, pid in re.findall(r"started (\w+) \(pid (\d+)\)", output)}


def output_of(proc):
    return "".join(proc.output_lines)


def wait_for_text(proc, pattern, timeout=15.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if re.search(pattern, output_of(proc)):
            return True
        time.sleep(0.05)
    return False


def start_stand_in_launcher(tmp_path, env, nodes, timeout=0.0):
    """The launcher's run() on nodes {name: python source or argv}."""
    commands = []
    for name, node in nodes.items():
        if isinstance(node, str):
            script = tmp_path / f"{name}.py"
            script.write_text(node)
            node = [sys.executable, str(script)]
        commands.append((name, node))
    return start_process([sys.executable, "-c", DRIVER, json.dumps(commands), str(timeout)], env,
                         name="puma_launch")


def assert_nothing_left(output):
    groups = started_pids(output).values()
    assert groups, output
    for pgid in groups:
        assert live_pids_in_group(pgid) == [], f"group {pgid} still running\n{output}"


# --- scenario files --------------------------------------------------------------------------

@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_scenario_file_is_a_params_file_for_its_task_and_algorithm(task, algorithm):
    path = config_dir() / "scenarios" / f"{task}_{algorithm}.yaml"
    sections = yaml.safe_load(path.read_text())
    params = {name: section["ros__parameters"] for name, section in sections.items()}
    assert set(params) == set(launch.NODES)
    assert params["force_controller"]["algorithm"] == algorithm
    assert params["puma_sim"]["surface"] == ("discontinuous" if task == "discontinuous_circle"
                                             else "planar")
    trajectory = TaskParameters(**params["trajectory"])
    assert trajectory.task == task
    end = build_task(trajectory, [0.45, 0.0, 0.0], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]).end_time
    assert params["puma_sim"]["duration"] > end


def test_commands_pass_the_scenario_as_params_file(tmp_path):
    scenario = config_dir() / "scenarios" / "line_admittance.yaml"
    commands = launch.scenario_commands(scenario, record_dir=tmp_path / "bag")
    assert [c.name for c in commands] == ["recorder", "puma_sim", "force_controller", "trajectory"]
    assert commands[0].argv[1:] == ["bag", "record", "-o", str(tmp_path / "bag"), "--all",
                                    "--node-name", "recorder", "--ready-for", "puma_sim"]
    for command in commands[1:]:
        assert Path(command.argv[0]).name == command.name
        assert command.argv[1] == "--ros-args"
        assert command.argv[-2:] == ["--params-file", str(scenario)]
    controller = commands[2].argv   # the law's gains first, so that the scenario overrides them
    assert controller[2:4] == ["--params-file", str(config_dir() / "controller_admittance.yaml")]


def test_rejects_a_scenario_without_a_node_section(tmp_path):
    scenario = tmp_path / "broken.yaml"
    scenario.write_text("puma_sim:\n  ros__parameters: {mode: lockstep}\n")
    with pytest.raises(ValueError, match="force_controller, trajectory"):
        launch.scenario_commands(scenario)


GOOD_SECTIONS = {name: {"ros__parameters": {}} for name in launch.NODES}


@pytest.mark.parametrize("name, section, message", [
    ("puma_simm", {"ros__parameters": {}}, "section 'puma_simm' names no node of a scenario "
                                           "(did you mean puma_sim?)"),
    ("controller", {"ros__parameters": {}}, "section 'controller' names no node"),
    ("trajectory", 5, "section 'trajectory' must be a mapping with ros__parameters (a mapping "
                      "of parameters), got 5"),
    ("force_controller", None, "section 'force_controller' must be a mapping with "
                               "ros__parameters (a mapping of parameters), got null"),
    ("puma_sim", {"ros__parameters": None}, "section 'puma_sim' must be a mapping"),
    ("puma_sim", {"mode": "lockstep"}, "section 'puma_sim' must be a mapping"),
])
def test_rejects_a_misspelled_unknown_scalar_or_null_section_naming_it(name, section, message):
    """On main a misspelled section was ignored and a scalar or null one gave every node an
    RCLError traceback."""
    with pytest.raises(ValueError) as refused:
        launch.check_sections({**GOOD_SECTIONS, name: section}, "s.yaml")
    assert message in str(refused.value)
    launch.check_sections({**GOOD_SECTIONS, "/**": {"ros__parameters": {"use_sim_time": False}},
                           "/puma_sim": {"ros__parameters": {}}}, "s.yaml")  # both valid


def test_puma_launch_refuses_a_bad_section_before_starting_anything(tmp_path, ros_env):
    scenario = tmp_path / "typo.yaml"
    scenario.write_text(yaml.safe_dump({**GOOD_SECTIONS, "trajectroy": {"ros__parameters": {}}}))
    proc = start_process(node_command("puma_launch") + [str(scenario)], ros_env)
    proc.wait(30)
    code, output = stop_process(proc)
    assert code == 1
    assert "section 'trajectroy' names no node of a scenario (did you mean trajectory?)" in output
    assert "started" not in output


# --- process management: stand-ins for the nodes of other engineers ---------------------------

def test_stops_every_process_when_the_task_is_done(tmp_path, ros_env):
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "puma_sim": CLOCK, "force_controller": PARENT, "trajectory": SHORT_TRAJECTORY})
    proc.wait(30)
    code, output = stop_process(proc)
    assert code == 0, output
    assert "[trajectory] [INFO]" in output and "task done at 0.500 s" in output
    assert "[puma_launch] task done" in output
    grandchild = int(re.search(r"^\[force_controller\] grandchild (\d+)$", output, re.M).group(1))
    # the grandchild ignored SIGINT (on a loaded machine another node may be slow to exit too)
    escalated = re.search(r"\[puma_launch\] ([\w, ]+) still running: SIGTERM", output)
    assert escalated and "force_controller" in escalated.group(1).split(", "), output
    assert process_states().get(grandchild, ("Z",))[0] == "Z"
    assert_nothing_left(output)


def test_a_dead_node_stops_the_rest_and_is_named(tmp_path, ros_env):
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "puma_sim": SLEEPER, "force_controller": SLEEPER, "trajectory": SLEEPER})
    assert wait_for_text(proc, r"(?m)^\[trajectory\] ready$"), output_of(proc)
    os.kill(started_pids(output_of(proc))["force_controller"], signal.SIGKILL)
    proc.wait(15)
    code, output = stop_process(proc)
    assert code == 1
    assert "node force_controller died (exit code -9)" in output
    assert_nothing_left(output)


def test_ctrl_c_stops_everything(tmp_path, ros_env):
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "puma_sim": PARENT, "force_controller": SLEEPER, "trajectory": SLEEPER})
    assert wait_for_text(proc, r"(?m)^\[trajectory\] ready$"), output_of(proc)
    os.kill(proc.pid, signal.SIGINT)
    proc.wait(15)
    code, output = stop_process(proc)
    assert code == 128 + signal.SIGINT, output
    assert "interrupted by SIGINT" in output
    assert_nothing_left(output)


def test_timeout_stops_everything(tmp_path, ros_env):
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "puma_sim": SLEEPER, "force_controller": SLEEPER, "trajectory": SLEEPER}, timeout=1.0)
    proc.wait(15)
    code, output = stop_process(proc)
    assert code == launch.EXIT_TIMEOUT and "timed out after 1.0 s" in output, output
    assert_nothing_left(output)


# --- the real nodes ---------------------------------------------------------------------------

needs_real_nodes = pytest.mark.skipif(
    not all(p.exists() for p in REAL_NODES), reason="puma_sim or force_controller not written yet")


def short_line_scenario(tmp_path):
    sections = yaml.safe_load((config_dir() / "scenarios" / "line_admittance.yaml").read_text())
    sections["trajectory"]["ros__parameters"].update(
        approach_time=0.3, line_length=0.03, speed=0.1, duration=1.0)
    sections["puma_sim"]["ros__parameters"]["duration"] = 2.0
    path = tmp_path / "short_line.yaml"
    path.write_text(yaml.safe_dump(sections))
    return path


@needs_real_nodes
def test_short_line_task_end_to_end(tmp_path, ros_env):
    proc = start_process(node_command("puma_launch") + [str(short_line_scenario(tmp_path)),
                                                        "--timeout", "45"], ros_env)
    proc.wait(60)
    code, output = stop_process(proc)
    assert code == 0, output
    assert "[trajectory]" in output and "task done" in output
    assert_nothing_left(output)


@needs_real_nodes
def test_killing_a_real_node_is_reported(tmp_path, ros_env):
    proc = start_process(node_command("puma_launch") + [str(short_line_scenario(tmp_path)),
                                                        "--timeout", "45"], ros_env)
    assert wait_for_text(proc, r"started trajectory \(pid"), output_of(proc)
    os.kill(started_pids(output_of(proc))["force_controller"], signal.SIGKILL)
    proc.wait(30)
    code, output = stop_process(proc)
    assert code == 1 and "node force_controller died (exit code -9)" in output, output
    assert_nothing_left(output)
