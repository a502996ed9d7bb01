"""commutator_node: the commutator library on ROS 2 (Hall in, gate duties out).

Subscribes `hall` (sensor_msgs/JointState with the phase currents, see protocol.py),
`current_ticks` (a stop with the ticks a plant ran on its shadow: the delegated current loop),
`speed_command` (std_msgs/Float64, rad/s mechanical; voltage and current modes), `duty_command`
(std_msgs/Float64, signed open-loop duty; voltage mode) and `torque_command` (std_msgs/Float64,
N*m; torque mode); with `vesc_topics` also `commands/motor/speed` (electrical RPM) and
`commands/motor/duty_cycle` ([-1, 1]). Publishes `gates` (std_msgs/Float64MultiArray: the
lock-step answer Q1..Q6, seq, wake_ns, stamp_ns, then predictions or the delegation),
`commutator_state` (std_msgs/UInt8MultiArray: its state for a plant's shadow) and
`/diagnostics`. Services `~/reset` (std_srvs/Trigger: clears a latched
fault) and `~/enable` (std_srvs/SetBool). Time is the hall message's stamp, never the receive
time, so a replay of recorded hall messages gives the same gate commands.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, fields, replace

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String, UInt8MultiArray
from std_srvs.srv import SetBool, Trigger

from . import ros_params
from .commutator import Commutator
from .conventions import HALL_NAMES
from .params import (
    CURRENT_LOOP_SPECS,
    SPECS,
    CommutatorParams,
    CurrentLoopParams,
    SpeedLoopParams,
)
from .protocol import (
    COMMUTATOR_DESCRIPTION,
    MAX_PREDICTIONS,
    TICKS_STOP_FIELDS,
    Answerer,
    GatesEncoder,
    HallDecoder,
    TickRow,
    decode_ticks,
    description,
    encode_state,
    ns_to_s,
    parse_stop,
)
from .specs import ParameterError, Spec

NODE_SPECS = {s.name: s for s in (
    Spec('speed_setpoint', 'rad/s', 'speed set-point at start-up (mechanical; the '
         'speed_command topic changes it); control_mode voltage or current', default=0.0),
    Spec('torque_setpoint', 'N*m', 'torque command at start-up (the torque_command topic '
         'changes it); control_mode torque', default=0.0),
    Spec('pretorque', 'N*m', 'control_mode current: the speed loop\'s integral preloaded at '
         'start-up with a load known to act from standstill (Commutator.set_pretorque), so the '
         'soft cascade does not let it roll the rotor back; 0: none. ~/reset clears it',
         default=0.0, low=-1000.0, high=1000.0, read_only=True),
    Spec('current_loop_in_plant', '-', 'lock-step, current and torque modes: let a plant '
         'that asks for it run the current loop on a copy of this commutator between Hall '
         'edges (it sends the ticks back, replayed and checked here); false: a round trip '
         'per current-loop tick', kind=bool, default=True, read_only=True),
    Spec('vesc_topics', '-', 'also accept VESC-style commands/motor/speed [electrical RPM] and '
         'commands/motor/duty_cycle [-1, 1]', kind=bool, default=False, read_only=True),
    Spec('diagnostics_period', 's', 'wall-clock period of /diagnostics', default=1.0,
         low=0.01, high=60.0),
    Spec('prediction_depth', '-', 'lock-step: predicted answers sent with each answer (what '
         'it would answer at its wake times if no Hall edge comes first), so the plant waits '
         'only at Hall edges; 0: none (one round trip per stop). Ignored when composed',
         kind=int, default=8, low=0, high=MAX_PREDICTIONS, read_only=True),
)}
LIVE = Commutator.LIVE_PARAMS + Commutator.LIVE_SPEED_LOOP + ('speed_setpoint',
                                                             'torque_setpoint',
                                                             'diagnostics_period')
COMMUTATOR_FIELDS = [f.name for f in fields(CommutatorParams)]
LOOP_FIELDS = [f.name for f in fields(SpeedLoopParams)]
CURRENT_FIELDS = [f.name for f in fields(CurrentLoopParams)]
ALL_SPECS = {**SPECS, **CURRENT_LOOP_SPECS, **NODE_SPECS}
HALL, TICKS = 'hall', 'current_ticks'      # the two topics a stop comes on
LATER = ' (at the next stop the plant waits for: after a prediction or a delegation)'
QOS_LOCKSTEP = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)
# The latest description is kept for late joiners (a recorder, an analysis).
QOS_DESCRIPTION = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class CommutatorNode(Node):
    def __init__(self, *, local: bool = False, **kwargs):
        """local: the plant is in this process and hands each stop to `answer_stop` directly
        (no hall subscription); the answers are still published on gates."""
        super().__init__('bldc_commutator', **kwargs)
        values = ros_params.declare(self, SPECS.values())
        values.update(ros_params.declare(self, CURRENT_LOOP_SPECS.values()))
        values.update(ros_params.declare(self, NODE_SPECS.values()))
        self.params = CommutatorParams(**{k: values[k] for k in COMMUTATOR_FIELDS})
        self.loop_params = SpeedLoopParams(**{k: values[k] for k in LOOP_FIELDS})
        self.current_params = CurrentLoopParams(**{k: values[k] for k in CURRENT_FIELDS})
        self.mode = self.current_params.control_mode
        self.values = values
        self._check_setpoints(values)
        self.torque_setpoint = values['torque_setpoint']      # N*m, the command in force
        self.commutator = self._new_commutator()
        # Composed, the plant hands over the stops it waits for only: no predictions.
        self.answerer = Answerer(self.commutator, 0 if local else values['prediction_depth'],
                                 delegate=values['current_loop_in_plant'])
        self.last_seq: int | None = None
        self.last_stamp = -1
        self.last_answer: bytes | None = None
        self.last_state: bytes | None = None
        self.answers = 0
        self.repeats = 0
        self.update_s = 0.0
        self.refused_stops = 0
        self._faults_seen = 0
        self._mismatches_seen = 0
        self._mispredicted_seen = 0
        self._encoder = GatesEncoder()
        self._decoder = HallDecoder()
        self.gates_pub = self.create_publisher(Float64MultiArray, 'gates', QOS_LOCKSTEP)
        self.state_pub = self.create_publisher(UInt8MultiArray, 'commutator_state',
                                               QOS_LOCKSTEP)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.description_pub = self.create_publisher(String, COMMUTATOR_DESCRIPTION,
                                                     QOS_DESCRIPTION)
        self._described = ''
        self.publish_description()
        # Raw: the hot path works on the serialised bytes (protocol.py), no message objects.
        if not local:
            self.create_subscription(JointState, 'hall', self._on_hall, QOS_LOCKSTEP,
                                     raw=True)
            self.create_subscription(Float64MultiArray, TICKS, self._on_ticks,
                                     QOS_LOCKSTEP, raw=True)
        self.create_subscription(Float64, 'speed_command', self._on_speed, 10)
        self.create_subscription(Float64, 'duty_command', self._on_duty, 10)
        self.create_subscription(Float64, 'torque_command', self._on_torque, 10)
        if values['vesc_topics']:
            self.create_subscription(Float64, 'commands/motor/speed', self._on_erpm, 10)
            self.create_subscription(Float64, 'commands/motor/duty_cycle', self._on_vesc_duty,
                                     10)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(values['diagnostics_period'],
                                             self.publish_diagnostics, clock=self._steady)

    def _check_setpoints(self, values: dict) -> None:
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

    def _new_commutator(self) -> Commutator:
        c = Commutator(self.params, self.loop_params, current_loop=self.current_params)
        if self.mode == 'torque':
            c.set_torque(self.torque_setpoint)
        else:
            c.set_speed(self.values['speed_setpoint'])
        if self.values['pretorque']:
            c.set_pretorque(self.values['pretorque'])
        return c

    # -- the loop ----------------------------------------------------------------------
    def _on_hall(self, raw: bytes) -> None:
        self.answer_stop(raw)

    def _on_ticks(self, raw: bytes) -> None:
        self.answer_stop(raw, TICKS)

    def _log_mismatches(self, seq: int | None) -> None:
        if self.answerer.mispredicted > self._mispredicted_seen:
            self.get_logger().error(
                f'stop {seq}: the update at a predicted stop differs from the prediction the '
                'plant applied', throttle_duration_sec=5)
            self._mispredicted_seen = self.answerer.mispredicted
        if self.answerer.replay_mismatches > self._mismatches_seen:
            self.get_logger().error(
                f'stop {seq}: {self.answerer.replay_mismatches - self._mismatches_seen} '
                "tick(s) the plant's shadow ran gave answers unlike this commutator's; its "
                'state goes to the plant again', throttle_duration_sec=5)
            self._mismatches_seen = self.answerer.replay_mismatches

    def answer_local(self, raw: bytes, topic: str = HALL) -> tuple[bytes, bytes | None] | None:
        """Composed: answer_stop's gates message and the state message sent with it."""
        gates = self.answer_stop(raw, topic)
        return None if gates is None else (gates, self.last_state)

    def answer_stop(self, raw: bytes, topic: str = HALL) -> bytes | None:
        """Answer one serialised stop (a hall message, or a current_ticks message: a stop
        with the ticks the plant ran before it): the gates message published, or None
        (refused, or a stop the plant answered with a prediction: updated, checked, not
        answered). The state sent with it, if any, was published on commutator_state just
        before (last_state)."""
        ticks: list[TickRow] = []
        try:
            if topic == TICKS:
                stamp, stop, ticks = decode_ticks(raw)
                names = list(TICKS_STOP_FIELDS)
            else:
                stamp, names, position = self._decoder.decode(raw)
                stop = parse_stop(names, position)
        except (ValueError, IndexError) as exc:
            self.get_logger().warning(f'{topic} message refused: {exc}',
                                      throttle_duration_sec=5)
            return None
        seq = stop.seq
        if seq is not None and seq == self.last_seq and self.last_answer is not None:
            self.repeats += 1                     # the plant asked again: same answer
            if self.last_state is not None:
                self.state_pub.publish(self.last_state)
            self.gates_pub.publish(self.last_answer)
            return self.last_answer
        if stop.currents is None and self.current_params.regulated:
            self.refused_stops += 1
            self.get_logger().warning(
                f'hall message refused: control_mode {self.mode!r} needs the phase currents '
                f'(entries ia, ib, ic), names are {list(names)}', throttle_duration_sec=5)
            return None
        if stamp < self.last_stamp:
            self.get_logger().warning(
                f'sim time went back ({ns_to_s(stamp):.9f} s < {ns_to_s(self.last_stamp):.9f}'
                ' s): the plant restarted; commutator back to power-on state')
            self.commutator = self._new_commutator()
            self.answerer.restart(self.commutator)
        # The plant applied the prediction that covers this stop: it waits for no answer.
        applied = stop.predicted and topic == HALL and self.answerer.covers(stamp, stop.code)
        t0 = time.perf_counter()
        got_answer = self.answerer.answer_stop(stamp, stop.code, stop.currents, ticks,
                                               stop.state_version)
        self.update_s += time.perf_counter() - t0
        delegation = got_answer.delegation
        self.last_state = None
        gates = None
        if delegation is not None and delegation.state is not None:
            self.last_state = encode_state(-1 if seq is None else seq, delegation.version,
                                           delegation.state)
            self.state_pub.publish(self.last_state)
        if not applied:
            gates = self._encoder.encode(
                got_answer.duties, -1 if seq is None else seq, got_answer.wake, stamp,
                got_answer.predictions, None if delegation is None
                else (delegation.version, delegation.state is not None))
            self.gates_pub.publish(gates)
        self.last_seq, self.last_stamp, self.answers = seq, stamp, self.answers + 1
        self.last_answer = gates
        self._log_mismatches(seq)
        tracker = self.commutator.tracker
        total = sum(tracker.fault_counts.values())    # the history keeps the latest 64 only
        if total > self._faults_seen:
            new = min(total - self._faults_seen, len(tracker.faults))
            for fault in list(tracker.faults)[len(tracker.faults) - new:]:
                self.get_logger().warning(f'Hall fault: {fault}')
            self._faults_seen = total
            self.publish_diagnostics()
        return gates

    def publish_description(self) -> None:
        """The parameters, the control mode and the set-point in force, when they changed
        (speed_setpoint None in torque mode, torque_setpoint None in the others)."""
        torque = self.mode == 'torque'
        text = description({
            'parameters': {**asdict(self.params), **asdict(self.loop_params),
                           **asdict(self.current_params)},
            'control_mode': self.mode,
            'current_loop_in_plant': self.values['current_loop_in_plant'],
            'speed_setpoint': None if torque else self.commutator.loop.target,
            'torque_setpoint': self.torque_setpoint if torque else None})
        if text != self._described:
            self._described = text
            self.description_pub.publish(String(data=text))

    @property
    def enabled(self) -> bool:
        return self.answerer.gates_on

    # -- commands: checked at once, applied when no prediction or delegation is outstanding --
    def _fits_mode(self, topic: str, value: float, modes: tuple[str, ...], instead: str) -> bool:
        """False, with a warning, for a command the control mode has no use for."""
        if self.mode in modes:
            return True
        self.get_logger().warning(
            f'{topic} {value!r} refused: it needs control_mode {" or ".join(modes)}; '
            f'control_mode is {self.mode!r} (use {instead})', throttle_duration_sec=1)
        return False

    def _speed_topic_fits(self, topic: str, value: float) -> bool:
        return self._fits_mode(topic, value, ('voltage', 'current'), 'torque_command')

    def _set_speed(self, omega: float) -> None:
        def apply() -> None:
            self.commutator.set_speed(omega)
            self.publish_description()
        self.answerer.defer(apply)

    def _on_speed(self, msg: Float64) -> None:
        if not self._speed_topic_fits('speed_command', msg.data):
            return
        if not math.isfinite(msg.data):
            self.get_logger().warning(f'speed_command {msg.data!r} refused: must be finite')
            return
        self._set_speed(msg.data)

    def _set_duty(self, duty: float, topic: str) -> None:
        if not self._fits_mode(topic, duty, ('voltage',),
                               'torque_command' if self.mode == 'torque' else 'speed_command'):
            return
        limit = self.loop_params.duty_max
        if not (math.isfinite(duty) and abs(duty) <= limit):
            self.get_logger().warning(f'{topic} {duty!r} refused: open-loop duty must be in '
                                      f'[-{limit}, {limit}] (duty_max)')
            return
        self.answerer.defer(lambda: self.commutator.set_duty(duty))

    def _on_duty(self, msg: Float64) -> None:
        self._set_duty(msg.data, 'duty_command')

    def _on_torque(self, msg: Float64) -> None:
        if not self._fits_mode('torque_command', msg.data, ('torque',), 'speed_command'):
            return
        if not math.isfinite(msg.data):
            self.get_logger().warning(f'torque_command {msg.data!r} refused: must be finite')
            return
        self._set_torque(msg.data)

    def _set_torque(self, torque: float) -> None:
        def apply() -> None:
            self.commutator.set_torque(torque)
            self.torque_setpoint = torque
            self.publish_description()
        self.answerer.defer(apply)

    def _on_erpm(self, msg: Float64) -> None:
        if not self._speed_topic_fits('commands/motor/speed', msg.data):
            return
        if not math.isfinite(msg.data):
            self.get_logger().warning(f'commands/motor/speed {msg.data!r} refused: must be '
                                      'finite')
            return
        self._set_speed(msg.data * 2.0 * math.pi / 60.0 / self.params.pole_pairs)

    def _on_vesc_duty(self, msg: Float64) -> None:
        if not -1.0 <= msg.data <= 1.0:
            self.get_logger().warning(f'commands/motor/duty_cycle {msg.data!r} refused: '
                                      'must be in [-1, 1]')
            return
        self._set_duty(msg.data, 'commands/motor/duty_cycle')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        fault = self.commutator.status.active_fault
        now = self.answerer.defer(self._reset)
        response.success = True
        response.message = f'reset; cleared: {fault}' if fault else 'reset; no active fault'
        if not now:
            response.message += LATER
        self.get_logger().info(response.message)
        return response

    def _reset(self) -> None:
        self.commutator.reset()
        self.publish_diagnostics()

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response):
        on = bool(request.data)

        def apply() -> None:
            if on and not self.answerer.gates_on:
                self.commutator.reset()     # the interlock starts again from all switches off
            self.answerer.gates_on = on
            self.publish_diagnostics()
        now = self.answerer.defer(apply)
        response.success = True
        response.message = 'gates enabled' if on else 'gates disabled (all off)'
        if not now:
            response.message += LATER
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            values = ros_params.check_update(ALL_SPECS, params)
            fixed = sorted(set(values) - set(LIVE))
            if fixed:
                raise ParameterError(f'parameter(s) {", ".join(fixed)} can be set at start-up '
                                     'only')
            self._check_setpoints(values)
            com = {k: v for k, v in values.items() if k in COMMUTATOR_FIELDS}
            loop = {k: v for k, v in values.items() if k in LOOP_FIELDS}
            new_params = replace(self.params, **com) if com else self.params
            new_loop = replace(self.loop_params, **loop) if loop else self.loop_params
            # A trial on a copy checks it all; the commutator takes it when no prediction
            # is outstanding.
            Commutator(self.params, self.loop_params,
                       current_loop=self.current_params).retune(new_params, new_loop)
            duty = self.commutator.loop.open_loop_duty
            if duty is not None and abs(duty) > new_loop.duty_max:
                raise ParameterError(f'duty_max {new_loop.duty_max} is below the open-loop '
                                     f'duty {duty}')
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.params, self.loop_params = new_params, new_loop

        def apply() -> None:
            self.commutator.retune(new_params, new_loop)
            if 'speed_setpoint' in values:
                self.commutator.set_speed(values['speed_setpoint'])
            if 'torque_setpoint' in values:
                self.commutator.set_torque(values['torque_setpoint'])
                self.torque_setpoint = values['torque_setpoint']
            self.publish_description()
        self.answerer.defer(apply)
        if 'diagnostics_period' in values:
            self._diag_timer.cancel()
            self._diag_timer = self.create_timer(values['diagnostics_period'],
                                                 self.publish_diagnostics, clock=self._steady)
        self.values.update(values)
        self.publish_description()
        return SetParametersResult(successful=True)

    # -- diagnostics -------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        s = self.commutator.status
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name()}: commutator',
                                  hardware_id='bldc_commutator')
        if s.active_fault is not None:
            status.level, status.message = DiagnosticStatus.ERROR, str(s.active_fault)
        elif self.answerer.replay_mismatches:
            status.level = DiagnosticStatus.ERROR
            status.message = (f"{self.answerer.replay_mismatches} tick(s) of the plant's shadow "
                              'unlike this commutator')
        elif not self.enabled:
            status.level, status.message = DiagnosticStatus.WARN, 'gates disabled'
        elif s.failed_sensor is not None:
            status.level = DiagnosticStatus.WARN
            status.message = f'sensor {HALL_NAMES[s.failed_sensor]} failed: degraded mode'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'running'
        per_update = self.update_s / self.answers if self.answers else math.nan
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
            'predicted_stops': str(self.answerer.covered),
            'mispredictions': str(self.answerer.mispredicted),
            'updates': str(self.answers), 'repeated_answers': str(self.repeats),
            'update_time [us]': f'{1e6 * per_update:.3g}',
            'sim_time [s]': f'{ns_to_s(max(self.last_stamp, 0)):.9f}',
            'control_mode': self.mode,
        }
        if self.current_params.regulated:
            a = self.answerer
            pairs.update({
                'current_reference [A]': f'{s.current_reference:.6g}',
                'current_feedback [A]': f'{s.current_feedback:.6g}',
                'current_ticks': str(s.current_ticks), 'saturated_ticks': str(s.saturated_ticks),
                'commutations': str(s.commutations),
                'saturated_commutations': str(s.saturated_commutations),
                'torque_clipped': str(s.torque_clipped).lower(),
                'replayed_ticks': str(a.replayed), 'replay_mismatches': str(a.replay_mismatches),
                'states_sent': str(a.states_sent), 'refused_stops': str(self.refused_stops)})
            if self.mode == 'torque':
                pairs['set-point [rad/s]'] = 'none'
                pairs['torque_setpoint [N*m]'] = f'{self.torque_setpoint:.6g}'
        status.values = [KeyValue(key=k, value=v) for k, v in pairs.items()]
        array_msg = DiagnosticArray(status=[status])
        array_msg.header.stamp.sec, ns = divmod(max(self.last_stamp, 0), 1_000_000_000)
        array_msg.header.stamp.nanosec = ns
        self.diag_pub.publish(array_msg)

    def summary(self) -> str:
        """The current loop's counts so far (empty in voltage mode), for the end of a run."""
        if not self.current_params.regulated:
            return ''
        s, a = self.commutator.status, self.answerer
        return (f'{self.mode} control, {self.current_params.current_feedback} feedback: '
                f'{s.saturated_commutations} of {s.commutations} commutations saturated the '
                f'current loop ({s.saturated_ticks} of {s.current_ticks} ticks); '
                f'{a.replayed} ticks replayed from the plant, {a.replay_mismatches} unlike')

    def flush(self, timeout: float = 2.0) -> None:
        """The diagnostics now, and wait (bounded) until the reliable readers have them."""
        from rclpy.duration import Duration
        self.publish_diagnostics()
        for pub in (self.diag_pub, self.gates_pub, self.state_pub):
            pub.wait_for_all_acked(Duration(seconds=timeout))


def make_executor():
    """The executor every node of the project spins on (about 10x faster than the
    single-threaded one here)."""
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def spin_until_done(executor, nodes) -> None:
    """Spin until every node that can finish (has .done) has, or until shutdown; in short
    steps, since EventsExecutor.spin() busy-waits and misses Ctrl-C."""
    finishers = [n for n in nodes if hasattr(n, 'done')]
    while rclpy.ok() and not (finishers and all(n.done for n in finishers)):
        executor.spin_once(timeout_sec=0.1)


def main(args=None) -> int:
    try:
        rclpy.init(args=args)
    except Exception as exc:       # a malformed --ros-args
        print(f'commutator_node: {exc}', file=sys.stderr)
        return 2
    node = None
    try:
        node = CommutatorNode()
        executor = make_executor()
        executor.add_node(node)
        spin_until_done(executor, [node])
    except ParameterError as exc:
        print(f'commutator_node: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            summary = node.summary()
            if summary:
                print(f'commutator_node: {summary}', flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
