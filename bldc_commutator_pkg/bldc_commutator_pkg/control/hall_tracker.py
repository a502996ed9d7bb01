"""Rotor sector from the Hall code, with the fault rules and the 6-Hall degraded mode.

Per update the tracker turns the code into a sector and reports the edges it saw (for the speed
estimate) and any fault:
- an invalid code (000/111 with 3 Halls, not one of the 12 codes with 6) or a jump of more than
  one sector: gates off; once the code has been valid for `recovery_hold` they come back on, and
  the recovery is counted;
- more than `retry_limit` such faults without a clean electrical revolution between them
  (a wiring error or a dead sensor that keeps coming back): latched, until reset;
- back-and-forth steps across one boundary while the command asks the rotor to move on (the
  signature of two swapped sensors: the torque changes sign at that boundary and pushes the
  rotor back from both sides, so it stays there however hard it is driven): gates off, latched
  until reset. `chatter_edges` reversals are needed, and over them the command must have asked
  for more than MISWIRING_DEMAND_SECTORS sectors of travel. A rotor held still (speed set-point
  0) rocks across a boundary under a load as the speed loop balances it: no fault. In the
  current-regulated modes the drive's effort (the current reference) must also have grown
  MISWIRING_EFFORT_GROWTH-fold since the rocking began: a correctly wired rotor balanced by an
  active load (a torque command holding it, a soft cascade winding up) moves on before that;
- 6 Halls: an invalid code that one non-toggling sensor explains (the sensor missed its edge,
  the next one came) marks that sensor failed. The tracker then runs on the other five; where
  the missing bit leaves two sectors alike it synthesises the lost edge 30 deg (at the estimated
  speed) after the edge that entered the pair. If the failed sensor toggles later the signals
  are inconsistent (e.g. swapped wires): a latched wiring fault.
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from . import tables
from .faults import Fault, FaultKind
from .hall_geometry import SENSOR_NAMES, HallLayout, format_code, sector_codes, sensor_bit
from .state_checks import deadline, finite, require, time_or_never

# A deadline (synthesised edge, end of a recovery hold, control tick) counts as reached when
# the time is at most this far before it: callers that carry times as integer nanoseconds
# (DDS) round a wake time down by up to 1 ns; 1.5 ns also covers the float error of k * period.
TIME_TOLERANCE = 1.5e-9           # s
# Rocking at one boundary is miswiring evidence only once the command asked for more travel
# than this many sectors meanwhile: a rotor that should have crossed more than one boundary.
MISWIRING_DEMAND_SECTORS = 2.0
# ... and, where the drive's effort is a current, once that current has grown this much since
# the rocking began: a correctly wired drive's torque per ampere varies by less than 2:1 over
# a revolution at low speed (at most 1.97 on the default motor, every feedback, 3 and 6 Halls),
# so a rotor balanced by an active load leaves the boundary before its current has tripled; a
# miswired one is pushed back by its own torque however much current it gets.
MISWIRING_EFFORT_GROWTH = 3.0
FAULT_HISTORY = 64                # faults kept in HallTracker.faults (counts are kept for all)


KINDS = tuple(FaultKind)           # a fault kind's number is its index (HallFault's constants)
NONE = -1                          # a sensor, sector or code that is none, in a state


@dataclass(frozen=True)
class HallFaultState:
    """A Fault as plain values (kind: its index in FaultKind; sensor NONE if none)."""

    kind: int
    t: float
    code: int
    message: str
    sensor: int

    @classmethod
    def of(cls, fault: Fault) -> HallFaultState:
        return cls(KINDS.index(fault.kind), fault.t, fault.code, fault.message,
                   NONE if fault.sensor is None else fault.sensor)

    @staticmethod
    def fault(state: Any) -> Fault:
        require(0 <= state.kind < len(KINDS), 'hall_tracker fault kind',
                f'0..{len(KINDS) - 1}', state.kind)
        require(state.sensor == NONE or 0 <= state.sensor < 6, 'hall_tracker fault sensor',
                '0..5 or -1', state.sensor)
        require(finite(state.t), 'hall_tracker fault t', 'finite', state.t)
        return Fault(KINDS[int(state.kind)], float(state.t), int(state.code), str(state.message),
                     None if state.sensor == NONE else int(state.sensor))


@dataclass(frozen=True)
class HallTrackerState:
    """What HallTracker.restore needs to go on as the tracker it came from (the code map
    follows from the layout and the failed sensor)."""

    sector: int
    turns: int
    last_code: int
    raw_code: int
    active_fault: tuple[HallFaultState, ...]       # none or one
    recovery_at: float
    recoveries: int
    failed_sensor: int
    faults: tuple[HallFaultState, ...]
    fault_counts: tuple[int, ...]                  # per kind, in FaultKind order
    deadline: float
    last_step: int
    last_step_time: float
    alternations: int
    rocking_demand: float
    rocking_effort: float
    synth_at: float
    synth_step: int
    last_edge_time: float
    fault_run: int
    clean_steps: int


@dataclass
class TrackerUpdate:
    """What one HallTracker.update() saw."""

    sector: int | None                   # None: position unknown (gates must stay off)
    edges: list[tuple[float, float]] = field(default_factory=list)  # (t, unwrapped boundary deg)
    faults: list[Fault] = field(default_factory=list)
    recovered: bool = False
    wake_time: float = math.inf


class HallTracker:
    """Hall code -> commutation sector, with the fault rules of the module docstring.

    hall_count: 3 (6 sectors of 60 deg) or 6 (12 of 30 deg); inputs: sensors in the code
    handed to update() (6 with hall_count 3 uses HA HB HC only); layout: where the controller
    believes the sensors are; recovery_hold [s]: valid-code time before gates come back after a
    fault; chatter_edges: boundary reversals that can mean miswiring; retry_limit: recovered
    faults without a clean electrical revolution before a wiring fault latches.
    """

    # What its updates change, and what they never do (control/snapshot.py).
    RUNNING = ('sector', 'turns', 'last_code', 'fault', 'recovery_at', 'recoveries',
               'failed_sensor', 'faults', 'fault_counts', 'raw_code', 'deadline', '_map',
               '_last_step', '_t_last_step', '_alternations', '_rocking_demand',
               '_rocking_effort', '_synth_at', '_synth_step', '_t_edge', '_fault_run',
               '_clean_steps')
    RUNNING_CONTAINERS = ('faults', 'fault_counts', '_map')
    SETTINGS = ('hall_count', 'inputs', 'recovery_hold', 'chatter_edges', 'retry_limit',
                'codes', 'sectors', 'width', '_miswiring_travel')

    def __init__(self, *, hall_count: int, inputs: int, layout: HallLayout,
                 recovery_hold: float, chatter_edges: int, retry_limit: int):
        self.hall_count = hall_count
        self.inputs = inputs
        self.recovery_hold = recovery_hold
        self.chatter_edges = chatter_edges
        self.retry_limit = retry_limit
        self.codes = sector_codes(layout, hall_count)
        self.sectors = len(self.codes)
        self.width = tables.sector_width_deg(hall_count)
        self._miswiring_travel = MISWIRING_DEMAND_SECTORS * math.radians(self.width)
        self.reset()

    def reset(self) -> None:
        self.sector: int | None = None
        self.turns = 0                  # unwrapped sector count = sector + turns * sectors
        self.last_code: int | None = None
        self.fault: Fault | None = None  # active gates-off fault
        self.recovery_at = math.inf
        self.recoveries = 0
        self.failed_sensor: int | None = None
        self.faults: deque[Fault] = deque(maxlen=FAULT_HISTORY)   # the latest, oldest first
        self.fault_counts: dict[FaultKind, int] = dict.fromkeys(FaultKind, 0)  # never drop
        self.raw_code: object = None    # last code as handed in (for the caller's quiet path)
        self.deadline = math.inf        # next synthesised edge or recovery, whichever first
        self._map: dict[int, tuple[int, ...]] = {c: (k,) for k, c in enumerate(self.codes)}
        self._last_step = 0
        self._t_last_step = -math.inf
        self._alternations = 0
        self._rocking_demand = 0.0      # rad electrical the command asked for while rocking
        self._rocking_effort = math.inf  # the drive's effort when the rocking began
        self._synth_at = math.inf
        self._synth_step = 0
        self._t_edge = -math.inf
        self._fault_run = 0             # gates-off faults without a clean revolution between
        self._clean_steps = 0

    def state(self) -> HallTrackerState:
        def none(value: int | None) -> int:
            return NONE if value is None else value
        raw = self.raw_code
        return HallTrackerState(
            none(self.sector), self.turns, none(self.last_code),
            raw if type(raw) is int else NONE,
            () if self.fault is None else (HallFaultState.of(self.fault),), self.recovery_at,
            self.recoveries, none(self.failed_sensor),
            tuple(HallFaultState.of(f) for f in self.faults),
            tuple(self.fault_counts[k] for k in KINDS), self.deadline, self._last_step,
            self._t_last_step, self._alternations, self._rocking_demand, self._rocking_effort,
            self._synth_at, self._synth_step, self._t_edge, self._fault_run, self._clean_steps)

    def restore(self, state: Any) -> None:
        """Back to a state() (or any object with its fields); StateError if it is not one
        this tracker makes."""
        def value(number: int) -> int | None:
            return None if number == NONE else int(number)

        def within(name: str, number: int, high: int) -> None:
            require(number == NONE or 0 <= number < high, f'hall_tracker.{name}',
                    f'0..{high - 1} or -1', number)
        within('sector', state.sector, self.sectors)
        within('last_code', state.last_code, 1 << self.hall_count)
        within('raw_code', state.raw_code, 1 << self.inputs)
        within('failed_sensor', state.failed_sensor, 6 if self.hall_count == 6 else 0)
        require(len(state.active_fault) <= 1, 'hall_tracker.active_fault', 'none or one',
                len(state.active_fault))
        require(abs(state.last_step) <= self.sectors, 'hall_tracker.last_step',
                f'within +-{self.sectors}', state.last_step)
        require(state.synth_step in (-1, 0, 1), 'hall_tracker.synth_step', '-1, 0 or 1',
                state.synth_step)
        for name in ('alternations', 'fault_run', 'clean_steps'):
            require(getattr(state, name) >= 0, f'hall_tracker.{name}', '>= 0',
                    getattr(state, name))
        for name in ('recovery_at', 'deadline', 'synth_at'):
            require(deadline(getattr(state, name)), f'hall_tracker.{name}', 'a time or inf',
                    getattr(state, name))
        for name in ('last_step_time', 'last_edge_time'):
            require(time_or_never(getattr(state, name)), f'hall_tracker.{name}',
                    'a time or -inf', getattr(state, name))
        require(finite(state.rocking_demand), 'hall_tracker.rocking_demand', 'finite',
                state.rocking_demand)
        require(state.rocking_effort >= 0.0, 'hall_tracker.rocking_effort', '>= 0 (or inf)',
                state.rocking_effort)
        self.reset()
        self.sector, self.turns = value(state.sector), int(state.turns)
        self.last_code, self.raw_code = value(state.last_code), value(state.raw_code)
        self.fault = (HallFaultState.fault(state.active_fault[0]) if state.active_fault
                      else None)
        self.recovery_at, self.recoveries = float(state.recovery_at), int(state.recoveries)
        self.faults.extend(HallFaultState.fault(f) for f in state.faults)
        self.fault_counts = {kind: int(n) for kind, n in zip(KINDS, state.fault_counts,
                                                              strict=True)}
        self.deadline = float(state.deadline)
        self._last_step, self._t_last_step = int(state.last_step), float(state.last_step_time)
        self._alternations = int(state.alternations)
        self._rocking_demand = float(state.rocking_demand)
        self._rocking_effort = float(state.rocking_effort)
        self._synth_at, self._synth_step = float(state.synth_at), int(state.synth_step)
        self._t_edge = float(state.last_edge_time)
        self._fault_run, self._clean_steps = int(state.fault_run), int(state.clean_steps)
        sensor = value(state.failed_sensor)
        if sensor is not None:
            self._fail_sensor(sensor)

    @property
    def gates_enabled(self) -> bool:
        return self.sector is not None and self.fault is None

    # -- main entry ---------------------------------------------------------------------------

    def update(self, t: float, raw_code: int, command: int, omega_e: float,
               demand_omega_e: float = math.inf, effort: float = math.inf) -> TrackerUpdate:
        """The sector at time t [s] for Hall code raw_code.

        command: sign of the torque being applied (+1, -1, 0); omega_e: the estimated
        electrical speed [rad/s] (times a synthesised edge); demand_omega_e: how fast [rad/s
        electrical] the command asks the rotor to turn, inf for an open-loop duty (any
        nonzero torque asks for motion), 0 when holding still: rocking at a boundary is
        miswiring evidence only against a demand for travel. effort: what the drive applies,
        in proportion to its torque (the current reference [A] in the current-regulated
        modes); inf (voltage mode): not known, the demand alone decides.
        """
        code = self._mode_code(t, raw_code)
        self.raw_code = raw_code
        out = TrackerUpdate(sector=self.sector)
        if self.fault is not None and self.fault.kind.latched:
            self.last_code = code
            self.deadline = math.inf
            out.sector = None
            return out
        if code != self.last_code:
            self._on_change(t, code, command, omega_e, demand_omega_e, effort, out)
        elif t >= self._synth_at - TIME_TOLERANCE and self.sector is not None:
            self._synth_at = math.inf      # the lost edge is due: step into the pair's twin
            self._move(self._synth_step)
        if (self.fault is not None and not self.fault.kind.latched
                and self.sector is not None and t >= self.recovery_at - TIME_TOLERANCE):
            self.fault = None
            self.recovery_at = math.inf
            self.recoveries += 1
            out.recovered = True
        out.sector = self.sector if self.gates_enabled else None
        out.wake_time = self.deadline = min(
            self._synth_at, self.recovery_at if self.fault else math.inf)
        return out

    # -- steps --------------------------------------------------------------------------------

    def _on_change(self, t: float, code: int, command: int, omega_e: float,
                   demand_omega_e: float, effort: float, out: TrackerUpdate) -> None:
        toggled = 0 if self.last_code is None else code ^ self.last_code
        self.last_code = code
        self._synth_at = math.inf
        if self.failed_sensor is not None and toggled & self._bit(self.failed_sensor):
            name = SENSOR_NAMES[self.failed_sensor]
            self._raise(out, FaultKind.WIRING, t, code, self.failed_sensor,
                        f'{name} was taken as failed but toggled: the Hall signals are '
                        f'inconsistent (swapped or intermittent sensor); check the wiring')
            return
        candidates = self._map.get(self._masked(code), ())
        if not candidates:
            if self._diagnose_stuck(t, code, toggled, omega_e, out):
                return
            self._invalid(t, code, out)
            return
        if self.sector is None:                 # start-up or resynchronising after a fault
            self._resync(t, candidates, command, out)
            return
        move, distance = self._step_to(candidates)
        if distance > 1:
            self._raise(out, FaultKind.SECTOR_JUMP, t, code, None,
                        f'Hall code {format_code(code, self.hall_count)} is sector '
                        f'{self._target(move)}, {distance} sectors from sector {self.sector}')
            self._move(move)
            self.recovery_at = t + self.recovery_hold
            return
        if move == 0:
            return
        self._edge(t, move, out)
        self._clean_steps += 1
        if self._clean_steps >= self.sectors:
            self._fault_run = 0
        self._check_chatter(t, code, move, command, demand_omega_e, effort, out)
        self._schedule_synth(t, move, omega_e)

    def _edge(self, t: float, step: int, out: TrackerUpdate) -> None:
        """A real edge moving the rotor by `step` sectors: tell the speed estimate which
        boundary it marks (the last one crossed)."""
        self._move(step)
        self._t_edge = t
        boundary = (self._unwrapped() + (0 if step > 0 else 1)) * self.width
        out.edges.append((t, boundary + tables.SECTOR_START_DEG))

    def _current(self) -> int:
        """The sector, for the steps that run only while it is known."""
        assert self.sector is not None
        return self.sector

    def _move(self, step: int) -> None:
        total = self._current() + step
        self.turns += total // self.sectors
        self.sector = total % self.sectors

    def _unwrapped(self) -> int:
        return self._current() + self.turns * self.sectors

    def _target(self, step: int) -> int:
        return (self._current() + step) % self.sectors

    def _step_to(self, candidates: tuple[int, ...]) -> tuple[int, int]:
        """(move from the current sector, sectors skipped) to the nearest candidate.

        In the degraded mode the current sector may be one of a pair whose synthesised edge has
        not come yet, so the distance is measured from the nearer member of the pair.
        """
        sector = self._current()
        best: tuple[int, int] | None = None
        for c in candidates:
            for origin in self._pair_of(sector):
                d = self._signed(c - origin)
                if d != 0 and (best is None or abs(d) < abs(best[1])):
                    best = (c, d)
        if best is None:
            return 0, 0
        return self._signed(best[0] - sector), abs(best[1])

    def _signed(self, d: int) -> int:
        d %= self.sectors
        return d - self.sectors if d > self.sectors // 2 else d

    def _resync(self, t: float, candidates: tuple[int, ...], command: int,
                out: TrackerUpdate) -> None:
        # An ambiguous pair: assume the rotor just entered it in the commanded direction.
        self.sector = candidates[0] if command >= 0 or len(candidates) == 1 else candidates[-1]
        self._last_step = 0
        self._alternations = 0
        self._rocking_demand = 0.0
        self._t_edge = t
        if self.fault is not None:
            self.recovery_at = t + self.recovery_hold

    def _invalid(self, t: float, code: int, out: TrackerUpdate) -> None:
        rule = ('000 and 111 are never valid with 3 Halls' if self.hall_count == 3
                else 'not one of the 12 valid 6-Hall codes')
        self._raise(out, FaultKind.INVALID_CODE, t, code, None,
                    f'invalid Hall code {format_code(code, self.hall_count)} ({rule})')
        self.sector = None

    def _raise(self, out: TrackerUpdate, kind: FaultKind, t: float, code: int,
               sensor: int | None, message: str) -> None:
        fault = Fault(kind=kind, t=t, code=code, sensor=sensor, message=message)
        self.faults.append(fault)
        self.fault_counts[kind] += 1
        out.faults.append(fault)
        if kind.gates_off:
            new_episode = self.fault is None       # not a further bad code of the same one
            self.fault = fault
            self.recovery_at = math.inf
            self._synth_at = math.inf
            self._clean_steps = 0
            if not kind.latched and new_episode:
                self._fault_run += 1
                if self._fault_run > self.retry_limit:
                    self._raise(out, FaultKind.WIRING, t, code, None,
                                f'{self._fault_run} Hall faults without a clean electrical '
                                f'revolution between them (retry_limit {self.retry_limit}): '
                                f'the sequence keeps failing, so the Hall wiring or a sensor '
                                f'is faulty')

    # -- miswiring ----------------------------------------------------------------------------

    def _check_chatter(self, t: float, code: int, step: int, command: int,
                       demand_omega_e: float, effort: float, out: TrackerUpdate) -> None:
        """Swapped sensors make a boundary where the torque changes sign: the rotor is pushed
        back across it from both sides and stays there however hard it is driven. A correctly
        wired rotor may rock across a boundary too (holding still against a load), so the
        reversals count as miswiring only once the command asked meanwhile for more than
        MISWIRING_DEMAND_SECTORS sectors of travel, i.e. the rotor should have left it, and
        the effort grew MISWIRING_EFFORT_GROWTH-fold (where it is known: a current)."""
        if command == 0:
            self._alternations = 0
            self._rocking_demand = 0.0
        elif step == -self._last_step:
            if self._alternations == 0:
                self._rocking_effort = effort
            self._alternations += 1
            dt = t - self._t_last_step
            if dt > 0.0:                         # coincident edges add no time (and no inf*0)
                self._rocking_demand += abs(demand_omega_e) * dt
        else:
            self._alternations = 0
            self._rocking_demand = 0.0
        self._last_step = step
        self._t_last_step = t
        if (self._alternations >= self.chatter_edges
                and self._rocking_demand > self._miswiring_travel
                and effort >= MISWIRING_EFFORT_GROWTH * self._rocking_effort):
            demanded = (f'{math.degrees(self._rocking_demand) / self.width:.1f} sectors'
                        if math.isfinite(self._rocking_demand) else 'an open-loop duty')
            grew = (f' while the current asked for grew from {self._rocking_effort:.3g} A to '
                    f'{effort:.3g} A' if math.isfinite(effort) else '')
            self._raise(out, FaultKind.WIRING, t, code, None,
                        f'rotor rocks across the boundary of sector {self.sector} '
                        f'({self._alternations} reversals) under a steady '
                        f'{"forward" if command > 0 else "reverse"} command that asked for '
                        f'{demanded} of travel{grew}: the torque changes sign there, so the '
                        f'Hall sensors are miswired (e.g. two swapped), or the gates are '
                        f'applied more than a sector after the Hall edge')

    # -- 6-Hall redundancy --------------------------------------------------------------------

    def _bit(self, sensor: int) -> int:
        return sensor_bit(sensor, self.hall_count)

    def _masked(self, code: int) -> int:
        return code if self.failed_sensor is None else code & ~self._bit(self.failed_sensor)

    def _pair_of(self, sector: int) -> tuple[int, ...]:
        """The sectors the degraded code cannot tell from `sector` (itself included)."""
        return self._map[self._masked(self.codes[sector])]

    def _diagnose_stuck(self, t: float, code: int, toggled: int, omega_e: float,
                        out: TrackerUpdate) -> bool:
        """A sensor that misses its edge shows, one sector later, as the code two sectors on
        with that sensor's bit wrong, the edge seen being the one that starts the arrival
        sector, about two sector widths of travel after the last edge. Only that pattern, in
        the direction of travel, names a sensor (a sensor dropping out elsewhere than at its
        edge is first an invalid code, and is named at its next missed edge)."""
        if self.hall_count != 6 or self.failed_sensor is not None or self.sector is None \
                or self._last_step == 0:
            return False
        travelled = abs(omega_e) * (t - self._t_edge)
        if travelled < 1.5 * math.radians(self.width):
            return False
        direction = 1 if self._last_step > 0 else -1
        arrival = self._target(2 * direction)
        # The boundary crossed last: start of the arrival sector going up, of the sector in
        # between going down.
        crossed = arrival if direction > 0 else self._target(direction)
        edge_bit = self.codes[crossed] ^ self.codes[crossed - 1]
        explanations = []
        for sensor in range(6):
            bit = self._bit(sensor)
            if toggled != edge_bit or toggled & bit:
                continue                       # not the expected edge, or it just moved
            if code ^ bit == self.codes[arrival]:
                explanations.append((sensor, arrival))
        if len(explanations) != 1:
            return False
        sensor, sector = explanations[0]
        level = (code >> (5 - sensor)) & 1
        self._fail_sensor(sensor)
        self._raise(out, FaultKind.SENSOR_FAILED, t, code, sensor,
                    f'{SENSOR_NAMES[sensor]} stuck at {level}: it missed its edge before '
                    f'sector {sector}; commutating on the other five sensors')
        step = self._signed(sector - self._current())
        self._edge(t, step, out)
        self._last_step = step
        return True

    def _fail_sensor(self, sensor: int) -> None:
        """Run on the other five sensors from now on (codes alike without it share a
        sector pair)."""
        self.failed_sensor = sensor
        masked: dict[int, tuple[int, ...]] = {}
        for k, c in enumerate(self.codes):
            masked[self._masked(c)] = masked.get(self._masked(c), ()) + (k,)
        self._map = masked

    def _schedule_synth(self, t: float, step: int, omega_e: float) -> None:
        """Entering an ambiguous pair at its near end: the edge between the two is lost, so
        expect it one sector width later at the estimated speed."""
        pair = self._pair_of(self._current())
        direction = 1 if step > 0 else -1
        if len(pair) < 2 or omega_e == 0.0 or self._target(direction) not in pair:
            return
        self._synth_step = direction
        self._synth_at = t + math.radians(self.width) / abs(omega_e)

    # -- input --------------------------------------------------------------------------------

    def _mode_code(self, t: float, raw_code: object) -> int:
        if type(raw_code) is not int:
            raw_code = self._whole_code(t, raw_code)
        if not 0 <= raw_code < (1 << self.inputs):
            raise ValueError(f'Hall code {raw_code!r} at t={t!r} s is not a {self.inputs}-sensor '
                             f'code (an integer in [0, {(1 << self.inputs) - 1}])')
        return raw_code >> (self.inputs - self.hall_count)   # a 6-Hall set in 3-Hall mode

    def _whole_code(self, t: float, raw_code: object) -> int:
        """An integer-valued number as an int; anything else refused, naming what it was."""
        expected = f'a {self.inputs}-sensor code (an integer in [0, {(1 << self.inputs) - 1}])'
        if isinstance(raw_code, bool) or not isinstance(raw_code, numbers.Real):
            raise ValueError(f'Hall code {raw_code!r} ({type(raw_code).__name__}) at t={t!r} s '
                             f'is not {expected}')
        if isinstance(raw_code, numbers.Integral):
            return int(raw_code)
        value = float(raw_code)
        if not value.is_integer():
            raise ValueError(f'Hall code {raw_code!r} at t={t!r} s is not a whole number, so '
                             f'not {expected}')
        return int(value)
