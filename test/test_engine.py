"""The engine seam, results streaming and resume, and stability maps (in-process, no ROS):
grid parsing, cell classification on synthetic series, the predicted boundary, a small map end
to end, and the same runs on a local Ray equal to the process pool's."""
import csv
import json

import numpy as np
import pytest

from puma_force_control import stability
from puma_force_control.analysis import RunSeries, compute_metrics
from puma_force_control.geometry import CONTACT_STIFFNESS
from puma_force_control.tools import engine as engine_mod
from puma_force_control.tools import inprocess
from puma_force_control.tools import stability_map as sm
from puma_force_control.tools.engine import Engine, run_specs
from puma_force_control.tools.experiment import (
    RunResult,
    RunSpec,
    load_scenario,
    main,
    sweep_runs,
    wall_pose,
)
from puma_force_control.tools.results_log import FILE_NAME, load_series, save_series

KF = "force_controller:stiffness.k_f"
MAP_ARGS = ["map", "scenarios/line.yaml", "--algorithm", "stiffness", "--grid", f"{KF}=0.005:0.05:3:log",
            "--grid", "puma_sim:control_period=0.001:0.003:2", "--duration", "1.8", "--jobs", "2"]


# -- grid parsing --------------------------------------------------------------------------------

def test_grid_values_linear_and_log():
    axis = sm.parse_grid(f"{KF}=0.001:0.1:3:log")
    assert (axis.node, axis.parameter, axis.log) == ("force_controller", "stiffness.k_f", True)
    assert axis.values == pytest.approx((0.001, 0.01, 0.1))
    assert axis.edges()[1] == pytest.approx(np.sqrt(0.001 * 0.01))   # geometric midpoints
    lin = sm.parse_grid("puma_sim:control_period=0.001:0.003:3")
    assert lin.values == pytest.approx((0.001, 0.002, 0.003)) and not lin.log
    assert lin.edges() == pytest.approx([0.0005, 0.0015, 0.0025, 0.0035])


@pytest.mark.parametrize("text, reason", [
    (f"{KF}=0.1:0.01:3", "LO must be below HI"),
    (f"{KF}=0.1:0.1:3", "LO must be below HI"),
    (f"{KF}=a:1:3", "LO and HI must be numbers"),
    (f"{KF}=0:1:1", r"N must be an integer >= 2"),
    (f"{KF}=0:1:2.5", r"N must be an integer >= 2"),
    (f"{KF}=0:1:3:log", "a log grid needs LO > 0"),
    (f"{KF}=-1:1:3:log", "a log grid needs LO > 0"),
    (f"{KF}=0:1:3:cubic", "optionally :log"),
    (f"{KF}=0:1", "optionally :log"),
    ("sim:environment_stiffness=1:2:3", "unknown node 'sim'"),
    ("stiffness.k_f=0:1:3", "no NODE:PARAM="),
    (f"{KF}", "no NODE:PARAM="),
])
def test_bad_grids_are_refused_with_the_reason(text, reason):
    with pytest.raises(ValueError, match=reason):
        sm.parse_grid(text)


def test_a_misspelt_parameter_is_refused_when_the_declared_ones_are_known():
    known = sm.declared_parameters()
    assert "environment_stiffness" in known["puma_sim"]
    assert "admittance.ki" in known["force_controller"]
    with pytest.raises(ValueError, match="has no parameter 'stiffness.kf'"):
        sm.parse_grid("force_controller:stiffness.kf=0.001:0.1:3", known)
    assert sm.parse_grid("trajectory:desired_force=5:20:4", known).values[-1] == 20.0


# -- classification ------------------------------------------------------------------------------

def _series(force_x, dt=0.002):
    n = len(force_x)
    force = np.zeros((n, 3))
    force[:, 0] = force_x
    tip = np.zeros((n, 3))
    tip[:, 0] = 0.6 + force[:, 0] / CONTACT_STIFFNESS
    return RunSeries(t=np.arange(n) * dt, tip=tip, force=force, reference=tip.copy(),
                     desired_force=np.tile([15.0, 0.0, 0.0], (n, 1)))


def _pressing(n=1250, first=50):
    f = np.full(n, 15.0)
    f[:first] = 0.0
    return f


def test_a_steady_press_is_stable():
    cls, reason = sm.classify(_series(_pressing()))
    assert (cls, reason) == (sm.STABLE, "")


def test_repeated_free_flights_after_the_impact_are_bouncing():
    f = _pressing()
    for start in range(400, 1200, 100):     # 50 ms in flight every 200 ms
        f[start:start + 25] = 0.0
    cls, reason = sm.classify(_series(f))
    assert cls == sm.BOUNCING and "contact losses" in reason and "bounce" in reason


def test_a_sustained_force_swing_in_contact_is_bouncing():
    f = _pressing()
    f[50:] = 15.0 + 10.0 * np.sin(np.arange(1200) * 0.002 * 2 * np.pi * 8)
    cls, reason = sm.classify(_series(f))
    assert cls == sm.BOUNCING and "swings" in reason


def test_leaving_the_wall_for_good_is_bouncing():
    f = _pressing()
    f[600:] = 0.0     # before the last second: no swing to see there, only the lost contact
    cls, reason = sm.classify(_series(f))
    assert cls == sm.BOUNCING and "off the wall" in reason


def test_runaway_force_ik_failure_and_physics_divergence_are_diverged():
    f = _pressing()
    f[-10:] = 2e4
    assert sm.classify(_series(f))[0] == sm.DIVERGED
    steady = _series(_pressing())
    assert sm.classify(steady, ik_failures=3) == (
        sm.DIVERGED, "modified reference out of reach (3 cycles)")
    assert sm.classify(steady, divergences=1)[0] == sm.DIVERGED


def test_no_contact_and_failed_runs_have_classes_of_their_own():
    assert sm.classify(_series(np.zeros(1250)))[0] == sm.NO_CONTACT
    assert sm.classify(_series(_pressing()), error="boom") == (sm.FAILED, "boom")


def test_cell_details_give_the_steady_error_against_the_desired_force():
    series = _series(_pressing() * 0.9)     # 13.5 N against 15 N
    result = RunResult(RunSpec("map", "cell", {}), 0, 0.1, series, compute_metrics(series))
    details = sm.cell_details(result)
    assert details["class"] == sm.STABLE
    assert details["steady_error_percent"] == pytest.approx(10.0)
    assert sm.metric_value(RunResult(result.spec, 0, 0.1, None, result.metrics, "",
                                     details), "steady_error_percent") == pytest.approx(10.0)


# -- predicted boundary --------------------------------------------------------------------------

def test_the_stiffness_boundary_follows_the_prediction_over_the_period():
    raw = load_scenario("scenarios/line.yaml", "stiffness")
    axes = [sm.parse_grid(f"{KF}=0.001:0.1:4:log"),
            sm.parse_grid("puma_sim:control_period=0.001:0.003:3")]
    (curve,) = sm.boundaries(raw, axes)
    assert curve["gain"] == 0 and len(curve["y"]) == sm.BOUNDARY_POINTS
    flat = inprocess.merged(raw)
    arm = wall_pose(flat, sm._press(flat))
    k = int(np.argmin(abs(curve["y"] - 0.002)))
    expected = stability.critical_gain("stiffness.k_f", flat["force_controller"], curve["y"][k],
                                       CONTACT_STIFFNESS, arm=arm)[0]
    assert curve["x"][k] == pytest.approx(expected, rel=1e-6)
    # the exact limit falls with the period, near 1/T (the old closed form fell as 1/T^2)
    assert np.all(np.diff(curve["x"]) < 0.0)
    product = curve["x"] * curve["y"]
    assert product.max() < 1.2 * product.min()


def test_the_boundary_over_the_environment_stiffness_uses_the_series_stiffness():
    raw = load_scenario("scenarios/line.yaml", "admittance")
    axes = [sm.parse_grid("puma_sim:environment_stiffness=1000:100000:3:log"),
            sm.parse_grid("force_controller:admittance.ki=0.01:10:3:log")]
    (curve,) = sm.boundaries(raw, axes)
    assert curve["gain"] == 1
    flat = inprocess.merged(raw)
    k_se = stability.series_stiffness(5000.0, curve["x"][0])
    expected = stability.critical_gain("admittance.ki", flat["force_controller"],
                                       sm.control_period(flat["puma_sim"]), k_se,
                                       arm=wall_pose(flat, sm._press(flat)))[0]
    assert curve["y"][0] == pytest.approx(expected, rel=1e-6)


def test_a_boundary_only_on_its_own_law():
    impedance = load_scenario("scenarios/line.yaml", "impedance")
    (curve,) = sm.boundaries(impedance, [sm.parse_grid("force_controller:impedance.mass=1:20:3")])
    assert curve["y"] is None and 0.5 < curve["x"][0] < 20.0
    # K_F's limit is the stiffness law's: not drawn on an admittance scenario
    admittance = load_scenario("scenarios/line.yaml", "admittance")
    assert sm.boundaries(admittance, [sm.parse_grid(f"{KF}=0.001:0.1:3:log")]) == []


# -- streaming and resume ------------------------------------------------------------------------

def test_series_round_trip_through_npz_exactly(tmp_path):
    series = _series(_pressing())
    series.extra = {"force_error": np.ones((1250, 3)), "divergences": 2, "max_joint_speed": 1.5}
    save_series(series, tmp_path / "s.npz")
    back = load_series(tmp_path / "s.npz", {"run": "x"})
    for name in ("t", "tip", "force", "reference", "desired_force"):
        assert np.array_equal(getattr(back, name), getattr(series, name))
    assert back.switch_time is None and back.path_end == np.inf and back.labels == {"run": "x"}
    assert back.extra["divergences"] == 2 and np.array_equal(back.extra["force_error"],
                                                             np.ones((1250, 3)))


def test_resume_runs_only_what_results_jsonl_lacks(tmp_path, monkeypatch):
    """A fake runner: the bookkeeping alone (which specs run, what is restored)."""
    ran = []

    def fake_runner(specs, engine, backend, from_bags=False):
        for spec in specs:
            ran.append(spec.label)
            series = _series(_pressing())
            yield RunResult(spec, 0, 0.5, series, compute_metrics(series),
                            "boom" if spec.label == "v=3" else "")

    monkeypatch.setitem(engine_mod.RUNNERS, "local", fake_runner)
    raw = load_scenario("scenarios/line.yaml", "admittance")
    specs = sweep_runs("g", raw, "trajectory", "desired_force", [1.0, 2.0, 3.0, 4.0], "v={:g}")
    for spec in specs:
        spec.directory = tmp_path / "runs" / spec.label
    first, _ = run_specs(specs, tmp_path, Engine("local", 1), "inprocess")
    lines = (tmp_path / FILE_NAME).read_text().splitlines()
    assert [json.loads(line)["label"] for line in lines] == ["v=1", "v=2", "v=3", "v=4"]
    # killed while writing the 4th line: half a line left
    (tmp_path / FILE_NAME).write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])
    ran.clear()
    second, _ = run_specs(specs, tmp_path, Engine("local", 1), "inprocess", resume=True)
    assert ran == ["v=3", "v=4"]    # v=3 had failed: run again; v=4's line was cut short
    assert second[0].details == {"resumed": True} and not second[3].details
    for a, b in zip(first, second):
        np.testing.assert_equal(a.metrics.as_dict(), b.metrics.as_dict())   # nan == nan
        assert np.array_equal(a.series.force, b.series.force)
    assert second[0].series.labels["run"] == "v=1"
    ran.clear()
    run_specs(specs, tmp_path, Engine("local", 1), "inprocess")   # no --resume: all again
    assert len(ran) == 4 and len((tmp_path / FILE_NAME).read_text().splitlines()) == 4


@pytest.mark.parametrize("backend, compose", [("nodes", False), ("composed", True)])
def test_a_node_backend_launches_its_mode(backend, compose, monkeypatch):
    """--backend composed runs each spec through puma_launch --compose (execute's compose, whose
    runs test_inprocess_equality checks against the in-process backend), nodes as three
    processes."""
    from puma_force_control.tools import experiment
    calls = []
    monkeypatch.setattr(experiment, "execute",
                        lambda spec, domain, compose=False: calls.append((domain, compose)) or
                        RunResult(spec, 0, 0.1))
    spec = RunSpec("g", "run", load_scenario("scenarios/line.yaml", "admittance"))
    assert engine_mod.run_one(spec, backend, 7).exit_code == 0
    assert calls == [(7, compose)]
    assert experiment.parse_args(["reproduce", "--backend", backend]).backend == backend


FAKE_LAUNCH = ("import sys; print(\"[puma_launch] error: task done, but the contact force passed "
               "the sim's max_contact_force for 3 steps (peak 250 N)\"); sys.exit({code})")


def _fake_launcher(monkeypatch, code, series_of):
    """puma_launch replaced by a process that exits ``code`` printing the launcher's line of a
    run past the sim's force bound; the bag's analysis by ``series_of(call)``."""
    import sys

    from puma_force_control.tools import experiment
    calls = []
    monkeypatch.setattr(experiment, "_launcher",
                        lambda: [sys.executable, "-c", FAKE_LAUNCH.format(code=code)])

    def load_run(*args, **kwargs):
        calls.append(args[0])
        return series_of(len(calls))
    monkeypatch.setattr(experiment, "load_run", load_run)
    return calls


def test_a_node_run_past_the_sims_force_bound_is_a_flagged_result(tmp_path, monkeypatch):
    """puma_launch exits 3 when the task was done but the force passed the sim's bound: the
    campaign keeps the run (its bag is whole) and the report flags it (the in-process backend
    has no such guard). Any other non-zero exit stays a failed run."""
    from puma_force_control.tools import experiment
    from puma_force_control.tools.report import group_section
    _fake_launcher(monkeypatch, 3, lambda call: _series(_pressing()))
    spec = RunSpec("g", "run", load_scenario("scenarios/line.yaml", "admittance"))
    spec.directory = tmp_path / "run"
    result = experiment.execute(spec, 7)
    assert (result.exit_code, result.error) == (0, "") and result.metrics is not None
    assert result.details["force_bound"] == ("the contact force passed the sim's "
                                             "max_contact_force for 3 steps (peak 250 N)")
    group = experiment.Group("g", "G", [spec])
    group.results = [result]
    (tmp_path / "fig").mkdir()
    table = "\n".join(group_section(group, tmp_path / "fig", []))
    assert "| run **(the sim's force guard: the contact force passed" in table
    _fake_launcher(monkeypatch, 1, lambda call: _series(_pressing()))
    failed = experiment.execute(spec, 7)
    assert failed.exit_code == 1 and "puma_launch exited 1" in failed.error


def test_a_bag_recorded_late_is_run_again_once_and_said(tmp_path, monkeypatch, capsys):
    from puma_force_control.tools import experiment
    from puma_force_control.tools.run_data import LateRecording

    def late_first(call):
        if call == 1:
            raise LateRecording("bag: the reference is recorded from t = 0.100 s only")
        return _series(_pressing())
    calls = _fake_launcher(monkeypatch, 0, late_first)
    spec = RunSpec("g", "run", load_scenario("scenarios/line.yaml", "admittance"))
    spec.directory = tmp_path / "run"
    result = experiment.execute(spec, 7)
    assert len(calls) == 2 and result.error == "" and result.metrics is not None
    assert "recorded from t = 0.100 s" in result.details["rerun"]
    assert "g/run: bag: the reference is recorded from t = 0.100 s only; running it again" in (
        capsys.readouterr().out)
    calls.clear()
    always_late = _fake_launcher(monkeypatch, 0, lambda call: late_first(1))
    again = experiment.execute(spec, 7)
    assert len(always_late) == 2 and again.error.startswith("analysis failed: bag: the reference")


def test_resume_reruns_and_names_records_that_do_not_fit(tmp_path, monkeypatch, capsys):
    """Issue 19 MED 10: a valid JSON record with a field more (or less) crashed --resume
    (RunMetrics got an unexpected keyword); such a record is run again and named."""
    ran = []

    def fake_runner(specs, engine, backend, from_bags=False):
        for spec in specs:
            ran.append(spec.label)
            series = _series(_pressing())
            yield RunResult(spec, 0, 0.5, series, compute_metrics(series), "")

    monkeypatch.setitem(engine_mod.RUNNERS, "local", fake_runner)
    raw = load_scenario("scenarios/line.yaml", "admittance")
    specs = sweep_runs("g", raw, "trajectory", "desired_force", [1.0, 2.0, 3.0, 4.0], "v={:g}")
    for spec in specs:
        spec.directory = tmp_path / "runs" / spec.label
    run_specs(specs, tmp_path, Engine("local", 1), "inprocess")
    records = [json.loads(line) for line in (tmp_path / FILE_NAME).read_text().splitlines()]
    records[0]["metrics"]["bogus"] = 1.0          # an extra metric
    records[1]["bogus"] = "x"                     # an extra field
    del records[2]["metrics"]["force_rmse"]       # a missing metric
    (tmp_path / FILE_NAME).write_text("".join(json.dumps(r) + "\n" for r in records))
    ran.clear()
    again, _ = run_specs(specs, tmp_path, Engine("local", 1), "inprocess", resume=True)
    assert ran == ["v=1", "v=2", "v=3"] and again[3].details == {"resumed": True}
    err = capsys.readouterr().err
    assert "line 1 (v=1) does not fit (metrics: unknown field(s) bogus)" in err
    assert "line 2 (v=2) does not fit (unknown field(s) bogus)" in err
    assert "line 3 (v=3) does not fit (metrics: missing field(s) force_rmse)" in err


def _sweep_report(out, extra=()):
    argv = ["scenarios/line.yaml", "--algorithm", "admittance", "--sweep", "trajectory:duration=1.8,2.0,2.2",
            "--backend", "inprocess", "--jobs", "2", "-o", str(out), *extra]
    assert main(argv) == 0
    with open(out / "metrics.csv", encoding="utf-8") as f:
        rows = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(f)]
    report = [line for line in (out / "report.md").read_text().splitlines()
              if not line.startswith("Made by")]
    return rows, report


def test_a_resumed_sweep_reports_what_an_uninterrupted_one_does(tmp_path):
    whole, whole_report = _sweep_report(tmp_path / "whole")
    # interrupted after its first run: keep one line of results.jsonl
    out = tmp_path / "resumed"
    _sweep_report(out)
    log = out / FILE_NAME
    log.write_text(log.read_text().splitlines()[0] + "\n")
    resumed, resumed_report = _sweep_report(out, ["--resume"])
    assert resumed == whole and resumed_report == whole_report
    assert len(log.read_text().splitlines()) == 3
    kept = json.loads(log.read_text().splitlines()[0])
    assert (out / kept["series"]).is_file() and kept["metrics"]["force_rmse"] > 0
    # the header's wall time is this invocation's: it says which runs it did not run
    made_by = (out / "report.md").read_text().splitlines()[2]
    assert ("1 run of these came from an earlier invocation (results.jsonl, --resume), not run "
            f"in this one: their own wall times add up to {kept['wall_time']:.0f} s") in made_by


# -- maps end to end -----------------------------------------------------------------------------

def _read_map(out):
    with open(out / "map.csv", encoding="utf-8") as f:
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def local_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("map_local")
    assert main([*MAP_ARGS, "-o", str(out)]) == 0
    return out


def test_a_small_map_in_process_end_to_end(local_map):
    rows = _read_map(local_map)
    assert len(rows) == 6
    assert {r["class"] for r in rows} <= set(sm.CLASSES)
    cell = {(float(r[KF]), float(r["puma_sim:control_period"])): r["class"] for r in rows}
    assert cell[(0.005, 0.001)] == sm.STABLE          # far inside the closed-form limit
    assert cell[(0.05, 0.003)] != sm.STABLE            # 6x past it (0.0087 at 3 ms)
    text = (local_map / "map.md").read_text()
    assert "## Predicted boundary against measured" in text and "exact ZOH eigenvalues" in text
    for name in ("map_class.png", "map_steady_error_percent.png"):
        assert (local_map / "figures" / name).stat().st_size > 1000
    assert len((local_map / FILE_NAME).read_text().splitlines()) == 6


def test_a_map_resumes_from_its_results(local_map, tmp_path):
    out = tmp_path / "map"
    out.mkdir()
    lines = (local_map / FILE_NAME).read_text().splitlines()
    (out / FILE_NAME).write_text("\n".join(lines[:4]) + "\n")
    assert main([*MAP_ARGS, "-o", str(out), "--resume"]) == 0
    assert _read_map(out) == _read_map(local_map)
    assert "4 taken from results.jsonl" in (out / "map.md").read_text()


def test_map_arguments_are_checked_before_any_run(tmp_path, capsys):
    assert main(["map", "scenarios/line.yaml", "--algorithm", "stiffness", "--grid", f"{KF}=0:1:1",
                 "-o", str(tmp_path)]) == 2
    assert "N must be an integer >= 2" in capsys.readouterr().err
    assert main(["map", "scenarios/line.yaml", "--algorithm", "stiffness", "-o", str(tmp_path)]) == 2
    assert main(["map", "scenarios/line.yaml", "--algorithm", "stiffness", "--grid", f"{KF}=0.001:0.1:2",
                 "--duration", "1.0", "-o", str(tmp_path)]) == 2
    assert "ends before the path does" in capsys.readouterr().err
    assert main(["map", "scenarios/line.yaml", "--algorithm", "stiffness", "--grid",
                 "puma_sim:control_period=0.0005:0.002:4", "-o", str(tmp_path)]) == 2
    assert "whole number of physics steps" in capsys.readouterr().err
    assert main(["map", "scenarios/line.yaml", "--algorithm", "stiffness", "--grid", f"{KF}=0.001:0.2:4:log",
                 "-o", str(tmp_path)]) == 2
    assert "stiffness.k_f: 0.2 is outside [0.0, 0.1]" in capsys.readouterr().err
    assert not (tmp_path / FILE_NAME).exists()


# -- Ray: the same results as the process pool (last in this module: Ray stays up till the end) --

def _short_specs(tmp_path):
    raw = load_scenario("scenarios/line.yaml", "admittance")
    specs = sweep_runs("g", raw, "trajectory", "duration", [1.8, 2.0, 2.2])
    for spec in specs:
        spec.directory = tmp_path / spec.label
    return specs


@pytest.fixture(scope="module")
def local_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("local_runs")
    return run_specs(_short_specs(out), out, Engine("local", 2), "inprocess")[0]


@pytest.fixture(scope="module")
def local_ray(local_map, local_runs):
    """A local Ray for this module (its local-pool runs first: no fork after Ray is up)."""
    import ray
    engine_mod.init_local_ray(2)   # retried once if Ray's start-up times out on a busy machine
    yield ray
    ray.shutdown()


def test_ray_runs_equal_the_process_pools(local_runs, local_ray, tmp_path):
    ray_runs, _ = run_specs(_short_specs(tmp_path), tmp_path, Engine("ray", 2), "inprocess")
    assert local_ray.is_initialized()       # the engine used the running Ray, left it up
    for a, b in zip(local_runs, ray_runs):
        assert a.spec.key == b.spec.key and not a.error and not b.error
        for name in ("t", "tip", "force", "reference", "desired_force"):
            assert np.array_equal(getattr(a.series, name), getattr(b.series, name)), name
        np.testing.assert_equal(a.metrics.as_dict(), b.metrics.as_dict())


def test_ray_runs_name_the_ray_node_that_ran_them(local_ray, tmp_path, capsys):
    """On a cluster the driver says where its runs went: each result (and its results.jsonl
    record) names the Ray node, and the end of the runs counts them per node."""
    runs, _ = run_specs(_short_specs(tmp_path)[:2], tmp_path, Engine("ray", 2), "inprocess")
    node = local_ray.get_runtime_context().get_node_id()   # one node: the driver's
    assert [r.details.get("ray_node") for r in runs] == [node, node]
    records = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert [r["details"]["ray_node"] for r in records] == [node, node]
    assert f"runs per Ray node: {node[:8]} (" in capsys.readouterr().out


def test_a_small_map_on_a_local_ray_equals_the_local_map(local_map, local_ray, tmp_path):
    assert main([*MAP_ARGS, "--engine", "ray", "-o", str(tmp_path)]) == 0
    assert _read_map(tmp_path) == _read_map(local_map)
    assert "engine ray" in (tmp_path / "map.md").read_text()


def test_a_timed_out_ray_start_up_is_retried_once_and_said(monkeypatch, capsys):
    import ray
    calls = []

    def init(**kwargs):
        calls.append(kwargs)
        if len(calls) == 1:
            raise Exception("The current node timed out during startup. This could happen ...")
        return "started"

    monkeypatch.setattr(ray, "init", init)
    monkeypatch.setattr(ray, "shutdown", lambda: calls.append("shutdown"))
    assert engine_mod.init_local_ray(2) == "started"
    assert calls[1] == "shutdown" and calls[2]["num_cpus"] == 2
    assert "Ray's start-up timed out (a busy machine?)" in capsys.readouterr().err
    calls.clear()
    monkeypatch.setattr(ray, "init", lambda **kw: (_ for _ in ()).throw(Exception("other")))
    with pytest.raises(Exception, match="other"):
        engine_mod.init_local_ray(2)


def _children(pid):
    """The pids whose parent is ``pid`` (from /proc)."""
    import os
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", encoding="utf-8") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signalled_campaign_stops_its_workers_and_keeps_what_finished(tmp_path, sig):
    """SIGTERM or SIGINT to the main pid of puma_experiment (in-process runs on a process pool):
    the workers stop with it, within a few seconds, and the finished runs stay in
    results.jsonl for --resume. On main SIGTERM left the workers running."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "campaign"
    proc = subprocess.Popen(
        [sys.executable, "-m", "puma_force_control.tools.experiment", "scenarios/line.yaml",
         "--algorithm", "admittance", "--sweep",
         "trajectory:duration=" + ",".join(f"{1.0 + 0.1 * k:.1f}" for k in range(12)),
         "--backend", "inprocess", "--jobs", "2", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    log = out / FILE_NAME
    try:
        deadline = time.monotonic() + 300.0   # a loaded machine
        while time.monotonic() < deadline and proc.poll() is None and not (
                log.is_file() and log.read_text().strip() and _children(proc.pid)):
            time.sleep(0.2)
        workers = _children(proc.pid)
        assert proc.poll() is None and workers, "the campaign did not get going"
        os.kill(proc.pid, getattr(signal, sig))
        stopped = time.monotonic()
        proc.wait(60.0)
        output = proc.stdout.read()
        took = time.monotonic() - stopped
        gone = lambda: not [w for w in workers if os.path.exists(f"/proc/{w}")  # noqa: E731
                            and open(f"/proc/{w}/stat").read().split()[2] != "Z"]
        end = time.monotonic() + 30.0
        while not gone() and time.monotonic() < end:
            time.sleep(0.2)
        assert gone(), f"workers {workers} still running after {sig}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    print(f"{sig}: stopped in {took:.1f} s")
    assert proc.returncode != 0
    assert "interrupted:" in output and "--resume" in output, output
    kept = log.read_text().splitlines()
    assert 1 <= len(kept) < 12
