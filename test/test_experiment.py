"""The experiment runner's pure parts: sweeps, campaign files, task timelines, claims on data."""
import pytest

from puma_force_control.tools.experiment import (campaign_groups, load_scenario, parse_sweep,
                                                  task_timeline, with_overrides)


def test_sweep_values_parse_as_doubles_when_any_is_a_double():
    assert parse_sweep("force_controller:admittance.kp=0,0.001") == (
        "force_controller", "admittance.kp", [0.0, 0.001])
    assert parse_sweep("puma_sim:ft_noise_seed=1,2")[2] == [1, 2]
    with pytest.raises(ValueError, match="NODE:PARAMETER"):
        parse_sweep("admittance.kp=1")
    with pytest.raises(ValueError, match="no values"):
        parse_sweep("force_controller:admittance.kp=")


def test_overrides_do_not_touch_the_scenario():
    base = load_scenario("scenarios/line_admittance.yaml")
    changed = with_overrides(base, {"force_controller": {"admittance.kp": 0.002}})
    assert changed["force_controller"]["ros__parameters"]["admittance.kp"] == 0.002
    assert "admittance.kp" not in base["force_controller"]["ros__parameters"]


def test_reproduce_campaign_names_every_group_the_claims_use():
    groups = {g.name: g for g in campaign_groups("experiments/reproduce.yaml")}
    for name in ("stiffness_line_kf", "impedance_line_wn", "hybrid_line_gains", "line_all",
                 "circle_all", "discontinuous_all", "error_mapping_large_error"):
        assert groups[name].runs, name
    assert len(groups["line_all"].runs) == 7
    algorithms = {r.params["force_controller"]["ros__parameters"]["algorithm"]
                  for r in groups["circle_all"].runs}
    assert len(algorithms) == 7


def test_task_timeline_of_the_discontinuous_circle():
    start, end, switch = task_timeline(load_scenario("scenarios/discontinuous_circle_admittance.yaml"))
    assert start == 0.0 and switch == pytest.approx(3.0) and end == pytest.approx(6.0)
    assert task_timeline(load_scenario("scenarios/line_admittance.yaml"))[2] is None
