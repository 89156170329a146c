"""Habits of issue 15: scenario lookup (current directory's config/ first), the launcher's result
line, laws without a force set-point (metrics n/a, no desired line), the figures' scales."""
import dataclasses

import numpy as np
import pytest
import yaml

from puma_force_control import plots
from puma_force_control.analysis import (
    NO_FORCE_SET_POINT,
    RunSeries,
    compute_metrics,
    has_force_set_point,
)
from puma_force_control.control import ALGORITHMS
from puma_force_control.paths import config_dir, config_file, locate_config
from puma_force_control.tools import launch
from puma_force_control.tools.report import _metric

from ros_helpers import node_command, start_process, stop_process
from test_control_laws import X_E, Loop, reference
from test_launch import needs_real_nodes, short_line_scenario

# --- scenario lookup ------------------------------------------------------------------------------

def test_a_scenario_name_is_looked_up_in_the_current_directorys_config_first(tmp_path,
                                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    shipped, origin = locate_config("scenarios/line.yaml")
    assert shipped == config_dir() / "scenarios" / "line.yaml"
    assert origin.startswith("the installed share")
    local = tmp_path / "config" / "scenarios" / "line.yaml"
    local.parent.mkdir(parents=True)
    local.write_text(shipped.read_text())
    assert locate_config("scenarios/line.yaml") == (
        local, "the current directory's config/")
    assert config_file("scenarios/line.yaml") == local
    assert locate_config(str(shipped)) == (shipped, "as given")
    with pytest.raises(FileNotFoundError, match="looked in"):
        locate_config("scenarios/none.yaml")


def test_the_recorder_gets_the_scenarios_robot(tmp_path):
    """It reads the run's file: its own section and /**, where the robot goes."""
    sections = yaml.safe_load((config_dir() / "scenarios" / "line.yaml").read_text())
    for name in launch.NODES:
        sections[name]["ros__parameters"]["robot"] = "xarm6"
    scenario = tmp_path / "xarm.yaml"
    scenario.write_text(yaml.safe_dump(sections))
    params_file = launch.compose_file(scenario, tmp_path)
    recorder = launch.scenario_commands(params_file, tmp_path / "bag")[0]
    assert recorder.argv[-3:] == ["--ros-args", "--params-file", str(params_file)]
    assert yaml.safe_load(params_file.read_text())["/**"]["ros__parameters"]["robot"] == "xarm6"
    sections["trajectory"]["ros__parameters"]["robot"] = "panda"   # two robots: refused
    scenario.write_text(yaml.safe_dump(sections))
    with pytest.raises(ValueError, match="the nodes name different robots"):
        launch.compose_file(scenario, tmp_path)


def test_the_result_line_never_fails_the_launch(tmp_path):
    line, sound = launch.result_line(tmp_path / "no_bag", config_dir() / "scenarios" /
                                     "line.yaml")
    assert line.startswith("result: not computed (") and not sound   # the launch exits 3


@needs_real_nodes
def test_a_recorded_run_ends_with_its_result(tmp_path, ros_env):
    scenario, bag = short_line_scenario(tmp_path), tmp_path / "bag"
    proc = start_process(node_command("puma_launch") + [str(scenario), "--record", str(bag),
                                                        "--timeout", "60"], ros_env)
    proc.wait(90)
    code, output = stop_process(proc)
    assert code == 0, output
    assert f"[puma_launch] scenario {scenario} (from as given)" in output
    result = next(line for line in output.splitlines() if "[puma_launch] result:" in line)
    assert "steady force " in result and " contact losses" in result, result
    assert "force RMSE " in result and "not computed" not in result, result
    assert "published until" in result and "(100.00 %)" in result, result
    assert "within the sim's max_contact_force" in result, result
    assert "/tf: " in output and "/robot_description: 1" in output


# --- laws without a force set-point ---------------------------------------------------------------

def test_the_laws_without_a_set_point_are_those_whose_command_ignores_f_d():
    """Each law from the same contact state with F_D = 15 N and 5 N: the command differs exactly
    for the laws that track F_D (the contract behind analysis.NO_FORCE_SET_POINT)."""
    ignores = set()
    for name in ALGORITHMS:
        torques = []
        for force in (15.0, 5.0):
            loop = Loop(name, x0=X_E + 0.002)
            loop.reset(reference(force=force))
            loop.run(0.2, force=force)
            torques.append(loop.torque)
        if np.allclose(torques[0], torques[1], rtol=0, atol=1e-12):
            ignores.add(name)
    assert ignores == NO_FORCE_SET_POINT


def series(algorithm=None, n=400):
    t = np.linspace(0.0, 4.0, n)
    force = np.zeros((n, 3))
    force[t > 0.5, 0] = 12.0
    desired = np.tile([15.0, 0.0, 0.0], (n, 1))
    labels = {"parameters": {"force_controller": {"algorithm": algorithm}}} if algorithm else {}
    return RunSeries(t=t, tip=np.zeros((n, 3)), force=force, reference=np.zeros((n, 3)),
                     desired_force=desired, labels=labels)


def test_metrics_against_f_d_are_na_without_a_set_point():
    tracked = compute_metrics(series("admittance"))
    assert tracked.force_set_point and tracked.force_rmse == pytest.approx(3.0)
    assert compute_metrics(series()).force_rmse == pytest.approx(3.0)  # unlabelled: tracked
    for law in NO_FORCE_SET_POINT:
        m = compute_metrics(series(law))
        assert not m.force_set_point and not has_force_set_point(series(law))
        assert np.isnan(m.force_rmse) and np.isnan(m.overshoot_percent)
        assert np.isnan(m.settling_time)
        assert m.steady_state_mean == pytest.approx(12.0) and m.contact_losses == 0
        row = m.as_dict()
        assert [_metric(row, k) for k in ("force_rmse", "overshoot_percent", "settling_time",
                                          "steady_state_mean")] == ["n/a", "n/a", "n/a", "12"]
    assert _metric(tracked.as_dict(), "force_rmse") == "3"
    # the steady std at the tables' force resolution (1e-3 N): float noise reads 0
    assert _metric({"steady_state_std": 4.44e-16}, "steady_state_std") == "0"
    assert _metric({"steady_state_std": 0.01234}, "steady_state_std") == "0.012"


@pytest.fixture
def figures(monkeypatch):
    """The figures the plots module saves, kept open for inspection."""
    saved = []
    monkeypatch.setattr(plots.plt.Figure, "savefig", lambda fig, *a, **k: saved.append(fig))
    monkeypatch.setattr(plots.plt, "close", lambda fig=None: None)
    yield saved
    for fig in saved:
        plots.plt.close(fig)


def labels_of(ax):
    return [h.get_label() for h in ax.get_legend_handles_labels()[0]]


def test_no_desired_line_without_a_set_point_and_the_band_with_one(figures):
    plots.plot_forces([("stiffness", series("stiffness"))], "f.png", "t")
    plots.plot_forces([("admittance", series("admittance"))], "f.png", "t")
    plots.plot_comparison([("impedance", series("impedance"))], "c.png", "t")
    without, tracked, comparison = (fig.axes[0] for fig in figures)
    assert "desired" not in [line.get_label() for line in without.lines]
    assert not without.collections  # no band
    assert "desired" in [line.get_label() for line in tracked.lines]
    band = tracked.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == pytest.approx(15.0 * 0.98) and band.max() == pytest.approx(15.0 * 1.02)
    assert "desired" not in [line.get_label() for line in comparison.lines]


def test_the_drawn_path_has_a_force_scale_and_the_wall_is_in_the_legend(figures):
    run = series("admittance")
    n = len(run.t)
    run = dataclasses.replace(run, tip=np.column_stack([np.full(n, 0.6),
                                                        np.linspace(-0.1, 0.1, n), np.zeros(n)]))
    plots.plot_drawn_path(run, "d.png", "t")
    plots.plot_positions([("admittance", run)], "p.png", "t")
    drawn, positions = figures
    assert len(drawn.axes) == 2 and drawn.axes[1].get_ylabel() == "contact force |F| (N)"
    assert drawn.axes[0].collections[0].get_array().max() == pytest.approx(12.0)
    assert "wall (u1 = 0.6 m)" in labels_of(positions.axes[0])
