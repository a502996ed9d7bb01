"""Power and energy balances, with an ideal and a lossy bridge, in both PWM models."""

import numpy as np
import pytest
from commutation_fixture import SIX_STATE, TWELVE_STATE, run_angle_driven

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

LOSSY = dict(diode_drop=0.7, switch_resistance=0.05)


def run(pwm='averaged', table=SIX_STATE, duty=0.9, t_end=0.1, sample_rate_hz=200e3, **overrides):
    params = load_params(initial_speed=150.0, **overrides)
    plant = Plant(params, PlantOptions(pwm=pwm, hall_count=3 if table is SIX_STATE else 6,
                                       sample_rate_hz=sample_rate_hz))
    run_angle_driven(plant, t_end, table=table, high_duty=duty)
    return params, plant


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
@pytest.mark.parametrize('table', [SIX_STATE, TWELVE_STATE], ids=['6-state', '12-state'])
@pytest.mark.parametrize('bridge', [{}, LOSSY], ids=['ideal', 'lossy'])
def test_electrical_input_equals_losses_plus_output_plus_stored(pwm, table, bridge):
    params, plant = run(pwm, table, **bridge)
    e = plant.energy()
    out = e['copper'] + e['switch'] + e['diode'] + e['mechanical'] + e['magnetic']
    assert e['input'] > 1.0
    assert e['input'] == pytest.approx(out, rel=5e-3)
    if bridge:
        assert e['diode'] > 0.0 and e['switch'] > 0.0


def test_mechanical_balance_from_the_speed_state():
    params, plant = run()
    e = plant.energy()
    kinetic_start = 0.5 * params.inertia * params.initial_speed ** 2
    assert e['mechanical'] == pytest.approx(
        e['friction'] + e['load'] + e['kinetic'] - kinetic_start, rel=5e-3)


def test_terminal_power_from_samples_balances():
    """Independent of the engine's energy integrals: integrate sum(v_k i_k) over the samples.

    Averaged PWM holds each terminal voltage between gate changes, so trapezoidal integration
    of finely sampled v*i is accurate; copper loss and output come from the samples too.
    """
    params, plant = run(sample_rate_hz=1e6, t_end=0.05)
    s = plant.samples()
    i = np.stack([s['ia'], s['ib'], s['ic']])
    v = np.stack([s['va'], s['vb'], s['vc']])
    terminal = np.trapezoid((v * i).sum(axis=0), s['t'])
    copper = np.trapezoid(params.resistance * (i * i).sum(axis=0), s['t'])
    mechanical = np.trapezoid(s['torque'] * s['omega_m'], s['t'])
    magnetic = 0.5 * params.inductance * ((i[:, -1] ** 2).sum() - (i[:, 0] ** 2).sum())
    assert terminal == pytest.approx(copper + mechanical + magnetic, rel=5e-3)


def test_currents_obey_kirchhoff():
    _, plant = run()
    s = plant.samples()
    assert np.max(np.abs(s['ia'] + s['ib'] + s['ic'])) < 1e-9


FIDELITY = dict(coulomb_torque=0.02, breakaway_torque=0.03, cogging_torque=0.04,
                cogging_harmonics=[0.01, 0.0, 0.005], thermal_resistance=1.0,
                thermal_capacitance=0.05, temp_coeff_resistance=0.00393, temp_coeff_ke=-0.0012)


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
def test_balances_close_with_friction_cogging_and_a_heating_winding(pwm):
    """The electrical balance with R(T) and ke(T); the mechanical one with the Coulomb
    friction in 'friction' and the cogging potential's change in 'cogging'."""
    params, plant = run(pwm, **FIDELITY)
    e = plant.energy()
    assert e['input'] == pytest.approx(e['copper'] + e['switch'] + e['diode'] + e['mechanical']
                                       + e['magnetic'], rel=5e-3)
    kinetic_start = 0.5 * params.inertia * params.initial_speed ** 2
    assert e['mechanical'] == pytest.approx(
        e['friction'] + e['load'] + e['kinetic'] - kinetic_start + e['cogging'], rel=5e-3)
    assert e['cogging'] != 0.0 and plant.temperature > params.initial_temperature
