"""Whether the drive follows its set-point: the follow watch's rule, alone and on the real
plant (an unreachable set-point is reported with the speed it saturates at; a reachable one
follows again)."""

from __future__ import annotations

import math

import pytest

from bldc_commutator_pkg import Commutator
from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS, CommutatorDrive
from bldc_commutator_pkg.control.follow import DUTY, HOLD_PERIODS, LONGEST_HOLD, FollowWatch
from bldc_sim_pkg.cosim.closed_loop import ClosedLoop
from bldc_sim_pkg.plant import load_params

POLE_PAIRS = 4


def test_hold_is_a_few_electrical_periods_and_bounded_at_standstill():
    watch = FollowWatch(POLE_PAIRS)
    omega_m = 100.0                         # rad/s: an electrical period of 2 pi / 400 s
    assert watch.hold(omega_m) == pytest.approx(HOLD_PERIODS * 2 * math.pi / 400.0)
    assert watch.hold(-omega_m) == watch.hold(omega_m)
    assert watch.hold(0.0) == LONGEST_HOLD
    assert watch.hold(0.1) == LONGEST_HOLD


def test_a_limit_counts_once_it_has_bound_for_the_hold_and_releases_at_once():
    watch = FollowWatch(POLE_PAIRS)
    hold = watch.hold(100.0)
    watch.tick(0.0, DUTY)
    watch.tick(hold / 2, DUTY)
    assert watch.binding(hold / 2, 100.0) is None                  # not long enough yet
    watch.tick(hold, DUTY)
    assert watch.binding(hold, 100.0) == DUTY
    watch.tick(hold + 1e-3, None)                                  # off the limit: follows
    assert watch.binding(hold + 1e-3, 100.0) is None
    watch.tick(2.0, DUTY)                                          # the count starts again
    assert watch.since == 2.0
    assert watch.binding(2.0 + hold / 2, 100.0) is None


def test_a_prediction_leaves_the_watch_as_it_was():
    c = Commutator()
    c.set_speed(1e4)                      # far beyond reach: the duty saturates at once
    c.update(0.0, 0b101101)
    c.update(5e-4, 0b101101)
    since, limit = c.follow.since, c.follow.limit
    c.predict(1.0, 0b101101)
    assert (c.follow.since, c.follow.limit) == (since, limit)


def drive(setpoint: float) -> CommutatorDrive:
    values = {name: spec.default for name, spec in COMMUTATOR_PARAMETER_SPECS.items()}
    values.update(speed_setpoint=setpoint, prediction_depth=0)
    return CommutatorDrive(values, local=True)


def test_an_unreachable_setpoint_warns_with_its_speed_and_a_reachable_one_follows_again():
    """1600 rad/s (1600 rpm typed as rad/s) on the default motor at its rated load: the duty
    saturates, the speed settles at 176.5 rad/s (6 Halls), and the drive says so within a few
    electrical periods of saturating; 150 rad/s is followed again."""
    d = drive(1600.0)
    loop = ClosedLoop(load_params(), d.commutator)
    t, saturated_at, warned_at = 0.0, None, None
    while t < 0.5:
        t += 1e-3
        loop.run_until(t)
        level, message, pairs = d.diagnostics()
        if saturated_at is None and d.commutator.follow.limit == DUTY:
            saturated_at = d.commutator.follow.since
        if warned_at is None and level == 'warn':
            warned_at = t
    assert level == 'warn'
    omega = d.commutator.status.omega_m
    assert omega == pytest.approx(176.5, abs=0.1)
    assert message == f'set-point 1600 rad/s unreachable: duty saturated at {omega:.1f} rad/s'
    assert message.endswith('at 176.5 rad/s')
    assert pairs['unreachable'] == DUTY
    assert [text for level, text in d.news()] == [message]
    # Within the hold (3 electrical periods at the speed then, 27 ms) and a 1 ms step.
    assert saturated_at is not None and warned_at is not None
    assert warned_at - saturated_at <= d.commutator.follow.hold(omega) + 2e-3
    assert d.command_speed(150.0) is None
    while t < 2.0:
        t += 1e-3
        loop.run_until(t)
        if d.diagnostics()[0] == 'ok':
            break
    level, message, pairs = d.diagnostics()
    assert (level, message, pairs['unreachable']) == ('ok', 'running', 'none')
    [(level, text)] = d.news()
    assert level == 'ok' and text.startswith('follows its set-point again at ')


def test_the_rated_point_never_warns():
    d = drive(167.55)
    loop = ClosedLoop(load_params(), d.commutator)
    t = 0.0
    while t < 0.4:
        t += 1e-3
        loop.run_until(t)
        assert d.commutator.unreachable()[0] is None, t
    assert d.diagnostics()[:2] == ('ok', 'running')
