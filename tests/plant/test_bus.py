"""The DC bus: source resistance and bus capacitor, the diode source, the over-voltage trip."""

import numpy as np
import pytest
from commutation_fixture import SIX_STATE, TWELVE_STATE, run_angle_driven

from bldc_sim_pkg.plant import ParameterError, Plant, PlantOptions, load_params

BUS = dict(source_resistance=0.1, bus_capacitance=2e-3)
A_PLUS_B_MINUS = [0, 0, 0, 0, 0, 1]


def locked(duty, bus_model, t_end=0.05, **overrides):
    params = load_params(load_mode='fixed_speed', fixed_speed=0.0, initial_angle_deg=60.0,
                         bus_model=bus_model, **{**BUS, **overrides})
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False, sample_rate_hz=20e3))
    plant.set_duties([duty] + A_PLUS_B_MINUS[1:])
    plant.run_until(t_end)
    return params, plant, plant.samples()


@pytest.mark.parametrize('bus_model', ['source', 'diode_source'])
def test_locked_rotor_sag_is_the_closed_form(bus_model):
    """A+ chopping at d (averaged), B- on, locked: the phase current is i = d v / 2R and the
    bridge draws d i, so v = E - R_s d i = E / (1 + R_s d^2 / 2R); the sag is R_s times the
    source current, which in steady state is the bridge's current."""
    d = 0.5
    params, plant, s = locked(d, bus_model)
    e, rs, r = params.bus_voltage, params.source_resistance, params.resistance
    v = e / (1.0 + rs * d * d / (2.0 * r))
    i = d * v / (2.0 * r)
    assert s['bus_voltage'][-1] == pytest.approx(v, rel=1e-9)
    assert s['ia'][-1] == pytest.approx(i, rel=1e-9)
    assert s['source_current'][-1] == pytest.approx(d * i, rel=1e-9)
    assert e - s['bus_voltage'][-1] == pytest.approx(rs * d * i, rel=1e-8)
    assert plant.bus_voltage == s['bus_voltage'][-1] and v < e - 1.0


def test_ideal_bus_is_stiff_and_its_source_supplies_the_bridge():
    params, plant, s = locked(0.5, 'ideal')
    i = 0.5 * params.bus_voltage / (2.0 * params.resistance)
    assert np.all(s['bus_voltage'] == params.bus_voltage)
    assert s['source_current'][-1] == pytest.approx(0.5 * i, rel=1e-8)   # 20 L/R: e^-20


def spinning(bus_model, pwm='averaged', table=SIX_STATE, t_end=0.05, sample_rate_hz=1e6,
             max_step=None, **overrides):
    params = load_params(initial_speed=150.0, bus_model=bus_model, **{**BUS, **overrides})
    plant = Plant(params, PlantOptions(pwm=pwm, hall_count=3 if table is SIX_STATE else 6,
                                       sample_rate_hz=sample_rate_hz, max_step=max_step))
    run_angle_driven(plant, t_end, table=table, high_duty=0.9)
    return params, plant


@pytest.mark.parametrize('bus_model', ['source', 'diode_source'])
def test_capacitor_charge_balances(bus_model):
    """C (v(t) - v(0)) = integral of (i_s - i_bridge), with the bridge's current from the
    terminal samples: an ideal bridge passes power unchanged, v i_bridge = sum_k v_k i_k.
    A fine step (2.5 us) leaves the trapezoidal rule's error at the 64 current kinks."""
    params, plant = spinning(bus_model, max_step=2.5e-6)
    s = plant.samples()
    i = np.stack([s['ia'], s['ib'], s['ic']])
    v = np.stack([s['va'], s['vb'], s['vc']])
    i_bridge = (v * i).sum(axis=0) / s['bus_voltage']
    charge = params.bus_capacitance * (s['bus_voltage'] - params.bus_voltage)
    flowed = np.concatenate([[0.0], np.cumsum(
        0.5 * np.diff(s['t']) * (s['source_current'] - i_bridge)[1:]
        + 0.5 * np.diff(s['t']) * (s['source_current'] - i_bridge)[:-1])])
    supplied = np.trapezoid(s['source_current'], s['t'])
    assert supplied > 0.1                                  # coulombs: 0.05 s of ~10 A
    np.testing.assert_allclose(charge, flowed, atol=1e-4 * supplied)
    assert abs(charge[-1]) > 1e-3 * supplied               # the capacitor did move
    # the mean sag over the run is R_s times the mean source current (the ODE's algebra)
    assert np.mean(params.bus_voltage - s['bus_voltage']) == pytest.approx(
        params.source_resistance * np.mean(s['source_current']), rel=1e-9)


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
@pytest.mark.parametrize('table', [SIX_STATE, TWELVE_STATE], ids=['6-state', '12-state'])
@pytest.mark.parametrize('bus_model', ['source', 'diode_source'])
def test_energy_balance_closes_with_the_source_its_resistance_and_the_capacitor(
        bus_model, table, pwm):
    params, plant = spinning(bus_model, pwm, table, sample_rate_hz=20e3, diode_drop=0.7,
                             switch_resistance=0.05)
    e = plant.energy()
    assert e['source'] > 1.0 and e['source_resistance'] > 0.0 and e['capacitor'] != 0.0
    # the step rule's error (0.5 R_s C, bus.py): ~1e-5 averaged; 1e-11 at a 2.5 us step
    assert e['source'] == pytest.approx(e['source_resistance'] + e['capacitor'] + e['input'],
                                        rel=5e-5)
    assert e['input'] == pytest.approx(e['copper'] + e['switch'] + e['diode'] + e['mechanical']
                                       + e['magnetic'], rel=5e-3)


def test_halving_the_step_changes_the_bus_little():
    """The step rule 0.5 R_s C (bus.py) is converged: the halved step agrees."""
    runs = [spinning('source', t_end=0.02, sample_rate_hz=20e3, max_step=h)[1].samples()
            for h in (None, 0.25 * 0.1 * 2e-3)]
    sag = 48.0 - runs[1]['bus_voltage']
    assert sag.max() > 0.5
    np.testing.assert_allclose(runs[0]['bus_voltage'], runs[1]['bus_voltage'],
                               atol=1e-3 * sag.max())
    np.testing.assert_allclose(runs[0]['ia'], runs[1]['ia'], atol=1e-3)     # 1e-4 of 10 A


BRAKE_CURRENT = 10.0


def regenerative_stop(t_end=0.06, bus_model='diode_source', **overrides):
    """Braking from 150 rad/s into a diode source: every low switch chops at d, chosen each
    0.5 ms so the generated current stays ~10 A (a boost converter: the phase with the
    positive EMF drives its current up the high diode into the bus during 1 - d); no friction,
    an ideal bridge, so the kinetic energy goes into the copper and the capacitor only."""
    params = load_params(initial_speed=150.0, load_torque=0.0, friction=0.0,
                         bus_model=bus_model, **{**BUS, **overrides})
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False, control_rate_hz=2e3,
                                       sample_rate_hz=1e6))
    while plant.t < t_end:
        emf_line = 2.0 * params.ke * plant.measurement().omega_m
        off = (emf_line - 2.0 * params.resistance * BRAKE_CURRENT) / plant.bus_voltage
        d = float(np.clip(1.0 - off, 0.0, 1.0))
        plant.set_duties([0.0, d, 0.0, d, 0.0, d])       # Q2, Q4, Q6: the low switches
        plant.advance(t_end)
    return params, plant, plant.samples()


def test_regenerative_stop_pumps_the_bus_by_what_the_kinetic_energy_predicts():
    """C/2 (v1^2 - v0^2) = J/2 (w0^2 - w1^2) - the copper loss, the loss integrated from the
    sampled currents; the diode blocks throughout, so the source takes nothing back."""
    params, plant, s = regenerative_stop()
    kinetic = 0.5 * params.inertia * (150.0 ** 2 - s['omega_m'][-1] ** 2)
    i = np.stack([s['ia'], s['ib'], s['ic']])
    copper = np.trapezoid(params.resistance * (i * i).sum(axis=0), s['t'])
    magnetic = 0.5 * params.inductance * (i[:, -1] ** 2).sum()
    v0, v1 = params.bus_voltage, s['bus_voltage'][-1]
    predicted = np.sqrt(v0 ** 2 + 2.0 * (kinetic - copper - magnetic) / params.bus_capacitance)
    assert abs(s['omega_m'][-1]) < 5.0 and kinetic > 3.3
    assert v1 > v0 + 10.0
    assert v1 == pytest.approx(predicted, abs=1e-3 * (v1 - v0))
    assert np.all(s['source_current'] == 0.0)            # the diode blocked from the start
    e = plant.energy()
    assert e['source'] == 0.0 and e['input'] < -1.0


def test_a_sinking_source_takes_the_regenerated_energy_back():
    params, plant, s = regenerative_stop(bus_model='source')
    assert s['source_current'].min() < -1.0
    assert s['bus_voltage'].max() < params.bus_voltage + 2.0
    assert plant.energy()['source'] < 0.0


def test_overvoltage_trips_the_bridge_off_at_the_limit():
    """Pumping towards ~66 V with a 56 V limit: the trip is located at the limit; after it the
    bridge is off whatever is commanded, the inductors' energy tops the bus up a little, then
    nothing moves the capacitor (the diode blocks, the bridge draws nothing)."""
    limit = 56.0
    params, plant, s = regenerative_stop(overvoltage_limit=limit)
    v = s['bus_voltage']
    first = int(np.argmax(v >= limit))
    assert first > 0 and v[first - 1] < limit
    rate = (v[first - 1] - v[first - 2]) / (s['t'][first - 1] - s['t'][first - 2])
    assert v[first] - limit <= 1.5 * rate * 1e-6              # within the sample interval
    assert limit < v.max() < limit + 1.0                      # not the 66 V without a trip
    assert plant.fault == 'overvoltage' and plant.measurement().fault == 'overvoltage'
    assert np.all(plant._state.duty == 0.0)                   # commanded on, held off
    later = s['t'] > s['t'][first] + 5e-3
    assert np.all(s['ia'][later] == 0.0) and np.all(s['ib'][later] == 0.0)
    assert np.ptp(v[later]) == 0.0
    plant.clear_fault()                                        # still above it: trips again
    plant.set_duties([0, 1, 0, 1, 0, 1])
    plant.advance(plant.t + 1e-3)
    assert plant.fault == 'overvoltage'


def test_no_fault_without_a_limit_and_bad_bus_parameters_are_named():
    plant = Plant(load_params())
    assert plant.fault == '' and plant.measurement().fault == ''
    with pytest.raises(ParameterError, match='overvoltage_limit'):
        load_params(bus_model='diode_source', overvoltage_limit=40.0)
    with pytest.raises(ParameterError, match='bus_model'):
        load_params(bus_model='battery')
    with pytest.raises(ParameterError, match='bus_capacitance'):
        load_params(bus_capacitance=0.0)
