"""Closed loop with the real plant: torque, direction, speed loop, miswiring, stuck sensors."""

import itertools
import math

import numpy as np
import pytest
from commutator_loops import fan_load, motor, run

from bldc_commutator_pkg import CommutatorParams, FaultKind, SpeedLoopParams
from bldc_sim_pkg.cosim.closed_loop import HallHarness, torque_figures
from bldc_sim_pkg.plant import load_params

GATES_OFF = {FaultKind.WIRING, FaultKind.INVALID_CODE, FaultKind.SECTOR_JUMP}
motor = pytest.fixture(scope='module')(motor)


@pytest.mark.parametrize('hall_count', [3, 6])
@pytest.mark.parametrize('direction', [1, -1])
def test_both_tables_drive_positive_mean_torque_in_both_directions(motor, hall_count, direction):
    # Open loop, a fixed duty, from standstill against a fan load: the rotor has to be driven
    # the commanded way, and the mean torque over the last 0.1 s carries the load.
    loop = run(fan_load(motor), hall_count=hall_count, duty=0.6 * direction, until=0.3)
    fig = torque_figures(loop.plant.samples(), 0.2)
    assert direction * fig['mean'] > 0.5
    assert direction * fig['omega_mean'] > 0.3 * motor.rated_speed
    st = loop.commutator.status
    assert st.direction == direction and not st.faults


@pytest.mark.parametrize('hall_count, speed, settle', [(3, None, 0.25), (6, 150.0, 0.25)])
def test_speed_loop_settles_at_rated_load_without_steady_state_error(motor, hall_count, speed,
                                                                     settle):
    # Rated constant load; set-point the rated speed (3 Halls) or, for 12 states, one the
    # 12-state table can reach at rated load on this motor (its duty saturates at ~176 rad/s).
    speed = motor.rated_speed if speed is None else speed
    loop = run(motor, hall_count=hall_count, speed=speed, until=0.5)
    tr = loop.trace.arrays()
    after = tr['t'] >= settle
    # Settled: within 2 % from `settle` on (torque ripple makes the speed itself ripple).
    assert np.all(np.abs(tr['omega_m'][after] - speed) < 0.02 * speed)
    # No steady-state error: the mean speed over the last 0.15 s is the set-point.
    fig = torque_figures(loop.plant.samples(), 0.35)
    assert fig['omega_mean'] == pytest.approx(speed, rel=2e-3)
    assert fig['mean'] == pytest.approx(motor.rated_torque + motor.friction * speed, rel=0.01)
    assert not loop.commutator.status.faults


def test_reverse_set_point_runs_the_mirrored_table(motor):
    params = load_params(load_torque=-motor.rated_torque)   # the load opposes reverse rotation
    loop = run(params, hall_count=6, speed=-150.0, until=0.4)
    fig = torque_figures(loop.plant.samples(), 0.3)
    assert fig['omega_mean'] == pytest.approx(-150.0, rel=2e-3)
    assert fig['mean'] < -motor.rated_torque * 0.99
    assert loop.commutator.status.direction == -1


def test_six_hall_set_in_three_hall_mode_drives_like_three_halls(motor):
    three = run(motor, hall_count=3, speed=150.0, until=0.4)
    six_as_three = run(motor, hall_count=3, speed=150.0, until=0.4,
                       commutator_params=CommutatorParams(hall_count=3, sensors_fitted=6))
    a = torque_figures(three.plant.samples(), 0.3)
    b = torque_figures(six_as_three.plant.samples(), 0.3)
    assert b == pytest.approx(a, rel=1e-6)
    assert not six_as_three.commutator.status.faults


@pytest.mark.parametrize('scheme', ['h_pwm_l_on', 'h_on_l_pwm', 'both_pwm'])
def test_every_pwm_scheme_holds_the_set_point_at_rated_load(motor, scheme):
    loop = run(motor, hall_count=6, speed=150.0, until=0.45, commutator_params=CommutatorParams(
        hall_count=6, pwm_scheme=scheme))
    fig = torque_figures(loop.plant.samples(), 0.35)
    assert fig['omega_mean'] == pytest.approx(150.0, rel=2e-3)
    assert fig['mean'] == pytest.approx(motor.rated_torque + motor.friction * 150.0, rel=0.01)


@pytest.mark.parametrize('hall_count', [3, 6])
def test_speed_reversal_with_braking_respects_the_dead_time_in_the_plant(motor, hall_count):
    # Plugging through zero flips every leg high <-> low: the interlock must hold each switch
    # for the dead time (the plant raises ShootThroughError on any overlap) and the trace must
    # show the wait.
    params = fan_load(motor)
    loop = run(params, hall_count=hall_count, speed=120.0, until=0.2,
               speed_loop=SpeedLoopParams(reverse_braking=True),
               commutator_params=CommutatorParams(hall_count=hall_count, dead_time=2e-6))
    loop.commutator.set_speed(-120.0)
    loop.run_until(0.6)
    fig = torque_figures(loop.plant.samples(), 0.5)
    assert fig['omega_mean'] == pytest.approx(-120.0, rel=5e-3)
    assert loop.commutator.status.direction == -1 and not loop.commutator.status.faults
    tr = loop.trace.arrays()
    # Where the loop's duty changes sign the legs that flip are held off (in sectors where
    # every conducting leg flips, all six switches are), and the next update is the release.
    flips = (np.sign(tr['duty'][1:]) * np.sign(tr['duty'][:-1]) < 0) & (tr['t'][1:] > 0.2)
    gaps = np.diff(tr['t'])[1:][flips[:-1]]
    assert np.any(np.isclose(gaps, 2e-6, rtol=1e-6))        # a switch held for the dead time


@pytest.mark.parametrize('hall_count, pair', [(3, p) for p in itertools.combinations(range(3), 2)]
                         + [(6, p) for p in itertools.combinations(range(6), 2)])
def test_swapped_halls_give_a_clear_fault_not_a_wrong_drive(motor, hall_count, pair):
    wiring = list(range(hall_count))
    wiring[pair[0]], wiring[pair[1]] = wiring[pair[1]], wiring[pair[0]]
    for angle in (10.0, 100.0, 250.0):
        harness = HallHarness(hall_count, wiring=tuple(wiring))
        loop = run(fan_load(motor, initial_angle_deg=angle), hall_count=hall_count,
                   speed=motor.rated_speed, until=0.15, harness=harness)
        st = loop.commutator.status
        assert st.faults and st.faults[0].t < 0.1, (angle, st.faults)
        assert not st.gates_enabled and st.active_fault.kind in GATES_OFF, (angle, st)
        assert abs(loop.plant.measurement().omega_m) < 0.25 * motor.rated_speed
        assert str(st.active_fault)                         # names the code and the time


@pytest.mark.parametrize('hall_count', [3, 6])
@pytest.mark.parametrize('load', [None, 1.0])
def test_holding_zero_speed_under_a_constant_load_is_not_a_wiring_fault(motor, hall_count, load):
    # bldc_demo --speed 0 [--load 1]: the speed loop holds the rotor against the load, and in
    # 3-Hall mode it settles rocking across one sector boundary. That is not miswiring: no
    # fault, gates on, and the rotor stays put instead of being driven backwards by the load.
    params = load_params(load_mode='constant',
                         load_torque=motor.rated_torque if load is None else load)
    loop = run(params, hall_count=hall_count, speed=0.0, until=1.2)
    st = loop.commutator.status
    assert not st.faults and st.gates_enabled, [str(f) for f in st.faults]
    fig = torque_figures(loop.plant.samples(), 0.4)
    assert abs(fig['omega_mean']) < 0.5                       # rad/s: held, not dragged off
    assert fig['mean'] == pytest.approx(params.load_torque, rel=0.05)
    # Less than one electrical revolution of travel after the start-up transient.
    theta_e = loop.plant.samples()['theta_e']
    assert np.ptp(theta_e[loop.plant.samples()['t'] >= 0.4]) < 2 * np.pi


class NanosecondClock:
    """Times as integer nanoseconds (DDS), rounded down or to nearest. A loop that stalls
    (advancing by zero over and over) fails on the call budget instead of hanging."""

    def __init__(self, rounding, budget=200_000):
        self.rounding, self.budget = rounding, budget

    def __call__(self, t):
        self.budget -= 1
        assert self.budget > 0, f'the loop stalled at t={t!r} s'
        ns = math.floor(t * 1e9) if self.rounding == 'floor' else round(t * 1e9)
        return ns * 1e-9


@pytest.mark.parametrize('hall_count', [3, 6])
@pytest.mark.parametrize('rounding', ['floor', 'nearest'])
def test_times_rounded_to_nanoseconds_both_ways_give_the_unrounded_figures(motor, hall_count,
                                                                           rounding):
    # DDS carries times as integer nanoseconds: every time crossing between plant and
    # commutator is rounded, down or to nearest. The tick grid and the deadlines must still be
    # met (no stall at a wake time rounded onto the present) and the figures must not move.
    to_ns = NanosecondClock(rounding)

    exact = run(motor, hall_count=hall_count, speed=motor.rated_speed, until=0.3, trace=False)
    rounded = run(motor, hall_count=hall_count, speed=motor.rated_speed, until=0.3,
                  trace=False, quantise_time=to_ns)
    a = torque_figures(exact.plant.samples(), 0.2)
    b = torque_figures(rounded.plant.samples(), 0.2)
    assert b == pytest.approx(a, rel=1e-6)
    assert rounded.updates < 1.05 * exact.updates              # no run of empty advances
    assert not rounded.commutator.status.faults


def test_dead_time_waits_with_times_rounded_down_to_nanoseconds_still_progress(motor):
    # A dead-time release is never early, so a wake time rounded down onto the present must
    # make the loop step to the next nanosecond, not advance by zero over and over.
    floor_ns = NanosecondClock('floor')
    loop = run(fan_load(motor), hall_count=3, speed=120.0, until=0.2, quantise_time=floor_ns,
               speed_loop=SpeedLoopParams(reverse_braking=True),
               commutator_params=CommutatorParams(hall_count=3, dead_time=2.0000000003e-6))
    loop.commutator.set_speed(-120.0)
    loop.run_until(0.4)
    assert loop.commutator.status.direction == -1 and not loop.commutator.status.faults
    tr = loop.trace.arrays()
    gaps = np.diff(tr['t'])[~tr['duties'].any(axis=1)[:-1] & (tr['t'][:-1] > 0.2)]
    # The wait is the dead time up to the next whole nanosecond, never shorter.
    assert np.any((gaps >= 2e-6) & (gaps <= 2.0000000003e-6 + 1.01e-9))
    assert np.all(np.diff(tr['t']) >= 0.0) and loop.updates < 5000
