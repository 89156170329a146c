"""The convergence study's rule (tools/convergence.py): the default substeps are the smallest N
whose boundaries move < 5 % and steady forces < 1 % at 2N (pure, no runs)."""
import math

from puma_force_control.tools.convergence import choose


def test_the_smallest_n_meeting_both_tolerances_is_chosen():
    # a boundary converging as 1/N, b(N) = 0.013 (1 + 1/N): it moves 10 % from 4 to 8, 5.6 % from
    # 8 to 16, 3.0 % from 16 to 32; the forces are still within 1 % from 4 on
    boundaries = {("stiffness", "stiffness.k_f"): {n: 0.013 * (1 + 1 / n) for n in (4, 8, 16, 32)}}
    forces = {"impedance": {4: 1.30, 8: 1.295, 16: 1.294, 32: 1.2935}}
    choice, reasons = choose(boundaries, forces, (4, 8, 16, 32))
    assert choice == 16
    assert [round(reasons[n][0], 3) for n in (4, 8, 16)] == [0.1, 0.056, 0.029]


def test_a_steady_force_that_still_moves_blocks_the_choice():
    boundaries = {("stiffness", "stiffness.k_f"): {4: 0.013, 8: 0.013, 16: 0.013}}
    forces = {"stiffness": {4: 13.0, 8: 13.5, 16: 13.6}}   # 3.8 % then 0.7 %
    choice, reasons = choose(boundaries, forces, (4, 8, 16))
    assert choice == 8 and not reasons[4][2]


def test_no_n_meets_the_rule_when_the_last_pair_still_moves():
    boundaries = {("admittance", "admittance.kp"): {1: 0.03, 2: 0.02, 4: 0.015}}
    choice, reasons = choose(boundaries, {}, (1, 2, 4))
    assert choice is None and not any(ok for _, _, ok in reasons.values())


def test_an_unbracketed_boundary_does_not_count_as_a_move():
    boundaries = {("hybrid", "hybrid.ki"): {8: math.nan, 16: math.nan},
                  ("stiffness", "stiffness.k_f"): {8: 0.0140, 16: 0.0139}}
    choice, _ = choose(boundaries, {}, (8, 16))
    assert choice == 8
