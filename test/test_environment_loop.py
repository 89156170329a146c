"""The sampled 1-D admittance contact loop (claim 12's evidence) against a brute-force
simulation of the same loop."""
import numpy as np
import pytest

from puma_force_control.environment_loop import admittance_radius, expm

M, T, K_S = 5.0, 0.001, 5000.0


def test_expm_matches_the_closed_form_of_an_oscillator():
    w = 2.0
    expected = [[np.cos(w), np.sin(w) / w], [-w * np.sin(w), np.cos(w)]]
    np.testing.assert_allclose(expm(np.array([[0.0, 1.0], [-w * w, 0.0]])), expected, atol=1e-12)


def brute_force_growth(k_e, kp, ki, m_tool, periods=600, substeps=20):
    """Per-period growth of the loop's state, simulated with fine RK4 steps under the held
    command (module docstring of environment_loop), from a 1 mm push."""
    k_se = K_S * k_e / (K_S + k_e)
    z = np.array([0.001, 0.0, 0.0, 0.0])   # x, v, y (tool), w
    integral = 0.0

    def deriv(z, u):
        x, v, y, w = z
        if m_tool > 0.0:
            f = K_S * (x - y)
            return np.array([v, u - f / M, w, (f - k_e * y) / m_tool])
        return np.array([v, u - k_se * x / M, 0.0, 0.0])

    h, late = T / substeps, 0.0
    for k in range(periods):
        f = K_S * (z[0] - z[2]) if m_tool > 0.0 else k_se * z[0]
        e = -f
        x_c = kp * e + ki * integral
        integral += T * e
        u = 50.0 ** 2 * (x_c - z[0]) - 2 * 0.8 * 50.0 * z[1]
        for _ in range(substeps):
            k1 = deriv(z, u)
            k2 = deriv(z + h / 2 * k1, u)
            k3 = deriv(z + h / 2 * k2, u)
            k4 = deriv(z + h * k3, u)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # a linear loop: rescale the state each period (no overflow), keep the growth
        norm = float(np.linalg.norm(np.r_[z, integral]))
        z, integral = z / norm, integral / norm
        if k >= periods // 2:
            late += np.log(norm)
    return float(np.exp(late / (periods - periods // 2)))


@pytest.mark.parametrize("k_e, kp, ki, m_tool", [
    (1e6, 0.0008, 2.0, 0.0),       # unstable: the integral too strong for the servo's lag
    (1e6, 0.05, 0.01, 0.0),        # unstable: kp too large at 1 ms
    (5000.0, 0.0008, 2.0, 1.0)])   # unstable, with the tool between the springs
def test_the_spectral_radius_is_the_simulated_growth(k_e, kp, ki, m_tool):
    radius = admittance_radius(K_S, k_e, M, T, kp, ki, m_tool=m_tool)
    assert radius > 1.0
    assert brute_force_growth(k_e, kp, ki, m_tool) == pytest.approx(radius, rel=5e-3)


def test_the_thesis_gains_are_stable_near_the_sensor_stiffness_with_and_without_a_tool():
    for k_e in (500.0, 2500.0, 5000.0, 10000.0, 50000.0):
        for m_tool in (0.0, 1.0):
            assert admittance_radius(K_S, k_e, M, T, 0.0008, 0.01, m_tool=m_tool) < 1.0


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        admittance_radius(K_S, -1.0, M, T, 0.0008, 0.01)
