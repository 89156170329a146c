"""puma_launch: scenario files, process management (stand-in nodes) and a real short run."""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from puma_force_control.control import ALGORITHMS
from puma_force_control.paths import config_dir
from puma_force_control.tools import launch
from puma_force_control.trajectory import TASKS

from ros_helpers import node_command, start_process, stop_process

REPO = Path(__file__).resolve().parent.parent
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
sys.exit(launch.run(commands, grace=0.5, timeout=float(sys.argv[2]) or None,
                    **json.loads(sys.argv[3])))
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


def start_stand_in_launcher(tmp_path, env, nodes, timeout=0.0, **run_options):
    """The launcher's run() on nodes {name: python source or argv}."""
    commands = []
    for name, node in nodes.items():
        if isinstance(node, str):
            script = tmp_path / f"{name}.py"
            script.write_text(node)
            node = [sys.executable, str(script)]
        commands.append((name, node))
    return start_process([sys.executable, "-c", DRIVER, json.dumps(commands), str(timeout),
                          json.dumps(run_options)], env, name="puma_launch")


def assert_nothing_left(output):
    groups = started_pids(output).values()
    assert groups, output
    for pgid in groups:
        assert live_pids_in_group(pgid) == [], f"group {pgid} still running\n{output}"


# --- scenario files --------------------------------------------------------------------------

@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_task_scenario_composes_for_every_law(task, algorithm):
    from puma_force_control.scenario import compose, load
    from puma_force_control.tools.inprocess import merged, task_of
    raw = load(f"scenarios/{task}.yaml")
    composed = compose(raw, algorithm)
    params = {name: section["ros__parameters"] for name, section in composed.items()}
    assert set(params) == set(launch.NODES)
    assert params["force_controller"]["algorithm"] == algorithm
    assert params["puma_sim"]["surface"] == ("discontinuous" if task == "discontinuous_circle"
                                             else "planar")
    # the law's trajectory settings: the path 5 mm behind the wall, on it for implicit force
    assert params["trajectory"]["surface_offset"] == (0.0 if algorithm == "implicit_force"
                                                      else 0.005)
    _, trajectory, task_ = task_of(merged(composed))
    assert trajectory.task == task
    assert params["puma_sim"]["duration"] > task_.end_time
    if algorithm == "admittance":   # the default law
        assert compose(raw) == composed


def test_compose_puts_the_robot_in_the_wildcard_and_refuses_unknown_parameters():
    from puma_force_control.scenario import compose, load
    raw = load("scenarios/circle.yaml")
    raw["trajectory"]["ros__parameters"]["robot"] = "panda"
    composed = compose(raw, "hybrid", "xarm6")
    assert composed["/**"]["ros__parameters"]["robot"] == "xarm6"
    assert "robot" not in composed["trajectory"]["ros__parameters"]   # it would beat /**
    raw["puma_sim"]["ros__parameters"]["enviroment_stiffness"] = 1e4
    with pytest.raises(ValueError, match="puma_sim has no parameter 'enviroment_stiffness' "
                                         r"\(did you mean environment_stiffness\?\)"):
        compose(raw)


def test_commands_pass_the_composed_file_to_every_node(tmp_path):
    scenario = config_dir() / "scenarios" / "line.yaml"
    params_file = launch.compose_file(scenario, tmp_path, "hybrid", "xarm6")
    commands = launch.scenario_commands(params_file, record_dir=tmp_path / "bag")
    assert [c.name for c in commands] == ["recorder", "puma_sim", "force_controller", "trajectory"]
    assert commands[0].argv[1:] == ["bag", "record", "-o", str(tmp_path / "bag"), "--all",
                                    "--node-name", "recorder", "--ready-for", "puma_sim",
                                    "--ready-for", "force_controller", "--ready-for", "trajectory",
                                    "--ros-args", "--params-file", str(params_file)]
    for command in commands[1:]:
        assert Path(command.argv[0]).name == command.name
        assert command.argv[1:] == ["--ros-args", "--params-file", str(params_file)]
    composed = yaml.safe_load(params_file.read_text())
    assert composed["force_controller"]["ros__parameters"]["algorithm"] == "hybrid"
    assert composed["force_controller"]["ros__parameters"]["hybrid.kp"] == 10.0  # the law's
    assert composed["/**"]["ros__parameters"]["robot"] == "xarm6"


def test_rejects_a_scenario_without_a_node_section(tmp_path):
    scenario = tmp_path / "broken.yaml"
    scenario.write_text("puma_sim:\n  ros__parameters: {mode: lockstep}\n")
    with pytest.raises(ValueError, match="force_controller, trajectory"):
        launch.compose_file(scenario, tmp_path)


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


def test_a_run_whose_force_passed_the_sims_bound_exits_3(tmp_path, ros_env):
    """Issue 19 HIGH 4: the sim's exit statistics say the contact force passed its
    max_contact_force: the launcher ends the run non-zero, recorded or not."""
    clock_with_statistics = CLOCK.replace("except KeyboardInterrupt:\n    pass", (
        "except KeyboardInterrupt:\n    print('[INFO] [puma_sim.exit]: statistics: mode lockstep, "
        "steps 500, force_bound_exceeded_steps 7, peak_contact_force 243.5, resets 0', "
        "flush=True)"))
    assert clock_with_statistics != CLOCK
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "puma_sim": clock_with_statistics, "force_controller": SLEEPER,
        "trajectory": SHORT_TRAJECTORY})
    proc.wait(30)
    code, output = stop_process(proc)
    assert "task done at 0.500 s" in output
    assert code == launch.EXIT_RESULT, output
    assert "the contact force passed the sim's max_contact_force for 7 steps (peak 243.5 N)" in output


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
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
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
    # every run ends with its result, without --record too (from a bag in its temporary folder)
    assert re.search(r"result: steady force [-0-9.e]+ N .*contact losses.*peak", output), output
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


@needs_real_nodes
@pytest.mark.parametrize("robot, algorithm", [("xarm6", "admittance"), ("panda", "hybrid")])
def test_another_robot_presses_15_n_through_the_real_nodes(tmp_path, ros_env, robot, algorithm):
    """puma_launch SCENARIO --robot R --algorithm LAW: the sim, the controller and the trajectory
    node all run the robot of its model file (its joints, placement and gains), recorded."""
    from puma_force_control.tools.experiment import task_timeline
    from puma_force_control.tools.run_data import load_run
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    sections["trajectory"]["ros__parameters"]["duration"] = 4.0
    sections["puma_sim"]["ros__parameters"]["duration"] = 4.5
    scenario, bag = tmp_path / "line.yaml", tmp_path / "bag"
    scenario.write_text(yaml.safe_dump(sections))
    proc = start_process(node_command("puma_launch") + [
        str(scenario), "--robot", robot, "--algorithm", algorithm, "--record", str(bag),
        "--timeout", "90"], ros_env)
    proc.wait(120)
    code, output = stop_process(proc)
    assert code == 0, output[-3000:]
    assert f"force_controller ready: robot {robot}, algorithm {algorithm}" in output
    from puma_force_control.scenario import compose
    composed = compose(sections, algorithm, robot)
    path_start, path_end, switch, end = task_timeline(composed)
    run = load_run(bag, path_start, path_end, switch, end_time=end)
    tail = run.force[run.t > end - 0.5, 0]
    # (the controller matches the sim's joint states by the robot's joint names: with other
    # names it would drop them, and nothing would press)
    assert np.abs(tail - 15.0).max() < 1.0, f"{tail.min():.2f} .. {tail.max():.2f} N"


@needs_real_nodes
def test_composed_nodes_stay_visible_and_swap_the_law_at_runtime(tmp_path, ros_env):
    """puma_launch --compose: one puma_container process holds puma_sim, force_controller and
    trajectory; outside tools see the three nodes and their parameters, and a law swap from
    outside takes effect (~/active_algorithm follows). The run lasts until the test stops it
    (a real-time task of 600 s): on a loaded machine each CLI call may take tens of seconds, and
    a task that ended first would leave nothing to ask."""
    from tool_nodes import run_cli
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    sections["puma_sim"]["ros__parameters"].update(mode="realtime", duration=600.0)
    sections["trajectory"]["ros__parameters"]["duration"] = 600.0
    scenario = tmp_path / "realtime_line.yaml"
    scenario.write_text(yaml.safe_dump(sections))
    proc = start_process(node_command("puma_launch") + [str(scenario), "--compose",
                                                        "--timeout", "900"], ros_env)
    cli = 180.0   # s: one CLI process (start-up, discovery, answer) beside busy processes
    try:
        deadline = time.monotonic() + 300.0
        nodes = ""
        while time.monotonic() < deadline and not all(
                n in nodes for n in ("/puma_sim", "/force_controller", "/trajectory")):
            nodes = run_cli(["node", "list"], ros_env, timeout=cli).stdout
        assert all(n in nodes for n in ("/puma_sim", "/force_controller", "/trajectory")), nodes
        swapped = run_cli(["param", "set", "/force_controller", "algorithm", "hybrid"], ros_env,
                          timeout=cli)
        assert swapped.returncode == 0, swapped.stderr
        # the swap takes effect at the controller's next cycle, and the latched topic says the
        # old law until then: read it until it follows (a loaded machine may take seconds)
        deadline = time.monotonic() + 300.0
        echo = run_cli(["topic", "echo", "--once", "/force_controller/active_algorithm"], ros_env,
                       timeout=cli)
        while "hybrid" not in echo.stdout and time.monotonic() < deadline:
            time.sleep(0.5)
            echo = run_cli(["topic", "echo", "--once", "/force_controller/active_algorithm"],
                           ros_env, timeout=cli)
        assert "hybrid" in echo.stdout, echo.stdout + echo.stderr
    finally:
        code, output = stop_process(proc, timeout=60.0)
    assert "started puma_container" in output and "started puma_sim" not in output
    assert code == 128 + signal.SIGINT, output[-2000:]
    assert_nothing_left(output)


# A node slow to stop: it takes SIGINT and SIGTERM, and exits 1.5 s after the first.
SLOW_TO_STOP = """import signal, sys, time
stop = []
for s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(s, lambda *_: stop.append(time.monotonic()))
print('ready', flush=True)
while not stop or time.monotonic() - stop[0] < 1.5:
    time.sleep(0.02)
sys.exit(0)
"""


@pytest.mark.parametrize("own_grace, killed", [(None, True), (5.0, False)])
def test_a_node_with_its_own_grace_is_given_that_long_to_stop(own_grace, killed):
    """The recorder's case (RECORDER_GRACE): a node that needs longer than --grace to write and
    close its files is not killed before its own grace has passed."""
    with open(os.devnull, "w") as devnull:
        output = launch.Output(devnull)
        child = launch.Child(launch.NodeCommand("slow", [sys.executable, "-c", SLOW_TO_STOP],
                                                grace=own_grace), dict(os.environ), output)
        time.sleep(0.5)   # its handlers are set
        launch.stop_all([child], 0.3, output)
    assert child.killed is killed
    assert child.exit_code() == (-signal.SIGKILL if killed else 0)


def test_a_bag_its_recorder_did_not_close_is_rebuilt(tmp_path, capsys):
    from rosbags.rosbag2 import Reader

    from view_bags import write_bag

    write_bag(tmp_path / "bag", seconds=2.0)
    (tmp_path / "bag" / "metadata.yaml").unlink()   # what a SIGKILL leaves (no index either)
    launch.recover_bag(tmp_path / "bag")
    assert "the recorder did not close" in capsys.readouterr().out
    with Reader(tmp_path / "bag") as reader:
        assert sum(1 for _ in reader.messages()) == 100 * 3 + 10
    launch.recover_bag(tmp_path / "bag")   # a closed bag is left alone
    assert capsys.readouterr().out == ""


def test_a_task_and_law_name_means_the_tasks_scenario_with_that_law(tmp_path, monkeypatch):
    from puma_force_control.scenario import task_and_law

    assert task_and_law("scenarios/circle_admittance.yaml") == ("scenarios/circle.yaml",
                                                                "admittance")
    assert task_and_law("scenarios/discontinuous_circle_hybrid_impedance.yaml") == (
        "scenarios/discontinuous_circle.yaml", "hybrid_impedance")
    assert task_and_law("scenarios/circle_magic.yaml") is None
    assert task_and_law("scenarios/circle.yaml") is None
    monkeypatch.chdir(tmp_path)   # no config/ here: the installed share's files
    path, origin, law = launch.find_scenario("scenarios/line_stiffness.yaml", None)
    assert (path.name, law) == ("line.yaml", "stiffness") and "--algorithm stiffness" in origin
    assert launch.find_scenario("scenarios/line_stiffness.yaml", "stiffness")[2] == "stiffness"
    with pytest.raises(ValueError, match="names the law stiffness, --algorithm hybrid"):
        launch.find_scenario("scenarios/line_stiffness.yaml", "hybrid")
    with pytest.raises(FileNotFoundError, match="no config file 'scenarios/line_magic.yaml'"):
        launch.find_scenario("scenarios/line_magic.yaml", None)


def test_a_huge_scenario_is_refused_quickly_by_the_launcher_and_the_node(tmp_path, ros_env):
    """Issue 19 MED 9: a 12 MB scenario (800 000 names in lockstep_wait_for) hung silently: the
    launcher refuses the file by its size, the node the list by its length, each naming the
    limit."""
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    names = [f"n{k:06d}" for k in range(800_000)]
    listed = "".join(f"      - {name}\n" for name in names)   # YAML by hand: PyYAML takes a minute
    del sections["puma_sim"]["ros__parameters"]["lockstep_wait_for"]
    huge = tmp_path / "huge.yaml"
    huge.write_text(yaml.safe_dump(sections, sort_keys=False).replace(   # puma_sim first
        "  ros__parameters:\n", "  ros__parameters:\n    lockstep_wait_for:\n" + listed, 1))
    assert huge.stat().st_size > 10_000_000
    launched = start_process(node_command("puma_launch") + [str(huge)], ros_env)
    launched.wait(120)
    code, output = stop_process(launched)
    assert code == 1 and "the limit of a scenario file is 1048576" in output, output[-500:]
    params = tmp_path / "params.yaml"
    params.write_text("puma_sim:\n  ros__parameters:\n    mode: lockstep\n"
                      "    lockstep_wait_for:\n" + listed)
    sim = start_process(node_command("puma_sim", "--params-file", str(params)), ros_env)
    sim.wait(300)
    code, output = stop_process(sim)
    assert code == 2, output[-500:]
    assert "lockstep_wait_for: has 800000 values, the limit is 1024" in output
    # the launcher also checks sizes within a file under the size limit
    sections["puma_sim"]["ros__parameters"]["lockstep_wait_for"] = names[:2000]
    small = tmp_path / "many.yaml"
    small.write_text(yaml.safe_dump(sections))
    with pytest.raises(ValueError, match="lockstep_wait_for has 2000 values, the limit is 1024"):
        launch.compose_file(small, tmp_path)


def realtime_scenario(tmp_path, name="realtime.yaml", **sim):
    """The short line in real time with the README's settings (thread_priority 50 on sim and
    controller, ft_max_age 0.005) at a 2 ms control period (what these tests were written for:
    with 16 physics substeps a 1 ms period leaves a 2-core machine little room in real time)."""
    sections = yaml.safe_load(short_line_scenario(tmp_path).read_text())
    parameters = sections["puma_sim"]["ros__parameters"]
    parameters.pop("lockstep_wait_for")
    parameters.update(mode="realtime", thread_priority=50, duration=3.0, control_period=0.002,
                      **sim)
    sections["force_controller"]["ros__parameters"].update(
        thread_priority=50, ft_max_age=0.005, input_wait_timeout=0.5)
    sections["trajectory"]["ros__parameters"]["duration"] = 2.5
    path = tmp_path / name
    path.write_text(yaml.safe_dump(sections))
    return path


def _result(output):
    return next(line for line in output.splitlines() if "[puma_launch] result:" in line)


@needs_real_nodes
def test_a_recorded_realtime_run_keeps_its_joint_states(tmp_path, ros_env):
    """Issue 19 HIGH 2: with thread_priority 50 the recorder got nothing until the final drain
    and the run still exited 0. It now runs at the run's priority, and the launcher fails a run
    whose bag lost more than 1 % of the published /joint_states (or has no result)."""
    bag = tmp_path / "bag"
    proc = start_process(node_command("puma_launch") + [
        str(realtime_scenario(tmp_path)), "--record", str(bag), "--timeout", "90"], ros_env)
    proc.wait(150)
    code, output = stop_process(proc)
    result = _result(output)
    held = re.search(r"the bag holds (\d+) of the (\d+) /joint_states", result)
    assert held, result
    kept, published = int(held.group(1)), int(held.group(2))
    assert published > 500, result   # 1 s or more at the 2 ms control period (of 3 s)
    if kept >= 0.99 * published:
        # the recording is whole; the run may still end 3 for its force alone (a slow machine
        # missing real-time deadlines: seen at 200.1 N for one step), which the launcher says
        # and test_the_sim_bounds_the_contact_force_of_a_realtime_run_under_load checks
        force_only = (code == launch.EXIT_RESULT and "LOST" not in result
                      and "passed the sim's max_contact_force" in output)
        assert code == 0 or force_only, output[-2000:]
    else:   # said loudly, and not a success
        assert code == launch.EXIT_RESULT and "LOST" in result, output[-2000:]
    assert "SCHED_FIFO at priority 50" in output   # the recorder's line
    assert kept >= 0.99 * published, result


@needs_real_nodes
@pytest.mark.xfail(strict=False, reason=(
    "issue 19 HIGH 4, not a hard bound: the guard's look-ahead held 24 of 25 such runs on the "
    "2-core host of 2026-12-25 (peak 31-190 N); the 25th reached 219.8 N, its controller's "
    "torques clamped from t = 0.006 s (docs/benchmarks.md, figures of 2026-12-25)"))
def test_the_sim_bounds_the_contact_force_of_a_realtime_run_under_load(tmp_path, ros_env):
    """Issue 19 HIGH 4: under two busy processes a real-time run reached 729 N (3163 N with a
    divergence) and exited 0. The sim holds and backs off from 90 % of its max_contact_force;
    the recorded peak stays within it (a run above it exits 3)."""
    import subprocess
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        proc = start_process(node_command("puma_launch") + [
            str(realtime_scenario(tmp_path)), "--record", str(tmp_path / "bag"),
            "--timeout", "90"], ros_env)
        proc.wait(150)
        code, output = stop_process(proc)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    result = _result(output)
    peak = float(re.search(r"peak contact force ([\d.e+]+) N", result).group(1))
    assert "within the sim's max_contact_force" in result, result
    assert peak <= 200.0
    assert code == 0 or (code == launch.EXIT_RESULT and "LOST" in result), output[-2000:]


# --- supervision (issue 19) ---------------------------------------------------------------------

def groups_gone(groups, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(not live_pids_in_group(g) for g in groups):
            return True
        time.sleep(0.1)
    return False


# A node stand-in that says which signals it was started with blocked, and how it was stopped.
MASK_REPORTER = """import signal, time
print("blocked", sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])), flush=True)
try:
    time.sleep(60)
except KeyboardInterrupt:
    print("stopped by SIGINT", flush=True)
"""


def test_a_launcher_started_with_sigint_blocked_still_stops_its_nodes_with_it(tmp_path, ros_env):
    """A Ray worker starts its processes with SIGINT blocked: the launcher's nodes inherited the
    mask and sat out the SIGINT they are stopped with until SIGTERM came (two node runs on Ray
    took 65.8 s against 37.9 s on the local engine). The launcher unblocks it: its nodes start
    with nothing blocked and stop on SIGINT."""
    script = tmp_path / "blocked_driver.py"
    script.write_text("import signal\nsignal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})\n"
                      + DRIVER)
    nodes = {"puma_sim": MASK_REPORTER, "force_controller": MASK_REPORTER,
             "trajectory": MASK_REPORTER}
    commands = []
    for name, source in nodes.items():
        (tmp_path / f"{name}.py").write_text(source)
        commands.append((name, [sys.executable, str(tmp_path / f"{name}.py")]))
    proc = start_process([sys.executable, str(script), json.dumps(commands), "3.0",
                          json.dumps({})], ros_env, name="puma_launch")
    proc.wait(120)
    code, output = stop_process(proc)
    for name in nodes:
        assert f"[{name}] blocked []" in output, output
        assert re.search(rf"(?m)^\[{name}\] stopped by SIGINT", output), output
    assert "SIGTERM" not in output, output
    assert_nothing_left(output)


def test_a_sigkilled_launchers_nodes_die_with_it(tmp_path, ros_env):
    # PARENT's grandchild ignores SIGINT and SIGTERM: only the watchdog's SIGKILL of its group
    # stops it; the sleepers end on the parent-death SIGINT
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "puma_sim": SLEEPER, "force_controller": PARENT, "trajectory": SLEEPER})
    assert wait_for_text(proc, r"(?m)^\[force_controller\] grandchild \d+$", 30.0), output_of(proc)
    assert wait_for_text(proc, r"(?m)^\[trajectory\] ready$"), output_of(proc)
    groups = list(started_pids(output_of(proc)).values())
    assert len(groups) == 3
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    assert groups_gone(groups, 60.0), {g: live_pids_in_group(g) for g in groups}


# A trajectory node of another run (its run id in PUMA_RUN_ID): done latched, and its ~/ready
STALE_DONE = """import time, rclpy
from std_msgs.msg import Bool
from puma_force_control.ros_common import LATCHED_QOS, announce_ready
rclpy.init()
node = rclpy.create_node("trajectory")
node.create_publisher(Bool, "/trajectory/done", LATCHED_QOS).publish(Bool(data=True))
announce_ready(node)
print("done latched", flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def start_stale_trajectory(tmp_path, env):
    script = tmp_path / "stale.py"
    script.write_text(STALE_DONE)
    stale = start_process([sys.executable, str(script)], {**env, "PUMA_RUN_ID": "an-old-run"},
                          name="stale_trajectory")
    assert wait_for_text(stale, "done latched", 30.0), output_of(stale)
    return stale


def test_a_launcher_refuses_a_domain_held_by_another_runs_trajectory(tmp_path, ros_env):
    stale = start_stale_trajectory(tmp_path, ros_env)
    try:   # a generous look at the graph: discovery is slow on a loaded machine
        proc = start_stand_in_launcher(tmp_path, ros_env, {
            "puma_sim": SLEEPER, "force_controller": SLEEPER, "trajectory": SLEEPER},
            occupancy_wait=20.0, linger=2.0)
        proc.wait(90)
        code, output = stop_process(proc)
    finally:
        stop_process(stale)
    assert code == 1, output
    assert "waiting up to 2 s for them to leave" in output
    assert "another run holds ROS domain" in output and "/trajectory already running" in output
    assert "task done" not in output and not started_pids(output)


def test_a_stale_trajectorys_latched_done_is_not_this_runs(tmp_path, ros_env):
    """Past the graph check (here skipped): the stale node's done does not end the run (its
    nodes never say done: the run times out); the real trajectory's own done does end one
    (test_stops_every_process_when_the_task_is_done)."""
    stale = start_stale_trajectory(tmp_path, ros_env)
    try:
        proc = start_stand_in_launcher(tmp_path, ros_env, {
            "puma_sim": SLEEPER, "force_controller": SLEEPER, "trajectory": SLEEPER},
            timeout=8.0, check_domain=False)
        proc.wait(60)
        code, output = stop_process(proc)
    finally:
        stop_process(stale)
    assert code == launch.EXIT_TIMEOUT, output
    assert "ignored a /trajectory/done from a trajectory node of another run" in output
    assert "task done" not in output


def test_stale_launcher_folders_are_removed_only_when_their_owner_is_dead(tmp_path):
    from puma_force_control.tools import supervision

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f"puma_launch_{dead.pid}_abc"
    alive = tmp_path / f"puma_launch_{os.getppid()}_def"
    unnamed = tmp_path / "puma_launch_xyz"
    for folder in (stale, alive, unnamed):
        folder.mkdir()
        (folder / "run.yaml").write_text("x")
    assert supervision.clean_stale_folders(tmp_path) == [stale]
    assert not stale.exists() and alive.exists() and unnamed.exists()


def test_a_recorder_that_stops_cleanly_is_not_a_death(tmp_path, ros_env):
    proc = start_stand_in_launcher(tmp_path, ros_env, {
        "recorder": "print('recording', flush=True)\n", "puma_sim": SLEEPER,
        "force_controller": SLEEPER, "trajectory": SLEEPER})
    proc.wait(60)
    code, output = stop_process(proc)
    assert code == launch.EXIT_INCOMPLETE, output
    assert "recorder stopped cleanly (exit code 0) before the task was done" in output
    assert "died" not in output
    assert_nothing_left(output)


@pytest.mark.parametrize("extra, message", [
    (["--robot", "nosuchrobot"], "robot: "),
    (["--record", "{existing}"], "it exists already"),
])
def test_the_launcher_checks_before_starting_any_node(tmp_path, ros_env, extra, message):
    existing = tmp_path / "bag"
    existing.mkdir()
    argv = [a.format(existing=existing) for a in extra]
    proc = start_process(node_command("puma_launch") + [str(short_line_scenario(tmp_path))]
                         + argv, ros_env)
    proc.wait(60)
    code, output = stop_process(proc)
    assert code == 1 and message in output, output
    assert not started_pids(output) and "Traceback" not in output


def test_a_list_parameter_with_elements_of_the_wrong_type_is_refused_before_start(tmp_path):
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    sections["puma_sim"]["ros__parameters"]["torque_limits"] = ["a", "b", "c", "d", "e", "f"]
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(yaml.safe_dump(sections))
    params_file = launch.compose_file(scenario, tmp_path)
    with pytest.raises(ValueError, match="puma_sim parameter torque_limits"):
        launch.check_run_file(params_file)


def test_a_view_port_in_use_is_refused_naming_its_holder():
    import socket

    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        with pytest.raises(OSError, match=rf"--view-port {port}: the port is taken \(held by "
                           rf"pid {os.getpid()}"):
            launch.check_port_free(port)
    launch.check_port_free(port)   # free again
