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

Control modes (CurrentLoopParams.control_mode). 'voltage' (the default): the speed loop's PI
sets the duty at each control tick, as above. 'current': the ticks are the current loop's
(current_rate_hz, 20 kHz by default); at each the current PI turns the error between the
current reference and the feedback (feedback.py) into the duty, and every
current_rate_hz / control_rate_hz ticks the cascade speed loop sets the current reference
(set_pretorque(T) starts its integral at a known load's T / (2 ke)).
'torque': as 'current' with the reference set_torque(T) / (2 ke) and no speed loop. These need
the phase currents at each current-loop tick: update(t, code, currents=(ia, ib, ic)).

Saturation during commutation. A commutation opens at a sector change that turns a phase on,
takes in the phases turned off until the next such change, and ends when each of them carries
no current (|i| <= COMMUTATION_END_CURRENT, at a tick) or at the next commutation. It counts as
saturated if at any current-loop tick within it the PI asked for the full duty (duty_max):
there the current loop has lost control and the full-bus analysis of the paper applies.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping
from dataclasses import asdict, fields
from types import MappingProxyType
from typing import Any, NamedTuple

from . import pwm, tables
from .commutator_state import (
    NO_LEGS,
    CommutatorState,
    CurrentRegulationState,
    legs_bits,
    legs_of,
)
from .current_loop import CurrentLoop
from .faults import Fault, FaultKind
from .feedback import (
    HIGH_SWITCH,
    LOW_SWITCH,
    FeedbackFunction,
    FeedbackInput,
    TorqueEstimate,
    dc_link_current,
    dc_link_sum,
    peak_current,
    peak_phase_current,
)
from .follow import CURRENT_LIMIT, CURRENT_LOOP, DUTY, FollowWatch
from .hall_geometry import HallLayout
from .hall_tracker import TIME_TOLERANCE, HallTracker
from .interlock import ALL_OFF, Duties, Interlock
from .params import (
    SPECS,
    CommutatorParams,
    CurrentLoopParams,
    ParameterError,
    SpeedLoopParams,
)
from .snapshot import Snapshots
from .speed_estimator import SpeedEstimator
from .speed_loop import SpeedLoop
from .state_checks import finite, require, time_or_never

__all__ = ['COMMUTATION_END_CURRENT', 'TIME_TOLERANCE', 'Commutator', 'CommutatorOutput',
           'CommutatorStatus']

COMMUTATION_END_CURRENT = 0.01      # A: a phase turned off carries no current below this


ALL_OFF_TEMPLATE = (pwm.OFF,) * 6
# CommutatorOutput built without NamedTuple's Python-level __new__ (every update makes one).
_new_output = tuple.__new__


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
    # The current-regulated modes (zeros in voltage mode):
    control_mode: str = 'voltage'
    current_reference: float = 0.0      # A, signed: speed-loop output or torque / (2 ke)
    current_feedback: float = 0.0       # A, the last feedback sample, in the torque direction
    current_ticks: int = 0              # current-loop ticks run
    saturated_ticks: int = 0            # of them, ticks where the PI asked for duty_max
    commutations: int = 0               # commutations seen (see the module docstring)
    saturated_commutations: int = 0     # of them, those with a saturated tick
    torque_clipped: bool = False        # the torque command exceeds 2 ke current_limit
    unreachable: str | None = None      # the limit that has held the set-point out of reach
    #                                     for a few electrical periods (follow.py), or None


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
                 layout: HallLayout | None = None,
                 current_loop: CurrentLoopParams | None = None,
                 feedback: FeedbackFunction | None = None) -> None:
        self.params = params if params is not None else CommutatorParams()
        self.loop_params = speed_loop if speed_loop is not None else SpeedLoopParams()
        self.current_params = current_loop if current_loop is not None else CurrentLoopParams()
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
        self.follow = FollowWatch(p.pole_pairs)
        self._sector_width_rad = math.radians(tables.sector_width_deg(p.hall_count))
        self._period = 1.0 / self.loop_params.control_rate_hz
        self._sector_rad = math.radians(tables.sector_width_deg(p.hall_count))
        self._set_up_tables(p.pwm_scheme)
        self._regulated = self.current_params.regulated
        self._snapshots: Snapshots | None = None      # made at the first snapshot()
        if self._regulated:
            self._set_up_current_loop(feedback)
        elif feedback is not None:
            raise ParameterError("a feedback function needs CurrentLoopParams(control_mode="
                                 "'current' or 'torque'); control_mode is 'voltage'")
        self.reset()

    def reset(self) -> None:
        """Back to power-on state, clearing latched faults; the set-point or duty is kept."""
        target, open_loop = self.loop.target, self.loop.open_loop_duty
        self.tracker.reset()
        self.estimator.reset()
        self.loop.reset()
        self.interlock.reset()
        self.follow.reset()
        self.loop.target = target
        self.loop.open_loop_duty = open_loop
        self._t = -math.inf
        self._tick_origin = -math.inf     # time of tick 0 of the current grid
        self._tick_index = 0              # index of the next tick on that grid
        self._next_tick = -math.inf       # its time, origin + index * period
        self._tick_due = -math.inf        # from when it counts as reached (TIME_TOLERANCE)
        self._duties_key: tuple[tuple[int, ...], float] | None = None
        self._duties: Duties = ALL_OFF
        # The last real edge: (t, its boundary [rad el., unwrapped], the speed estimate's
        # average then [rad/s el.]), what the angle estimate moves on from at every tick.
        self._last_edge: tuple[float, float, float] | None = None
        if self._regulated:
            self._reset_current_loop()

    def _set_up_tables(self, pwm_scheme: str) -> None:
        """Per direction, per sector: which switch is off, chops or is fully on (the
        template), and the getter that picks the six duties from (0.0, duty, 1.0) by it."""
        hall_count = self.params.hall_count
        self._templates = {
            direction: tuple(pwm.template(state, pwm_scheme)
                             for state in tables.table(hall_count, direction))
            for direction in (1, -1)}
        self._pickers = {direction: tuple(operator.itemgetter(*template)
                                          for template in templates)
                         for direction, templates in self._templates.items()}
        self._duties_key = None

    # -- the current-regulated modes ---------------------------------------------------------
    def _set_up_current_loop(self, feedback: FeedbackFunction | None) -> None:
        cp = self.current_params
        ratio = cp.current_rate_hz / self.loop_params.control_rate_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise ParameterError(
                f'parameter current_rate_hz ({cp.current_rate_hz:g} Hz) must be a whole '
                f'multiple of control_rate_hz ({self.loop_params.control_rate_hz:g} Hz): the '
                f'speed loop runs every n-th current-loop tick')
        self._speed_every = round(ratio)
        self._cascade = cp.control_mode == 'current'
        self._period = 1.0 / cp.current_rate_hz
        self.loop = SpeedLoop(self.loop_params, kp=cp.speed_kp_current,
                              ki=cp.speed_ki_current, limit=cp.current_limit,
                              rate_limit=cp.speed_rate_limit_current, schedule_speed=0.0)
        self.current_loop = CurrentLoop(cp.current_kp, cp.current_ki, self.loop_params.duty_max)
        self.torque_estimate = TorqueEstimate(cp.ke, cp.emf_shape, cp.flat_top_deg)
        self._two_ke = 2.0 * cp.ke          # torque / (2 ke): the line current it stands for
        if feedback is not None and not callable(feedback):
            raise ParameterError(f'feedback must be a function of a FeedbackInput returning '
                                 f'amperes, got {feedback!r}')
        builtin: dict[str, FeedbackFunction] = {
            'dc_link': dc_link_current, 'phase_peak': peak_phase_current,
            'torque_estimate': self.torque_estimate}
        self.feedback: FeedbackFunction = (feedback if feedback is not None
                                           else builtin[cp.current_feedback])
        # Legs (0 A, 1 B, 2 C) that conduct in each sector, per direction.
        self._legs = {
            direction: tuple(frozenset(k for k in range(3)
                                       if template[HIGH_SWITCH[k]] != pwm.OFF
                                       or template[LOW_SWITCH[k]] != pwm.OFF)
                             for template in self._templates[direction])
            for direction in (1, -1)}

    def _reset_current_loop(self) -> None:
        self.current_loop.reset()
        self._torque_command = getattr(self, '_torque_command', 0.0)
        self._reference = (self._torque_reference() if self.current_params.control_mode
                           == 'torque' else 0.0)
        self._feedback_value = 0.0
        self._applied: Duties = ALL_OFF
        self._tick_count = 0
        self._current_ticks = 0
        self._saturated_ticks = 0
        self._commutations = 0
        self._saturated_commutations = 0
        self._legs_before: frozenset[int] | None = None
        self._last_commutation: tuple[int, int] | None = None   # (sector, direction) booked
        self._window_open = False
        self._window_saturated = False
        self._window_released: set[int] = set()

    def _torque_reference(self) -> float:
        cp = self.current_params
        amps = self._torque_command / (2.0 * cp.ke)
        return min(max(amps, -cp.current_limit), cp.current_limit)

    def set_torque(self, torque: float) -> None:
        """Torque mode: the torque command [N*m], signed (negative runs the reverse table).
        The current reference is torque / (2 ke) within +-current_limit."""
        if self.current_params.control_mode != 'torque':
            raise ValueError(f"set_torque needs CurrentLoopParams(control_mode='torque'); "
                             f"control_mode is {self.current_params.control_mode!r}")
        if isinstance(torque, bool) or not isinstance(torque, numbers.Real) \
                or not math.isfinite(torque):
            raise ValueError(f'torque command must be a finite number of N*m, got {torque!r}')
        self._torque_command = float(torque)
        self._reference = self._torque_reference()

    def set_pretorque(self, torque: float) -> None:
        """Cascade (control_mode 'current'): set the speed loop's integral to torque / (2 ke)
        [A], within its output limits (without reverse_braking: on the set-point's side of
        zero): a pre-torque for a load known to act now (a weighed hoist load, the holding
        torque of the last run), given after set_speed. The soft cascade rejects an active
        load at standstill slowly (docs/commutator.md, "Current-regulated drive"); with the
        load's torque preloaded it holds the rotor from the first tick instead."""
        if self.current_params.control_mode != 'current':
            raise ValueError(f"set_pretorque needs CurrentLoopParams(control_mode='current'); "
                             f"control_mode is {self.current_params.control_mode!r}")
        if isinstance(torque, bool) or not isinstance(torque, numbers.Real) \
                or not math.isfinite(torque):
            raise ValueError(f'pre-torque must be a finite number of N*m, got {torque!r}')
        self.loop.preload(torque / self._two_ke)

    def _angle_estimate(self, t: float, sector: int) -> float:
        """Electrical angle [rad]: the last real Hall edge's boundary, moved on at the speed
        estimate for the time since, by at most one sector (the next edge has not come)."""
        width = self._sector_width_rad
        edge = self._last_edge
        if edge is None:             # no edge yet: the middle of the sector the code says
            return math.radians(tables.sector_start_deg(self.params.hall_count, sector)) \
                + 0.5 * width
        t_edge, boundary, omega_e = edge
        travel = omega_e * (t - t_edge)
        return boundary + min(max(travel, -width), width)

    def _rotor_angle(self, t: float) -> float | None:
        """The speed loop's rotor angle [rad mechanical, unwrapped]: as _angle_estimate,
        None without a real edge since the last fault or reset (the angle is not known)."""
        edge = self._last_edge
        if edge is None:
            return None
        t_edge, boundary, omega_e = edge
        width = self._sector_width_rad
        travel = min(max(omega_e * (t - t_edge), -width), width)
        return (boundary + travel) / self.params.pole_pairs

    def _commutation_bookkeeping(self, sector: int, direction: int) -> None:
        legs = self._legs[direction][sector]
        before = self._legs_before
        self._legs_before = legs
        if before is None or legs == before:
            return
        if legs - before or not self._window_open:        # a phase turned on: a new one
            self._commutations += 1
            self._window_open = True
            self._window_saturated = False
            self._window_released = set(before - legs)
        else:                                              # a release within it (12 states)
            self._window_released |= before - legs

    def _current_tick(self, t: float, sector: int | None,
                      currents: tuple[float, float, float] | None) -> None:
        if currents is None:
            raise ValueError(f'update at t={t!r} s: currents=(ia, ib, ic) [A] are needed at '
                             f'every current-loop tick in control_mode '
                             f'{self.current_params.control_mode!r}')
        if self._cascade and self._tick_count % self._speed_every == 0:
            self._reference = self.loop.step(t, self.estimator.omega_m(t))
        self._tick_count += 1
        if sector is None:
            self.follow.tick(t, None)
            return
        reference = self._reference
        feedback = self.feedback
        if feedback is dc_link_current:          # the built-ins without a FeedbackInput
            value = dc_link_sum(currents, self._applied)
        elif feedback is peak_phase_current:
            value = peak_current(currents)
        elif feedback is self.torque_estimate:
            value = feedback.torque(self._angle_estimate(t, sector), currents) \
                * (1.0 if reference >= 0.0 else -1.0) / self._two_ke
        else:
            value = float(feedback(FeedbackInput(
                t, currents, self._applied, 1 if reference >= 0.0 else -1,
                self._angle_estimate(t, sector), self.estimator.omega_m(t))))
        self._feedback_value = value
        loop = self.current_loop
        loop.step(t, abs(reference), value)
        self._current_ticks += 1
        if loop.saturated:
            self._saturated_ticks += 1
            self.follow.tick(t, CURRENT_LOOP)
        elif self._cascade and reference != 0.0 and abs(reference) >= self.loop.limit:
            self.follow.tick(t, CURRENT_LIMIT)
        else:
            self.follow.tick(t, None)
        if self._window_open:
            if loop.saturated and not self._window_saturated:
                self._window_saturated = True
                self._saturated_commutations += 1
            released = self._window_released
            if released and all(abs(currents[k]) <= COMMUTATION_END_CURRENT for k in released):
                self._window_open = False

    def _track(self, t: float, hall_code: int) -> tuple[int | None, float, tuple[Fault, ...]]:
        """The Hall tracker's step when the code changed or one of its deadlines is due:
        (sector or None, its wake time, the faults raised); real edges feed the speed
        estimate."""
        loop = self.loop
        if self._regulated:
            signed = self._reference
            asks_speed = self._cascade
            effort = abs(signed)            # the current asked for: see the tracker's rule
        else:
            signed = loop.duty
            asks_speed = loop.open_loop_duty is None
            effort = math.inf
        command = 1 if signed > 0.0 else (-1 if signed < 0.0 else 0)
        demand = abs(loop.reference) * self.params.pole_pairs if asks_speed else math.inf
        seen = self.tracker.update(t, hall_code, command, self.estimator.average_omega_e(),
                                   demand, effort)
        faults = tuple(seen.faults)
        if any(f.kind.gates_off for f in faults):
            self.estimator.reset()          # edges across a fault do not measure the rotor
            self._last_edge = None
            if self._regulated:
                self.current_loop.reset()
        for t_edge, boundary in seen.edges:
            self.estimator.edge(t_edge, boundary)
            self._last_edge = (t_edge, math.radians(boundary), self.estimator.average_omega_e())
        return seen.sector, seen.wake_time, faults

    def set_speed(self, omega_ref: float) -> None:
        """Speed mode: set-point [rad/s mechanical]; negative runs the reverse table. In
        control_mode 'current' the speed loop sets the current loop's reference."""
        if self.current_params.control_mode == 'torque':
            raise ValueError("set_speed needs control_mode 'voltage' or 'current'; "
                             "control_mode is 'torque' (use set_torque)")
        self.loop.set_speed(omega_ref)

    def set_duty(self, duty: float) -> None:
        """Open-loop mode: signed duty in [-duty_max, duty_max] (voltage mode only)."""
        if self._regulated:
            raise ValueError(f"set_duty (open loop) needs control_mode 'voltage'; "
                             f"control_mode is {self.current_params.control_mode!r}")
        self.loop.set_duty(duty)

    def update(self, t: float, hall_code: int,
               currents: tuple[float, float, float] | None = None) -> CommutatorOutput:
        """The gate duties from time t [s] on, for the Hall code now read.

        t: seconds, finite, never before the last update's (equal is fine: coincident edges).
        hall_code: the sensors as an integer, HA in the most significant bit (3 or 6 bits as
        CommutatorParams.inputs says). Returns the six duties Q1..Q6, the wake time (call
        again then at the latest, and at every Hall edge before it), the sector (None while
        the gates are off) and the faults this update raised. Bad input raises ValueError
        naming the value and the time.
        currents: the phase currents (ia, ib, ic) [A] measured at t; needed at every
        current-loop tick in the current and torque modes, ignored in voltage mode.
        """
        if type(t) is not float:
            t = self._checked_time(t)
        if not (t >= self._t and t - t == 0.0):          # NaN, +-inf and the past fail here
            raise ValueError(f'update time t={t!r} s must be finite and not before the last '
                             f'update (t={self._t!r} s)')
        self._t = t
        tracker = self.tracker
        faults: tuple[Fault, ...]
        if (type(hall_code) is int and hall_code == tracker.raw_code
                and t < tracker.deadline - TIME_TOLERANCE):
            # Quiet path: the code has not changed and nothing of the tracker's is due.
            sector = tracker.sector if tracker.fault is None else None
            tracker_wake = tracker.deadline
            faults = ()
        else:
            sector, tracker_wake, faults = self._track(t, hall_code)
        regulated = self._regulated
        if regulated and sector is not None and self._reference != 0.0:
            commutation = (sector, 1 if self._reference >= 0.0 else -1)
            if commutation != self._last_commutation:   # the legs change with these only
                self._last_commutation = commutation
                self._commutation_bookkeeping(*commutation)
        if t >= self._tick_due:
            if regulated:
                self._current_tick(t, sector, currents)
            else:
                loop = self.loop
                duty = loop.step(t, self.estimator.omega_m(t), self._rotor_angle(t))
                self.follow.tick(t, DUTY if duty != 0.0 and abs(duty) >= loop.limit
                                 and loop.open_loop_duty is None else None)
            self._tick_index += 1
            if self._tick_origin + self._tick_index * self._period - TIME_TOLERANCE <= t:
                # The first update, or a late one that missed a tick: start the grid here.
                self._tick_origin = t
                self._tick_index = 1
            self._next_tick = self._tick_origin + self._tick_index * self._period
            self._tick_due = self._next_tick - TIME_TOLERANCE
        if regulated:                   # the current loop's duty in the reference's direction
            reference, duty = self._reference, self.current_loop.duty
            if reference <= 0.0:
                duty = -duty if reference < 0.0 else 0.0
        else:
            duty = self.loop.duty
        template: tuple[int, ...]
        if sector is None or duty == 0.0:
            wanted, template = ALL_OFF, ALL_OFF_TEMPLATE
        else:
            direction = 1 if duty > 0.0 else -1
            template = self._templates[direction][sector]
            key = (template, duty)
            if key != self._duties_key:        # a new sector or a new duty: pick the six
                self._duties = self._pickers[direction][sector]((0.0, abs(duty), 1.0))
                self._duties_key = key
            wanted = self._duties
        duties, release = self.interlock.apply(t, wanted, template)
        if regulated:
            self._applied = duties
        return _new_output(CommutatorOutput,
                           (duties, min(self._next_tick, release, tracker_wake), sector, faults))

    # -- run-time changes ---------------------------------------------------------------------
    # What may change at run time: the parameters whose specs are not read-only.
    LIVE_PARAMS = tuple(f.name for f in fields(CommutatorParams) if not SPECS[f.name].read_only)
    LIVE_SPEED_LOOP = tuple(f.name for f in fields(SpeedLoopParams)
                            if not SPECS[f.name].read_only)

    def retune(self, params: CommutatorParams | None = None,
               speed_loop: SpeedLoopParams | None = None) -> None:
        """Take new parameters at run time, the state kept. Only LIVE_PARAMS and
        LIVE_SPEED_LOOP may differ from those in force (ParameterError names any other), and
        in the current and torque modes only the LIVE_PARAMS other than pwm_scheme, and
        reverse_braking. From the next update on: a new pwm_scheme picks the next duties from
        its tables, a new dead_time holds the next switch-ons back by it, the fault rules
        (recovery_hold, chatter_edges, retry_limit, standstill_timeout) judge from then on (a
        recovery already scheduled keeps its time), the speed loop's gains, limit and ramp
        act at its next tick (its integral kept). Nothing changes if it raises."""
        new = params if params is not None else self.params
        loop = speed_loop if speed_loop is not None else self.loop_params
        self.check_retune(new, loop)
        if new.pwm_scheme != self.params.pwm_scheme:
            self._set_up_tables(new.pwm_scheme)
        self.params, self.loop_params = new, loop
        self.interlock.dead_time = new.dead_time
        self.tracker.recovery_hold = new.recovery_hold
        self.tracker.chatter_edges = new.chatter_edges
        self.tracker.retry_limit = new.retry_limit
        self.estimator.standstill_timeout = new.standstill_timeout
        self.loop.params = loop
        if not self._regulated:
            self.loop.kp, self.loop.ki = loop.kp, loop.ki
            self.loop.limit, self.loop.rate_limit = loop.duty_max, loop.setpoint_rate_limit
            self.loop.schedule_speed = loop.gain_schedule_speed

    def check_retune(self, new: CommutatorParams, loop: SpeedLoopParams) -> None:
        """ParameterError if `retune(new, loop)` would refuse them now; changes nothing."""
        live = set(self.LIVE_PARAMS) - ({'pwm_scheme'} if self._regulated else set())
        live_loop = {'reverse_braking'} if self._regulated else set(self.LIVE_SPEED_LOOP)
        fixed = [f.name for f in fields(new)
                 if f.name not in live and getattr(new, f.name) != getattr(self.params, f.name)]
        fixed += [f.name for f in fields(loop) if f.name not in live_loop
                  and getattr(loop, f.name) != getattr(self.loop_params, f.name)]
        if fixed:
            mode = f' in control_mode {self.current_params.control_mode!r}' \
                if self._regulated else ''
            raise ParameterError(f'parameter(s) {", ".join(fixed)} cannot change at run '
                                 f'time{mode}')
        duty = self.loop.open_loop_duty
        if duty is not None and abs(duty) > loop.duty_max:
            raise ParameterError(f'duty_max {loop.duty_max} is below the open-loop duty {duty}')

    # -- prediction: what update() would answer, without changing the state ----------------
    # What its updates change, and what they never do (control/snapshot.py); the current-
    # regulated modes add the *_REGULATED ones.
    RUNNING = ('_t', '_tick_origin', '_tick_index', '_next_tick', '_tick_due', '_duties_key',
               '_duties', '_last_edge')
    RUNNING_REGULATED = ('_torque_command', '_reference', '_feedback_value', '_applied',
                         '_tick_count', '_current_ticks', '_saturated_ticks', '_commutations',
                         '_saturated_commutations', '_legs_before', '_last_commutation',
                         '_window_open', '_window_saturated', '_window_released')
    RUNNING_CONTAINERS: tuple[str, ...] = ()
    RUNNING_CONTAINERS_REGULATED = ('_window_released',)
    SETTINGS = ('params', 'loop_params', 'current_params', 'layout', 'tracker', 'estimator',
                'loop', 'interlock', 'follow', '_sector_width_rad', '_period', '_sector_rad',
                '_templates', '_pickers', '_regulated', '_snapshots')
    SETTINGS_REGULATED = ('_speed_every', '_cascade', 'current_loop', 'torque_estimate',
                          '_two_ke', 'feedback', '_legs')

    def snapshot(self) -> object:
        """The running state of this commutator and of its tracker, estimator, speed loop,
        interlock, follow watch and current loop, by the names each declares
        (control/snapshot.py), for `restore`."""
        if self._snapshots is None:
            regulated = self._regulated
            own = (self, self.RUNNING + (self.RUNNING_REGULATED if regulated else ()),
                   self.RUNNING_CONTAINERS
                   + (self.RUNNING_CONTAINERS_REGULATED if regulated else ()))
            parts: list[Any] = [self.loop, self.tracker, self.estimator, self.interlock,
                                self.follow] + ([self.current_loop] if regulated else [])
            self._snapshots = Snapshots([own, *((part, part.RUNNING, part.RUNNING_CONTAINERS)
                                                for part in parts)])
        return self._snapshots.take()

    def restore(self, saved: object) -> None:
        """Back to the state `snapshot()` took; a snapshot is restored at most once."""
        assert self._snapshots is not None
        self._snapshots.put_back(saved)              # type: ignore[arg-type]

    def predict(self, t: float, hall_code: int) -> CommutatorOutput | None:
        """What update(t, hall_code) would return now, with the state left as it was.

        Exactly update's answer (the same code runs, from the same state), so a caller may act
        on it at t instead of asking then, provided nothing else changes the commutator
        (set_speed, set_duty, reset, parameters) before that update. None in the current and
        torque modes, whose ticks need currents not measured yet. A bad time or code raises
        as update does.
        """
        if self._regulated:
            return None
        saved = self.snapshot()
        try:
            return self.update(t, hall_code)
        finally:
            self.restore(saved)

    # -- the whole state, for a copy elsewhere (the plant's shadow) ------------------------
    def state(self) -> CommutatorState:
        """Everything a copy needs to answer every later update as this one would, bit for
        bit (from_state builds it). A commutator with a feedback function of its own has no
        such state: the function cannot travel."""
        if self._regulated and self.feedback not in (dc_link_current, peak_phase_current,
                                                     self.torque_estimate):
            raise ValueError('a commutator with a feedback function of its own cannot be '
                             'copied from its state (the function does not travel)')
        edge = self._last_edge
        regulation = CurrentRegulationState()
        if self._regulated:
            last = self._last_commutation
            regulation = CurrentRegulationState(
                self._torque_command, self._reference, self._feedback_value,
                tuple(self._applied), self._tick_count, self._current_ticks,
                self._saturated_ticks, self._commutations, self._saturated_commutations,
                legs_bits(self._legs_before), last is not None,
                last[0] if last else 0, last[1] if last else 0, self._window_open,
                self._window_saturated, legs_bits(self._window_released),
                *self.current_loop.state())
        return CommutatorState(
            {**asdict(self.params), **asdict(self.loop_params), **asdict(self.current_params)},
            tuple(self.layout.rising_deg), self._t, self._tick_origin, self._tick_index,
            self._next_tick, self._tick_due, edge is not None,
            *(edge if edge is not None else (0.0, 0.0, 0.0)),
            self.tracker.state(), self.estimator.state(), self.loop.state(),
            self.interlock.state(), regulation)

    @classmethod
    def from_state(cls, state: Any) -> Commutator:
        """A commutator in `state` (a CommutatorState, or any object with its fields: the
        decoded message); ParameterError or ValueError if it is not one this code builds."""
        values = dict(state.parameters)
        picked = [{f.name: values.pop(f.name) for f in fields(kind) if f.name in values}
                  for kind in (CommutatorParams, SpeedLoopParams, CurrentLoopParams)]
        if values:
            raise ParameterError(f'commutator state: unknown parameter(s) '
                                 f'{", ".join(sorted(values))}')
        made = cls(CommutatorParams(**picked[0]), SpeedLoopParams(**picked[1]),
                   layout=HallLayout(tuple(float(d) for d in state.hall_rising_deg)),
                   current_loop=CurrentLoopParams(**picked[2]))
        made._restore(state)
        return made

    def _restore(self, state: Any) -> None:
        for name in ('last_update', 'tick_origin', 'next_tick', 'tick_due'):
            require(time_or_never(getattr(state, name)), name, 'a time or -inf',
                    getattr(state, name))
        require(state.tick_index >= 0, 'tick_index', '>= 0', state.tick_index)
        for name in ('last_edge_time', 'last_edge_boundary', 'last_edge_speed'):
            require(finite(getattr(state, name)), name, 'finite', getattr(state, name))
        self._t, self._tick_origin = float(state.last_update), float(state.tick_origin)
        self._tick_index = int(state.tick_index)
        self._next_tick, self._tick_due = float(state.next_tick), float(state.tick_due)
        self._last_edge = ((float(state.last_edge_time), float(state.last_edge_boundary),
                            float(state.last_edge_speed)) if state.has_last_edge else None)
        self.tracker.restore(state.hall_tracker)
        self.estimator.restore(state.speed_estimator)
        self.loop.restore(state.speed_loop)
        canonical = {template: template for by_direction in self._templates.values()
                     for template in by_direction}
        canonical[ALL_OFF_TEMPLATE] = ALL_OFF_TEMPLATE
        self.interlock.restore(state.interlock, lambda p: canonical.get(p, p))
        if not self._regulated:
            return
        r = state.current_regulation
        cp = self.current_params
        for name in ('torque_command', 'reference', 'feedback'):
            require(finite(getattr(r, name)), f'current_regulation.{name}', 'finite',
                    getattr(r, name))
        require(abs(r.reference) <= cp.current_limit, 'current_regulation.reference',
                f'within +-{cp.current_limit:g} A (current_limit)', r.reference)
        require(all(0.0 <= d <= 1.0 for d in r.applied), 'current_regulation.applied',
                'duties in [0, 1]', tuple(r.applied))
        require(r.legs_before == NO_LEGS or 0 <= r.legs_before <= 7,
                'current_regulation.legs_before', f'0..7 or {NO_LEGS}', r.legs_before)
        require(0 <= r.window_released <= 7, 'current_regulation.window_released', '0..7',
                r.window_released)
        require(not r.has_last_commutation or (
            0 <= r.last_commutation_sector < len(self._legs[1])
            and r.last_commutation_direction in (-1, 1)), 'current_regulation.last_commutation',
            'a sector and a direction of +-1',
            (r.last_commutation_sector, r.last_commutation_direction))
        self._torque_command, self._reference = float(r.torque_command), float(r.reference)
        self._feedback_value = float(r.feedback)
        self._applied = tuple(float(d) for d in r.applied)   # type: ignore[assignment]
        self._tick_count, self._current_ticks = int(r.tick_count), int(r.current_ticks)
        self._saturated_ticks, self._commutations = int(r.saturated_ticks), int(r.commutations)
        self._saturated_commutations = int(r.saturated_commutations)
        self._legs_before = legs_of(int(r.legs_before))
        self._last_commutation = ((int(r.last_commutation_sector),
                                   int(r.last_commutation_direction))
                                  if r.has_last_commutation else None)
        self._window_open, self._window_saturated = bool(r.window_open), bool(
            r.window_saturated)
        self._window_released = set(legs_of(int(r.window_released)) or ())
        self.current_loop.restore(r.loop_integral, r.loop_duty, r.loop_saturated,
                                  r.loop_has_last_tick, r.loop_last_tick)

    def next_edge_due(self, sectors: float = 1.0) -> float:
        """When the rotor has turned `sectors` sectors past the last real Hall edge [s], at
        the speed estimated there (1: when the next edge is due); inf with no edge or no
        speed. Predictions past the next edge are mostly wasted: an edge is a stop no
        prediction covers."""
        edge = self._last_edge
        if edge is None or edge[2] == 0.0:
            return math.inf
        return edge[0] + sectors * self._sector_rad / abs(edge[2])

    @staticmethod
    def _checked_time(t: object) -> float:
        if isinstance(t, bool) or not isinstance(t, numbers.Real):
            raise ValueError(f'update time t={t!r} ({type(t).__name__}) must be a number of '
                             f'seconds')
        return float(t)

    def unreachable(self) -> tuple[str | None, float]:
        """(the limit that holds the set-point out of reach now, or None: follow.py; the speed
        estimate [rad/s mechanical])."""
        t = self._t if math.isfinite(self._t) else 0.0
        omega_m = self.estimator.omega_m(t)
        return self.follow.binding(t, omega_m), omega_m

    @property
    def status(self) -> CommutatorStatus:
        """The state now: sector, gates, duty, estimated speed, faults (the latest 64 and a
        count per kind since power-on or reset), recoveries and interlock refusals."""
        tr = self.tracker
        regulated: dict[str, object] = {}
        duty = self.loop.duty
        if self._regulated:
            direction = 1 if self._reference >= 0.0 else -1
            duty = direction * self.current_loop.duty
            cp = self.current_params
            regulated = dict(
                control_mode=cp.control_mode, current_reference=self._reference,
                current_feedback=self._feedback_value, current_ticks=self._current_ticks,
                saturated_ticks=self._saturated_ticks, commutations=self._commutations,
                saturated_commutations=self._saturated_commutations,
                torque_clipped=(cp.control_mode == 'torque'
                                and abs(self._torque_command) > 2.0 * cp.ke * cp.current_limit))
        unreachable, omega_m = self.unreachable()
        return CommutatorStatus(
            sector=tr.sector, gates_enabled=tr.gates_enabled, duty=duty,
            omega_m=omega_m, unreachable=unreachable,
            direction=self.estimator.direction(),
            active_fault=tr.fault, faults=tuple(tr.faults), recoveries=tr.recoveries,
            failed_sensor=tr.failed_sensor, interlock_conflicts=self.interlock.conflicts,
            fault_counts=MappingProxyType(dict(tr.fault_counts)), **regulated)  # type: ignore[arg-type]
