"""Run metrics on synthetic signals whose answers are known in closed form."""
import numpy as np
import pytest

from puma_force_control.analysis import RunSeries, compute_metrics

DT = 0.001


def series(force_x, t=None, tip=None, reference=None, **kw):
    t = np.arange(len(force_x)) * DT if t is None else t
    n = len(t)
    force = np.zeros((n, 3))
    force[:, 0] = force_x
    tip = np.zeros((n, 3)) if tip is None else tip
    reference = np.zeros((n, 3)) if reference is None else reference
    desired = np.tile([15.0, 0.0, 0.0], (n, 1))
    return RunSeries(t=t, tip=tip, force=force, reference=reference, desired_force=desired, **kw)


def test_step_to_set_point_settles_immediately():
    f = np.where(np.arange(3000) >= 1000, 15.0, 0.0)
    m = compute_metrics(series(f))
    assert m.time_to_first_contact == pytest.approx(1.0)
    assert m.overshoot_percent == 0.0
    assert m.settling_time == 0.0
    assert m.steady_state_mean == pytest.approx(15.0)
    assert m.force_rmse == pytest.approx(0.0)
    assert m.contact_losses == 0


def test_underdamped_response_overshoot_and_settling():
    t = np.arange(4000) * DT
    zeta, wn = 0.3, 20.0
    wd = wn * np.sqrt(1 - zeta ** 2)
    tau = np.clip(t - 1.0, 0.0, None)
    response = 1 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * tau))
    f = np.where(t >= 1.0, 15.0 * response, 0.0)
    m = compute_metrics(series(f, t=t))
    expected_overshoot = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2))
    assert m.overshoot_percent == pytest.approx(expected_overshoot, rel=1e-3)
    # 2 % settling of a second-order system: the envelope bound 4/(zeta wn) is an upper bound
    assert 0.2 < m.settling_time < 4.0 / (zeta * wn) + 0.05


def test_contact_losses_are_counted_with_hysteresis():
    f = np.zeros(5000)
    f[1000:2000] = 10.0
    f[2000:2002] = 0.3      # dip inside the hysteresis band: not a loss
    f[2002:3000] = 10.0
    f[3000:3500] = 0.0      # a real loss
    f[3500:] = 10.0
    m = compute_metrics(series(f))
    assert m.contact_losses == 1
    assert m.steady_state_mean == pytest.approx(10.0)


def test_path_rmse_ignores_the_normal_direction():
    n = 2000
    tip = np.zeros((n, 3))
    tip[:, 0] = 0.003         # pressed 3 mm into the wall: along F_D, not a path error
    tip[:, 1] = 0.002         # 2 mm off along the wall
    m = compute_metrics(series(np.full(n, 15.0), tip=tip))
    assert m.path_rmse == pytest.approx(0.002)


def test_no_contact_reports_nan_not_garbage():
    m = compute_metrics(series(np.zeros(1000)))
    assert np.isnan(m.force_rmse) and np.isnan(m.time_to_first_contact)
    assert m.contact_losses == 0 and not m.diverged


def test_bad_series_is_rejected():
    with pytest.raises(ValueError, match="strictly increasing"):
        series(np.zeros(3), t=np.array([0.0, 0.0, 0.1]))
    with pytest.raises(ValueError, match="shape"):
        RunSeries(t=np.arange(3.0), tip=np.zeros((2, 3)), force=np.zeros((3, 3)),
                  reference=np.zeros((3, 3)), desired_force=np.zeros((3, 3)))


def test_figures_are_written(tmp_path):
    from puma_force_control import plots

    t = np.arange(2000) * DT
    tip = np.column_stack([0.6 + 0.003 * (t > 1), 0.1 * np.cos(t), 0.1 * np.sin(t)])
    runs = [("a", series(np.where(t > 1, 15.0, 0.0), t=t, tip=tip, reference=tip)),
            ("b", series(np.where(t > 1, 12.0, 0.0), t=t, tip=tip, reference=tip))]
    outputs = {
        "pos.png": lambda p: plots.plot_positions(runs, p, "positions"),
        "force.png": lambda p: plots.plot_forces(runs, p, "forces", axes_to_plot=(0, 1)),
        "path.png": lambda p: plots.plot_drawn_path(runs[0][1], p, "path", discontinuous=True),
        "cmp.png": lambda p: plots.plot_comparison(runs, p, "comparison"),
    }
    for name, draw in outputs.items():
        draw(tmp_path / name)
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_first_contact_after_the_path_still_gives_metrics():
    f = np.where(np.arange(3000) >= 2500, 15.0, 0.0)
    m = compute_metrics(series(f, path_end=2.0))
    assert m.time_to_first_contact == pytest.approx(2.5)
    assert m.steady_state_mean == pytest.approx(15.0)



def test_contact_is_any_ground_truth_force_and_episodes_are_its_runs():
    from puma_force_control.analysis import contact_episodes, contact_mask

    f = np.zeros(1000)
    f[100:300] = 0.25          # a 0.25 N contact is still contact
    f[500:] = 15.0
    assert contact_mask(f).sum() == 700
    assert contact_episodes(series(f)) == [(100, 300), (500, 1000)]


def test_instability_sees_repeated_losses_and_sustained_swings_not_one_bounce():
    from puma_force_control.analysis import instability

    t = np.arange(4000) * DT
    steady = np.where(t > 0.1, 15.0, 0.0)
    one_bounce = steady.copy()
    one_bounce[(t > 0.15) & (t < 0.2)] = 0.0
    assert instability(series(steady)) == "" and instability(series(one_bounce)) == ""
    chatter = np.where((t > 0.1) & (np.floor(t / 0.01) % 2 == 0), 0.3, 0.0)
    assert "contact losses" in instability(series(chatter))
    swing = np.where(t > 0.1, 15.0 + 10.0 * np.sin(60.0 * t), 0.0)
    assert "swings" in instability(series(swing))
    assert instability(series(np.where(t > 0.1, np.inf, 0.0))) == "diverged"


def test_a_run_that_never_touches_is_no_contact_never_stable():
    from puma_force_control.analysis import NO_CONTACT, instability

    verdict = instability(series(np.zeros(2000)))
    assert verdict == NO_CONTACT and verdict   # truthy: ``not instability(run)`` is False


def test_the_back_off_count_comes_into_the_metrics():
    from puma_force_control.analysis import compute_metrics

    t = np.arange(2000) * DT
    run = series(np.where(t > 0.1, 15.0, 0.0))
    assert compute_metrics(run).backoffs == 0
    run.extra["backoffs"] = 3
    assert compute_metrics(run).backoffs == 3


def test_bounces_need_a_free_flight_and_report_approach_and_leaving_speeds():
    from puma_force_control.analysis import bounces

    t = np.arange(1000) * DT
    x = np.where(t < 0.3, 0.5 + 0.1 * t / 0.3, 0.6 - 0.2 * (t - 0.3))   # in at 1/3, out at 0.2
    f = np.where((t >= 0.29) & (t < 0.31), 10.0, 0.0)
    tip = np.column_stack([x, 0 * t, 0 * t])
    (t_in, v_in, t_out, v_out), = bounces(series(f, tip=tip))
    assert v_in == pytest.approx(1 / 3, rel=1e-6) and v_out == pytest.approx(0.2, rel=1e-6)
    assert bounces(series(f, tip=tip), min_flight=10.0) == []


def test_force_slope_and_holding_contact():
    from puma_force_control.analysis import force_slope, holds_contact

    t = np.arange(3000) * DT
    run = series(np.where(t > 0.1, 15.0 - 0.5 * t, 0.0))
    assert force_slope(run, 0.5, 2.5) == pytest.approx(-0.5)
    assert holds_contact(run)
    assert not holds_contact(series(np.where(t < 2.8, 15.0, 0.0)))
