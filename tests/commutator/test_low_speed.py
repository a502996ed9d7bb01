"""The speed loop holds low speeds (docs/commutator.md, "Speed loop"; the benchmark
tests/benchmarks/bench_low_speed.py prints the whole table): from 5 % of the rated speed up,
3 and 6 Halls, loads 0 to rated, the mean within 1 % of the set-point and the p-p at most
1.5 x the open loop's at the same mean duty plus 2 % of the set-point; at a zero set-point the
rotor's mean speed below one Hall edge per second. And the closed forms the design rests on:
the integral holds the position error (its change is ki times the reference's angle less the
rotor's), the schedule's factor, and the voltage plant's gain Vbus / (2 ke) in the no-load
duty."""

import math

import pytest
from low_speed import measure, zero_setpoint

from bldc_commutator_pkg import SpeedLoopParams
from bldc_commutator_pkg.control.speed_loop import GAIN_SCHEDULE_FLOOR, SpeedLoop, schedule_factor
from bldc_sim_pkg.plant import load_params

MOTOR = load_params()


@pytest.mark.parametrize('hall_count', [3, 6])
@pytest.mark.parametrize('fraction, load', [(0.05, 0.0), (0.05, 0.5), (0.05, 2.0),
                                            (0.10, 0.0), (0.15, 2.0)])
def test_low_speeds_are_held(hall_count, fraction, load):
    p = measure(hall_count, fraction * MOTOR.rated_speed, load)
    assert abs(p.mean_error) <= 0.01, p
    assert p.pp <= p.ripple_limit, p


@pytest.mark.parametrize('hall_count', [3, 6])
@pytest.mark.parametrize('load', [0.0, 0.5, 2.0])
def test_a_zero_set_point_holds_the_rotor(hall_count, load):
    edge_per_second = 2 * math.pi / (2 * hall_count * MOTOR.pole_pairs)
    for braking, start in ((False, 0.0), (True, 0.1 * MOTOR.rated_speed)):
        mean, _ = zero_setpoint(hall_count, load, reverse_braking=braking, from_speed=start)
        assert abs(mean) < edge_per_second, (braking, start, mean)


def test_the_no_load_duty_is_the_back_emf_s():
    # two phases conducting, no load: d Vbus = 2 ke w (the plant's gain Vbus / (2 ke) =
    # 240 rad/s per unit duty, what the crossover's closed form uses)
    p = measure(3, 0.05 * MOTOR.rated_speed, 0.0)
    assert p.duty == pytest.approx(2 * MOTOR.ke * p.setpoint / MOTOR.bus_voltage, rel=2e-3)


def test_the_integral_holds_ki_times_the_position_error():
    loop = SpeedLoop(SpeedLoopParams(kp=0.0, ki=0.2, gain_schedule_speed=0.0,
                                     setpoint_rate_limit=1e7))
    loop.set_speed(50.0)
    loop.step(0.0, 0.0, 0.0)
    angle = 0.0
    for k in range(1, 200):                  # a rotor at 45 rad/s, its angle from the edges
        angle += 45.0 * 5e-4 + (1e-3 if k % 7 == 0 else 0.0)
        loop.step(k * 5e-4, 45.0, angle)
    reference_angle = 50.0 * 199 * 5e-4
    assert loop.integral == pytest.approx(0.2 * (reference_angle - angle), rel=1e-12)


def test_the_schedule_factor():
    assert schedule_factor(33.5, 33.5) == 1.0 and schedule_factor(-100.0, 33.5) == 1.0
    assert schedule_factor(16.75, 33.5) == pytest.approx(0.5)
    assert schedule_factor(0.0, 33.5) == GAIN_SCHEDULE_FLOOR == 0.25
    assert schedule_factor(0.0, 0.0) == 1.0                      # no schedule
