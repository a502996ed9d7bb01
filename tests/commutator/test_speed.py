"""Speed estimate from Hall edges and the speed loop's own rules."""

import math

import numpy as np
import pytest
from commutator_loops import motor, run
from commutator_signals import hall_events

from bldc_commutator_pkg import HallLayout
from bldc_commutator_pkg.control.hall_tracker import HallTracker
from bldc_commutator_pkg.control.params import SpeedLoopParams
from bldc_commutator_pkg.control.speed_estimator import SpeedEstimator
from bldc_commutator_pkg.control.speed_loop import SpeedLoop

motor = pytest.fixture(scope='module')(motor)


def estimate_along(events, hall_count, edges=None):
    tr = HallTracker(hall_count=hall_count, inputs=hall_count, layout=HallLayout(),
                     recovery_hold=1e-4, chatter_edges=4, retry_limit=3)
    est = SpeedEstimator(edges=edges or 2 * hall_count, standstill_timeout=0.05, pole_pairs=1)
    for t, code, _ in events:
        for t_edge, boundary in tr.update(t, code, 1, 0.0).edges:
            est.edge(t_edge, boundary)
    return est


@pytest.mark.parametrize('hall_count', [3, 6])
@pytest.mark.parametrize('omega_e', [800.0, -800.0])
def test_constant_speed_with_mounting_errors_is_exact_over_one_revolution(hall_count, omega_e):
    layout = HallLayout.with_offsets([8.0, -6.0, 4.0, -9.0, 7.0, 3.0])
    est = estimate_along(hall_events(sensors=hall_count, layout=layout, omega_e=omega_e,
                                     duration=0.05), hall_count)
    t_last = est._history[-1][0]
    assert est.omega_e(t_last) == pytest.approx(omega_e, rel=1e-9)
    assert est.direction() == (1 if omega_e > 0 else -1)
    # ...but one edge alone would be off by the mounting error.
    short = estimate_along(hall_events(sensors=hall_count, layout=layout, omega_e=omega_e,
                                       duration=0.05), hall_count, edges=1)
    assert abs(short.omega_e(t_last) / omega_e - 1) > 0.02


def test_standstill_timeout_and_slowing_bound():
    est = SpeedEstimator(edges=6, standstill_timeout=0.05, pole_pairs=4)
    for k in range(7):
        est.edge(k * 1e-3, 30.0 + 60.0 * k)            # 60 deg per ms
    w = math.radians(60.0) / 1e-3
    assert est.omega_e(6e-3) == pytest.approx(w)
    assert est.omega_m(6e-3) == pytest.approx(w / 4)
    assert est.omega_e(6e-3 + 4e-3) == pytest.approx(math.radians(60.0) / 4e-3)  # no edge yet
    assert est.omega_e(6e-3 + 0.051) == 0.0
    est.edge(7e-3, 30.0 + 60.0 * 5)                     # turned back: old edges dropped
    assert est.direction() == -1 and est.omega_e(7e-3) == pytest.approx(-w)


@pytest.mark.parametrize('hall_count', [3, 6])
def test_estimate_tracks_the_plant_at_constant_speed_and_under_acceleration(motor, hall_count):
    # Start-up at rated load: the set-point ramps at 2000 rad/s^2; after it, steady speed.
    loop = run(motor, hall_count=hall_count, speed=150.0, until=0.3)
    tr = loop.trace.arrays()
    # While the rotor accelerates, the estimate is the mean speed over the last electrical
    # revolution of edges: between the true speed one revolution (and a sector) ago and now.
    # (The rated load rolls the rotor back first; a revolution of forward edges is in by
    # 0.045 s.)
    accel = (tr['t'] > 0.045) & (tr['t'] < 0.09)
    assert tr['omega_m'][accel][-1] - tr['omega_m'][accel][0] > 50.0   # really accelerating
    t = tr['t'][accel]
    revolution = 2 * np.pi / (motor.pole_pairs * tr['omega_m'][accel])
    # The mean over the window is at least the slowest the rotor went in it (a revolution
    # and a sector back, the estimate new at edges only).
    start = np.searchsorted(tr['t'], t - revolution * (1 + 2 / (2 * hall_count)))
    stop = np.searchsorted(tr['t'], t)
    slowest = np.array([tr['omega_m'][a:b + 1].min() for a, b in zip(start, stop, strict=True)])
    est = tr['omega_estimate'][accel]
    assert np.all(est >= 0.99 * slowest) and np.all(est <= 1.01 * tr['omega_m'][accel])
    assert np.mean(tr['omega_m'][accel] - est) > 1.0                # it lags, as it must
    steady = tr['t'] > 0.2
    rel = np.abs(tr['omega_estimate'][steady] / tr['omega_m'][steady] - 1)
    assert rel.max() < 0.01


def test_rate_limit_pi_anti_windup_and_duty_limits():
    p = SpeedLoopParams(kp=0.01, ki=20.0, duty_max=0.8, setpoint_rate_limit=100.0,
                        control_rate_hz=1000.0)
    loop = SpeedLoop(p)
    loop.set_speed(50.0)
    for k in range(101):
        duty = loop.step(k * 1e-3, 0.0)                # rotor held: the loop saturates
    assert loop.reference == pytest.approx(10.0)       # 100 rad/s^2 for 0.1 s
    assert duty == 0.8 and loop.integral <= 0.8        # limit, and no wind-up past it
    # Once the speed is over the reference the output leaves saturation at once.
    assert loop.step(0.101, 40.0) < 0.8
    loop.set_speed(-50.0)                              # no braking: stays >= 0 while ref > 0
    assert loop.step(0.102, 40.0) >= 0.0


def test_open_loop_duty_and_its_limits():
    loop = SpeedLoop(SpeedLoopParams(duty_max=0.9))
    loop.set_duty(-0.5)
    assert loop.step(0.0, 123.0) == -0.5
    with pytest.raises(ValueError, match='duty_max'):
        loop.set_duty(0.95)
    with pytest.raises(ValueError, match='set-point'):
        loop.set_speed(float('inf'))
