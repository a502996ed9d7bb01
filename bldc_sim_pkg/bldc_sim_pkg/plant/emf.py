"""Back-EMF shape functions f(theta_e): phase EMF e_k = ke * omega_m * f(theta_e - k * 120 deg)."""

from __future__ import annotations

import math

import numpy as np

PHASE_SHIFT = 2.0 * math.pi / 3.0  # phase k lags phase A by k * 120 deg
TWO_PI = 2.0 * math.pi


def trapezoid(theta_e, flat_top_rad: float):
    """Unit trapezoid: 0 at theta 0 rising, +1 on [pi/2 -+ flat/2], -1 on [3pi/2 -+ flat/2]."""
    ramp = 0.5 * (math.pi - flat_top_rad)      # half-width of each ramp
    x = np.mod(theta_e, TWO_PI)
    return np.select(
        [x < ramp, x <= math.pi - ramp, x < math.pi + ramp, x <= TWO_PI - ramp],
        [x / ramp, 1.0, 1.0 - (x - (math.pi - ramp)) / ramp, -1.0],
        -1.0 + (x - (TWO_PI - ramp)) / ramp,
    )


def trapezoid_breakpoints(flat_top_rad: float) -> np.ndarray:
    """Angles in [0, 2pi) where phase A's trapezoid changes slope."""
    ramp = 0.5 * (math.pi - flat_top_rad)
    return np.array([ramp, math.pi - ramp, math.pi + ramp, TWO_PI - ramp])


def shape_values(theta_e, emf_shape: str, flat_top_rad: float) -> np.ndarray:
    """f for phases A, B, C at theta_e; shape (..., 3)."""
    theta = np.asarray(theta_e, dtype=float)[..., None] - PHASE_SHIFT * np.arange(3)
    if emf_shape == 'trapezoidal':
        return trapezoid(theta, flat_top_rad)
    return np.sin(theta)
