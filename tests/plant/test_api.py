"""The plant API: refused input names what was wrong; the telemetry and load-change paths."""

import math

import numpy as np
import pytest

from bldc_sim_pkg.plant import SAMPLE_COLUMNS, Plant, PlantOptions, ShootThroughError, load_params
from bldc_sim_pkg.plant.options import MAX_SAMPLE_RATE_HZ, OPTION_SPECS


def test_advance_into_the_past_is_refused_naming_both_times():
    plant = Plant(load_params(initial_speed=100.0))
    plant.advance(1e-3)
    t = plant.t
    with pytest.raises(ValueError, match=f'{0.5e-3!r}.*{t!r}'):
        plant.advance(0.5e-3)
    assert plant.t == t


def test_zero_length_advance_stays_legal():
    plant = Plant(load_params(initial_speed=100.0))
    plant.advance(1e-3)
    m = plant.advance(plant.t)
    assert m.t == plant.t and m.reason == 't_max'


@pytest.mark.parametrize('bad', ['1', True, None, b'1'])
def test_a_duty_that_is_not_a_number_is_refused_naming_the_switch(bad):
    plant = Plant(load_params())
    with pytest.raises(ValueError, match=r'Q1 \(A\+\).*must be a number'):
        plant.set_duties([bad, 0, 0, 0, 0, 1])


def test_numpy_duties_are_accepted():
    plant = Plant(load_params())
    plant.set_duties(np.array([1, 0, 0, 0, 0, 1.0]))
    plant.set_duties([np.float32(0.5), np.int64(0), 0, 0, 0, 1])


def test_shoot_through_message_shows_the_sum_above_one():
    plant = Plant(load_params())
    with pytest.raises(ShootThroughError) as info:
        plant.set_duties([0.5000000001, 0, 0, 0.5, 0, 0])
    text = str(info.value)
    assert '0.5000000001' in text and '1.0000000001' in text


def test_sample_rate_is_bounded_and_buffers_grow_on_demand():
    with pytest.raises(ValueError, match='sample_rate_hz.*1e\\+07'):
        PlantOptions(sample_rate_hz=1e9)
    plant = Plant(load_params(initial_speed=100.0),
                  PlantOptions(sample_rate_hz=MAX_SAMPLE_RATE_HZ, stop_at_hall_edges=False))
    plant.run_until(2e-3)
    t = plant.samples()['t']
    assert len(t) == 20001
    np.testing.assert_allclose(np.diff(t), 1e-7, rtol=1e-6)


def test_energy_entries_are_python_floats():
    plant = Plant(load_params(initial_speed=100.0))
    plant.set_duties([1, 0, 0, 0, 0, 1])
    plant.advance(1e-3)
    e = plant.energy()
    assert set(e) == {'input', 'copper', 'switch', 'diode', 'mechanical', 'friction', 'load',
                      'magnetic', 'kinetic', 'cogging', 'source', 'source_resistance',
                      'capacitor'}
    assert e['source'] == e['input'] and e['capacitor'] == 0.0    # the ideal bus
    assert all(type(v) is float for v in e.values())


def test_set_load_torque_changes_the_constant_load_from_now_on():
    """Coasting with friction B and load T: w(t) = w_inf + (w0 - w_inf) exp(-t B / J)."""
    params = load_params(initial_speed=200.0, load_torque=0.0)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.01)
    plant.set_load_torque(1.0)
    w0 = plant.measurement().omega_m
    assert w0 == pytest.approx(200.0 * math.exp(-params.friction / params.inertia * 0.01),
                               rel=1e-9)
    plant.run_until(0.02)
    w_inf = -1.0 / params.friction
    expected = w_inf + (w0 - w_inf) * math.exp(-params.friction / params.inertia * 0.01)
    assert plant.measurement().omega_m == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(('bad', 'why'), [
    (float('nan'), 'must be finite'), (float('inf'), 'must be finite'), ('1', 'a number'),
    (True, 'a number'), (1e300, r'must be in \[-1000, 1000\]'), (-1e4, 'must be in')])
def test_set_load_torque_refuses_what_its_spec_refuses(bad, why):
    # The same range as the load_torque parameter: a finite but absurd load (1e300 N*m) would
    # otherwise drive the state to NaN.
    plant = Plant(load_params())
    with pytest.raises(ValueError, match=f"load torque.*'load_torque'.*{why}"):
        plant.set_load_torque(bad)


def test_set_load_torque_does_not_apply_to_other_load_modes():
    plant = Plant(load_params(load_mode='fan', fan_coefficient=1e-5))
    with pytest.raises(ValueError, match="load_mode constant.*'fan'.*fan_coefficient"):
        plant.set_load_torque(1.0)


def test_drain_samples_returns_the_pending_rows_and_clears_them():
    plant = Plant(load_params(initial_speed=100.0), PlantOptions(stop_at_hall_edges=False))
    plant.run_until(1e-3)
    expected = plant.samples()
    rows = plant.drain_samples()
    assert rows.shape == (21, len(SAMPLE_COLUMNS)) and rows.dtype == np.float64
    for j, name in enumerate(SAMPLE_COLUMNS):
        np.testing.assert_array_equal(rows[:, j], expected[name])
    assert plant.drain_samples().shape == (0, len(SAMPLE_COLUMNS))
    plant.run_until(2e-3)
    again = plant.drain_samples()
    assert again[0, 0] == pytest.approx(1.05e-3) and len(again) == 20
    rows[:] = 0.0                       # a copy: the plant's buffer is not touched
    assert plant.samples()['t'].size == 0


def test_option_specs_cover_every_option_but_the_gate_table():
    import dataclasses
    fields = {f.name: f.default for f in dataclasses.fields(PlantOptions)}
    specs = {spec.name: spec.default for spec in OPTION_SPECS}
    assert specs == {name: d for name, d in fields.items() if name != 'gate_table'}


def test_the_same_duty_tuple_again_is_applied_once_and_a_new_one_is_checked():
    plant = Plant(load_params(), PlantOptions())
    duties = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    plant.set_duties(duties)
    plant.set_duties(duties)                      # the cached answer of a controller
    plant.advance(1e-3)
    assert plant.measurement().ia > 0.0
    with pytest.raises(ValueError, match='must be in'):
        plant.set_duties((1.0, 0.0, 0.0, 0.0, 0.0, 1.5))
    with pytest.raises(ValueError, match='must be a number'):
        plant.set_duties([1.0, 0.0, 0.0, 0.0, 0.0, '1'])
