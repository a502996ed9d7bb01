"""The drive's sim time as the live view sees it on the streams it serves.

Every message is logged at its sim time, and the server's clock (Foxglove's timeline) is the
latest sim time seen on any stream, broadcast at most every BROADCAST_PERIOD_S of wall time.
A stream whose stamps go back is a new run (the drive started again, or a second drive in the
same namespace): its decimation starts afresh, and the clock with it.
"""

from __future__ import annotations

BROADCAST_PERIOD_S = 0.05    # wall time between broadcasts of the clock


class SimClock:
    def __init__(self, period_s: float = BROADCAST_PERIOD_S) -> None:
        self.period_s = period_s
        self.last_ns: dict[str, int] = {}       # per stream, its latest stamp
        self.latest_ns: int | None = None       # on any stream
        self.broadcast_ns: int | None = None    # the clock as last broadcast
        self.next_broadcast = 0.0

    def seen(self, stream: str, first_ns: int, last_ns: int) -> int | None:
        """A stream's stamps from first_ns to last_ns; the stream's previous latest stamp if
        sim time went back on it (a new run), else None."""
        previous = self.last_ns.get(stream)
        self.last_ns[stream] = last_ns
        if self.latest_ns is None or last_ns > self.latest_ns:
            self.latest_ns = last_ns
        return previous if previous is not None and first_ns < previous else None

    def restart(self, now_ns: int) -> None:
        """A new run, now at `now_ns`: the clock follows it from there."""
        self.latest_ns, self.broadcast_ns = now_ns, None

    def due(self, now: float) -> int | None:
        """The sim time to broadcast at wall time `now`, if one is due."""
        if self.latest_ns is None or self.latest_ns == self.broadcast_ns \
                or now < self.next_broadcast:
            return None
        self.broadcast_ns, self.next_broadcast = self.latest_ns, now + self.period_s
        return self.latest_ns
