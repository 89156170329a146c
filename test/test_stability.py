"""Closed-form stability limits and the bisection that measures them (no simulation)."""
import math

import pytest

from puma_force_control.geometry import CONTACT_STIFFNESS
from puma_force_control.stability import (admittance_ki_closed_form, bisect,
                                          hybrid_ki_closed_form, stiffness_closed_form)


def test_stiffness_limit_is_wn_t_sqrt_1_plus_kf_kse_equal_one():
    # the figures: 0.080 at 1 ms, 0.020 at 2 ms, 0.0087 at 3 ms with k_SE = 4975 N/m
    for period, expected in ((0.001, 0.080), (0.002, 0.020), (0.003, 0.0087)):
        k_f = stiffness_closed_form(50.0, period, CONTACT_STIFFNESS)
        assert k_f == pytest.approx(expected, rel=0.01)
        assert 50.0 * period * math.sqrt(1.0 + k_f * CONTACT_STIFFNESS) == pytest.approx(1.0)
    assert math.isnan(stiffness_closed_form(50.0, 0.03, CONTACT_STIFFNESS))  # wn T > 1


def test_accommodation_limits_put_the_integrator_pole_at_minus_one():
    kp, period = 0.0008, 0.002
    ki = admittance_ki_closed_form(kp, period, CONTACT_STIFFNESS)
    assert 1.0 - ki * CONTACT_STIFFNESS * period / (1.0 + kp * CONTACT_STIFFNESS) == \
        pytest.approx(-1.0)
    assert 1.0 - hybrid_ki_closed_form(10.0, period) * period / 11.0 == pytest.approx(-1.0)


def test_bisection_brackets_the_boundary_in_log_space_both_ways():
    good, bad = bisect(lambda g: g < 0.0123, 1e-4, 1.0, iterations=30)
    assert good < 0.0123 <= bad and bad / good < 1.001
    good, bad = bisect(lambda m: m > 5.0, 0.05, 20.0, iterations=30, increasing=False)
    assert bad <= 5.0 < good
    with pytest.raises(ValueError, match="still stable"):
        bisect(lambda g: True, 1.0, 2.0)
    with pytest.raises(ValueError, match="unstable already"):
        bisect(lambda g: False, 1.0, 2.0)
