"""A lock-step run of the plant node: each awaited stop sent and its reply waited for (or,
composed, asked of the commutator in this process), the stops predictions and the shadow
answer run through, re-sends and the watchdog; composed in real time, paced to the wall
clock."""

from __future__ import annotations

import time
from typing import Any

from bldc_commutator_pkg.interface.wire import ERROR, GatesMessage

from ..plant import Plant, PlantError
from .lockstep_plant import LockstepPlant
from .plant_run import Local, Outputs, PlantRun, RunState
from .realtime import LatencyStats

OVERRUN_S = 1e-3         # composed real time: a stop this far behind the wall clock is late


class LockstepRun(PlantRun):
    """local: a commutator in this process, StopMessage -> Reply (None: no reply due)."""

    driver: LockstepPlant

    def __init__(self, plant: Plant, opts: dict[str, Any], outputs: Outputs, *,
                 local: Local | None = None) -> None:
        super().__init__(plant, opts, outputs)
        self.local = local
        self.driver = self.lockstep = LockstepPlant(plant, opts['commutation_delay'])
        # Composed, real time is the lock-step loop paced to the wall clock: exact, with the
        # robot-facing topics at the wall clock's rate.
        self.paced = opts['mode'] == 'realtime' and local is not None
        self.round_trips = LatencyStats()     # wall s from sending a stop to its reply
        self.pacing = LatencyStats()          # composed real time: wall s behind the clock
        self.overruns = 0                     # stops more than OVERRUN_S behind it

    def _sending(self) -> None:
        self.lockstep.side.sent_at = time.perf_counter()   # a reply may come before publish

    def _apply(self, msg: GatesMessage, now: float) -> None:
        """The reply to the stop awaited: on to the next stop that waits (else ignored)."""
        if self._guarded(self.lockstep.receive_gates, msg):
            waited = now - self.lockstep.side.sent_at
            self.wait_s += waited
            self.round_trips.add(waited)
            self.run_on()

    def run_on(self) -> Any:
        """On through the stops a prediction or the shadow answers, to the next stop that
        waits for a reply (sent, and returned) or the end of the run (None)."""
        lockstep = self.lockstep
        mismatches = lockstep.side.shadow_mismatches
        try:
            while True:
                t0 = time.perf_counter()
                stop = lockstep.next_stop(self.t_end)
                self.plant_s += time.perf_counter() - t0
                if stop is None:
                    self.finish()
                    return None
                if not stop.awaited:          # travels with the next stop that waits
                    self._periodic(lockstep.measurement)
                    self.stops += stop.predicted
                    continue
                self._send(stop)
                return stop
        except PlantError as exc:
            self.set_fault(str(exc))
            return None
        finally:
            if lockstep.side.shadow_mismatches > mismatches:
                self.out.log(ERROR, 'the shadow commutator replied unlike the commutator; '
                                    'dropped until its state comes again')

    def work(self, budget: float = 0.02) -> float | None:
        """Composed: stops answered by the commutator in this process, for up to `budget`
        wall seconds; None once the run no longer goes on, else the wall seconds until the
        next stop is due (0: at once; paced to the wall clock x rate in real time, where the
        lag behind it is measured at every stop: `pacing`)."""
        lockstep, local = self.lockstep, self.local
        if self.state is not RunState.RUNNING or local is None:
            return None
        end = time.perf_counter() + budget
        while self.state is RunState.RUNNING:
            now = time.perf_counter()
            if self.paced and self.wall0 is not None:
                rate = self.opts['rate']
                ahead = self.plant.t - (now - self.wall0) * rate   # sim s ahead of the clock
                if ahead > 0.0:
                    return ahead / rate
                self.pacing.add(-ahead / rate)
                if -ahead / rate > OVERRUN_S:
                    self.overruns += 1
            if now >= end:
                return 0.0
            stop = self.awaited
            if stop is None or lockstep.awaiting != stop.seq:
                return None
            reply = local(stop.message())
            if reply is None:                 # refused (the commutator said why)
                return None
            if self._guarded(lockstep.take_reply, stop.seq, reply):
                self.run_on()
        return None

    def check_watchdog(self) -> bool:
        """A fault if the reply stays away too long; True if the awaited stop should be sent
        again now. Composed, the commutator is in this process: nothing to watch."""
        if self.state is not RunState.RUNNING or self.local is not None:
            return False
        lockstep = self.lockstep
        if lockstep.awaiting is None:
            return False
        now = time.perf_counter()
        timeout = self.opts['watchdog_timeout']
        if now - lockstep.side.sent_at > timeout:
            self.set_fault(f'watchdog: no reply to stop {lockstep.awaiting} '
                           f'(t = {self.plant.t:.9f} s) within {timeout:g} s')
            return False
        return lockstep.side.resend_due(now, self.opts['resend_period'])

    def _finish_text(self) -> str:
        side = self.lockstep.side
        text = (f'; {side.local_ticks} current-loop ticks run here on the shadow'
                if side.local_ticks else '')
        if self.paced:
            lag = self.pacing.summary()
            text += (f'; paced to the wall clock: lag median {1e6 * lag["median"]:.0f} us, '
                     f'p99 {1e6 * lag["p99"]:.0f} us, max {1e6 * lag["max"]:.0f} us, '
                     f'{self.overruns} stops over {1e3 * OVERRUN_S:g} ms late')
        return text

    @property
    def predicted(self) -> int:
        return self.lockstep.side.predicted_stops

    def _side(self) -> Any:
        return self.lockstep.side

    def _diagnostic_pairs(self) -> dict[str, str]:
        pairs = {}
        if self.local is None:
            trips = self.round_trips.summary()
            pairs.update({'round_trip_median [us]': f'{1e6 * trips["median"]:.4g}',
                          'round_trip_p99 [us]': f'{1e6 * trips["p99"]:.4g}'})
        if self.paced:
            lag = self.pacing.summary()
            pairs.update({'pacing_lag_median [us]': f'{1e6 * lag["median"]:.4g}',
                          'pacing_lag_p99 [us]': f'{1e6 * lag["p99"]:.4g}',
                          'pacing_lag_max [us]': f'{1e6 * lag["max"]:.4g}',
                          'overruns': str(self.overruns)})
        return pairs
