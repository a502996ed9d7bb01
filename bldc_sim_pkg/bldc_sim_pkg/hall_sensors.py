"""Hall sensor geometry and the Hall code.

Each sensor outputs 1 for the 180 electrical degrees after its rising edge. Nominal rising edges:
HA at 30 deg, where phase A's 120-degree flat top begins, so the three main sensors' edges fall on
the 6-state commutation instants; HB and HC 120 and 240 deg later; the extra sensors HA' HB' HC'
lag HA HB HC by 30 deg. Code bits, most significant first: HA HB HC (HA' HB' HC').
"""

from __future__ import annotations

import math

import numpy as np

from .params import HALL_NAMES

NOMINAL_RISING_DEG = (30.0, 150.0, 270.0, 60.0, 180.0, 300.0)  # HA HB HC HA' HB' HC'
HALL_COUNTS = (3, 6)


def rising_angles(hall_offsets_deg, hall_count: int) -> np.ndarray:
    """Rising-edge electrical angles [rad] of the sensors present, mounting error included."""
    if hall_count not in HALL_COUNTS:
        raise ValueError(f'hall_count must be 3 or 6, got {hall_count!r}')
    degrees = np.add(NOMINAL_RISING_DEG, hall_offsets_deg)[:hall_count]
    return np.mod(np.radians(degrees), 2.0 * math.pi)


def levels(theta_e, rising: np.ndarray) -> np.ndarray:
    """Sensor levels (0/1) at theta_e; shape (..., n_sensors)."""
    phase = np.mod(np.asarray(theta_e, dtype=float)[..., None] - rising, 2.0 * math.pi)
    return (phase < math.pi).astype(np.int64)


def code_from_levels(sensor_levels) -> np.ndarray:
    """Pack levels (..., n) into the Hall code, the first sensor in the most significant bit."""
    sensor_levels = np.asarray(sensor_levels, dtype=np.int64)
    n = sensor_levels.shape[-1]
    weights = 1 << np.arange(n - 1, -1, -1)
    return sensor_levels @ weights


def format_code(code: int, hall_count: int) -> str:
    """The code as its bits, e.g. '101' or '101 100' for six sensors."""
    bits = format(int(code), f'0{hall_count}b')
    return bits if hall_count == 3 else f'{bits[:3]} {bits[3:]}'


def sensor_name(index: int) -> str:
    return HALL_NAMES[index]
