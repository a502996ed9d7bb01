"""Steady-state window: where the speed has stopped moving, found from the samples alone.

The samples are cut into whole electrical periods (theta_e crossing multiples of 2 pi). The
window is the longest tail of periods whose mean speeds all lie within a tolerance of the mean
of the last `settled_periods` of them; it must hold at least `min_periods` periods, or the run
never settled. Taking the tail, not the first quiet stretch, puts the window after a load step
or a set-point change rather than before it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Window:
    t_start: float
    t_end: float
    periods: int                  # whole electrical periods inside
    settled: bool                 # False: the run never held its speed for min_periods
    reason: str = ''              # why it is not settled


def period_bounds(t: np.ndarray, theta_e: np.ndarray) -> np.ndarray:
    """Times at which theta_e crosses a multiple of 2 pi (either direction), interpolated."""
    turns = np.floor(theta_e / TWO_PI)
    crossed = np.nonzero(np.diff(turns) != 0)[0]
    bounds = []
    for k in crossed:
        level = TWO_PI * max(turns[k], turns[k + 1])
        a, b = theta_e[k], theta_e[k + 1]
        s = (level - a) / (b - a) if b != a else 0.0
        bounds.append(t[k] + s * (t[k + 1] - t[k]))
    return np.asarray(bounds)


def steady_window(t: np.ndarray, omega_m: np.ndarray, theta_e: np.ndarray, *,
                  tolerance: float = 0.005, tolerance_abs: float = 0.5,
                  min_periods: int = 12, settled_periods: int = 6) -> Window:
    """The steady-state window of a run (see the module docs).

    tolerance: relative speed band; tolerance_abs [rad/s]: the band near zero speed.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return Window(float(t[0]) if t.size else 0.0, float(t[-1]) if t.size else 0.0, 0,
                      False, 'fewer than two samples')
    bounds = period_bounds(t, np.asarray(theta_e, dtype=float))
    if bounds.size < min_periods + 1:
        return Window(float(t[0]), float(t[-1]), max(bounds.size - 1, 0), False,
                      f'only {max(bounds.size - 1, 0)} whole electrical periods recorded '
                      f'(at least {min_periods} needed)')
    index = np.searchsorted(t, bounds)
    means = np.array([omega_m[a:b].mean() for a, b in zip(index[:-1], index[1:], strict=True)])
    final = means[-settled_periods:].mean()
    band = max(tolerance * abs(final), tolerance_abs)
    outside = np.nonzero(np.abs(means - final) > band)[0]
    first = int(outside[-1]) + 1 if outside.size else 0
    periods = means.size - first
    if periods < min_periods:
        return Window(float(bounds[first]), float(bounds[-1]), periods, False,
                      f'the speed held within {band:.3g} rad/s for only {periods} electrical '
                      f'periods at the end (at least {min_periods} needed)')
    return Window(float(bounds[first]), float(bounds[-1]), periods, True)


def explicit_window(t: np.ndarray, theta_e: np.ndarray, t_start: float,
                    t_end: float | None = None) -> Window:
    """A window given by the user, trimmed to whole electrical periods."""
    t = np.asarray(t, dtype=float)
    t_end = float(t[-1]) if t_end is None else t_end
    bounds = period_bounds(t, np.asarray(theta_e, dtype=float))
    inside = bounds[(bounds >= t_start) & (bounds <= t_end)]
    if inside.size < 2:
        return Window(t_start, t_end, 0, False, 'no whole electrical period in the window')
    return Window(float(inside[0]), float(inside[-1]), inside.size - 1, True)
