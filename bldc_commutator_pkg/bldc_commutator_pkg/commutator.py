"""The commutator: Hall code in, six gate duties out.

Per update: the Hall tracker gives the sector (or a fault), real edges feed the speed estimate,
on control ticks the speed loop sets a signed duty, the table of that direction gives the
conducting switches, the PWM scheme their duties, and the interlock makes them safe. The
caller should call again at `wake_time` at the latest (next control tick, a switch released
after its dead time, a synthesised Hall edge, the end of a fault's recovery hold), and at
every Hall edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import pwm, tables
from .faults import Fault
from .hall_geometry import HallLayout
from .hall_tracker import HallTracker
from .interlock import Interlock
from .params import CommutatorParams, SpeedLoopParams
from .speed_estimator import SpeedEstimator
from .speed_loop import SpeedLoop


@dataclass(frozen=True)
class CommutatorOutput:
    duties: np.ndarray                  # Q1..Q6, each in [0, 1]
    wake_time: float                    # s, call update() again at this time at the latest
    sector: int | None                  # None while the gates are off for a fault
    faults: tuple[Fault, ...] = field(default=())   # faults raised by this update


@dataclass(frozen=True)
class CommutatorStatus:
    sector: int | None
    gates_enabled: bool
    duty: float                         # signed duty from the speed loop / open-loop mode
    omega_m: float                      # rad/s, estimated mechanical speed
    direction: int                      # +1 / -1 / 0 seen in the Hall sequence
    active_fault: Fault | None
    faults: tuple[Fault, ...]           # every fault so far, oldest first
    recoveries: int                     # automatic recoveries from gates-off faults
    failed_sensor: int | None           # 0..5 = HA HB HC HA' HB' HC' in the 6-Hall degraded mode
    interlock_conflicts: int            # requests the interlock had to refuse


class Commutator:
    def __init__(self, params: CommutatorParams | None = None,
                 speed_loop: SpeedLoopParams | None = None, *, layout: HallLayout | None = None):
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
        self._next_tick = -math.inf

    def set_speed(self, omega_ref: float) -> None:
        """Speed mode: set-point [rad/s mechanical]; negative runs the reverse table."""
        self.loop.set_speed(omega_ref)

    def set_duty(self, duty: float) -> None:
        """Open-loop mode: signed duty in [-duty_max, duty_max]."""
        self.loop.set_duty(duty)

    def update(self, t: float, hall_code: int) -> CommutatorOutput:
        if not math.isfinite(t) or t < self._t:
            raise ValueError(f'update time t={t!r} s must be finite and not before the last '
                             f'update (t={self._t!r} s)')
        self._t = t
        command = int(np.sign(self.loop.duty))
        seen = self.tracker.update(t, hall_code, command, self.estimator.average_omega_e())
        if any(f.kind.gates_off for f in seen.faults):
            self.estimator.reset()          # edges across a fault do not measure the rotor
        for t_edge, boundary in seen.edges:
            self.estimator.edge(t_edge, boundary)
        if t >= self._next_tick:
            self.loop.step(t, self.estimator.omega_m(t))
            # Keep the tick grid when on time; start afresh after a late call.
            self._next_tick += self._period
            if self._next_tick <= t:
                self._next_tick = t + self._period
        wanted = self._wanted_duties(seen.sector)
        duties, release = self.interlock.apply(t, wanted)
        wake = min(self._next_tick, release, seen.wake_time)
        return CommutatorOutput(duties=duties, wake_time=wake, sector=seen.sector,
                                faults=tuple(seen.faults))

    def _wanted_duties(self, sector: int | None) -> np.ndarray:
        duty = self.loop.duty
        if sector is None or duty == 0.0:
            return np.zeros(6)
        direction = 1 if duty > 0.0 else -1
        state = tables.table(self.params.hall_count, direction)[sector]
        return pwm.gate_duties(state, abs(duty), self.params.pwm_scheme)

    @property
    def status(self) -> CommutatorStatus:
        tr = self.tracker
        t = self._t if math.isfinite(self._t) else 0.0
        return CommutatorStatus(
            sector=tr.sector, gates_enabled=tr.gates_enabled, duty=self.loop.duty,
            omega_m=self.estimator.omega_m(t), direction=self.estimator.direction(),
            active_fault=tr.fault, faults=tuple(tr.faults), recoveries=tr.recoveries,
            failed_sensor=tr.failed_sensor, interlock_conflicts=self.interlock.conflicts)
