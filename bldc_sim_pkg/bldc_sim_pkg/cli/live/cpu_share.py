"""bldc_live's share of the CPU: only what the drive leaves, and at most a share of a core.

Serving a message costs the server about a microsecond per client subscribed to its channel (it
copies the message into every client's queue, in the logging call and in its sender threads),
so 200 clients turned 3,300 messages per second into most of a core, taken from a real-time
drive on the same machine. Two bounds:

- the scheduling policy and niceness (`lower_priority`). Every thread runs under SCHED_IDLE:
  a thread of any ordinary process that wakes up on a core where one of bldc_live's runs
  takes that core at once, and a core running only those counts as idle for the wakeup.
  A niceness alone does not give that: the scheduler lets the running thread finish its slice
  (up to a few ms) before a woken one of a higher priority runs, and a real-time drive that
  wakes for its next stop is then late. Where the kernel groups processes by session
  (autogroup, the default of many distributions), the groups share the CPU between them by
  their own niceness: a bldc_live that leads a session of its own (`setsid bldc_live`, or
  started by a launcher that gives it one) sets its group's niceness to `--nice`; one started
  in a terminal's session leaves that group alone, since it holds every command of the
  terminal. Linux keeps the policy and the niceness per thread, and a thread starts with its
  creator's, so both are set before any thread is started (the server's, DDS's);
- a share of one core (`CpuShare`), counted on the CPU time of the whole process, every thread
  of it: a token bucket that fills at the share per wall second and holds a short burst. Over
  it, bldc_live serves nothing (the messages that arrive are dropped, as a best-effort reader
  drops what it cannot take) until the bucket has refilled.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path

BURST_S = 0.2           # wall seconds of the share that may be spent at once
AUTOGROUP = Path('/proc/self/autogroup')      # "/autogroup-42 nice 0", where the kernel has it


def lower_priority(niceness: int) -> int:
    """Run under SCHED_IDLE where the system has it, at least at `niceness` (0..19), and the
    session's scheduling group at it too where this process leads the session; the niceness
    now. Call before starting threads."""
    if hasattr(os, 'sched_setscheduler') and hasattr(os, 'SCHED_IDLE'):
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    current = os.nice(0)
    if niceness > current:
        current = os.nice(niceness - current)
    if os.getsid(0) == os.getpid():
        with contextlib.suppress(OSError, ValueError, IndexError):
            if int(AUTOGROUP.read_text().split()[-1]) < niceness:
                AUTOGROUP.write_text(str(niceness))
    return current


class CpuShare:
    """At most `share` (of one core: 0.25 is a quarter) of CPU time per wall second."""

    def __init__(self, share: float, burst_s: float = BURST_S,
                 clock: Callable[[], float] = time.monotonic,
                 cpu: Callable[[], float] = time.process_time) -> None:
        self.share, self.clock, self.cpu = share, clock, cpu
        self.burst = share * burst_s
        self.credit = self.burst               # CPU seconds that may be spent now
        self.wall, self.used = clock(), cpu()
        self.over_s = 0.0                      # wall time spent over the share

    def _update(self) -> None:
        wall, used = self.clock(), self.cpu()
        if self.credit < 0.0:
            self.over_s += wall - self.wall
        self.credit = min(self.burst,
                          self.credit + self.share * (wall - self.wall) - (used - self.used))
        self.wall, self.used = wall, used

    def over(self) -> bool:
        """Whether the process has spent more than its share (serve nothing now)."""
        self._update()
        return self.credit < 0.0

    def wait_s(self) -> float:
        """Wall seconds until it is back within its share (0: it is)."""
        self._update()
        return max(0.0, -self.credit / self.share)
