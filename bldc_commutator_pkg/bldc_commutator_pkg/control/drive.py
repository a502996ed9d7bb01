"""The commutator as its node runs it, without ROS: parameters, commands, the protocol side,
the description and the status report.

The node (node/commutator_node.py) declares the parameters, hands each stop and each command
here and publishes what comes back. A command is checked at once (its control mode, its range)
and applied when no prediction or delegation is outstanding, so both sides of the protocol
always agree on what was applied.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, fields, replace
from typing import Any

from ..interface.conventions import HALL_NAMES
from ..interface.lockstep import CommutatorSide
from ..interface.specs import ParameterError, Spec, by_name
from ..interface.wire import (
    ERROR,
    MAX_PREDICTIONS,
    OK,
    WARN,
    Reply,
    StopMessage,
    description,
    ns_to_s,
)
from .commutator import Commutator
from .follow import CURRENT_LIMIT
from .params import (
    CURRENT_LOOP_SPECS,
    SPECS,
    CommutatorParams,
    CurrentLoopParams,
    SpeedLoopParams,
)

MAX_SPEED = 1e4          # rad/s mechanical (95,000 rpm): beyond any motor this drives
MAX_TORQUE = 1e3         # N*m
COMMUTATOR_NODE_SPECS = by_name((
    Spec('speed_setpoint', 'rad/s', 'speed set-point at start-up (mechanical; the '
         'speed_command topic changes it, within the same range); control_mode voltage or '
         'current', default=0.0, low=-MAX_SPEED, high=MAX_SPEED),
    Spec('torque_setpoint', 'N*m', 'torque command at start-up (the torque_command topic '
         'changes it, within the same range); control_mode torque', default=0.0,
         low=-MAX_TORQUE, high=MAX_TORQUE),
    Spec('pretorque', 'N*m', 'control_mode current: the speed loop\'s integral preloaded at '
         'start-up with a load known to act from standstill (Commutator.set_pretorque), so the '
         'soft cascade does not let it roll the rotor back; 0: none. ~/reset clears it',
         default=0.0, low=-1000.0, high=1000.0, read_only=True),
    Spec('current_loop_in_plant', '-', 'lock-step, current and torque modes: let a plant '
         'that offers it run the current loop on a copy of this commutator between Hall '
         'edges (it sends the ticks back, replayed and checked here); false: a round trip '
         'per current-loop tick', kind=bool, default=True, read_only=True),
    Spec('vesc_topics', '-', 'also accept VESC-style commands/motor/speed [electrical RPM] and '
         'commands/motor/duty_cycle [-1, 1]', kind=bool, default=False, read_only=True),
    Spec('diagnostics_period', 's', 'wall-clock period of /diagnostics', default=1.0,
         low=0.01, high=60.0),
    Spec('prediction_depth', '-', 'lock-step: predicted replies sent with each reply (what '
         'it would reply at its wake times if no Hall edge comes first), so the plant waits '
         'only at Hall edges; 0: none (one round trip per stop). Ignored when composed',
         kind=int, default=4, low=0, high=MAX_PREDICTIONS, read_only=True),
    Spec('gates_readers', '-', 'readers of gates that must see every reply: the plant, plus a '
         'recorder counted as the plant counts it in hall_readers. Above 1, gates keeps the '
         'last 1000 replies for the recorder (else 100)', kind=int, default=1, low=1,
         high=1000, read_only=True),
))
COMMUTATOR_PARAMETER_SPECS = {**SPECS, **CURRENT_LOOP_SPECS, **COMMUTATOR_NODE_SPECS}
COMMUTATOR_FIELDS = tuple(f.name for f in fields(CommutatorParams))
SPEED_LOOP_FIELDS = tuple(f.name for f in fields(SpeedLoopParams))
CURRENT_LOOP_FIELDS = tuple(f.name for f in fields(CurrentLoopParams))
HELD_BACK = ' (at the next stop the plant waits for: after a prediction or a delegation)'
PLANT_GONE_S = 3.0       # wall s without a stop after which the diagnostics say so


class CommutatorDrive:
    """The commutator node's state. values: every COMMUTATOR_PARAMETER_SPECS parameter,
    checked; local: the plant is in this process and hands over the stops it waits for only
    (no predictions)."""

    def __init__(self, values: dict[str, Any], *, local: bool = False) -> None:
        self.values = dict(values)
        self.params = CommutatorParams(**{k: values[k] for k in COMMUTATOR_FIELDS})
        self.loop_params = SpeedLoopParams(**{k: values[k] for k in SPEED_LOOP_FIELDS})
        self.current_params = CurrentLoopParams(**{k: values[k] for k in CURRENT_LOOP_FIELDS})
        self.mode = self.current_params.control_mode
        self._check_setpoints(values)
        # The commands in force: a restarted plant's new run starts from them.
        self.torque_setpoint = values['torque_setpoint']       # N*m
        self.speed_setpoint = values['speed_setpoint']         # rad/s
        self.open_loop_duty: float | None = None
        self.side = CommutatorSide(
            self.power_on(), depth=0 if local else values['prediction_depth'],
            delegate=values['current_loop_in_plant'], power_on=self.power_on,
            shared=local)
        self._faults_seen = 0
        self._mismatches_seen = 0
        self._mispredicted_seen = 0
        self._missed_seen = 0
        self._restarts_seen = 0
        self._unreachable_said: str | None = None

    @property
    def commutator(self) -> Commutator:
        return self.side.commutator

    def power_on(self) -> Commutator:
        """A commutator in its start-up state with the commands in force."""
        c = Commutator(self.params, self.loop_params, current_loop=self.current_params)
        if self.mode == 'torque':
            c.set_torque(self.torque_setpoint)
        elif self.open_loop_duty is not None:
            c.set_duty(self.open_loop_duty)
        else:
            c.set_speed(self.speed_setpoint)
        if self.values['pretorque']:
            c.set_pretorque(self.values['pretorque'])
        return c

    def _check_setpoints(self, values: dict[str, Any]) -> None:
        """A set-point the control mode has no use for is a mistake, not something to drop."""
        if self.mode == 'torque' and values.get('speed_setpoint'):
            raise ParameterError(f'parameter speed_setpoint ({values["speed_setpoint"]:g}) '
                                 "needs control_mode 'voltage' or 'current'; control_mode is "
                                 "'torque' (use torque_setpoint)")
        if self.mode != 'current' and values.get('pretorque'):
            raise ParameterError(f'parameter pretorque ({values["pretorque"]:g}) needs '
                                 f"control_mode 'current'; control_mode is {self.mode!r}")
        if self.mode != 'torque' and values.get('torque_setpoint'):
            raise ParameterError(f'parameter torque_setpoint ({values["torque_setpoint"]:g}) '
                                 f"needs control_mode 'torque'; control_mode is {self.mode!r}")

    # -- stops ------------------------------------------------------------------------------
    def on_stop(self, stop: StopMessage) -> Reply | None:
        """The reply to a stop (None: the plant applied a prediction here); raises the
        protocol's ProtocolError for a stop it cannot answer."""
        return self.side.on_stop(stop)

    def news(self) -> list[tuple[str, str]]:
        """(level, text) of what happened since the last call that the log should say: new
        Hall faults, mispredictions, replay mismatches."""
        side, said = self.side, []
        seq = side.last_seq
        if side.mispredicted > self._mispredicted_seen:
            said.append((ERROR, f'stop {seq}: the update at a predicted stop differs from the '
                                'prediction the plant applied'))
            self._mispredicted_seen = side.mispredicted
        if side.replay_mismatches > self._mismatches_seen:
            said.append((ERROR, f'stop {seq}: {side.replay_mismatches - self._mismatches_seen} '
                                "tick(s) the plant's shadow ran gave replies unlike this "
                                "commutator's; its state goes to the plant again"))
            self._mismatches_seen = side.replay_mismatches
        if side.missed > self._missed_seen:
            said.append((WARN, f'stop {seq}: {side.missed - self._missed_seen} stop(s) before '
                               'it never came (a gap in seq): a subscriber that fell behind'))
            self._missed_seen = side.missed
        if side.restarts > self._restarts_seen:
            said.append((WARN, 'a new run (seq 0 at t = 0): the plant restarted; commutator '
                               'back to power-on with the commands in force'))
            self._restarts_seen = side.restarts
        tracker = self.commutator.tracker
        total = sum(tracker.fault_counts.values())    # the history keeps the latest 64 only
        if total > self._faults_seen:
            new = min(total - self._faults_seen, len(tracker.faults))
            said += [(WARN, f'Hall fault: {fault}')
                     for fault in list(tracker.faults)[len(tracker.faults) - new:]]
            self._faults_seen = total
        if total < self._faults_seen:                 # a reset or a restart cleared them
            self._faults_seen = total
        commutator = self.commutator
        if commutator.follow.limit is not None or self._unreachable_said is not None:
            limit, omega_m = commutator.unreachable()
            reason = self.unreachable(limit, omega_m)
            if reason != self._unreachable_said:
                said.append((WARN, reason) if reason else
                            (OK, f'follows its set-point again at {omega_m:.1f} rad/s'))
                self._unreachable_said = reason
        return said

    # -- commands: checked at once, applied when no prediction or delegation is outstanding --
    def _fits_mode(self, topic: str, value: float, modes: tuple[str, ...], instead: str
                   ) -> str | None:
        if self.mode in modes:
            return None
        return (f'{topic} {value!r} refused: it needs control_mode {" or ".join(modes)}; '
                f'control_mode is {self.mode!r} (use {instead})')

    def command_speed(self, omega: float, topic: str = 'speed_command') -> str | None:
        """A speed set-point [rad/s mechanical]; None if taken, else why it was refused."""
        refused = self._fits_mode(topic, omega, ('voltage', 'current'), 'torque_command')
        if refused:
            return refused
        try:
            COMMUTATOR_NODE_SPECS['speed_setpoint'].check(omega, topic)
        except ParameterError as exc:
            return f'{topic} {omega!r} refused: {exc}'

        def apply() -> None:
            self.commutator.set_speed(omega)
            self.speed_setpoint, self.open_loop_duty = omega, None
        self.side.defer(apply)
        return None

    def command_erpm(self, erpm: float) -> str | None:
        """A VESC speed command [electrical RPM]."""
        topic = 'commands/motor/speed'
        refused = self._fits_mode(topic, erpm, ('voltage', 'current'), 'torque_command')
        if refused or not math.isfinite(erpm):
            return refused or f'{topic} {erpm!r} refused: must be finite'
        return self.command_speed(erpm * 2.0 * math.pi / 60.0 / self.params.pole_pairs,
                                  f'{topic} {erpm!r} electrical RPM as rad/s')

    def command_duty(self, duty: float, topic: str = 'duty_command',
                     limit: float | None = None) -> str | None:
        """A signed open-loop duty; `limit`: the topic's own range (VESC's [-1, 1])."""
        if limit is not None and not -limit <= duty <= limit:
            return f'{topic} {duty!r} refused: must be in [-{limit:g}, {limit:g}]'
        refused = self._fits_mode(topic, duty, ('voltage',), 'torque_command'
                                  if self.mode == 'torque' else 'speed_command')
        if refused:
            return refused
        most = self.loop_params.duty_max
        if not (math.isfinite(duty) and abs(duty) <= most):
            return (f'{topic} {duty!r} refused: open-loop duty must be in [-{most}, {most}] '
                    '(duty_max)')
        def apply() -> None:
            self.commutator.set_duty(duty)
            self.open_loop_duty = duty
        self.side.defer(apply)
        return None

    def command_torque(self, torque: float, topic: str = 'torque_command') -> str | None:
        refused = self._fits_mode(topic, torque, ('torque',), 'speed_command')
        if refused:
            return refused
        try:
            COMMUTATOR_NODE_SPECS['torque_setpoint'].check(torque, topic)
        except ParameterError as exc:
            return f'{topic} {torque!r} refused: {exc}'

        def apply() -> None:
            self.commutator.set_torque(torque)
            self.torque_setpoint = torque
        self.side.defer(apply)
        return None

    def reset(self) -> str:
        """Clear a latched fault (~/reset); the message for the caller."""
        fault = self.commutator.status.active_fault
        now = self.side.defer(lambda: self.commutator.reset())
        text = f'reset; cleared: {fault}' if fault else 'reset; no active fault'
        return text if now else text + HELD_BACK

    def enable(self, on: bool) -> str:
        """Gates on or all off (~/enable); the message for the caller."""
        def apply() -> None:
            if on and not self.side.gates_on:
                self.commutator.reset()     # the interlock starts again from all switches off
            self.side.gates_on = on
        now = self.side.defer(apply)
        text = 'gates enabled' if on else 'gates disabled (all off)'
        return text if now else text + HELD_BACK

    @property
    def enabled(self) -> bool:
        return self.side.gates_on

    def retune(self, values: dict[str, Any]) -> None:
        """Checked run-time parameter values (none read-only): applied, or ParameterError."""
        self._check_setpoints({**self.values, **values})
        com = {k: v for k, v in values.items() if k in COMMUTATOR_FIELDS}
        loop = {k: v for k, v in values.items() if k in SPEED_LOOP_FIELDS}
        new_params = replace(self.params, **com) if com else self.params
        new_loop = replace(self.loop_params, **loop) if loop else self.loop_params
        self.commutator.check_retune(new_params, new_loop)
        self.params, self.loop_params = new_params, new_loop

        def apply() -> None:
            self.commutator.retune(new_params, new_loop)
            # A zero set-point of the other mode passes _check_setpoints, and means nothing.
            if 'speed_setpoint' in values and self.mode != 'torque':
                self.commutator.set_speed(values['speed_setpoint'])
                self.speed_setpoint, self.open_loop_duty = values['speed_setpoint'], None
            if 'torque_setpoint' in values and self.mode == 'torque':
                self.commutator.set_torque(values['torque_setpoint'])
                self.torque_setpoint = values['torque_setpoint']
        self.side.defer(apply)
        self.values.update(values)

    # -- what it says about itself -----------------------------------------------------------
    def description(self) -> str:
        """The parameters, the control mode and the set-point in force (speed_setpoint None in
        torque mode, torque_setpoint None in the others), as the description topic's text."""
        torque = self.mode == 'torque'
        return description({
            'parameters': {**asdict(self.params), **asdict(self.loop_params),
                           **asdict(self.current_params)},
            'control_mode': self.mode,
            'current_loop_in_plant': self.values['current_loop_in_plant'],
            'speed_setpoint': None if torque else self.commutator.loop.target,
            'torque_setpoint': self.torque_setpoint if torque else None})

    def diagnostics(self) -> tuple[str, str, dict[str, str]]:
        """(level, message, key-value pairs) of the commutator now."""
        s, side = self.commutator.status, self.side
        if s.active_fault is not None:
            level, message = ERROR, str(s.active_fault)
        elif side.replay_mismatches:
            level, message = ERROR, (f"{side.replay_mismatches} tick(s) of the plant's shadow "
                                     'unlike this commutator')
        elif not self.enabled:
            level, message = WARN, 'gates disabled'
        elif self.plant_silent_for() is not None:
            level, message = WARN, f'no plant: no stop for {self.plant_silent_for():.0f} s'
        elif s.failed_sensor is not None:
            level, message = WARN, f'sensor {HALL_NAMES[s.failed_sensor]} failed: degraded mode'
        elif s.unreachable is not None:
            level, message = WARN, self.unreachable(s.unreachable, s.omega_m) or ''
        else:
            level, message = OK, 'running'
        per_update = side.update_s / side.updates if side.updates else math.nan
        pairs = {
            'sector': 'none' if s.sector is None else str(s.sector),
            'omega_m_estimate [rad/s]': f'{s.omega_m:.6g}',
            'duty': f'{s.duty:.6g}',
            'set-point [rad/s]': f'{self.commutator.loop.target:.6g}',
            'gates_enabled': str(s.gates_enabled and self.enabled).lower(),
            'active_fault': 'none' if s.active_fault is None else s.active_fault.kind.value,
            'failed_sensor': 'none' if s.failed_sensor is None else HALL_NAMES[s.failed_sensor],
            'faults': str(len(s.faults)), 'recoveries': str(s.recoveries),
            'interlock_conflicts': str(s.interlock_conflicts),
            'predicted_stops': str(side.covered),
            'mispredictions': str(side.mispredicted),
            'updates': str(side.updates), 'repeated_answers': str(side.repeats),
            'new_runs': str(side.restarts), 'missed_stops': str(side.missed),
            'recovered_stops': str(side.recovered),
            'stale_stops': str(side.stale), 'future_stops': str(side.future),
            'refused_stops': str(side.refused),
            'last_stop [s ago]': ('never' if side.last_stop_at is None else
                                  f'{time.monotonic() - side.last_stop_at:.3g}'),
            'update_time [us]': f'{1e6 * per_update:.3g}',
            'sim_time [s]': f'{ns_to_s(max(side.last_stamp, 0)):.9f}',
            'control_mode': self.mode,
            'unreachable': s.unreachable or 'none',
        }
        if self.current_params.regulated:
            pairs.update({
                'current_reference [A]': f'{s.current_reference:.6g}',
                'current_feedback [A]': f'{s.current_feedback:.6g}',
                'current_ticks': str(s.current_ticks), 'saturated_ticks': str(s.saturated_ticks),
                'commutations': str(s.commutations),
                'saturated_commutations': str(s.saturated_commutations),
                'torque_clipped': str(s.torque_clipped).lower(),
                'replayed_ticks': str(side.replayed),
                'replay_mismatches': str(side.replay_mismatches),
                'states_sent': str(side.states_sent)})
            if self.mode == 'torque':
                pairs['set-point [rad/s]'] = 'none'
                pairs['torque_setpoint [N*m]'] = f'{self.torque_setpoint:.6g}'
        return level, message, pairs

    def unreachable(self, limit: str | None, omega_m: float) -> str | None:
        """Why the set-point is out of reach with `limit` binding at omega_m [rad/s] (None:
        the drive follows it)."""
        if limit is None:
            return None
        if self.mode == 'torque':
            asked = f'torque set-point {self.torque_setpoint:g} N*m'
        else:
            asked = f'set-point {self.commutator.loop.target:g} rad/s'
        if limit == CURRENT_LIMIT:
            limit = f'current at current_limit ({self.current_params.current_limit:g} A)'
        return f'{asked} unreachable: {limit} at {omega_m:.1f} rad/s'

    def plant_silent_for(self) -> float | None:
        """Wall seconds since the last stop, once that is over PLANT_GONE_S (else None)."""
        at = self.side.last_stop_at
        silent = None if at is None else time.monotonic() - at
        return silent if silent is not None and silent > PLANT_GONE_S else None

    def summary(self) -> str:
        """The current loop's counts so far (empty in voltage mode), for the end of a run."""
        if not self.current_params.regulated:
            return ''
        s, side = self.commutator.status, self.side
        ticks = (f'{side.replayed} ticks run by the plant in this process on this commutator'
                 if side.shared else f'{side.replayed} ticks replayed from the plant, '
                 f'{side.replay_mismatches} unlike')
        return (f'{self.mode} control, {self.current_params.current_feedback} feedback: '
                f'{s.saturated_commutations} of {s.commutations} commutations saturated the '
                f'current loop ({s.saturated_ticks} of {s.current_ticks} ticks); {ticks}')
