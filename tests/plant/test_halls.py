"""Hall sensor codes and edges."""

import math

import numpy as np
import pytest

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params
from bldc_sim_pkg.plant.hall_sensors import NOMINAL_RISING_DEG

FORWARD_3 = [0b101, 0b100, 0b110, 0b010, 0b011, 0b001]   # from 30 deg, every 60 deg


def spin(speed, hall_count, offsets=(0.0,) * 6, t_end=0.02):
    """Rotate at a fixed speed with the bridge off (no current, below the diode threshold)."""
    params = load_params(load_mode='fixed_speed', fixed_speed=speed, hall_offsets_deg=offsets,
                         initial_angle_deg=1.0)
    plant = Plant(params, PlantOptions(hall_count=hall_count))
    plant.run_until(t_end)
    return params, plant.hall_edges(), plant.samples()


def cyclic_runs(sequence, reference):
    """Is `sequence` a contiguous run of the cyclic `reference`?"""
    start = reference.index(sequence[0])
    return all(c == reference[(start + n) % len(reference)] for n, c in enumerate(sequence))


@pytest.mark.parametrize('direction', [1, -1])
def test_three_hall_sequence_in_both_directions(direction):
    _, edges, samples = spin(150.0 * direction, 3)
    reference = FORWARD_3 if direction > 0 else FORWARD_3[::-1]
    assert len(edges['code']) >= 11         # 0.02 s at 600 rad/s electrical
    assert cyclic_runs(list(edges['code']), reference)
    assert not np.isin(samples['hall_code'], [0b000, 0b111]).any()


def test_three_hall_edges_fall_on_the_6_state_instants():
    _, edges, _ = spin(150.0, 3)
    degrees = np.degrees(np.mod(edges['theta_e'], 2 * math.pi))
    np.testing.assert_allclose((degrees - 30.0 + 1e-6) % 60.0, 0.0, atol=1e-5)
    # Each edge toggles one sensor to the level the code says.
    for sensor, level, code in zip(edges['sensor'], edges['level'], edges['code'], strict=True):
        assert (code >> (2 - sensor)) & 1 == level


@pytest.mark.parametrize('direction', [1, -1])
def test_six_halls_change_every_30_degrees(direction):
    _, edges, samples = spin(150.0 * direction, 6)
    spacing = np.diff(edges['theta_e'])
    np.testing.assert_allclose(np.abs(spacing), math.radians(30.0), rtol=1e-9)
    assert len(set(edges['code'][:12])) == 12              # twelve distinct codes per cycle
    assert (np.diff(edges['t']) > 0).all()
    # The first three sensors alone give the 3-Hall sequence.
    three = [c >> 3 for c in edges['code']]
    three = [c for n, c in enumerate(three) if n == 0 or c != three[n - 1]]
    reference = FORWARD_3 if direction > 0 else FORWARD_3[::-1]
    assert cyclic_runs(three, reference)
    assert not np.isin(samples['hall_code'] >> 3, [0b000, 0b111]).any()


def test_mounting_error_moves_each_sensors_edges():
    offsets = (3.0, -2.0, 0.0, 5.0, 0.0, -4.0)
    _, edges, _ = spin(150.0, 6, offsets)
    for sensor in range(6):
        mine = edges['sensor'] == sensor
        rising = edges['theta_e'][mine & (edges['level'] == 1)]
        expected = math.radians(NOMINAL_RISING_DEG[sensor] + offsets[sensor])
        error = (rising - expected + math.pi) % (2 * math.pi) - math.pi
        np.testing.assert_allclose(error, 0.0, atol=1e-9)


def test_edge_times_are_exact():
    """At constant speed an edge at angle a happens at t = (a - theta0) / (p * w)."""
    params, edges, _ = spin(150.0, 3)
    w_e = params.pole_pairs * 150.0
    expected = (edges['theta_e'] - math.radians(params.initial_angle_deg)) / w_e
    np.testing.assert_allclose(edges['t'], expected, rtol=0, atol=1e-11)
