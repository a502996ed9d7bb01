"""Shoot-through interlock with dead time, applied after the table and the PWM scheme.

Whatever it is asked for, the output never has both switches of a leg on, and a switch turns on
only after its leg partner has been off for `dead_time`. A switch held back is released at a
later update; `wake_time` says when to call again for that.
"""

from __future__ import annotations

import math

import numpy as np

from . import switches


class Interlock:
    def __init__(self, dead_time: float):
        if not (math.isfinite(dead_time) and dead_time >= 0.0):
            raise ValueError(f'dead_time must be a finite number of seconds >= 0, '
                             f'got {dead_time!r}')
        self.dead_time = dead_time
        self.reset()

    def reset(self) -> None:
        self._out = np.zeros(6)
        self._off_since = np.full(6, -math.inf)   # time each switch last went off
        self.conflicts = 0                        # requests with both switches of a leg on

    def apply(self, t: float, wanted) -> tuple[np.ndarray, float]:
        """Safe duties for time t and the time at which a held-back switch may turn on."""
        wanted = np.asarray(wanted, dtype=float)
        out = np.zeros(6)
        wake = math.inf
        for hi, lo in switches.LEGS:
            if wanted[hi] > 0.0 and wanted[lo] > 0.0:
                self.conflicts += 1                # a bad request: keep the whole leg off
                continue
            for me, other in ((hi, lo), (lo, hi)):
                if wanted[me] <= 0.0:
                    continue
                if self._out[me] > 0.0:            # already on: the partner is off already
                    out[me] = wanted[me]
                    continue
                # The partner is not wanted (checked above): it is off, or goes off now.
                off_since = t if self._out[other] > 0.0 else self._off_since[other]
                ready = off_since + self.dead_time
                if t >= ready:
                    out[me] = wanted[me]
                else:
                    wake = min(wake, ready)
        went_off = (self._out > 0.0) & (out <= 0.0)
        self._off_since[went_off] = t
        self._out = out
        return out.copy(), wake
