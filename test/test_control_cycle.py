"""ControlCycle (no ROS): the node's cycle on the PUMA model against a spring wall."""
import numpy as np
import pytest

from puma_force_control.control import ALGORITHMS, ControlCycle, JointSpaceInnerLoop, Reference
from puma_force_control.control.base import Measurement
from puma_force_control.force_sensing import ToolCompensation
from puma_force_control.robots.puma import PumaModel

DEFAULT_INITIAL_JOINT_POSITIONS = PumaModel().initial_joint_positions  # the thesis start

DT = 0.001
K_WALL = 5000.0
TIP = (0.0, 0.0, 0.12)


@pytest.fixture(scope="module")
def model():
    return PumaModel()


class Arm:
    """The model's forward dynamics, a spring wall at x = wall_x, the sim's F/T sensor model."""

    def __init__(self, model, wall_x=None):
        self.model = model
        self.q = DEFAULT_INITIAL_JOINT_POSITIONS.copy()
        self.qd = np.zeros(6)
        p, self.R0 = model.fk(self.q)
        self.p0 = p
        self.wall_x = p[0] + 0.002 if wall_x is None else wall_x
        self.k = 0
        self._com_velocity = None

    @property
    def t(self):
        return self.k * DT

    def contact(self):
        p = self.model.fk(self.q)[0]
        return np.array([K_WALL * max(0.0, p[0] - self.wall_x), 0.0, 0.0])

    def reading(self, extra_force=(0.0, 0.0, 0.0)):
        """F/T force reading (sensor frame) of the current state."""
        m = self.model
        R = m.fk(self.q)[1]
        twist = m.jacobian(self.q) @ self.qd
        v = twist[:3] + np.cross(twist[3:], R @ (m.tool_com - np.array(TIP)))
        a = np.zeros(3) if self._com_velocity is None else (v - self._com_velocity) / DT
        self._com_velocity = v
        return R.T @ (m.tool_mass * (m.gravity - a) - self.contact() - extra_force)

    def advance(self, tau):
        force = self.contact()
        J = self.model.jacobian(self.q)
        qdd = self.model.forward_dynamics(self.q, self.qd, tau - J[:3].T @ force)
        self.qd = self.qd + DT * qdd
        self.q = self.q + DT * self.qd
        self.k += 1

    def reference(self, force=15.0):
        return Reference(np.array([self.wall_x, self.p0[1], self.p0[2]]), self.R0,
                         force=np.array([force, 0.0, 0.0]))


def new_cycle(model, algorithm="admittance", **kwargs):
    return ControlCycle(model, algorithm, tip_offset=TIP, **kwargs)


def run(cycle, arm, steps, reference=None):
    reference = reference or arm.reference()
    torques = []
    for _ in range(steps):
        tau = cycle.step(arm.t, arm.q, arm.qd, arm.reading(), reference)
        torques.append(tau)
        arm.advance(tau)
    return np.array(torques)


def test_cycle_is_the_benchmark_sequence_bit_for_bit(model):
    """observe -> a_c -> F -> Measurement -> law, reset on the first step with dt = 0."""
    arm_a, arm_b = Arm(model), Arm(model)
    cycle = new_cycle(model, "admittance", gains={"kp": 8e-4})
    torques = run(cycle, arm_a, 30)
    law = ALGORITHMS["admittance"](JointSpaceInnerLoop(model), kp=8e-4)
    sensing = ToolCompensation(model, TIP)
    reference = arm_b.reference()
    for k in range(30):
        state = law.inner.observe(arm_b.q, arm_b.qd)
        a = sensing.com_acceleration(arm_b.t, state.rotation, state.jacobian @ arm_b.qd)
        f = sensing(state.rotation, arm_b.reading(), a)
        m = Measurement(arm_b.t, arm_b.q, arm_b.qd, f)
        if k == 0:
            law.reset(m, reference)
        tau = law.step(m, reference, 0.0 if k == 0 else DT, state)
        assert np.array_equal(tau, torques[k]), k
        arm_b.advance(tau)
    assert cycle.restarts == 0 and not cycle.backing_off
    assert np.all(np.isfinite(cycle.force)) and cycle.force[0] > 0.0  # in contact
    np.testing.assert_array_equal(cycle.modified_position, cycle.law.modified_position)
    np.testing.assert_array_equal(cycle.force_error, cycle.law.force_error)


@pytest.mark.parametrize("target", ["impedance", "hybrid_impedance"])  # stateful laws
def test_switch_is_bumpless(model, target):
    arm = Arm(model)
    cycle = new_cycle(model, "admittance")
    run(cycle, arm, 200)
    reference = arm.reference()
    before = cycle.step(arm.t, arm.q, arm.qd, arm.reading(), reference)
    cycle.switch(target)
    assert cycle.algorithm == "admittance"  # at the next step
    arm.k += 1  # the same state one step later: the new law reproduces the last command
    after = cycle.step(arm.t, arm.q, arm.qd, arm.reading(), reference)
    assert cycle.algorithm == target and cycle.restarts == 0
    scale = np.abs(before).max()
    assert np.abs(after - before).max() < 0.05 * scale
    with pytest.raises(ValueError):
        cycle.switch("nope")


def test_backs_off_above_max_contact_force_and_resumes_bumplessly(model):
    arm = Arm(model, wall_x=10.0)  # no wall: the extra force is all the contact there is
    cycle = new_cycle(model, "stiffness", max_contact_force=100.0)
    reference = arm.reference(force=0.0)
    cycle.step(arm.t, arm.q, arm.qd, arm.reading(), reference)
    arm.k += 1
    push = np.array([150.0, 0.0, 0.0])  # F along +x: retreat along -x
    tau = cycle.step(arm.t, arm.q, arm.qd, arm.reading(push), reference)
    assert cycle.backing_off
    np.testing.assert_allclose(cycle.force, push, atol=1e-9)
    p = model.fk(arm.q)[0]
    np.testing.assert_allclose(cycle.modified_position, p - [0.005, 0.0, 0.0], atol=1e-12)
    expected = cycle.inner.torque(cycle.inner.observe(arm.q, arm.qd), p - [0.005, 0.0, 0.0],
                                  reference.rotation)
    np.testing.assert_allclose(tau, expected, atol=1e-9)
    arm.k += 1
    cycle.step(arm.t, arm.q, arm.qd, arm.reading([95.0, 0.0, 0.0]), reference)
    assert cycle.backing_off  # hysteresis: 10 % below the limit to release
    assert cycle.backoffs == 1  # one back-off, however many cycles it lasts
    arm.k += 1
    cycle.step(arm.t, arm.q, arm.qd, arm.reading([50.0, 0.0, 0.0]), reference)
    assert not cycle.backing_off
    assert cycle.restarts == 0
    arm.k += 1
    cycle.step(arm.t, arm.q, arm.qd, arm.reading(push), reference)
    assert cycle.backing_off and cycle.backoffs == 2  # a new one counts


def test_discontinuity_restarts_afresh(model, caplog):
    """A sim reset (clock moves one step, the joints jump back): the next command is a fresh
    start's, bit for bit; continuous steps and holds are not discontinuities."""
    arm = Arm(model)
    cycle = new_cycle(model, "admittance")
    run(cycle, arm, 150)
    assert cycle.restarts == 0
    cycle.inner._last_target = np.full(6, 9.0)  # a stale IK target must not survive
    reset, twin = Arm(model), Arm(model)
    reset.k = twin.k = arm.k  # the reset state, one step after the last one
    fresh = new_cycle(model, "admittance")
    with caplog.at_level("WARNING"):
        torques = run(cycle, reset, 20)
    assert cycle.restarts == 1
    assert sum("discontinuity" in r.message for r in caplog.records) == 1
    np.testing.assert_array_equal(run(fresh, twin, 20), torques)
    assert cycle.inner._last_target is None or np.all(np.abs(cycle.inner._last_target) < 9.0)


def test_time_not_advancing_restarts(model):
    arm = Arm(model)
    cycle = new_cycle(model, "stiffness")
    run(cycle, arm, 10)
    arm.k -= 1
    cycle.step(arm.t, arm.q, arm.qd, arm.reading(), arm.reference())
    assert cycle.restarts == 1
    cycle.restart()
    arm.k += 1
    cycle.step(arm.t, arm.q, arm.qd, arm.reading(), arm.reference())
    assert cycle.restarts == 1  # an explicit restart is not counted as a discontinuity


def test_hold_then_bumpless_restart(model):
    arm = Arm(model)
    cycle = new_cycle(model, "admittance")
    run(cycle, arm, 50)
    hold = cycle.hold(arm.t, arm.q, arm.qd)
    np.testing.assert_array_equal(cycle.last_torque, hold)
    arm.advance(hold)
    cycle.step(arm.t, arm.q, arm.qd, arm.reading(), arm.reference())
    assert cycle.restarts == 0


def test_a_lowpassed_sensor_reads_no_force_in_free_motion_once_compensated_alike():
    """puma_sim's ft_lowpass_hz filters the tool's weight and inertia with the contact force; the
    controller's compensation must filter its model term the same way (ft_lowpass_hz), or the
    difference reads as contact force (hundreds of N in the thesis' start transient)."""
    from puma_force_control.tools.inprocess import load_params, run_scenario

    params = load_params("scenarios/line.yaml")

    def peak(period, controller_lowpass):
        run = run_scenario(params, {
            "puma_sim": {"surface": "none", "ft_lowpass_hz": 30.0, "control_period": period},
            "force_controller": {"ft_lowpass_hz": controller_lowpass}}, duration=1.0)
        return np.linalg.norm(run.measured_force, axis=1).max()

    assert peak(0.0, 30.0) < 1e-9          # every sample seen: the same filter, exactly
    assert peak(0.002, 30.0) < 2.0         # every other sample: the filters nearly agree
    assert peak(0.002, 0.0) > 100.0        # unmatched


# -- hardening: non-finite output, the desired-force clamp, the back-off of every law ------------

def test_a_non_finite_torque_is_never_returned(model, caplog):
    """A finite but absurd joint state (qd = 1e200) overflows the model: the cycle sends the
    gravity hold instead, says why, and restarts the law afresh."""
    arm = Arm(model)
    cycle = new_cycle(model, "admittance")
    run(cycle, arm, 20)
    with caplog.at_level("ERROR"):
        tau = cycle.step(arm.t, arm.q, np.full(6, 1e200), arm.reading(), arm.reference())
    assert np.all(np.isfinite(tau))
    np.testing.assert_array_equal(tau, model.gravity_torque(arm.q))
    assert cycle.non_finite_outputs == 1
    assert any("non-finite torque from admittance" in r.message for r in caplog.records)
    arm.k += 1
    tau = cycle.step(arm.t, arm.q, arm.qd, arm.reading(), arm.reference())  # fresh again
    assert np.all(np.isfinite(tau)) and cycle.non_finite_outputs == 1
    hold = cycle.hold(arm.t + DT, arm.q, np.full(6, 1e200))
    assert np.all(np.isfinite(hold)) and cycle.non_finite_outputs == 2


def test_a_desired_force_above_max_contact_force_is_clamped_to_it(model, caplog):
    """The law sees F_D scaled to max_contact_force: the same command, bit for bit, as when asked
    for max_contact_force itself; a warning when the clamp starts, a line when it ends."""
    arms = Arm(model), Arm(model)
    cycles = new_cycle(model, "explicit_force"), new_cycle(model, "explicit_force")
    with caplog.at_level("INFO"):
        for _ in range(30):
            taus = [c.step(a.t, a.q, a.qd, a.reading(), a.reference(force))
                    for c, a, force in zip(cycles, arms, (1e6, 100.0))]
            assert np.array_equal(*taus)
            for arm, tau in zip(arms, taus):
                arm.advance(tau)
        assert cycles[0].force_clamped and not cycles[1].force_clamped
        cycles[0].step(arms[0].t, arms[0].q, arms[0].qd, arms[0].reading(), arms[0].reference())
    assert not cycles[0].force_clamped
    messages = [r.message for r in caplog.records]
    assert sum("desired force 1e+06 N exceeds max_contact_force 100.0 N" in m
               for m in messages) == 1
    assert any("within max_contact_force again" in m for m in messages)
    cycles[1].max_contact_force = 50.0  # live, and it bounds the laws' force integrators too
    assert all(law.force_limit == 50.0 for law in cycles[1].laws.values())


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_the_back_off_holds_for_every_law(algorithm):
    """F_D = 1e6 N and a path 50 mm inside the wall (5 mm for admittance, whose target would be
    out of reach): whatever the law, once the first contact's impact has been backed off, the
    contact force stays within 5 % of max_contact_force (100 N). On main explicit force and
    hybrid pressed 230 N and 162 N, implicit force (a stateless law) pressed straight back
    through the limit each time the back-off released (235 N)."""
    from puma_force_control.tools.inprocess import load_params, run_scenario

    offset = 0.005 if algorithm in ("admittance", "adaptive_admittance") else 0.05
    result = run_scenario(load_params("scenarios/line.yaml", algorithm),
                          {"trajectory": {"desired_force": 1e6, "surface_offset": offset}},
                          duration=2.0)
    force = np.linalg.norm(result.series.force, axis=1)
    assert result.divergences == 0
    assert force.max() > 85.0  # it does press into the limit
    over = np.flatnonzero(force > 100.0)
    released = 0 if not over.size else over[0] + np.flatnonzero(force[over[0]:] < 90.0)[0]
    assert force[released:].max() < 105.0, f"{force[released:].max():.1f} N after the back-off"


def _set_point_sequence(algorithm, changes, end, overrides=None):
    """The line task in-process with F_D scaled by each change's factor from its time on:
    ((t, F_x) rows, the run)."""
    from puma_force_control.tools.inprocess import load_params, run_scenario
    result = run_scenario(load_params("scenarios/line.yaml", algorithm),
                          {**(overrides or {}), "trajectory": {"duration": end}},
                          force_scale=lambda t: ([1.0] + [k for t0, k in changes if t >= t0])[-1])
    return np.column_stack([result.series.t, result.series.force[:, 0]]), result


SEQUENCE = ((2.0, 200.0 / 15.0), (4.0, 5.0 / 15.0))   # 15 N, 200 N from 2 s, 5 N from 4 s


@pytest.mark.parametrize("algorithm", ["admittance", "hybrid", "explicit_force",
                                       "hybrid_impedance"])
def test_integrating_laws_settle_within_a_second_of_the_last_set_point_change(algorithm):
    """15 N -> 200 N (clamped to max_contact_force, 100 N) for 2 s -> 5 N: within 1 s of the last
    change the force is within 1 N of 5 N and stays there. On main admittance kept 15 N for the
    whole 5 N phase (its target out of reach, the integrator winding up), explicit force pressed
    nothing (its integrator wound down while the tool left the wall)."""
    rows, result = _set_point_sequence(algorithm, SEQUENCE, end=5.6)
    t, force = rows.T
    assert force[(t > 2.0) & (t < 4.0)].max() < 105.0
    settled = force[t >= 5.0]
    assert np.abs(settled - 5.0).max() < 1.0, f"{settled.min():.2f} .. {settled.max():.2f} N"
    assert result.non_finite_outputs == 0


def test_admittance_does_not_wind_up_while_its_target_is_out_of_reach():
    """With max_contact_force 250 N the 200 N set-point is not clamped: X_c leaves the arm's
    reach at once (k_p E alone is 0.15 m), the integrator holds instead of winding up, and the
    5 N phase settles within a second (on main: 15 N for the rest of the run)."""
    rows, result = _set_point_sequence(
        "admittance", SEQUENCE, end=5.6, overrides={"force_controller": {"max_contact_force": 250.0}})
    t, force = rows.T
    assert result.ik_failures > 100  # the modified reference was out of reach
    assert np.abs(force[t >= 5.0] - 5.0).max() < 1.0


# -- zeroing the F/T reading (force_sensing.ForceTare) -------------------------------------------
def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_tare_takes_the_mean_at_rest_in_the_sensor_frame_and_says_why_it_refuses():
    from puma_force_control.force_sensing import ForceTare

    tare = ForceTare(samples=4, max_force=10.0, max_speed=0.01)
    assert tare.tare() == (False, pytest.approx(tare.tare()[1]))
    assert "no F/T reading yet" in tare.tare()[1]
    R = _rotation(0.7)
    bias = np.array([5.0, -1.0, 0.5])                  # sensor frame
    rng = np.random.default_rng(1)
    for k in range(10):
        noise = rng.normal(0.0, 0.01, 3) if k >= 6 else np.full(3, 3.0)  # the old ones drop out
        tare.observe(R, R @ (bias + noise), np.zeros(6))
    ok, message = tare.tare()
    assert ok and "mean of 4 readings at rest" in message
    assert tare.offset == pytest.approx(bias, abs=0.02)
    # the offset turns with the sensor: at another orientation the same bias reads zero
    R2 = _rotation(-1.2)
    assert tare(R2, R2 @ bias) == pytest.approx(np.zeros(3), abs=0.02)
    assert tare.observe(R2, R2 @ bias, np.zeros(6)) == pytest.approx(np.zeros(3), abs=0.02)

    tare.observe(R2, R2 @ bias, np.full(6, 0.02))
    ok, message = tare.tare()
    assert not ok and message.startswith("moving: max |qd| = 0.02 rad/s > tare_max_speed 0.01")
    tare.observe(R2, R2 @ bias + np.array([15.0, 0.0, 0.0]), np.zeros(6))
    ok, message = tare.tare()
    assert not ok and message.startswith("in contact: |F| = 15 N > tare_max_force 10 N")
    tare.observe(R2, R2 @ bias, np.zeros(6))
    tare.pressing = True
    ok, message = tare.tare()
    assert not ok and "desired force is applied" in message
    tare.pressing = False
    before = tare.offset.copy()
    assert tare.tare()[0] and tare.offset == pytest.approx(before, abs=0.02)
    with pytest.raises(ValueError, match="whole number"):
        ForceTare(samples=0)
    with pytest.raises(ValueError, match="max_force must be positive"):
        ForceTare(max_force=-1.0)


def test_tare_at_start_uses_the_first_readings_at_rest_and_then_stops():
    from puma_force_control.force_sensing import ForceTare

    tare = ForceTare(samples=3, at_start=True)
    R = np.eye(3)
    first = tare.observe(R, np.array([4.0, 0.0, 0.0]), np.zeros(6))
    assert first == pytest.approx(np.zeros(3))          # tared from the first sample on
    tare.observe(R, np.array([6.0, 0.0, 0.0]), np.zeros(6))
    assert tare.offset == pytest.approx([5.0, 0.0, 0.0])
    tare.observe(R, np.array([5.0, 0.0, 0.0]), np.zeros(6))
    tare.observe(R, np.array([9.0, 0.0, 0.0]), np.zeros(6))  # past `samples`: frozen
    assert tare.offset == pytest.approx([5.0, 0.0, 0.0]) and tare.tares == 1
    moving = ForceTare(samples=3, at_start=True)
    moving.observe(R, np.array([4.0, 0.0, 0.0]), np.zeros(6))
    moving.observe(R, np.array([8.0, 0.0, 0.0]), np.full(6, 1.0))  # moving: frozen at once
    moving.observe(R, np.array([8.0, 0.0, 0.0]), np.zeros(6))
    assert moving.offset == pytest.approx([4.0, 0.0, 0.0])
    late = ForceTare(samples=3, at_start=True)
    late.observe(R, np.array([4.0, 0.0, 0.0]), np.full(6, 1.0))     # not at rest at the start
    late.observe(R, np.array([4.0, 0.0, 0.0]), np.zeros(6))
    assert late.offset == pytest.approx(np.zeros(3)) and late.tares == 0


def _steady_contact(model, bias, steps=3000, **kwargs):
    """Admittance on the model arm, the F/T reading biased by ``bias`` (sensor frame): the mean
    contact force (N, along u1) over the last 0.5 s, and the cycle."""
    arm = Arm(model)
    cycle = new_cycle(model, **kwargs)
    reference = arm.reference()
    forces = []
    for k in range(steps):
        tau = cycle.step(arm.t, arm.q, arm.qd, arm.reading() + bias, reference)
        arm.advance(tau)
        if k >= steps - 500:
            forces.append(arm.contact()[0])
    return float(np.mean(forces)), cycle


def test_a_biased_sensor_settles_off_untared_and_on_f_d_when_tared_at_start(model):
    R0 = model.fk(DEFAULT_INITIAL_JOINT_POSITIONS)[1]
    bias = 5.0 * R0.T @ np.array([1.0, 0.0, 0.0])    # reads as 5 N along u1 more
    clean, _ = _steady_contact(model, np.zeros(3))
    untared, _ = _steady_contact(model, bias)
    tared, cycle = _steady_contact(model, bias, tare_at_start=True)
    assert clean == pytest.approx(15.0, rel=0.01)
    # F = m g - R f_s: a +5 N bias along u1 of the reading is F 5 N lower, which the law makes up
    assert untared == pytest.approx(20.0, abs=0.3)
    assert tared == pytest.approx(15.0, rel=0.01)
    # the offset is F's (sensor frame): minus the reading's bias
    assert cycle.zero.offset == pytest.approx(-bias, abs=1e-3) and cycle.zero.tares == 1


def test_a_held_arm_feeds_the_tare(model):
    arm = Arm(model)
    cycle = new_cycle(model)
    bias = np.array([0.0, 0.0, 5.0])
    assert "no F/T reading yet" in cycle.tare()[1]
    for _ in range(20):
        tau = cycle.hold(arm.t, arm.q, arm.qd, ft_force=arm.reading() + bias)
        arm.advance(tau)
    ok, message = cycle.tare()
    assert ok, message
    assert cycle.zero.offset == pytest.approx(-bias, abs=0.05)
