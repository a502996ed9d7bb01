"""A real-time run of the plant node over DDS: the plant paced to the wall clock x `rate`,
each gates message applied when it comes, the watchdog on the gates' arrival."""

from __future__ import annotations

import time
from typing import Any

from bldc_commutator_pkg.interface.wire import GatesMessage

from ..plant import Plant, PlantError
from .plant_run import Outputs, PlantRun, RunState
from .realtime import RealtimePlant


class RealtimeRun(PlantRun):
    driver: RealtimePlant

    def __init__(self, plant: Plant, opts: dict[str, Any], outputs: Outputs) -> None:
        super().__init__(plant, opts, outputs)
        self.driver = self.realtime = RealtimePlant(
            plant, max_step=opts['realtime_step'] * opts['rate'])

    def _apply(self, msg: GatesMessage, now: float) -> None:
        self._guarded(self.realtime.apply, msg.duties, msg.seq, msg.wake)

    def pace(self) -> None:
        """Advance to rate x the wall time since the start, sending the stops."""
        if self.state is not RunState.RUNNING or self.wall0 is None:
            return
        t0 = time.perf_counter()
        target = min(self.t_end, (t0 - self.wall0) * self.opts['rate'])
        try:
            stops = self.realtime.advance_to(target)
        except PlantError as exc:
            self.set_fault(str(exc))
            return
        self.plant_s += time.perf_counter() - t0
        for stop in stops:
            self._send(stop)
        if self.plant.t >= self.t_end:
            self.finish()

    def set_rate(self, rate: float) -> None:
        """Go on from where sim time is, at the new rate."""
        if self.wall0 is not None:
            self.wall0 = time.perf_counter() - self.plant.t / rate
        super().set_rate(rate)

    def check_watchdog(self) -> bool:
        """A fault if no gates message came for watchdog_timeout (once one came)."""
        timeout = self.opts['watchdog_timeout']
        if self.state is RunState.RUNNING and self.last_gates_at is not None \
                and time.perf_counter() - self.last_gates_at > timeout:
            self.set_fault(f'watchdog: no gates message within {timeout:g} s')
        return False

    def _finish_text(self) -> str:
        lat = self.realtime.latency.summary()
        return ((f'; Hall edge to applied gates: median {1e6 * lat["median"]:.0f} us, '
                 f'p99 {1e6 * lat["p99"]:.0f} us' if lat['count'] else
                 '; Hall edge to applied gates: no reply to a Hall edge came')
                + f', {self.realtime.late} late replies')

    def _diagnostic_pairs(self) -> dict[str, str]:
        lat = self.realtime.latency.summary()
        return {'latency_count': str(lat['count']),
                'latency_median [us]': f'{1e6 * lat["median"]:.4g}',
                'latency_p99 [us]': f'{1e6 * lat["p99"]:.4g}',
                'latency_max [us]': f'{1e6 * lat["max"]:.4g}',
                'late_answers': str(self.realtime.late)}
