"""Whether the drive follows its set-point: an output held at its limit since a time.

A loop whose output sits at its limit cannot do what it is asked: the duty at duty_max (the
voltage speed loop, or the current loop asking for the full bus), or the cascade speed loop's
current reference at current_limit. Every control tick tells the watch which limit, if any,
binds (`tick`); once one has bound at every tick for HOLD_PERIODS electrical periods at the
speed estimated then (at most LONGEST_HOLD seconds: a stalled rotor has no period), the set-point
counts as unreachable (`binding`). The first tick off the limit makes it follow again.

Commutation dips saturate the current loop for a few ticks at each commutation and a
start-up ramp may saturate the duty briefly: neither lasts several electrical periods while
the drive follows. A limit that binds on and off (a limit cycle at the edge of reach) restarts
the count at each release and is not reported.
"""

from __future__ import annotations

import math

__all__ = ['CURRENT_LIMIT', 'CURRENT_LOOP', 'DUTY', 'HOLD_PERIODS', 'LONGEST_HOLD',
           'FollowWatch']

HOLD_PERIODS = 3.0     # electrical periods a limit must bind before the set-point is unreachable
LONGEST_HOLD = 0.25    # s: the hold at low speed and standstill, where the periods grow long

# What binds.
DUTY = 'duty saturated'                     # voltage mode: the speed loop's duty at duty_max
CURRENT_LOOP = 'current loop saturated'     # the current loop's duty at duty_max (full bus)
CURRENT_LIMIT = 'current at current_limit'  # the cascade speed loop's reference at its limit


class FollowWatch:
    """Which limit binds since when (times in the commutator's seconds)."""

    # What its updates change, and what they never do (control/snapshot.py).
    RUNNING = ('limit', 'since')
    RUNNING_CONTAINERS: tuple[str, ...] = ()
    SETTINGS = ('pole_pairs',)

    def __init__(self, pole_pairs: int) -> None:
        self.pole_pairs = pole_pairs
        self.reset()

    def reset(self) -> None:
        self.limit: str | None = None        # the limit binding now, None: the drive follows
        self.since = math.inf                # s, from when it has bound at every tick

    def tick(self, t: float, limit: str | None) -> None:
        """A control tick at t [s]: the limit that binds after it, or None."""
        if limit != self.limit:
            self.limit = limit
            self.since = t if limit is not None else math.inf

    def hold(self, omega_m: float) -> float:
        """How long [s] a limit must bind at omega_m [rad/s mechanical] to count."""
        omega_e = abs(omega_m) * self.pole_pairs
        if omega_e <= 0.0 or not math.isfinite(omega_e):
            return LONGEST_HOLD
        return min(HOLD_PERIODS * 2.0 * math.pi / omega_e, LONGEST_HOLD)

    def binding(self, t: float, omega_m: float) -> str | None:
        """The limit that has bound long enough at t [s] for the set-point to be unreachable
        (None: the drive follows, or not for long enough to tell)."""
        if self.limit is None or t - self.since < self.hold(omega_m):
            return None
        return self.limit
