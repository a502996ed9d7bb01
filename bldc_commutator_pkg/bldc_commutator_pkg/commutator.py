"""The commutator: Hall code in, six gate duties out.

Per update: the Hall tracker gives the sector (or a fault), real edges feed the speed estimate,
on control ticks the speed loop sets a signed duty, the table of that direction gives the
conducting switches, the PWM scheme their duties, and the interlock makes them safe. The
caller should call again at `wake_time` at the latest (next control tick, a switch released
after its dead time, a synthesised Hall edge, the end of a fault's recovery hold), and at
every Hall edge.

Time contract. Control tick k falls at origin + k / control_rate_hz, computed from k (never by
repeated addition), origin being the first update's time (or a late update's, which starts the
grid afresh). A tick, a synthesised edge and a recovery deadline count as reached when the
update time is at most TIME_TOLERANCE (1.5 ns) before it, so a caller that rounds times to
integer nanoseconds, down or to nearest, still meets them at the rounded wake time. The
dead-time release alone is strict (a dead time is a minimum): a caller whose clock rounded the
wake time down must step on to its next clock instant (ClosedLoop does).
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping
from types import MappingProxyType
from typing import NamedTuple

from . import pwm, tables
from .faults import Fault, FaultKind
from .hall_geometry import HallLayout
from .hall_tracker import TIME_TOLERANCE, HallTracker
from .interlock import ALL_OFF, Duties, Interlock
from .params import CommutatorParams, SpeedLoopParams
from .speed_estimator import SpeedEstimator
from .speed_loop import SpeedLoop

__all__ = ['TIME_TOLERANCE', 'Commutator', 'CommutatorOutput', 'CommutatorStatus']


ALL_OFF_TEMPLATE = (pwm.OFF,) * 6


class CommutatorOutput(NamedTuple):
    """One update's answer."""

    duties: Duties                      # Q1..Q6, six floats each in [0, 1]
    wake_time: float                    # s, call update() again at this time at the latest
    sector: int | None                  # None while the gates are off for a fault
    faults: tuple[Fault, ...] = ()      # faults raised by this update


class CommutatorStatus(NamedTuple):
    """A snapshot of the commutator's state (Commutator.status)."""

    sector: int | None
    gates_enabled: bool
    duty: float                         # signed duty from the speed loop / open-loop mode
    omega_m: float                      # rad/s, estimated mechanical speed
    direction: int                      # +1 / -1 / 0 seen in the Hall sequence
    active_fault: Fault | None
    faults: tuple[Fault, ...]           # the latest faults (at most 64), oldest first
    recoveries: int                     # automatic recoveries from gates-off faults
    failed_sensor: int | None           # 0..5 = HA HB HC HA' HB' HC' in the 6-Hall degraded mode
    interlock_conflicts: int            # requests the interlock had to refuse
    fault_counts: Mapping[FaultKind, int]   # every fault since power-on or reset, by kind


class Commutator:
    """Hall-sensor commutation of a BLDC motor: call update(t, hall_code) at every Hall edge
    and at the wake time it returns; apply the duties it returns.

    params: Hall mode, PWM scheme, dead time, fault rules (CommutatorParams); speed_loop: the PI
    speed loop and its control rate (SpeedLoopParams); layout: where the controller believes
    the Hall sensors are (nominal, or from calibration.calibrate). Command with set_speed()
    (rad/s mechanical) or set_duty() (open loop). Times are seconds on any clock that never
    runs backwards; see the module docstring for the tick and rounding contract.
    """

    def __init__(self, params: CommutatorParams | None = None,
                 speed_loop: SpeedLoopParams | None = None, *,
                 layout: HallLayout | None = None) -> None:
        self.params = params if params is not None else CommutatorParams()
        self.loop_params = speed_loop if speed_loop is not None else SpeedLoopParams()
        p = self.params
        self.layout = layout if layout is not None else HallLayout()
        self.tracker = HallTracker(hall_count=p.hall_count, inputs=p.inputs, layout=self.layout,
                                   recovery_hold=p.recovery_hold, chatter_edges=p.chatter_edges,
                                   retry_limit=p.retry_limit)
        self.estimator = SpeedEstimator(edges=p.averaged_edges,
                                        standstill_timeout=p.standstill_timeout,
                                        pole_pairs=p.pole_pairs)
        self.loop = SpeedLoop(self.loop_params)
        self.interlock = Interlock(p.dead_time)
        self._period = 1.0 / self.loop_params.control_rate_hz
        # Per direction, per sector: which switch is off, chops or is fully on, and the getter
        # that picks the six duties from (0.0, duty, 1.0) by it.
        self._templates = {
            direction: tuple(pwm.template(state, p.pwm_scheme)
                             for state in tables.table(p.hall_count, direction))
            for direction in (1, -1)}
        self._pickers = {template: operator.itemgetter(*template)
                         for templates in self._templates.values() for template in templates}
        self.reset()

    def reset(self) -> None:
        """Back to power-on state, clearing latched faults; the set-point or duty is kept."""
        target, open_loop = self.loop.target, self.loop.open_loop_duty
        self.tracker.reset()
        self.estimator.reset()
        self.loop.reset()
        self.interlock.reset()
        self.loop.target = target
        self.loop.open_loop_duty = open_loop
        self._t = -math.inf
        self._tick_origin = -math.inf     # time of tick 0 of the current grid
        self._tick_index = 0              # index of the next tick on that grid
        self._next_tick = -math.inf       # its time, origin + index * period
        self._tick_due = -math.inf        # from when it counts as reached (TIME_TOLERANCE)
        self._duties_key: tuple[tuple[int, ...], float] | None = None
        self._duties: Duties = ALL_OFF

    def set_speed(self, omega_ref: float) -> None:
        """Speed mode: set-point [rad/s mechanical]; negative runs the reverse table."""
        self.loop.set_speed(omega_ref)

    def set_duty(self, duty: float) -> None:
        """Open-loop mode: signed duty in [-duty_max, duty_max]."""
        self.loop.set_duty(duty)

    def update(self, t: float, hall_code: int) -> CommutatorOutput:
        """The gate duties from time t [s] on, for the Hall code now read.

        t: seconds, finite, never before the last update's (equal is fine: coincident edges).
        hall_code: the sensors as an integer, HA in the most significant bit (3 or 6 bits as
        CommutatorParams.inputs says). Returns the six duties Q1..Q6, the wake time (call
        again then at the latest, and at every Hall edge before it), the sector (None while
        the gates are off) and the faults this update raised. Bad input raises ValueError
        naming the value and the time.
        """
        if type(t) is not float:
            t = self._checked_time(t)
        if not (t >= self._t and t - t == 0.0):          # NaN, +-inf and the past fail here
            raise ValueError(f'update time t={t!r} s must be finite and not before the last '
                             f'update (t={self._t!r} s)')
        self._t = t
        loop = self.loop
        tracker = self.tracker
        duty = loop.duty
        if (type(hall_code) is int and hall_code == tracker.raw_code
                and t < tracker.deadline - TIME_TOLERANCE):
            # Quiet path: the code has not changed and nothing of the tracker's is due.
            sector = tracker.sector if tracker.gates_enabled else None
            tracker_wake = tracker.deadline
            faults: tuple[Fault, ...] = ()
        else:
            command = 1 if duty > 0.0 else (-1 if duty < 0.0 else 0)
            if loop.open_loop_duty is None:
                demand = abs(loop.reference) * self.params.pole_pairs
            else:
                demand = math.inf
            seen = tracker.update(t, hall_code, command, self.estimator.average_omega_e(),
                                  demand)
            faults = tuple(seen.faults)
            if any(f.kind.gates_off for f in faults):
                self.estimator.reset()      # edges across a fault do not measure the rotor
            for t_edge, boundary in seen.edges:
                self.estimator.edge(t_edge, boundary)
            sector = seen.sector
            tracker_wake = seen.wake_time
        if t >= self._tick_due:
            duty = loop.step(t, self.estimator.omega_m(t))
            self._tick_index += 1
            if self._tick_origin + self._tick_index * self._period - TIME_TOLERANCE <= t:
                # The first update, or a late one that missed a tick: start the grid here.
                self._tick_origin = t
                self._tick_index = 1
            self._next_tick = self._tick_origin + self._tick_index * self._period
            self._tick_due = self._next_tick - TIME_TOLERANCE
        template: tuple[int, ...]
        if sector is None or duty == 0.0:
            wanted, template = ALL_OFF, ALL_OFF_TEMPLATE
        else:
            template = self._templates[1 if duty > 0.0 else -1][sector]
            key = (template, duty)
            if key != self._duties_key:        # a new sector or a new duty: pick the six
                self._duties = self._pickers[template]((0.0, abs(duty), 1.0))
                self._duties_key = key
            wanted = self._duties
        duties, release = self.interlock.apply(t, wanted, template)
        wake = min(self._next_tick, release, tracker_wake)
        return CommutatorOutput(duties, wake, sector, faults)

    @staticmethod
    def _checked_time(t: object) -> float:
        if isinstance(t, bool) or not isinstance(t, numbers.Real):
            raise ValueError(f'update time t={t!r} ({type(t).__name__}) must be a number of '
                             f'seconds')
        return float(t)

    @property
    def status(self) -> CommutatorStatus:
        """The state now: sector, gates, duty, estimated speed, faults (the latest 64 and a
        count per kind since power-on or reset), recoveries and interlock refusals."""
        tr = self.tracker
        t = self._t if math.isfinite(self._t) else 0.0
        return CommutatorStatus(
            sector=tr.sector, gates_enabled=tr.gates_enabled, duty=self.loop.duty,
            omega_m=self.estimator.omega_m(t), direction=self.estimator.direction(),
            active_fault=tr.fault, faults=tuple(tr.faults), recoveries=tr.recoveries,
            failed_sensor=tr.failed_sensor, interlock_conflicts=self.interlock.conflicts,
            fault_counts=MappingProxyType(dict(tr.fault_counts)))
