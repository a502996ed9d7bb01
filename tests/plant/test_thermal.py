"""Winding temperature: the first-order thermal response, and R and ke following it."""

import math

import numpy as np
import pytest

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params
from bldc_sim_pkg.plant.thermal import ke_at, resistance_at

A_PLUS_B_MINUS = [0, 0, 0, 0, 0, 1]


def locked(duty, t_end, **overrides):
    """Locked rotor at 60 deg el., A+ B- at `duty`: i = I (1 - exp(-t/te)), te = L/R."""
    params = load_params(load_mode='fixed_speed', fixed_speed=0.0, initial_angle_deg=60.0,
                         **overrides)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False, sample_rate_hz=2e3))
    plant.set_duties([duty] + A_PLUS_B_MINUS[1:])
    plant.run_until(t_end)
    return params, plant, plant.samples()


def test_constant_loss_step_is_first_order_with_tau_rth_cth_and_rise_p_rth():
    """alpha = 0: P(t) = 2 R I^2 (1 - exp(-t/te))^2 (the current's own rise), and
    C dT/dt = P - (T - Ta)/Rth has the closed form below (each exponential of P gives
    (exp(-t/a) - exp(-t/tau)) / (C (1/tau - 1/a))); the rise tends to P Rth."""
    rth, cth = 2.0, 0.05            # tau = 0.1 s
    params, plant, s = locked(0.1, 1.0, thermal_resistance=rth, thermal_capacitance=cth,
                              ambient_temperature=20.0, initial_temperature=20.0)
    current = 0.1 * params.bus_voltage / (2 * params.resistance)
    p = 2 * params.resistance * current ** 2
    tau, te, t = rth * cth, params.inductance / params.resistance, s['t']

    def response(a):
        return (np.exp(-t / a) - np.exp(-t / tau)) / (cth * (1 / tau - 1 / a))
    expected = 20.0 + p * (rth * (1 - np.exp(-t / tau)) - 2 * response(te) + response(te / 2))
    np.testing.assert_allclose(s['temperature'], expected, rtol=1e-8, atol=1e-5)  # 1e-7 of it
    assert s['temperature'][-1] - 20.0 == pytest.approx(p * rth, rel=1e-4)   # 10 tau
    assert plant.temperature == s['temperature'][-1]


def test_cooling_from_a_hot_start_is_exponential():
    params, plant, s = locked(0.0, 0.5, thermal_resistance=1.0, thermal_capacitance=0.1,
                              ambient_temperature=25.0, initial_temperature=105.0)
    np.testing.assert_allclose(s['temperature'], 25.0 + 80.0 * np.exp(-s['t'] / 0.1),
                               rtol=1e-9)


def test_resistance_and_ke_follow_their_coefficients():
    """A hot winding held at 125 degC: the locked-rotor current is duty Ud / 2 R(T), its
    torque 2 ke(T) i; spinning open-circuit, the line EMF is ke(T) w (fa - fb)."""
    hot = dict(initial_temperature=125.0, temp_coeff_resistance=0.00393,
               temp_coeff_ke=-0.0012)
    params, plant, s = locked(0.1, 0.05, **hot)
    r, ke = resistance_at(params, 125.0), ke_at(params, 125.0)
    assert r == pytest.approx(0.2 * 1.393) and ke == pytest.approx(0.1 * 0.88)
    i = 0.1 * params.bus_voltage / (2 * r)
    assert s['ia'][-1] == pytest.approx(i, rel=1e-9)
    assert s['torque'][-1] == pytest.approx(2 * ke * i, rel=1e-9)
    assert np.all(s['temperature'] == 125.0)            # no thermal dynamics: R_th = 0
    spin = load_params(load_mode='fixed_speed', fixed_speed=100.0, initial_angle_deg=90.0,
                       **hot)
    plant = Plant(spin, PlantOptions(stop_at_hall_edges=False))
    m = plant.measurement()
    s0 = plant.samples()
    assert m.ia == 0.0 and len(s0['t']) == 0
    plant.run_until(1e-3)
    s = plant.samples()
    from bldc_sim_pkg.plant.emf import shape_values
    f = shape_values(s['theta_e'], 'trapezoidal', math.radians(spin.flat_top_deg))
    np.testing.assert_allclose(s['va'] - s['vb'], ke * 100.0 * (f[:, 0] - f[:, 1]), atol=1e-9)


def test_copper_loss_heats_and_the_hot_resistance_balances_the_energy():
    from commutation_fixture import SIX_STATE, run_angle_driven
    params = load_params(initial_speed=150.0, thermal_resistance=1.0, thermal_capacitance=0.02,
                         temp_coeff_resistance=0.00393, temp_coeff_ke=-0.0012)
    plant = Plant(params, PlantOptions(sample_rate_hz=200e3))
    run_angle_driven(plant, 0.1, SIX_STATE, 0.9)
    e = plant.energy()
    assert plant.temperature > 30.0
    assert e['input'] == pytest.approx(e['copper'] + e['mechanical'] + e['magnetic'], rel=5e-3)
    # the heat stored plus the heat passed to ambient is the copper loss
    s = plant.samples()
    to_ambient = np.trapezoid(s['temperature'] - params.ambient_temperature, s['t']) / 1.0
    stored = 0.02 * (plant.temperature - params.initial_temperature)
    assert e['copper'] == pytest.approx(stored + to_ambient, rel=1e-3)
