"""Shoot-through interlock with dead time, applied after the table and the PWM scheme.

Whatever it is asked for, the output never has both switches of a leg on, and a switch turns on
only after its leg partner has been off for `dead_time`. A switch held back is released at a
later update; `wake_time` says when to call again for that. The release is never early (no
time tolerance here, unlike the other deadlines): a dead time is a minimum, so a caller whose
clock rounds the wake time down must step on to the next instant of its clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..interface.conventions import LEGS
from .state_checks import require, time_or_never

Duties = tuple[float, float, float, float, float, float]
ALL_OFF: Duties = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class InterlockState:
    """What Interlock.restore needs to go on as the interlock it came from."""

    output: Duties                       # the last duties granted
    off_since: tuple[float, ...]         # s, when each switch last went off
    settled: bool                        # the last grant was the request in full
    has_pattern: bool
    pattern: tuple[int, ...]             # the last request's pattern (a switch template)
    conflicts: int


class Interlock:
    # What its updates change, and what they never do (control/snapshot.py).
    RUNNING = ('_out', '_off_since', '_settled', '_pattern', 'conflicts')
    RUNNING_CONTAINERS = ('_off_since',)
    SETTINGS = ('dead_time',)

    def __init__(self, dead_time: float):
        if not (math.isfinite(dead_time) and dead_time >= 0.0):
            raise ValueError(f'dead_time must be a finite number of seconds >= 0, '
                             f'got {dead_time!r}')
        self.dead_time = dead_time
        self.reset()

    def reset(self) -> None:
        self._out: Duties = ALL_OFF
        self._off_since = [-math.inf] * 6         # time each switch last went off
        self._settled = True                      # last output was exactly the last request
        self._pattern: object = None              # that request's pattern (see apply)
        self.conflicts = 0                        # requests with both switches of a leg on

    def state(self) -> InterlockState:
        pattern = self._pattern
        has = isinstance(pattern, tuple)
        return InterlockState(tuple(self._out), tuple(self._off_since),  # type: ignore[arg-type]
                              self._settled, has, pattern if has else (0,) * 6,  # type: ignore[arg-type]
                              self.conflicts)

    def restore(self, state: Any, canonical: Callable[[tuple[int, ...]], object]) -> None:
        """Back to a state() (or any object with its fields); StateError if it is not one
        this interlock makes. canonical: the pattern object the caller passes for a template
        (apply compares patterns by identity)."""
        require(all(0.0 <= d <= 1.0 for d in state.output) and not any(
            state.output[hi] > 0.0 and state.output[lo] > 0.0 for hi, lo in LEGS),
            'interlock.output', 'duties in [0, 1], no leg with both switches on',
            tuple(state.output))
        require(all(time_or_never(t) for t in state.off_since), 'interlock.off_since',
                'times (or -inf)', tuple(state.off_since))
        require(all(p in (0, 1, 2) for p in state.pattern), 'interlock.pattern',
                '0, 1 or 2 per switch', tuple(state.pattern))
        self._out = tuple(float(d) for d in state.output)      # type: ignore[assignment]
        self._off_since = [float(t) for t in state.off_since]
        self._settled = bool(state.settled)
        self._pattern = canonical(tuple(state.pattern)) if state.has_pattern else None
        self.conflicts = int(state.conflicts)

    def apply(self, t: float, wanted: Sequence[float],
              pattern: object = None) -> tuple[Duties, float]:
        """Safe Q1..Q6 duties for time t [s] and the time at which a held-back switch may
        turn on (inf if none is held back).

        pattern: optional, an object standing for which switches `wanted` turns on (the same
        object, the same switches; Commutator passes its per-sector template). When it is the
        last call's and that call was granted in full, the switches on stay on and the off
        ones off, so `wanted` is granted as it is without the per-leg checks. ALL_OFF itself
        (the object) needs none either: nothing turns on.
        """
        if self._settled and pattern is not None and pattern is self._pattern \
                and type(wanted) is tuple:
            self._out = wanted
            return wanted, math.inf
        self._pattern = pattern
        if wanted is ALL_OFF:                      # nothing to hold back: all off now
            last, off_since = self._out, self._off_since
            for k in range(6):
                if last[k] > 0.0:
                    off_since[k] = t
            self._out = ALL_OFF
            self._settled = True
            return ALL_OFF, math.inf
        if pattern is None or type(wanted) is not tuple:
            wanted = tuple([float(w) for w in wanted])
        if len(wanted) != 6:
            raise ValueError(f'the interlock needs 6 duties (Q1..Q6), got {wanted!r}')
        last, off_since = self._out, self._off_since
        out = [0.0] * 6
        wake = math.inf
        for hi, lo in LEGS:
            if wanted[hi] > 0.0 and wanted[lo] > 0.0:
                self.conflicts += 1                # a bad request: keep the whole leg off
                continue
            for me, other in ((hi, lo), (lo, hi)):
                if wanted[me] <= 0.0:
                    continue
                if last[me] > 0.0:                 # already on: the partner is off already
                    out[me] = wanted[me]
                    continue
                # The partner is not wanted (checked above): it is off, or goes off now.
                ready = (t if last[other] > 0.0 else off_since[other]) + self.dead_time
                if t >= ready:
                    out[me] = wanted[me]
                else:
                    wake = min(wake, ready)
        for k in range(6):
            if last[k] > 0.0 and out[k] <= 0.0:
                off_since[k] = t
        result: Duties = tuple(out)  # type: ignore[assignment]
        self._out = result
        self._settled = result == wanted
        return result, wake
