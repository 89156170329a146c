"""The experiment runner's pure parts: sweeps, campaign files, task timelines, claims on data."""
import pytest

from puma_force_control.tools.experiment import (
    load_campaign,
    load_scenario,
    parse_sweep,
    stability_cells,
    task_timeline,
    with_overrides,
)


def test_sweep_values_parse_as_doubles_when_any_is_a_double():
    assert parse_sweep("force_controller:admittance.kp=0,0.001") == (
        "force_controller", "admittance.kp", [0.0, 0.001])
    assert parse_sweep("puma_sim:ft_noise_seed=1,2")[2] == [1, 2]
    with pytest.raises(ValueError, match="NODE:PARAMETER"):
        parse_sweep("admittance.kp=1")
    with pytest.raises(ValueError, match="no values"):
        parse_sweep("force_controller:admittance.kp=")


def test_overrides_do_not_touch_the_scenario():
    base = load_scenario("scenarios/line.yaml")
    changed = with_overrides(base, {"force_controller": {"admittance.kp": 0.002}})
    assert changed["force_controller"]["ros__parameters"]["admittance.kp"] == 0.002
    # the composed scenario holds the law's default, untouched by the override
    assert base["force_controller"]["ros__parameters"]["admittance.kp"] == 0.0008


def test_reproduce_campaign_has_every_group_and_run_the_claims_read():
    import inspect
    import re

    from puma_force_control.tools import claims

    campaign = load_campaign("experiments/reproduce.yaml")
    groups = {g.name: {r.label for r in g.runs} for g in campaign.groups}
    source = inspect.getsource(claims)
    for name, labels in re.findall(r'_group\(runs, "(\w+)"((?:, "[^"]+")*)\)', source):
        assert name in groups, name
        for label in re.findall(r'"([^"]+)"', labels):
            assert label in groups[name], (name, label)
    # the labels the claims name through constants
    assert set(claims.HYBRID_SETS) <= groups[claims.HYBRID_OFFSET_GROUP]
    assert set(claims.HYBRID_SETS) <= groups["hybrid_circle_gains"]
    for _, one_sided, two_sided in claims.TWO_SIDED:
        assert {one_sided, two_sided} <= groups["two_sided"]
    from puma_force_control.control import ALGORITHMS
    from puma_force_control.control.base import THESIS
    assert {r.params["force_controller"]["ros__parameters"]["algorithm"]
            for r in next(g for g in campaign.groups if g.name == "circle_all").runs} == \
        {name for name, law in ALGORITHMS.items() if law.ORIGIN == THESIS}   # the thesis' laws


def test_campaign_variants_setup_and_shared_runs():
    campaign = load_campaign("experiments/reproduce.yaml")
    ours = next(g for g in campaign.groups if g.name == "circle_all_ours")
    assert ours.variant == "ours"
    assert all(r.params["trajectory"]["ros__parameters"]["profile"] == "smooth" for r in ours.runs)
    specs = [r for g in campaign.groups for r in g.runs]
    # a swept value equal to the default is the default's run: shared, not repeated
    assert len({r.key for r in specs}) < len(specs)
    assert {row["origin"] for row in campaign.setup} == {"thesis", "added here"}
    cells = stability_cells(campaign.stability)
    assert {period for _, period in cells} == {0.001, 0.002, 0.003}


def test_setup_values_are_the_scenarios_and_the_nodes_defaults():
    """The report's setup table names values: they must be what the runs use."""
    from puma_force_control.tools.inprocess import load_params, node_configs

    campaign = load_campaign("experiments/reproduce.yaml")
    _, configs = node_configs(load_params(campaign.setup_scenario))   # every value the nodes use
    for row in campaign.setup:
        node, _, name = row["parameter"].partition(":")
        if "value" not in row or isinstance(row["value"], str) and " " in row["value"]:
            continue  # a described value (torque limits, start pose)
        assert configs[node][name] == row["value"], row["parameter"]


def test_task_timeline_of_the_discontinuous_circle():
    start, end, switch, stop = task_timeline(
        load_scenario("scenarios/discontinuous_circle.yaml"))
    assert start == 0.0 and switch == pytest.approx(3.0) and end == pytest.approx(6.0)
    assert stop == pytest.approx(6.5)
    assert task_timeline(load_scenario("scenarios/line.yaml"))[2] is None


def test_every_stability_entry_has_a_prediction_on_the_arm_at_its_start_pose():
    from puma_force_control.tools.experiment import predicted
    from puma_force_control.tools.inprocess import load_params
    campaign = load_campaign("experiments/reproduce.yaml")
    for entry in campaign.stability["entries"]:
        params = load_params(entry["scenario"], entry["law"])
        values = [predicted(entry, period, params) for period in (0.001, 0.003)]
        assert all(v > 0.0 and "arm" in how for v, how in values), entry["gain"]
        if entry["gain"] in ("stiffness.k_f", "admittance.kp"):  # the sampling limit: ~1/T
            assert values[1][0] < 0.5 * values[0][0], (entry["gain"], values)


@pytest.mark.parametrize("args, message", [
    (["--sweep", "trajectory:speed="], "--sweep 'trajectory:speed=': no values"),
    (["--sweep", "nonsense"], "expected NODE:PARAMETER=V1,V2,..."),
    (["-o", "/proc/puma_forbidden"], "-o /proc/puma_forbidden: cannot write there"),
    (["--sweep", "trajectory:speed=" + ",".join(str(0.05 + 1e-4 * k) for k in range(60))],
     "the sweep has 60 runs (more than 50): add --yes to run them all"),
])
def test_bad_experiment_input_ends_with_one_line(args, message, tmp_path, capsys, monkeypatch):
    from puma_force_control.tools import experiment

    monkeypatch.chdir(tmp_path)
    code = experiment.main(["scenarios/line.yaml", *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err
    assert err.strip().count("\n") == 0, err
