"""Speed from Hall edge times: angle travelled over the last N edges divided by their time span.

Edges are fed with the (unwrapped) electrical angle of the sector boundary they mark, so a
window of one electrical revolution cancels sensor mounting errors, and a missing sensor (the
6-Hall degraded mode) simply makes some steps 60 deg instead of 30.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from .state_checks import finite, require


@dataclass(frozen=True)
class SpeedEstimatorState:
    """What SpeedEstimator.restore needs to go on as the estimator it came from."""

    edge_times: tuple[float, ...]          # s, the edges kept, oldest first
    edge_boundaries: tuple[float, ...]     # deg el., their boundaries, unwrapped
    steps: tuple[float, ...]               # deg el., |boundary steps| between them
    average: float                         # rad/s el.


class SpeedEstimator:
    # What its updates change, and what they never do (control/snapshot.py).
    RUNNING = ('_history', '_steps', '_average')
    RUNNING_CONTAINERS = ('_history', '_steps')
    SETTINGS = ('edges', 'standstill_timeout', 'pole_pairs')

    def __init__(self, *, edges: int, standstill_timeout: float, pole_pairs: int):
        if edges < 1:
            raise ValueError(f'edges must be >= 1, got {edges!r}')
        self.edges = edges
        self.standstill_timeout = standstill_timeout
        self.pole_pairs = pole_pairs
        self.reset()

    def reset(self) -> None:
        self._history: deque[tuple[float, float]] = deque(maxlen=self.edges + 1)
        self._steps: deque[float] = deque(maxlen=self.edges)   # |angle steps| [deg] in it
        self._average = 0.0         # average_omega_e(), recomputed at each edge

    def state(self) -> SpeedEstimatorState:
        return SpeedEstimatorState(tuple(t for t, _ in self._history),
                                   tuple(b for _, b in self._history), tuple(self._steps),
                                   self._average)

    def restore(self, state: Any) -> None:
        """Back to a state() (or any object with its fields); StateError if it is not one
        this estimator makes."""
        times, boundaries = tuple(state.edge_times), tuple(state.edge_boundaries)
        steps = tuple(state.steps)
        require(len(times) == len(boundaries) <= self.edges + 1, 'speed_estimator.edge_times',
                f'as many as edge_boundaries, at most {self.edges + 1}', len(times))
        require(len(steps) <= self.edges, 'speed_estimator.steps', f'at most {self.edges}',
                len(steps))
        for name, values in (('edge_times', times), ('edge_boundaries', boundaries),
                             ('steps', steps), ('average', (state.average,))):
            require(all(finite(v) for v in values), f'speed_estimator.{name}', 'finite',
                    values)
        self.reset()
        self._history.extend(zip(map(float, times), map(float, boundaries), strict=True))
        self._steps.extend(map(float, steps))
        self._average = float(state.average)

    def edge(self, t: float, boundary_deg: float) -> None:
        """Record a Hall edge at time t marking the boundary at boundary_deg (unwrapped)."""
        history = self._history
        if len(history) >= 2:
            a0, a1 = history[-2][1], history[-1][1]
            if (a1 - a0) * (boundary_deg - a1) <= 0.0:
                # The rotor turned back: older edges belong to the other direction.
                last = history[-1]
                history.clear()
                history.append(last)
                self._steps.clear()
        if history:
            self._steps.append(abs(boundary_deg - history[-1][1]))
        history.append((t, boundary_deg))
        (t_first, a_first), (t_last, a_last) = history[0], history[-1]
        span = t_last - t_first
        self._average = math.radians(a_last - a_first) / span if span > 0.0 else 0.0

    def direction(self) -> int:
        """+1 forward, -1 reverse, 0 unknown, from the last two edges."""
        if len(self._history) < 2:
            return 0
        return 1 if self._history[-1][1] > self._history[-2][1] else -1

    def average_omega_e(self) -> float:
        """Electrical speed [rad/s], signed, averaged over the recorded edges only: what the
        edges say, without the slowing-down bound of omega_e(). 0 with fewer than two edges
        or when they all share one time stamp (coincident edges carry no time to divide by:
        two sensors mounted on one angle, or stamps rounded to the same nanosecond). Kept
        from the last edge: the current loop asks for it at every tick."""
        return self._average

    def omega_e(self, t: float) -> float:
        """Electrical speed [rad/s], signed, at time t (>= the last edge)."""
        if len(self._history) < 2:
            return 0.0
        since = t - self._history[-1][0]
        if since > self.standstill_timeout:
            return 0.0
        omega = self.average_omega_e()
        # Slowing down shows as a late edge: the rotor cannot be faster than "the next edge is
        # due now", so bound the estimate by the step over the time waited. The step is the
        # largest in the window: with a failed sensor some steps are two sectors.
        step = math.radians(max(self._steps))
        if since > 0.0 and step / since < abs(omega):
            omega = math.copysign(step / since, omega)
        return omega

    def omega_m(self, t: float) -> float:
        """Mechanical speed [rad/s], signed."""
        return self.omega_e(t) / self.pole_pairs
