"""The admittance contact loop of the thesis' 1-D model, sampled, with or without a tool mass
between the sensor spring and the wall (ROS-free): the evidence for claim 12 (tools/claims.py).

Along the surface normal (SI units: m, s, N, kg): the tip, of effective mass ``m``, is driven by
the joint servo as a held acceleration command u = wn^2 (x_c - x) - 2 zeta wn v (computed at each
period T from the sampled state, zero-order hold), and pushed back by the sensor force F:

* without a tool mass (the thesis' eq. 4.16, springs in series): F = k_SE x, k_SE = k_S k_E /
  (k_S + k_E);
* with a tool mass ``m_t`` between them: F = k_S (x - y) is what the sensor reads, and
  m_t y'' = k_S (x - y) - k_E y.

The admittance law (eq. 3.11, PID on E = F_D - F) moves the servo's target: x_c = kp E + ki I +
kd (E_k - E_k-1) / T, I += T E. The loop's spectral radius (< 1: stable) is that of the exact
discretisation over T (the matrix exponential of the continuous part).
"""
import numpy as np


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices)."""
    a = np.asarray(a, float)
    norm = float(np.max(np.sum(np.abs(a), axis=1))) if a.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / 2.0 ** squarings
    result, term = np.eye(len(a)), np.eye(len(a))
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def admittance_radius(k_s, k_e, m, period, kp, ki, kd=0.0, wn=50.0, zeta=0.8, m_tool=0.0):
    """Spectral radius of the sampled admittance contact loop (module docstring); < 1 stable."""
    if min(k_s, k_e, m, period) <= 0.0 or m_tool < 0.0:
        raise ValueError("k_s, k_e, m and period must be positive, m_tool >= 0")
    if m_tool > 0.0:
        # plant state [x, v, y, w]; the sensor reads k_S (x - y)
        a = np.array([[0.0, 1.0, 0.0, 0.0],
                      [-k_s / m, 0.0, k_s / m, 0.0],
                      [0.0, 0.0, 0.0, 1.0],
                      [k_s / m_tool, 0.0, -(k_s + k_e) / m_tool, 0.0]])
        sensor = np.array([k_s, 0.0, -k_s, 0.0])
    else:
        k_se = k_s * k_e / (k_s + k_e)
        a = np.array([[0.0, 1.0], [-k_se / m, 0.0]])
        sensor = np.array([k_se, 0.0])
    n = len(a)
    b = np.zeros(n)
    b[1] = 1.0
    # exact ZOH over T: [[A, b], [0, 0]] exponentiated
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = a, b
    phi = expm(aug * period)
    ad, bd = phi[:n, :n], phi[:n, n]
    # closed loop on [plant, I, E_prev]; E = -sensor . z (F_D is an input, not in the loop)
    size = n + 2
    e_row = np.zeros(size)
    e_row[:n] = -sensor
    x_c = kp * e_row + kd / period * e_row
    x_c[n] += ki
    x_c[n + 1] -= kd / period
    u = wn ** 2 * x_c
    u[0] -= wn ** 2
    u[1] -= 2.0 * zeta * wn
    closed = np.zeros((size, size))
    closed[:n, :] = np.outer(bd, u)
    closed[:n, :n] += ad
    closed[n, :] = period * e_row
    closed[n, n] += 1.0
    closed[n + 1, :] = e_row
    return float(np.max(np.abs(np.linalg.eigvals(closed))))
