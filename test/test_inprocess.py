"""The in-process loop (tools.inprocess): a scenario's core objects wired without ROS."""
import numpy as np
import pytest

from puma_force_control.tools.inprocess import load_params, run_scenario


@pytest.fixture(scope="module")
def line_admittance():
    return load_params("scenarios/line.yaml")


def test_a_scenario_merges_the_laws_config_under_its_own_values(line_admittance):
    controller = line_admittance["force_controller"]
    assert controller["algorithm"] == "admittance"
    assert controller["admittance.kp"] == 0.0008          # config/controller_admittance.yaml
    assert controller["input_wait_timeout"] == 30.0       # the scenario's own
    assert line_admittance["puma_sim"]["control_period"] == 0.001


def test_runs_are_deterministic_and_press_the_set_point(line_admittance):
    first = run_scenario(line_admittance, duration=1.5)
    second = run_scenario(line_admittance, duration=1.5)
    assert np.array_equal(first.torque, second.torque)
    s = first.series
    assert np.diff(s.t) == pytest.approx(0.001)  # one sample per control period
    assert s.path_start == 0.0 and s.force[-1, 0] == pytest.approx(15.0, abs=0.5)
    assert (first.divergences, first.restarts) == (0, 0)


def test_overrides_reach_the_nodes_parts(line_admittance):
    soft = run_scenario(line_admittance, {"trajectory": {"desired_force": 5.0},
                                          "puma_sim": {"control_period": 0.001}}, duration=1.5)
    assert np.diff(soft.series.t) == pytest.approx(0.001)
    assert soft.series.desired_force[-1, 0] == 5.0
    assert soft.series.force[-1, 0] == pytest.approx(5.0, abs=0.5)


def test_a_biased_sensor_settles_5_n_off_untared_and_on_f_d_tared_at_start():
    """scenarios/line_ft_bias.yaml (5 N bias along the sensor axis that is u1 at the task pose),
    in-process: the untared admittance law presses 5 N more; tare_at_start brings it to F_D."""
    params = load_params("scenarios/line_ft_bias.yaml")
    assert params["puma_sim"]["ft_bias"] == [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]
    untared = run_scenario(params).series
    tared = run_scenario(params, {"force_controller": {"tare_at_start": True}}).series
    hold = untared.t > untared.t[-1] - 0.5
    assert untared.force[hold, 0].mean() == pytest.approx(20.0, abs=0.3)
    assert tared.force[hold, 0].mean() == pytest.approx(15.0, rel=0.01)
