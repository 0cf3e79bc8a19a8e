"""The improved mode's horizontal-close test: hysteresis in space and in time, both ways."""

import numpy as np
from landing_planner.core.detectors import HorizontallyClose
from landing_planner.core.params import PlannerParams

REL = np.array([0.1, 0.0])  # any target: the decision reads the predicted miss


def _close(exit_hold_s: float) -> HorizontallyClose:
    params = PlannerParams(horizontal_close_radius_m=0.3, horizontal_close_exit_radius_m=0.6,
                           horizontal_close_hold_s=0.3, horizontal_close_exit_hold_s=exit_hold_s)
    d = HorizontallyClose(params)
    i = 0
    while not d.update(i / 100, True, REL, 0.1):  # inside the radius until the entry hold has passed
        i += 1
    assert i in (30, 31)
    return d


def test_without_an_exit_hold_one_step_beyond_the_exit_radius_stops_the_descent():
    d = _close(0.0)
    assert d.update(1.0, True, REL, 0.59) is True  # inside the band: still close
    assert d.update(1.01, True, REL, 0.61) is False


def test_the_exit_hold_ignores_a_short_excursion_and_stops_on_a_long_one():
    d = _close(0.2)
    assert all(d.update(1.0 + 0.01 * i, True, REL, 0.9) for i in range(10))  # 0.09 s beyond: close
    assert d.update(1.1, True, REL, 0.2) is True  # back inside: the exit clock restarts
    i = 0
    while d.update((200 + i) / 100, True, REL, 0.9):
        i += 1
    assert i in (20, 21)  # 0.2 s beyond without a break (within a step of float rounding)
    # Once stopped, the entry hold applies again from the start.
    assert d.update(2.3, True, REL, 0.1) is False
    assert d.update(2.6, True, REL, 0.1) is True


def test_an_unseen_target_keeps_the_last_decision():
    d = _close(0.2)
    assert d.update(1.0, True, REL, 0.9) is True
    assert d.update(1.1, False, REL, 5.0) is True  # not visible: no decision, whatever the miss
    assert d.update(1.15, True, REL, 0.9) is True  # the excursion that began at 1.0: 0.15 s
    assert d.update(1.21, True, REL, 0.9) is False
