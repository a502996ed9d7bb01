"""Mechanics and load models against closed forms (bridge off, below the diode threshold)."""

import math

import numpy as np
import pytest
from commutation_fixture import SIX_STATE, run_angle_driven

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params


def coast(t_end=0.2, **overrides):
    params = load_params(**overrides)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(t_end)
    return params, plant.samples()


def test_friction_decay_is_exponential():
    params, s = coast(initial_speed=200.0, load_torque=0.0)
    expected = 200.0 * np.exp(-params.friction / params.inertia * s['t'])
    np.testing.assert_allclose(s['omega_m'], expected, rtol=1e-9)


def test_constant_load_decelerates_linearly_plus_friction():
    params, s = coast(t_end=0.02, initial_speed=200.0, load_torque=1.0)
    tau = params.inertia / params.friction
    w_inf = -1.0 / params.friction
    expected = w_inf + (200.0 - w_inf) * np.exp(-s['t'] / tau)
    np.testing.assert_allclose(s['omega_m'], expected, rtol=1e-9)


def test_fan_load_matches_its_closed_form():
    """B = 0, T = k w|w|: w(t) = w0 / (1 + k w0 t / J)."""
    params, s = coast(initial_speed=200.0, friction=0.0, load_mode='fan', fan_coefficient=2e-5)
    expected = 200.0 / (1.0 + 2e-5 * 200.0 * s['t'] / params.inertia)
    np.testing.assert_allclose(s['omega_m'], expected, rtol=1e-8)


def test_load_step_happens_at_its_time():
    params, s = coast(t_end=0.02, initial_speed=200.0, friction=0.0, load_mode='step',
                      load_torque=0.0, load_step_torque=1.5, load_step_time=0.01)
    before = s['t'] <= 0.01
    np.testing.assert_allclose(s['omega_m'][before], 200.0, rtol=1e-12)
    after = ~before
    expected = 200.0 - 1.5 / params.inertia * (s['t'][after] - 0.01)
    np.testing.assert_allclose(s['omega_m'][after], expected, rtol=1e-9)


def test_fixed_speed_holds_the_speed_and_the_angle_advances():
    params, s = coast(load_mode='fixed_speed', fixed_speed=123.0)
    assert np.all(s['omega_m'] == 123.0)
    np.testing.assert_allclose(s['theta_e'], params.pole_pairs * 123.0 * s['t'], rtol=1e-12)


@pytest.mark.parametrize('direction', [1, -1])
def test_motoring_torque_in_both_directions(direction):
    # A constant load torque is signed (an active load, like gravity): oppose the motion.
    params = load_params(initial_speed=0.0, load_torque=0.5 * direction)
    plant = Plant(params)
    run_angle_driven(plant, 0.1, SIX_STATE, 0.5, direction=direction)
    s = plant.samples()
    assert direction * s['omega_m'][-1] > 50.0
    assert direction * np.mean(s['torque']) > 0.5


def test_standstill_torque_uses_the_shape_not_a_division_by_speed():
    """At w = 0 the torque is ke * sum(f_k i_k): the locked-rotor torque of phases A+ B-."""
    params = load_params(load_mode='fixed_speed', fixed_speed=0.0, initial_angle_deg=60.0)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.set_duties([0.1, 0, 0, 0, 0, 1])
    plant.run_until(0.05)
    m = plant.measurement()
    i_final = 0.1 * params.bus_voltage / (2 * params.resistance)
    assert m.ia == pytest.approx(i_final, rel=1e-6)
    assert m.torque == pytest.approx(2 * params.ke * i_final, rel=1e-6)
    assert math.isfinite(m.torque)


def test_sinusoidal_shape_runs_and_balances():
    params = load_params(emf_shape='sinusoidal', initial_speed=150.0)
    plant = Plant(params)
    run_angle_driven(plant, 0.05, SIX_STATE, 0.9)
    e = plant.energy()
    assert e['input'] == pytest.approx(e['copper'] + e['mechanical'] + e['magnetic'], rel=5e-3)
    s = plant.samples()
    f_a = np.sin(s['theta_e'])
    assert np.max(np.abs(f_a)) <= 1.0
