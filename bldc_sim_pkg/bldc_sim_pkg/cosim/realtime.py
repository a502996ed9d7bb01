"""Real-time co-simulation, plant side: sim time paced to a wall clock, gates applied on arrival.

The caller calls `advance_to(t)` with t = rate * elapsed wall time, publishes the stops it
returns (Hall edges, and the wake times the last answers asked for), and calls `apply()` as
gate commands arrive. The plant never waits: a late answer is applied late, and `latency`
records the sim time from each Hall edge to the application of the answer to it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from bldc_commutator_pkg.interface.lockstep import PlantStop
from bldc_commutator_pkg.interface.wire import NO_WAKE, ns_to_s, stop_ns

from ..plant import Measurement, Plant
from .lockstep_plant import OFF


class LatencyStats:
    """Hall-edge-to-applied-gates latencies [s], the last `keep` of them."""

    def __init__(self, keep: int = 4096):
        self.values: deque[float] = deque(maxlen=keep)
        self.count = 0

    def add(self, latency: float) -> None:
        self.values.append(latency)
        self.count += 1

    def summary(self) -> dict[str, float]:
        if not self.values:
            return {'count': 0, 'median': math.nan, 'p99': math.nan, 'max': math.nan}
        v = np.asarray(self.values)
        return {'count': self.count, 'median': float(np.median(v)),
                'p99': float(np.percentile(v, 99)), 'max': float(v.max())}


class RealtimePlant:
    # Unanswered Hall-edge stops kept for their latency: some seconds of stops, so that the
    # latest replies (a loaded machine's) are measured too, not dropped as too old.
    def __init__(self, plant: Plant, max_step: float = 1e-4, keep: int = 16384):
        if not (math.isfinite(max_step) and max_step > 0.0):
            raise ValueError(f'max_step must be > 0 s, got {max_step!r}')
        self.plant = plant
        self.max_step = max_step
        self.seq = -1
        self.wake = math.inf
        self.latency = LatencyStats()
        self._edges: dict[int, float] = {}      # seq -> time of an unanswered Hall-edge stop
        self._keep = keep
        self.bridge_on = True
        self.late = 0                            # replies to a stop that is not the latest
        self.measurement: Measurement = plant.measurement()

    def _stop(self, m: Measurement) -> PlantStop:
        self.seq += 1
        self.measurement = m
        if m.reason == 'hall_edge':
            self._edges[self.seq] = m.t
            while len(self._edges) > self._keep:
                self._edges.pop(next(iter(self._edges)))
        return PlantStop(self.seq, stop_ns(m.t), m.hall_code, (m.ia, m.ib, m.ic))

    def stop_now(self) -> PlantStop:
        return self._stop(self.plant.measurement())

    def advance_to(self, t_target: float) -> list[PlantStop]:
        """Advance to t_target in steps of at most max_step; the stops to publish on the way."""
        stops = []
        plant = self.plant
        while plant.t < t_target:
            m = plant.advance(min(t_target, self.wake, plant.t + self.max_step))
            if m.reason == 'hall_edge' or plant.t >= self.wake:
                if plant.t >= self.wake:
                    self.wake = math.inf            # asked once; the answer sets the next one
                stops.append(self._stop(m))
        return stops

    def apply(self, duties: Sequence[float], seq: int | None = None,
              wake: int = NO_WAKE) -> None:
        """Gate command arriving now: applied at the present sim time."""
        if self.bridge_on:
            self.plant.set_duties(duties)
        if seq is None:
            return
        if seq != self.seq:
            self.late += 1
        if wake != NO_WAKE and seq == self.seq:
            self.wake = max(ns_to_s(wake), self.plant.t)
        t_edge = self._edges.pop(seq, None)
        if t_edge is not None:
            self.latency.add(self.plant.t - t_edge)

    def bridge_off(self) -> None:
        self.bridge_on = False
        self.plant.set_duties(OFF)
