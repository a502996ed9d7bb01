"""The Commutator's own contract: call times, wake times, reset."""

import math

import numpy as np
import pytest

from bldc_commutator_pkg import Commutator, CommutatorParams, FaultKind, SpeedLoopParams


def test_time_going_backwards_is_refused_naming_both_times():
    c = Commutator(CommutatorParams(hall_count=3))
    c.update(0.01, 0b101)
    with pytest.raises(ValueError, match=r't=0.005 s .*\(t=0.01 s\)'):
        c.update(0.005, 0b101)


def test_wake_time_is_the_next_control_tick_and_ticks_keep_their_grid():
    c = Commutator(CommutatorParams(hall_count=3), SpeedLoopParams(control_rate_hz=1000.0))
    c.set_duty(0.5)
    out = c.update(0.0, 0b101)
    assert out.wake_time == pytest.approx(1e-3)
    assert c.update(0.4e-3, 0b100).wake_time == pytest.approx(1e-3)   # a Hall edge between
    assert c.update(1e-3, 0b100).wake_time == pytest.approx(2e-3)
    assert np.array_equal(out.duties, [0.5, 0, 0, 0, 0, 1.0])         # sector 0: Q1 Q6


def test_reset_clears_a_latched_wiring_fault_and_keeps_the_command():
    c = Commutator(CommutatorParams(hall_count=3, chatter_edges=2))
    c.set_duty(0.5)
    for k, code in enumerate([0b101, 0b100, 0b101, 0b100]):
        c.update(k * 1e-3, code)
    assert c.status.active_fault.kind is FaultKind.WIRING
    assert not any(c.update(0.01, 0b110).duties)
    c.reset()
    out = c.update(0.02, 0b110)
    assert c.status.active_fault is None and any(out.duties) and c.status.duty == 0.5
    assert math.isfinite(out.wake_time)
