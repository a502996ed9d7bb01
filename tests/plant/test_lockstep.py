"""The controller-in-the-loop API: stops cost no accuracy; bad commands are refused."""

import numpy as np
import pytest
from commutation_fixture import SIX_STATE, run_angle_driven

from bldc_sim_pkg.plant import Plant, PlantOptions, ShootThroughError, load_params


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
def test_stopping_at_control_ticks_costs_no_accuracy(pwm):
    # A short step keeps RK4's own truncation error (which depends on where steps fall)
    # far below the tolerance, so any difference would come from the stops themselves.
    params = load_params(initial_speed=180.0)
    plain = Plant(params, PlantOptions(pwm=pwm, max_step=25e-6))
    ticked = Plant(params, PlantOptions(pwm=pwm, max_step=25e-6, control_rate_hz=7e3))
    run_angle_driven(plain, 0.05, SIX_STATE, 0.9)
    reasons = []
    run_angle_driven(ticked, 0.05, SIX_STATE, 0.9,
                     on_stop=lambda plant, m: reasons.append(m.reason))
    assert reasons.count('control_tick') >= 340
    a, b = plain.samples(), ticked.samples()
    np.testing.assert_array_equal(a['t'], b['t'])
    for name in ('ia', 'ib', 'ic', 'omega_m', 'torque'):
        np.testing.assert_allclose(b[name], a[name], rtol=1e-6, atol=1e-6)


def test_advance_stops_at_the_first_hall_edge_with_its_code():
    params = load_params(initial_speed=180.0)
    plant = Plant(params)
    plant.set_duties([1, 0, 0, 0, 0, 1])
    m = plant.advance(1.0)
    edges = plant.hall_edges()
    assert m.reason == 'hall_edge'
    assert m.t == edges['t'][-1] and m.hall_code == edges['code'][-1]
    m = plant.advance(m.t + 1e-5)
    assert m.reason == 't_max' and m.t == pytest.approx(plant.t)


def test_control_ticks_land_on_the_tick_grid():
    plant = Plant(load_params(initial_speed=180.0),
                  PlantOptions(control_rate_hz=10e3, stop_at_hall_edges=False))
    times = [plant.advance(1.0).t for _ in range(5)]
    np.testing.assert_allclose(times, [1e-4, 2e-4, 3e-4, 4e-4, 5e-4], rtol=1e-12)


@pytest.mark.parametrize('duties, names', [
    ([1, 0, 0, 1, 0, 0], ('Q1', 'Q4')),
    ([0, 0, 0.6, 0, 0, 0.6], ('Q3', 'Q6')),
    ([0, 1, 0, 0, 0.2, 0], ('Q5', 'Q2')),
])
def test_shoot_through_is_refused_naming_the_switches(duties, names):
    plant = Plant(load_params())
    with pytest.raises(ShootThroughError) as info:
        plant.set_duties(duties)
    for name in names:
        assert name in str(info.value)


def test_complementary_duties_that_fit_a_period_are_accepted():
    plant = Plant(load_params(initial_speed=100.0), PlantOptions(pwm='switching'))
    plant.set_duties([0.5, 0, 0, 0.5, 0, 1])
    plant.run_until(0.002)
    assert plant.samples()['t'].size == 41


@pytest.mark.parametrize('duties, message', [
    ([1, 0, 0], '6 numbers'),
    ([1.2, 0, 0, 0, 0, 1], 'Q1 (A+)'),
    ([0, 0, 0, 0, float('nan'), 1], 'Q5 (C+)'),
    ('abcdef', '6 numbers'),
])
def test_bad_duties_are_refused(duties, message):
    plant = Plant(load_params())
    with pytest.raises(ValueError, match=message.replace('(', r'\(').replace(')', r'\)')
                       .replace('+', r'\+')):
        plant.set_duties(duties)
