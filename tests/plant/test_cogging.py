"""Cogging torque: its period, zero mean, no net work, and the detents it holds the rotor in."""

import math

import numpy as np
import pytest

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params
from bldc_sim_pkg.plant.mechanics import cogging_order, cogging_torque_at


def spin(speed=50.0, revolutions=1, sample_rate_hz=200e3, **overrides):
    """Fixed speed, bridge off (the back-EMF is below the rails: no current): the torque
    column is the cogging torque alone."""
    params = load_params(load_mode='fixed_speed', fixed_speed=speed, **overrides)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False, sample_rate_hz=sample_rate_hz))
    plant.run_until(revolutions * 2 * math.pi / speed)
    s = plant.samples()
    assert np.all(s['ia'] == 0.0)
    return params, plant, s


@pytest.mark.parametrize('slots, order', [(12, 24), (9, 72), (15, 120)])
def test_period_is_lcm_of_slots_and_poles(slots, order):
    assert cogging_order(slots, 4) == order
    params, _, s = spin(slots=slots, cogging_torque=0.05, cogging_harmonics=[0.0, 0.01, 0.0])
    theta_m = s['theta_e'] / params.pole_pairs
    np.testing.assert_allclose(s['torque'], [cogging_torque_at(params, a) for a in theta_m],
                               atol=1e-12)
    one_rev = s['t'] < 2 * math.pi / 50.0
    spectrum = np.abs(np.fft.rfft(s['torque'][one_rev])) / one_rev.sum()
    strong = set(np.flatnonzero(spectrum > 1e-4))
    assert strong == {order, 3 * order}          # a1 at n, a3 at 3n: orders per revolution
    assert spectrum[order] == pytest.approx(0.025, rel=1e-3)


def test_zero_mean_and_no_net_work_over_whole_revolutions():
    speed = 2 * math.pi * 5.0      # one revolution: exactly 40000 samples at 200 kHz
    params, plant, s = spin(speed=speed, revolutions=2, cogging_torque=0.05,
                            cogging_harmonics=[0.02, -0.01, 0.005], cogging_angle_deg=3.0)
    whole = np.arange(len(s['t'])) < 80000        # uniform in time = uniform in angle
    torque = s['torque'][whole]
    assert abs(torque.mean()) < 1e-12
    work = np.sum(torque * s['omega_m'][whole]) / 200e3          # J, rectangle rule: exact
    assert abs(work) < 1e-12
    assert np.abs(torque).max() > 0.05
    assert plant.energy()['cogging'] == pytest.approx(0.0, abs=1e-12)


def test_without_cogging_the_torque_column_is_unchanged():
    _, _, s = spin()
    assert np.all(s['torque'] == 0.0)


def test_rotor_settles_in_a_detent_and_the_potential_pays_the_friction():
    """Free rotor released off a detent: it oscillates about theta_m = theta0 + pi/n (a1
    alone) and settles there; the cogging potential given up equals the friction's work."""
    a1, offset_deg = 0.05, 2.0
    params = load_params(load_torque=0.0, friction=0.02, cogging_torque=a1,
                         cogging_angle_deg=offset_deg, initial_angle_deg=4 * 14.0)
    n = cogging_order(params.slots, params.pole_pairs)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.5)
    s = plant.samples()
    theta_m = s['theta_e'][-1] / params.pole_pairs
    detent = math.radians(offset_deg) + math.pi / n          # nearest to the start
    assert theta_m == pytest.approx(detent, abs=1e-6)
    assert abs(s['omega_m'][-1]) < 1e-4
    e = plant.energy()
    assert e['friction'] == pytest.approx(-e['cogging'] - e['kinetic'], rel=1e-6)
    assert e['cogging'] < 0.0


def test_stiction_holds_the_rotor_off_the_detent_within_its_band():
    """With stiction the rotor stops where the cogging torque is within the breakaway torque,
    not necessarily in the detent itself; it never moves again."""
    params = load_params(load_torque=0.0, friction=0.0, cogging_torque=0.05,
                         coulomb_torque=0.01, breakaway_torque=0.02, initial_angle_deg=56.0)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.5)
    assert plant.stuck
    theta_m = plant.measurement().theta_m
    assert abs(cogging_torque_at(params, theta_m)) <= 0.02
