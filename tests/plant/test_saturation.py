"""Inductance saturation (plant/saturation.py): L_d(i) = L0 / (1 + (i/Isat)^2).

Against independent references: the linear plant in the limit Isat -> inf, the energy balance
with the magnetic energy W(i), the closed-form rise of a locked-rotor current step, and a mesh
(loop-current) integration of a three-phase circuit that never forms the neutral voltage.
"""

import math

import numpy as np
import pytest
from commutation_fixture import SIX_STATE, TWELVE_STATE, run_angle_driven
from test_diodes import off_phase

from bldc_sim_pkg.plant import ParameterError, Plant, PlantOptions, load_params
from bldc_sim_pkg.plant.emf import shape_values

STRONG = 5.0          # A: far below the 30-80 A peaks of the runs below


def commutated(isat, pwm='averaged', table=SIX_STATE, t_end=0.05, on_stop=None,
               sample_rate_hz=200e3, **options):
    params = load_params(initial_speed=150.0, saturation_current=isat)
    plant = Plant(params, PlantOptions(pwm=pwm, hall_count=3 if table is SIX_STATE else 6,
                                       sample_rate_hz=sample_rate_hz, **options))
    run_angle_driven(plant, t_end, table=table, high_duty=0.9, on_stop=on_stop)
    return params, plant


def peak_current(samples):
    return max(np.abs(samples[name]).max() for name in ('ia', 'ib', 'ic'))


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
@pytest.mark.parametrize('table', [SIX_STATE, TWELVE_STATE], ids=['6-state', '12-state'])
def test_an_infinite_saturation_current_is_the_linear_plant(pwm, table):
    _, linear = commutated(0.0, pwm, table)
    _, limit = commutated(1e9, pwm, table)
    a, b = linear.samples(), limit.samples()
    assert len(a['t']) == len(b['t'])
    for name in ('ia', 'ib', 'ic', 'torque', 'omega_m', 'vn'):
        np.testing.assert_allclose(b[name], a[name], rtol=0.0, atol=1e-9, err_msg=name)
    assert limit.energy()['magnetic'] == pytest.approx(linear.energy()['magnetic'], rel=1e-9)


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
@pytest.mark.parametrize('table', [SIX_STATE, TWELVE_STATE], ids=['6-state', '12-state'])
def test_energy_balance_closes_with_the_saturated_magnetic_energy(pwm, table):
    """At every Hall edge (so also while the currents are far above Isat and the magnetic
    energy is far below L0/2 sum i^2): input = copper + switch + diode + mechanical + W."""
    worst = [0.0]
    least_stored = [1.0]        # the smallest W / (L0/2 sum i^2) seen

    def check_balance(plant, m):
        e = plant.energy()
        if e['input'] > 0.05:
            out = e['copper'] + e['switch'] + e['diode'] + e['mechanical'] + e['magnetic']
            worst[0] = max(worst[0], abs(e['input'] - out) / e['input'])
            linear = 0.5 * params.inductance * (m.ia ** 2 + m.ib ** 2 + m.ic ** 2)
            least_stored[0] = min(least_stored[0], e['magnetic'] / linear)

    params = load_params(saturation_current=STRONG)
    _, plant = commutated(STRONG, pwm, table, t_end=0.03, on_stop=check_balance)
    assert peak_current(plant.samples()) > 6.0 * STRONG
    assert worst[0] < 5e-3
    assert least_stored[0] < 0.3


def terminal_energy_terms(params, s):
    """From the samples alone: integral of sum v_k i_k, copper and mechanical energy."""
    i = np.stack([s['ia'], s['ib'], s['ic']])
    v = np.stack([s['va'], s['vb'], s['vc']])
    return (np.trapezoid((v * i).sum(axis=0), s['t']),
            np.trapezoid(params.resistance * (i * i).sum(axis=0), s['t']),
            np.trapezoid(s['torque'] * s['omega_m'], s['t']))


def test_terminal_power_from_samples_balances_with_w():
    """Independent of the engine's energy integrals: sum v_k i_k over 1 MHz samples equals
    copper + mechanical + the change of W(i) = (L0 Isat^2 / 2) sum ln(1 + (i_k/Isat)^2)."""
    isat = 10.0
    params, plant = commutated(isat, t_end=0.02, sample_rate_hz=1e6)
    s = plant.samples()
    terminal, copper, mechanical = terminal_energy_terms(params, s)
    i_end = np.array([s['ia'][-1], s['ib'][-1], s['ic'][-1]])
    w_end = 0.5 * params.inductance * isat ** 2 * np.log1p((i_end / isat) ** 2).sum()
    assert terminal == pytest.approx(copper + mechanical + w_end, rel=5e-3)
    # The linear magnetic energy would not close it: the test can tell the two apart.
    linear = 0.5 * params.inductance * (i_end ** 2).sum()
    assert abs(terminal - copper - mechanical - linear) > 10 * abs(
        terminal - copper - mechanical - w_end)


def rise_time_closed_form(i, u, r, l0, isat):
    """t(i) = integral_0^i 2 L_d(x) / (u - 2 r x) dx, L_d = l0 / (1 + (x/isat)^2): by partial
    fractions, a^2 / ((a^2 + x^2)(u - 2rx)) = A / (u - 2rx) + (B x + C) / (a^2 + x^2)."""
    a = isat
    big_a = 4 * r * r * a * a / (4 * r * r * a * a + u * u)
    big_b = big_a / (2 * r)
    big_c = big_a * u / (4 * r * r)
    return 2 * l0 * (-big_a / (2 * r) * np.log((u - 2 * r * i) / u)
                     + 0.5 * big_b * np.log1p((i / a) ** 2) + big_c / a * np.arctan(i / a))


def rise_time_quadrature(i, u, r, l0, isat, n=200_001):
    x = np.linspace(0.0, i, n)
    return np.trapezoid(2 * l0 / (1 + (x / isat) ** 2) / (u - 2 * r * x), x)


def locked_rotor_step(isat, duties, t_end):
    params = load_params(load_mode='fixed_speed', fixed_speed=0.0, saturation_current=isat)
    plant = Plant(params, PlantOptions(sample_rate_hz=1e6, stop_at_hall_edges=False))
    plant.set_duties(duties)
    plant.run_until(t_end)
    return params, plant.samples()


def test_locked_rotor_current_step_rises_as_the_closed_form():
    """A+ and B- on at standstill: U = 2 R i + 2 L_d(i) di/dt; the rise to 0.9 of the final
    current U / 2R against t(i) in closed form (checked against quadrature), and faster than
    the linear rise (L0 / R) ln(U / (U - 2 R i)) by the closed forms' ratio."""
    isat = 10.0
    duties = [1, 0, 0, 0, 0, 1]                          # Q1 A+, Q6 B-
    params, s = locked_rotor_step(isat, duties, 4e-3)
    u, r, l0 = params.bus_voltage, params.resistance, params.inductance
    final = u / (2 * r)
    for i in (5.0, 30.0, 100.0):
        assert rise_time_closed_form(i, u, r, l0, isat) == pytest.approx(
            rise_time_quadrature(i, u, r, l0, isat), rel=1e-9)
    rising = s['ia'] < 0.9 * final
    assert rising.sum() > 100 and not rising[-1]
    np.testing.assert_allclose(rise_time_closed_form(s['ia'][rising], u, r, l0, isat),
                               s['t'][rising], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(s['ib'], -s['ia'], rtol=0.0, atol=1e-12)
    assert np.all(s['ic'] == 0.0)
    # To half the final current: the saturated rise against the linear one.
    _, linear = locked_rotor_step(0.0, duties, 4e-3)
    half = 0.5 * final
    t_sat = np.interp(half, s['ia'], s['t'])
    t_lin = np.interp(half, linear['ia'], linear['t'])
    assert t_lin == pytest.approx(l0 / r * math.log(u / (u - 2 * r * half)), rel=1e-4)
    expected = rise_time_closed_form(half, u, r, l0, isat) / (l0 / r * math.log(2.0))
    assert t_sat / t_lin == pytest.approx(expected, rel=1e-4)
    assert expected < 0.25                               # 60 A = 6 Isat: four times faster


def mesh_reference(params, isat, v, t_end, dt):
    """Three phases at standstill on fixed terminal voltages v, by mesh analysis: loop
    currents x = i_a, y = i_b (i_c = -x - y); KVL around A-B and A-C,
        v_a - v_b = R (i_a - i_b) + L_d(i_a) i_a' - L_d(i_b) i_b'
        v_a - v_c = R (i_a - i_c) + L_d(i_a) i_a' - L_d(i_c) i_c',  i_c' = -i_a' - i_b',
    solved for (i_a', i_b'); no neutral voltage is formed. Classical RK4 at step dt; returns
    the currents and the neutral v_a - R i_a - L_d(i_a) i_a' every step."""
    r, l0 = params.resistance, params.inductance

    def ld(i):
        return l0 / (1 + (i / isat) ** 2)

    def slopes(z):
        ia, ib = z
        ic = -ia - ib
        la, lb, lc = ld(ia), ld(ib), ld(ic)
        matrix = np.array([[la, -lb], [la + lc, lc]])
        rhs = np.array([v[0] - v[1] - r * (ia - ib), v[0] - v[2] - r * (ia - ic)])
        return np.linalg.solve(matrix, rhs)

    z = np.zeros(2)
    n = round(t_end / dt)
    currents = np.zeros((n + 1, 3))
    neutral = np.zeros(n + 1)
    for j in range(n + 1):
        dz = slopes(z)
        currents[j] = (z[0], z[1], -z[0] - z[1])
        neutral[j] = v[0] - r * z[0] - ld(z[0]) * dz[0]
        k1 = dz
        k2 = slopes(z + 0.5 * dt * k1)
        k3 = slopes(z + 0.5 * dt * k2)
        k4 = slopes(z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return currents, neutral


def test_three_phases_with_unequal_currents_follow_the_mesh_equations():
    """A on the high rail, B on the low one, C held at 0.3 Ud (duties 0.3 / 0.7, no off
    time): three unequal currents rising to 136, -104 and -32 A with Isat = 10 A. Kirchhoff
    holds, and currents and neutral voltage match the loop-current integration."""
    isat = 10.0
    duties = [1.0, 0.7, 0.0, 0.0, 0.3, 1.0]              # Q1 A+, Q2 C- 0.7, Q5 C+ 0.3, Q6 B-
    params, s = locked_rotor_step(isat, duties, 2e-3)
    ud = params.bus_voltage
    currents, neutral = mesh_reference(params, isat, (ud, 0.0, 0.3 * ud), 2e-3, 2.5e-7)
    every_sample = slice(None, None, 4)                  # samples every 1 us, steps 0.25 us
    sim = np.stack([s['ia'], s['ib'], s['ic']], axis=1)
    assert sim.shape == currents[every_sample].shape
    np.testing.assert_allclose(sim.sum(axis=1), 0.0, atol=1e-9)
    # 1e-4 A: the engine's RK4 (0.08 of the fastest rate) to 1e-6 of the peak, as linear.
    np.testing.assert_allclose(sim, currents[every_sample], rtol=0.0, atol=1e-4)
    np.testing.assert_allclose(s['vn'], neutral[every_sample], rtol=0.0, atol=1e-5)
    assert abs(sim[-1, 0] + sim[-1, 1]) > 10.0 and sim[-1, 0] > 6 * isat
    # The neutral is not the mean of v_k - R i_k: the inductances differ.
    mean = (np.array([ud, 0.0, 0.3 * ud]) - params.resistance * sim).mean(axis=1)
    assert np.abs(s['vn'] - mean).max() > 1.0


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
def test_diode_and_rail_events_with_strong_saturation(pwm):
    """The freewheeling phase sits on its diode while it carries current, is exactly 0 A
    from its located current zero on, and floating its terminal is e + v_n (the weighted
    neutral) within the rails, which the rail events keep it to."""
    params, plant = commutated(STRONG, pwm, t_end=0.03, sample_rate_hz=500e3)
    s = plant.samples()
    ud = params.bus_voltage
    f = shape_values(s['theta_e'], params.emf_shape, math.radians(params.flat_top_deg))
    emf = params.ke * s['omega_m'][:, None] * f
    currents = np.stack([s['ia'], s['ib'], s['ic']], axis=1)
    volts = np.stack([s['va'], s['vb'], s['vc']], axis=1)
    assert np.abs(volts).max() <= ud + 1e-9 and volts.min() >= -1e-9
    clamped = floating = 0
    for n in range(len(s['t'])):
        th = s['theta_e'][n]
        if abs(((math.degrees(th) - 30.0) % 60.0) - 30.0) > 29.99:
            continue                                     # at a state boundary
        k = off_phase(th)
        i, v = currents[n, k], volts[n, k]
        if pwm == 'averaged' and i != 0.0:
            assert v == pytest.approx(0.0 if i > 0.0 else ud, abs=1e-9)
            clamped += 1
        elif i == 0.0:
            assert v == pytest.approx(emf[n, k] + s['vn'][n], abs=1e-9)
            floating += 1
    assert floating > 100 and (pwm == 'switching' or clamped > 100)
    assert peak_current(s) > 6.0 * STRONG


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
def test_halving_the_step_with_strong_saturation_moves_nothing(pwm):
    """The step follows the saturated rates (R / L_d and di/dt / Isat), so the results stay
    converged however far the inductance falls."""
    finer = {'averaged': 100e-6, 'switching': 10e-6}[pwm]
    results = []
    for options in ({}, {'max_step': finer}):
        _, plant = commutated(STRONG, pwm, t_end=0.05, **options)
        s = plant.samples()
        steady = s['torque'][s['t'] >= 0.03]
        results.append((steady.mean(), np.ptp(steady)))
    (mean, ripple), (mean_fine, ripple_fine) = results
    assert mean_fine == pytest.approx(mean, rel=2e-4)
    assert ripple_fine == pytest.approx(ripple, rel=2e-4)


@pytest.mark.parametrize('value', [-1.0, float('nan'), float('inf'), 1e-6, 'high', True])
def test_bad_saturation_current_is_refused_by_name(value):
    with pytest.raises(ParameterError, match="'saturation_current'"):
        load_params(saturation_current=value)
    with pytest.raises(ParameterError, match="'saturation_current'"):
        load_params().replace(saturation_current=value)
