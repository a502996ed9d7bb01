"""Coulomb friction with stiction against closed forms: breakaway, holding, stopping, reversing."""

import math

import numpy as np
import pytest

from bldc_sim_pkg.plant import ParameterError, Plant, PlantOptions, load_params

A_PLUS_B_MINUS = [0, 0, 0, 0, 0, 1]      # Q6 (B-) on; Q1 (A+) duty set per test


def locked_drive(duty, t_end, sample_rate_hz=1e6, **overrides):
    """Rotor at rest at 60 deg el. (A on its flat top, B at -1), A+ B- at `duty`: while stuck
    the current is the RL closed form i = I (1 - exp(-t R / L)), I = duty Ud / 2R."""
    params = load_params(initial_angle_deg=60.0, load_torque=0.0, **overrides)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False, sample_rate_hz=sample_rate_hz))
    plant.set_duties([duty] + A_PLUS_B_MINUS[1:])
    plant.run_until(t_end)
    return params, plant, plant.samples()


def test_breakaway_at_the_stated_torque():
    """Te = 2 ke i(t) rises through the breakaway torque at a closed-form instant; the rotor
    moves from exactly then, not a sample earlier, and not later than the next."""
    tb, tc = 1.0, 0.5
    params, plant, s = locked_drive(0.1, 6e-3, breakaway_torque=tb, coulomb_torque=tc)
    i_final = 0.1 * params.bus_voltage / (2 * params.resistance)
    tau = params.inductance / params.resistance
    t_break = -tau * math.log(1.0 - tb / (2 * params.ke * i_final))
    moving = np.flatnonzero(s['omega_m'] != 0.0)
    assert moving.size and s['t'][moving[0] - 1] < t_break <= s['t'][moving[0]]
    assert np.all(s['theta_e'][:moving[0]] == s['theta_e'][0])
    # just after breakaway: J dw/dt = Te - Tc - B w, Te = 2 ke i, from Tb up
    k = moving[0] + 20
    assert s['torque'][moving[0] - 1] < tb <= s['torque'][moving[0]] + 1e-6
    accel = np.gradient(s['omega_m'], s['t'])[k]
    expected = (s['torque'][k] - tc - params.friction * s['omega_m'][k]) / params.inertia
    assert accel == pytest.approx(expected, rel=1e-3)
    assert not plant.stuck


def test_holds_below_the_breakaway_torque():
    """The torque settles at 99% of the breakaway torque: the rotor never moves, and nothing
    happens at zero speed (no events once the current has settled)."""
    params = load_params()
    tb = 1.0
    duty = 0.99 * tb / (2 * params.ke) * 2 * params.resistance / params.bus_voltage
    params, plant, s = locked_drive(duty, 0.05, sample_rate_hz=20e3, breakaway_torque=tb,
                                    coulomb_torque=0.5)
    assert np.all(s['omega_m'] == 0.0) and np.all(s['theta_e'] == s['theta_e'][0])
    assert s['torque'][-1] == pytest.approx(0.99 * tb, rel=1e-6)
    assert plant.stuck
    events = int(plant.counters[1])
    plant.run_until(0.1)
    assert int(plant.counters[1]) == events


def test_active_load_below_breakaway_holds_and_above_it_moves():
    for load, moves in ((-0.29, False), (0.31, True)):
        params = load_params(load_torque=load, breakaway_torque=0.3, coulomb_torque=0.1)
        plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
        plant.run_until(0.01)
        w = plant.samples()['omega_m']
        assert (w[-1] != 0.0) == moves
        if moves:             # from t = 0: w = -(TL - Tc) / J t with viscous B
            b, j = params.friction, params.inertia
            w_inf = -(load - 0.1) / b
            assert w[-1] == pytest.approx(w_inf * (1 - math.exp(-b / j * 0.01)), rel=1e-9)


@pytest.mark.parametrize('viscous', [0.0, 1e-4])
def test_decelerates_to_rest_at_the_closed_form_rate_and_stays(viscous):
    """Bridge off, no load: J dw/dt = -Tc - B w. B = 0: w = w0 - Tc t / J, at rest at
    t = J w0 / Tc; with B: w = (w0 + Tc/B) exp(-B t / J) - Tc/B, at rest at
    t = J/B ln(1 + B w0 / Tc). Then it stays exactly at rest, without events."""
    w0, tc = 100.0, 0.3
    params = load_params(initial_speed=w0, load_torque=0.0, friction=viscous,
                         coulomb_torque=tc, breakaway_torque=0.4)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.15)
    s = plant.samples()
    j = params.inertia
    if viscous == 0.0:
        expected = w0 - tc / j * s['t']
        t_stop = j * w0 / tc
    else:
        expected = (w0 + tc / viscous) * np.exp(-viscous / j * s['t']) - tc / viscous
        t_stop = j / viscous * math.log(1 + viscous * w0 / tc)
    sliding = s['t'] < t_stop
    np.testing.assert_allclose(s['omega_m'][sliding], expected[sliding], rtol=1e-9,
                               atol=1e-9)
    assert np.all(s['omega_m'][~sliding] == 0.0)
    assert plant.stuck and np.all(np.diff(s['theta_e'][~sliding]) == 0.0)
    events = int(plant.counters[1])
    plant.run_until(0.3)
    assert int(plant.counters[1]) == events
    # all the kinetic energy went into friction (Coulomb and viscous)
    e = plant.energy()
    assert e['friction'] == pytest.approx(0.5 * j * w0 ** 2, rel=1e-9)


def test_an_active_load_above_breakaway_reverses_the_rotor_through_zero():
    """Forward at w0 against TL = 0.5 > Tb: decelerates at (TL + Tc)/J, passes zero (sticking is
    refused) and accelerates backwards at (TL - Tc)/J (B = 0)."""
    w0, tl, tc = 20.0, 0.5, 0.1
    params = load_params(initial_speed=w0, load_torque=tl, friction=0.0, coulomb_torque=tc,
                         breakaway_torque=0.2)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.03)
    s = plant.samples()
    j = params.inertia
    t0 = j * w0 / (tl + tc)
    expected = np.where(s['t'] < t0, w0 - (tl + tc) / j * s['t'], -(tl - tc) / j * (s['t'] - t0))
    np.testing.assert_allclose(s['omega_m'], expected, atol=1e-9)
    assert not plant.stuck


def test_breakaway_below_coulomb_is_refused_by_name():
    with pytest.raises(ParameterError, match="'breakaway_torque'.*'coulomb_torque'"):
        load_params(coulomb_torque=0.2, breakaway_torque=0.1)


def test_fixed_speed_ignores_coulomb_friction():
    params = load_params(load_mode='fixed_speed', fixed_speed=50.0, coulomb_torque=0.1,
                         breakaway_torque=0.2)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.01)
    assert np.all(plant.samples()['omega_m'] == 50.0)
