"""The in-process backend against the real nodes: in lockstep, the same trajectories.

Three laws on a short line, once through puma_launch (sim, controller, trajectory and recorder as
processes over DDS, the experiment runner's own path) and once in-process; the recorded tip pose
and contact force equal the in-process ones to 1e-9 (in practice bit for bit). One law also
through puma_launch --compose (the three loop nodes in one puma_container process).
"""
import numpy as np
import pytest

from puma_force_control.tools import inprocess
from puma_force_control.tools.experiment import RunSpec, execute, load_scenario, with_overrides

SHORT = {"trajectory": {"line_length": 0.1, "duration": 0.0, "hold_time": 0.2}}  # a 0.87 s task


# three laws cover the cycle's paths (a modified reference with an integrator, joint torques
# straight from the law, the implicit law's own offset); the rest share them, and each launch
# costs ~15 s of the suite's budget
@pytest.mark.parametrize("algorithm, compose", [
    ("admittance", False), ("hybrid_impedance", False), ("implicit_force", False),
    ("admittance", True)])
def test_lockstep_nodes_and_inprocess_give_the_same_run(algorithm, compose, ros_domain,
                                                          tmp_path):
    params = with_overrides(load_scenario("scenarios/line.yaml", algorithm), SHORT)
    spec = RunSpec("equality", algorithm, params, tmp_path / algorithm)
    nodes = execute(spec, ros_domain, compose=compose)
    log = (tmp_path / algorithm / "launch.log").read_text()
    assert not nodes.error, log[-3000:]
    # the task's end (0.867 s) lies between two /clock ticks: the hold past it came with the last
    # horizon, so the lockstep sim never waited for an answer
    assert "no command answers" not in log and "ran dry" not in log, log[-3000:]
    alone = inprocess.run_scenario(inprocess.merged(params)).series
    recorded = nodes.series
    common = np.intersect1d(np.round(recorded.t, 9), np.round(alone.t, 9))
    assert len(common) >= 430  # every control instant of the task (2 ms)
    pick = lambda s: np.isin(np.round(s.t, 9), common)
    np.testing.assert_allclose(recorded.tip[pick(recorded)], alone.tip[pick(alone)],
                               atol=1e-9, rtol=0)
    np.testing.assert_allclose(recorded.force[pick(recorded)], alone.force[pick(alone)],
                               atol=1e-9, rtol=0)
    assert np.abs(alone.force[:, 0]).max() > 1.0  # the run did press the wall


def test_the_back_off_count_is_recorded_and_equals_the_in_process_one(ros_domain, tmp_path):
    """max_contact_force below the admittance impact's peak (~27 N): the back-off fires; the
    controller's latched ~/backoffs carries the count into the bag, as tools.inprocess counts
    it."""
    params = with_overrides(load_scenario("scenarios/line.yaml", "admittance"),
                            {**SHORT, "force_controller": {"max_contact_force": 20.0}})
    spec = RunSpec("equality", "backoff", params, tmp_path / "backoff")
    nodes = execute(spec, ros_domain)
    assert not nodes.error, (tmp_path / "backoff" / "launch.log").read_text()[-3000:]
    alone = inprocess.run_scenario(inprocess.merged(params)).series
    assert alone.extra["backoffs"] >= 1
    assert nodes.series.extra["backoffs"] == alone.extra["backoffs"]
    assert nodes.metrics.backoffs == alone.extra["backoffs"]
