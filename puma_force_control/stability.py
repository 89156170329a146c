"""Stability limits of the force laws in contact: closed forms and the bisection that measures them.

A digital controller's sample time T is what limits the force gains (thesis section 5.1: "as the
K_F parameter increased over 0.01 ... system becomes unstable"). For a tip pressed on the wall of
stiffness k_SE (eq. 4.16), where a derivation holds:

* stiffness K_F, and admittance k_p (the same proportional loop, X_c = X_D + k_p E): the joint
  servo (K_p = wn^2 M, M diagonal) sees the force feedback as extra stiffness, so the contact
  loop's natural frequency is wn_c = wn sqrt(1 + K_F k_SE); a loop sampled and held for T stays
  stable while wn_c T < 1:

      K_F,crit = ((1 / (wn T))^2 - 1) / k_SE                (0.080, 0.020, 0.0087 m/N at 1, 2, 3 ms)

* admittance k_i, the discrete accommodation limit: with an ideal servo (X = X_c) the integrator
  I_k+1 = I_k + k_i T E_k has the pole 1 - k_i k_SE T / (1 + k_p k_SE), which leaves the unit
  circle at

      k_i,crit = 2 (1 + k_p k_SE) / (k_SE T)

  an upper bound: the servo's own lag (wn = 50 rad/s) destabilises the loop well before.
* hybrid k_i, the same argument on the Cartesian PI (position subspace removed along the normal,
  quasi-static: F = (k_p F_D + I) / (1 + k_p)): k_i,crit = 2 (1 + k_p) / T. It does not hold:
  the tip's mass on k_SE forms a contact mode damped only by the servo's K_v, which the PI
  destabilises long before; printed to show how far off the quasi-static view is.
* impedance: no closed form (the target impedance M, D, K in series with the servo and the wall
  is a fourth-order sampled loop, and the bounce it shows is a contact loss, outside any linear
  model); only the measured limit.

``bisect`` measures a limit: each probe is a full simulation judged stable or not
(``analysis.instability``), bisected in log space between a stable and an unstable gain.
"""
import math


def stiffness_closed_form(wn, period, k_se) -> float:
    """K_F,crit (m/N) of wn T sqrt(1 + K_F k_SE) = 1; nan when wn T >= 1 (never stable)."""
    x = 1.0 / (wn * period)
    return (x * x - 1.0) / k_se if x > 1.0 else float("nan")


def admittance_ki_closed_form(kp, period, k_se) -> float:
    """k_i,crit (m/(N s)) of the integrator pole 1 - k_i k_SE T / (1 + k_p k_SE) = -1."""
    return 2.0 * (1.0 + kp * k_se) / (k_se * period)


def hybrid_ki_closed_form(kp, period) -> float:
    """k_i,crit (1/s) of the quasi-static Cartesian PI pole 1 - k_i T / (1 + k_p) = -1."""
    return 2.0 * (1.0 + kp) / period


def bisect(stable, low, high, iterations=6, increasing=True):
    """(last stable, first unstable) gain between ``low`` and ``high`` (log-space bisection).

    ``stable(gain) -> bool``; ``increasing``: the loop loses stability as the gain grows (False:
    as it shrinks, e.g. a target mass). Raises ValueError if the ends do not bracket a boundary.
    """
    good, bad = (low, high) if increasing else (high, low)
    if not stable(good):
        raise ValueError(f"unstable already at {good:g}")
    if stable(bad):
        raise ValueError(f"still stable at {bad:g}")
    for _ in range(iterations):
        mid = math.sqrt(good * bad)
        if stable(mid):
            good = mid
        else:
            bad = mid
    return good, bad
