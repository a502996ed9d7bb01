"""plant_node: the BLDC plant on ROS 2; it owns sim time and publishes /clock.

Lock-step mode (default): advance to the next Hall edge or the wake time of the last answer,
publish `hall` for that stop (the Hall code and the phase currents sampled there), wait for
the `gates` answer carrying the same sequence number, apply it (after `commutation_delay`), go
on. In the current and torque modes a commutator may delegate its current loop: the plant then
runs a shadow copy of it at the ticks between Hall edges and sends those ticks with the next
stop, in one `current_ticks` message instead of `hall` (cosim/lockstep.py, protocol.py).
Nothing depends on when a message arrives: the same parameters give the same telemetry every
run. Watchdog: no answer within `watchdog_timeout` wall seconds turns the bridge off and
reports the fault; the node then idles (no spinning) until stopped. The stop is re-sent every
`resend_period` meanwhile (an answer lost before the two sides matched); the commutator
answers a repeated stop with the same answer.

Real-time mode: sim time follows the wall clock times `rate`; gate commands (the lock-step
answer, or six plain duties from any publisher) are applied when they arrive; the
Hall-edge-to-applied-gates latency is reported in /diagnostics.
"""

from __future__ import annotations

import math
import sys
import time
from array import array
from collections.abc import Callable

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String, UInt8MultiArray

from bldc_commutator_pkg import ros_params
from bldc_commutator_pkg.commutator_node import make_executor, spin_until_done
from bldc_commutator_pkg.protocol import (
    ANSWER_LENGTH,
    DELEGATED_LENGTH,
    PLANT_DESCRIPTION,
    TELEMETRY_COLUMNS,
    TELEMETRY_LABEL,
    Delegation,
    HallEncoder,
    decode_float64_array,
    decode_state,
    description,
    encode_ticks,
    parse_delegation,
    parse_gates,
    parse_predictions,
    stop_ns,
)
from bldc_commutator_pkg.specs import ParameterError, Spec
from bldc_commutator_pkg.state_transfer import StateError

from ..cosim import LockstepPlant, RealtimePlant, Stop
from ..plant import PARAM_SPECS, Plant, PlantOptions, load_params
from ..plant.params import SPECS_BY_NAME

NODE_SPECS = {s.name: s for s in (
    Spec('motor_file', '-', 'motor parameter file (a flat YAML mapping such as '
         'config/default_motor.yaml); empty: the packaged default motor. Single motor '
         'parameters given as ROS parameters override it', kind=str, default='',
         read_only=True),
    Spec('hall_count', '-', 'Hall sensors fitted (3 or 6)', kind=int, default=6,
         choices=(3, 6), read_only=True),
    Spec('mode', '-', 'lockstep: wait for each answer (deterministic); realtime: pace to the '
         'wall clock and apply gates on arrival', kind=str, default='lockstep',
         choices=('lockstep', 'realtime'), read_only=True),
    Spec('duration', 's', 'sim time to run, then stop and exit; 0: run until stopped',
         default=0.0, low=0.0),
    Spec('commutation_delay', 's', 'lock-step: delay from a stop to applying its answer',
         default=0.0, low=0.0, high=0.01, read_only=True),
    Spec('watchdog_timeout', 's', 'wall time without an answer (lock-step) or a gates message '
         '(real-time, once one came) after which the bridge is turned off', default=2.0,
         low=0.01, high=3600.0),
    Spec('resend_period', 's', 'lock-step: wall time after which an unanswered stop is sent '
         'again', default=0.25, low=0.001, high=3600.0),
    Spec('rate', '-', 'real-time: sim seconds per wall second', default=1.0, low=1e-3,
         high=100.0),
    Spec('realtime_step', 's', 'real-time: wall period of the pacing timer (also the longest '
         'sim step between gate applications at rate 1)', default=2e-4, low=1e-5, high=0.1,
         read_only=True),
    Spec('pwm', '-', 'bridge model: averaged or switching (20 kHz carrier)', kind=str,
         default='averaged', choices=('averaged', 'switching'), read_only=True),
    Spec('sample_rate_hz', 'Hz', 'telemetry sample rate', default=20e3, low=1.0, high=1e7,
         read_only=True),
    Spec('telemetry_period', 's', 'sim time per telemetry message (samples batched)',
         default=0.01, low=1e-4, high=1.0),
    Spec('state_period', 's', 'sim time between /clock, joint_states and phase_currents '
         'messages (also sent at every end of run)', default=5e-3, low=1e-6, high=1.0),
    Spec('joint_name', '-', 'joint name in joint_states', kind=str, default='rotor',
         read_only=True),
    Spec('hall_readers', '-', 'lock-step: start once hall has this many readers (the '
         'commutator, plus any recorder that must see every stop)', kind=int, default=1,
         low=1, high=1000, read_only=True),
    Spec('telemetry_readers', '-', 'start once telemetry has this many readers (a recorder '
         'that must see every sample)', kind=int, default=0, low=0, high=1000,
         read_only=True),
    Spec('wait_for_commutator', 's', 'lock-step: wall time to wait for the commutator to '
         'appear before starting; 0: wait forever', default=0.0, low=0.0),
    Spec('current_loop_in_plant', '-', 'lock-step: when the commutator delegates its current '
         'loop (current and torque modes), run it here on a copy of the commutator between '
         'Hall edges and send the ticks with the next stop; false: a round trip per tick',
         kind=bool, default=True, read_only=True),
)}
KEPT_STATES = 8
LIVE = ('load_torque', 'duration', 'watchdog_timeout', 'resend_period', 'rate',
        'telemetry_period', 'state_period', 'wait_for_commutator')
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
# Telemetry is kept for late joiners (a recorder started with the run misses nothing).
TELEMETRY_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                           history=HistoryPolicy.KEEP_LAST,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
DESCRIBED_OPTIONS = ('hall_count', 'mode', 'pwm', 'sample_rate_hz', 'commutation_delay', 'rate',
                     'current_loop_in_plant')
NS = 1_000_000_000
# A commutator in this process: (a stop message, its topic) -> (gates, state or None).
LocalAnswer = Callable[[bytes, str], tuple[bytes, bytes | None] | None]


class PlantNode(Node):
    def __init__(self, *, local_answer: LocalAnswer | None = None, **kwargs):
        """local_answer: a commutator in this process (composed), called with each serialised
        stop (and the topic it went on: hall, or current_ticks with the shadow's ticks) and
        returning its serialised answer and state message (or None): the lock-step loop then
        runs without waiting on DDS (every message is still published)."""
        super().__init__('bldc_plant', **kwargs)
        self.local_answer = local_answer
        opts = ros_params.declare(self, NODE_SPECS.values())
        base = load_params(opts['motor_file'] or None)
        motor = ros_params.declare(self, PARAM_SPECS, defaults=base.as_dict())
        self.params = base.replace(source='ROS parameter', **motor)
        self.opts = opts
        self.sensors = opts['hall_count']
        self.plant = Plant(self.params, PlantOptions(
            hall_count=self.sensors, pwm=opts['pwm'], sample_rate_hz=opts['sample_rate_hz']))
        self.lockstep = opts['mode'] == 'lockstep'
        # One of the two cores runs the plant: ls in lock-step, rt in real time.
        self.ls: LockstepPlant | None = None
        self.rt: RealtimePlant | None = None
        self.core: LockstepPlant | RealtimePlant
        if self.lockstep:
            self.core = self.ls = LockstepPlant(self.plant, opts['commutation_delay'],
                                                delegation=opts['current_loop_in_plant'])
        else:
            self.core = self.rt = RealtimePlant(
                self.plant, max_step=opts['realtime_step'] * opts['rate'])
        self.state = 'waiting'                 # waiting, running, finished, fault
        self.fault = ''
        self.done = False
        # Messages reused from stop to stop.
        self._hall_encoder = HallEncoder(self.sensors)
        # The last stop as sent (a hall or a current_ticks message), for re-sending.
        self._stop_msg = b''
        self._stop_topic = 'hall'
        self._states: dict[int, tuple[int, bytes]] = {}   # seq -> (version, state)
        self._parked: tuple[int | None, tuple[float, ...], float] | None = None   # answer
        self.bad_states = 0
        self._joint = JointState(name=[opts['joint_name']])
        self._currents = Vector3Stamped()
        self._currents.header.frame_id = 'phases_abc'
        self._clock_msg = ClockMsg()
        self.hall_pub = self.create_publisher(JointState, 'hall', RELIABLE)
        self.ticks_pub = self.create_publisher(Float64MultiArray, 'current_ticks', RELIABLE)
        self._stop_pub = self.hall_pub
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', 10)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.currents_pub = self.create_publisher(Vector3Stamped, 'phase_currents', 10)
        self.telemetry_pub = self.create_publisher(Float64MultiArray, 'telemetry', TELEMETRY_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # What the run is made of, kept for late joiners (a recorder, an analysis).
        self.description_pub = self.create_publisher(String, PLANT_DESCRIPTION, DESCRIPTION_QOS)
        options = {name: opts[name] for name in DESCRIBED_OPTIONS}
        self.description_pub.publish(String(data=description({
            'parameters': self.params.as_dict(),
            'options': {**options, 'carrier_hz': self.plant.options.carrier_hz}})))
        # Raw: the hot path works on the serialised bytes (protocol.py), no message objects.
        # A composed lock-step plant gets its answers from local_answer, not from the topic.
        self.gates_sub: Subscription | None = None
        if not (self.lockstep and local_answer is not None):
            self.gates_sub = self.create_subscription(Float64MultiArray, 'gates',
                                                      self._on_gates, RELIABLE, raw=True)
            if self.lockstep:
                self.create_subscription(UInt8MultiArray, 'commutator_state', self._on_state,
                                         RELIABLE, raw=True)
        self.create_subscription(Float64, 'load_torque', self._on_load_torque, 10)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Bookkeeping and timing (wall clock, perf_counter seconds).
        self.stops = 0
        self.resends = 0
        self.bad_gates = 0
        self._published_at = 0.0
        self._last_gates_at: float | None = None
        self._next_state = 0.0
        self._next_telemetry = opts['telemetry_period']
        self.plant_s = self.publish_s = self.wait_s = 0.0
        self._run_wall0: float | None = None
        self._run_wall_end: float | None = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start_wait = time.monotonic()
        self._start_timer = self.create_timer(0.02, self._try_start, clock=self._steady)
        self._watchdog = self.create_timer(0.05, self._check_watchdog, clock=self._steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=self._steady)
        self._pace_timer: Timer | None = None
        self._local_timer: Timer | None = None

    def _gates_topic(self) -> str:
        return self.gates_sub.topic_name if self.gates_sub is not None else 'gates'

    @property
    def t_end(self) -> float:
        return self.opts['duration'] if self.opts['duration'] > 0 else math.inf

    # -- start ---------------------------------------------------------------------------
    def _try_start(self) -> None:
        ready = self.telemetry_pub.get_subscription_count() >= self.opts['telemetry_readers']
        if self.lockstep and self.local_answer is not None:     # the commutator is here
            ready = ready and (self.hall_pub.get_subscription_count()
                               >= self.opts['hall_readers'] - 1)
        elif self.lockstep:
            ready = (ready and
                     self.hall_pub.get_subscription_count() >= self.opts['hall_readers']
                     and self.count_publishers(self._gates_topic()) > 0)
        if not ready:
            limit = self.opts['wait_for_commutator']
            if self.lockstep and limit and time.monotonic() - self._start_wait > limit:
                self._set_fault(f'no commutator on {self.hall_pub.topic_name} / '
                                f'{self._gates_topic()} within {limit:g} s')
                self._start_timer.cancel()
            return
        self._start_timer.cancel()
        self.state = 'running'
        self._run_wall0 = time.perf_counter()
        self.get_logger().info(
            f'{self.opts["mode"]} run, {self.sensors} Halls, '
            f'{"until stopped" if math.isinf(self.t_end) else f"{self.t_end:g} s sim"}')
        first = self.core.first_stop()
        self._publish_stop(first)
        if self.lockstep and self.local_answer is not None:
            self._local_timer = self.create_timer(0.001, self._local_burst, clock=self._steady)
        if not self.lockstep:
            self._pace_timer = self.create_timer(self.opts['realtime_step'], self._pace,
                                                 clock=self._steady)

    # -- outputs -------------------------------------------------------------------------
    def _publish_stop(self, stop: Stop) -> None:
        t0 = time.perf_counter()
        self._publish_periodic(stop)
        m = stop.measurement
        currents = (m.ia, m.ib, m.ic)
        if stop.ticks:              # one message: the stop and the ticks the shadow ran
            self._stop_topic, self._stop_pub = 'current_ticks', self.ticks_pub
            self._stop_msg = encode_ticks(stop.stamp_ns, stop.code, stop.seq, currents,
                                          stop.state_version, stop.ticks)
        else:
            self._stop_topic, self._stop_pub = 'hall', self.hall_pub
            self._stop_msg = self._hall_encoder.encode(stop.stamp_ns, stop.code, stop.seq,
                                                       currents, stop.state_version,
                                                       stop.predicted)
        self._stop_pub.publish(self._stop_msg)
        self.stops += 1
        self._published_at = now = time.perf_counter()
        self.publish_s += now - t0

    def _publish_periodic(self, stop: Stop) -> None:
        """/clock, joint_states, phase_currents and telemetry when their period is due (at
        every stop, and at the ticks a shadow runs)."""
        t = stop.measurement.t
        if t >= self._next_state:
            self._publish_state(stop)
            self._next_state = t + self.opts['state_period']
        if t >= self._next_telemetry:
            self.publish_telemetry()

    def _publish_state(self, stop: Stop) -> None:
        m = stop.measurement
        sec, nanosec = divmod(stop.stamp_ns, NS)
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = sec, nanosec
        self.clock_pub.publish(self._clock_msg)
        j = self._joint
        j.header.stamp.sec, j.header.stamp.nanosec = sec, nanosec
        j.position, j.velocity, j.effort = [m.theta_m], [m.omega_m], [m.torque]
        self.joint_pub.publish(j)
        c = self._currents
        c.header.stamp.sec, c.header.stamp.nanosec = sec, nanosec
        c.vector.x, c.vector.y, c.vector.z = m.ia, m.ib, m.ic
        self.currents_pub.publish(c)

    def publish_telemetry(self) -> None:
        samples = self.plant.samples(clear=True)
        rows = len(samples['t'])
        self._next_telemetry = self.plant.t + self.opts['telemetry_period']
        if rows == 0:
            return
        table = np.column_stack([samples[name] for name in TELEMETRY_COLUMNS]).astype(float)
        msg = Float64MultiArray()
        cols = len(TELEMETRY_COLUMNS)
        msg.layout.dim = [MultiArrayDimension(label='samples', size=rows, stride=rows * cols),
                          MultiArrayDimension(label=TELEMETRY_LABEL, size=cols, stride=cols)]
        data = array('d')
        data.frombytes(np.ascontiguousarray(table).tobytes())
        msg.data = data
        self.telemetry_pub.publish(msg)

    # -- lock-step ---------------------------------------------------------------------
    def _on_gates(self, raw: bytes) -> None:
        now = time.perf_counter()
        try:
            data = decode_float64_array(raw)
            duties, seq, wake, _ = parse_gates(data)
        except ValueError as exc:
            self.bad_gates += 1
            self.get_logger().warning(str(exc), throttle_duration_sec=5.0)
            return
        self._last_gates_at = now
        if self.state != 'running':
            return
        if self.ls is not None and len(data) == DELEGATED_LENGTH and seq == self.ls.awaiting:
            delegated = parse_delegation(data)
            assert delegated is not None
            if delegated[1] and seq not in self._states:     # its state is on the way
                self._parked = (seq, data, now)
                return
        self._answered(data, duties, seq, wake, now)

    def _on_state(self, raw: bytes) -> None:
        """A commutator's state for the shadow, sent with the answer of the same seq."""
        try:
            seq, version, state = decode_state(raw)
        except ValueError as exc:
            self.bad_states += 1
            self.get_logger().warning(f'commutator_state refused: {exc}',
                                      throttle_duration_sec=5.0)
            return
        self._states[seq] = (version, state)
        while len(self._states) > KEPT_STATES:
            self._states.pop(next(iter(self._states)))
        parked = self._parked
        if parked is not None and parked[0] == seq and self.state == 'running':
            self._parked = None
            _, data, at = parked
            duties, seq_, wake, _ = parse_gates(data)
            self._answered(data, duties, seq_, wake, at)

    def _answered(self, data: tuple[float, ...], duties: list[float], seq: int | None,
                  wake: int, now: float) -> None:
        """Apply an answer (real time: at once; lock-step: to the stop it answers) and run on
        to the next stop that waits."""
        try:
            if self.rt is not None:
                self.rt.apply(duties, seq, wake)
                return
            ls = self.ls
            assert ls is not None
            predicted = parse_predictions(data) if len(data) > ANSWER_LENGTH else ()
            delegation = None
            delegated = parse_delegation(data)
            if delegated is not None:
                predicted = ()
                version, sent = delegated
                state = None
                if sent:
                    got = self._states.pop(seq, None) if seq is not None else None
                    if got is None or got[0] != version:
                        raise StateError(f'answer {seq}: no state of version {version}')
                    state = got[1]
                delegation = Delegation(version, state)
            mismatches = ls.shadow_mismatches
            if seq is None or not ls.answer(seq, duties, wake, predicted, delegation):
                return          # a repeated answer, one to a predicted stop, or plain duties
            if ls.shadow_mismatches > mismatches:
                self.get_logger().error(f'stop {seq}: the shadow commutator answered unlike '
                                        'the commutator; dropped until its state comes again',
                                        throttle_duration_sec=5.0)
            self.wait_s += now - self._published_at
            while True:         # on through the stops the predictions or the shadow answer
                t0 = time.perf_counter()
                stop = ls.next_stop(self.t_end)
                self.plant_s += time.perf_counter() - t0
                if stop is None:
                    self._finish()
                    return
                if stop.local:
                    self._publish_periodic(stop)
                    continue
                self._publish_stop(stop)
                if not stop.predicted:
                    return
        except StateError as exc:
            self._set_fault(f'commutator state refused: {exc}')
        except ValueError as exc:                 # e.g. a shoot-through command
            self._set_fault(f'gate command refused: {exc}')

    def _local_burst(self, budget: float = 0.01) -> None:
        """Composed lock-step: stops answered by the in-process commutator, for up to `budget`
        wall seconds per call (the executor serves timers and services in between)."""
        end = time.perf_counter() + budget
        local_answer = self.local_answer
        assert local_answer is not None
        while self.state == 'running' and time.perf_counter() < end:
            got = local_answer(self._stop_msg, self._stop_topic)
            if got is None:
                return
            gates, state = got
            if state is not None:
                self._on_state(state)
            self._on_gates(gates)
        if self.state != 'running' and self._local_timer is not None:
            self._local_timer.cancel()

    def _check_watchdog(self) -> None:
        if self.state != 'running':
            return
        now = time.perf_counter()
        timeout = self.opts['watchdog_timeout']
        if self.ls is not None and self.ls.awaiting is not None:
            waited = now - self._published_at
            if waited > timeout:
                self._set_fault(f'watchdog: no answer to stop {self.ls.awaiting} '
                                f'(t = {self.plant.t:.9f} s) within {timeout:g} s')
            elif waited > self.opts['resend_period'] * (1 + self._resent_for_stop()):
                self.resends += 1
                self._resends_this_stop += 1
                self._stop_pub.publish(self._stop_msg)
        elif not self.lockstep and self._last_gates_at is not None \
                and now - self._last_gates_at > timeout:
            self._set_fault(f'watchdog: no gates message within {timeout:g} s')

    _resends_this_stop = 0
    _resend_seq = -1

    def _resent_for_stop(self) -> int:
        awaiting = self.ls.awaiting if self.ls is not None else None
        if awaiting is not None and self._resend_seq != awaiting:
            self._resend_seq, self._resends_this_stop = awaiting, 0
        return self._resends_this_stop

    def _set_fault(self, text: str) -> None:
        self.core.bridge_off()
        self.state, self.fault = 'fault', text
        self._run_wall_end = time.perf_counter()
        if self._pace_timer is not None:
            self._pace_timer.cancel()
        self.get_logger().error(f'{text}: bridge off')
        self.publish_diagnostics()

    def _finish(self) -> None:
        self.state = 'finished'
        self._run_wall_end = time.perf_counter()
        last = self.plant.measurement()
        self._publish_state(Stop(-1, stop_ns(last.t), last.hall_code, last))
        self.publish_telemetry()
        self.publish_diagnostics()
        tm = self.timing()
        self.get_logger().info(
            f'finished: {self.plant.t:g} s sim in {tm["wall"]:.3f} s wall (RTF {tm["rtf"]:.3g}),'
            f' {self.stops} stops, {self.stops - self._predicted()} round trips; per stop: '
            f'plant {tm["plant_us"]:.0f} us, publish '
            f'{tm["publish_us"]:.0f} us, waiting for the answer {tm["wait_us"]:.0f} us'
            + (f'; {self.ls.local_ticks} current-loop ticks run here on the shadow'
               if self.ls is not None and self.ls.local_ticks else ''))
        self.done = True

    def _predicted(self) -> int:
        return self.ls.predicted_stops if self.ls is not None else 0

    def flush(self, timeout: float = 2.0) -> None:
        """Wait (bounded) until the reliable readers acknowledged everything sent."""
        from rclpy.duration import Duration
        for pub in (self.telemetry_pub, self.hall_pub, self.diag_pub):
            pub.wait_for_all_acked(Duration(seconds=timeout))

    # -- real-time -----------------------------------------------------------------------
    def _pace(self) -> None:
        if self.state != 'running' or self.rt is None or self._run_wall0 is None:
            return
        t0 = time.perf_counter()
        target = min(self.t_end, (t0 - self._run_wall0) * self.opts['rate'])
        stops = self.rt.advance_to(target)
        self.plant_s += time.perf_counter() - t0
        for stop in stops:
            self._publish_stop(stop)
        if self.plant.t >= self.t_end:
            if self._pace_timer is not None:
                self._pace_timer.cancel()
            self._finish()

    # -- inputs and parameters ---------------------------------------------------------
    def _on_load_torque(self, msg: Float64) -> None:
        try:
            self.plant.set_load_torque(msg.data)
        except ValueError as exc:
            self.get_logger().warning(f'load_torque refused: {exc}')

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            values = ros_params.check_update({**SPECS_BY_NAME, **NODE_SPECS}, params)
            fixed = sorted(set(values) - set(LIVE))
            if fixed:
                raise ParameterError(f'parameter(s) {", ".join(fixed)} can be set at start-up '
                                     'only')
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if 'load_torque' in values:
            try:
                self.plant.set_load_torque(values.pop('load_torque'))
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if 'rate' in values and self._run_wall0 is not None and not self.lockstep:
            # Rebase the pacing so sim time goes on from where it is, at the new rate.
            self._run_wall0 = time.perf_counter() - self.plant.t / values['rate']
        self.opts.update(values)
        return SetParametersResult(successful=True)

    # -- diagnostics ---------------------------------------------------------------------
    def timing(self) -> dict[str, float]:
        wall_end = self._run_wall_end or time.perf_counter()
        wall = wall_end - self._run_wall0 if self._run_wall0 else math.nan
        n = max(self.stops, 1)
        return {'wall': wall, 'rtf': self.plant.t / wall if wall else math.nan,
                'round_trips_per_s': self.stops / wall if wall else math.nan,
                'plant_us': 1e6 * self.plant_s / n, 'publish_us': 1e6 * self.publish_s / n,
                'wait_us': 1e6 * self.wait_s / n}

    def publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name()}: plant',
                                  hardware_id='bldc_plant')
        level = {'fault': DiagnosticStatus.ERROR, 'waiting': DiagnosticStatus.WARN}
        status.level = level.get(self.state, DiagnosticStatus.OK)
        status.message = self.fault or self.state
        tm = self.timing()
        pairs = {'state': self.state, 'mode': self.opts['mode'], 'fault': self.fault or 'none',
                 'sim_time [s]': f'{self.plant.t:.9f}', 'stops': str(self.stops),
                 'rtf': f'{tm["rtf"]:.4g}', 'round_trips_per_s': f'{tm["round_trips_per_s"]:.4g}',
                 'plant_per_stop [us]': f'{tm["plant_us"]:.4g}',
                 'publish_per_stop [us]': f'{tm["publish_us"]:.4g}',
                 'wait_per_stop [us]': f'{tm["wait_us"]:.4g}',
                 'resends': str(self.resends), 'bad_gates': str(self.bad_gates),
                 'predicted_stops': str(self._predicted()),
                 'mispredictions': str(self.ls.mispredictions if self.ls else 0),
                 'shadow_ticks': str(self.ls.local_ticks if self.ls else 0),
                 'shadow_states_received': str(self.ls.states_received if self.ls else 0),
                 'shadow_mismatches': str(self.ls.shadow_mismatches if self.ls else 0),
                 'bridge_on': str(self.core.bridge_on).lower()}
        if self.rt is not None:
            lat = self.rt.latency.summary()
            pairs.update({'latency_count': str(lat['count']),
                          'latency_median [us]': f'{1e6 * lat["median"]:.4g}',
                          'latency_p99 [us]': f'{1e6 * lat["p99"]:.4g}',
                          'latency_max [us]': f'{1e6 * lat["max"]:.4g}',
                          'late_answers': str(self.rt.late)})
        status.values = [KeyValue(key=k, value=v) for k, v in pairs.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._clock_msg.clock
        self.diag_pub.publish(msg)


def main(args=None) -> int:
    try:
        rclpy.init(args=args)
    except Exception as exc:       # a malformed --ros-args
        print(f'plant_node: {exc}', file=sys.stderr)
        return 2
    node = None
    try:
        node = PlantNode()
        executor = make_executor()
        executor.add_node(node)
        spin_until_done(executor, [node])
        node.flush()
    except ParameterError as exc:
        print(f'plant_node: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 1 if node is not None and node.state == 'fault' else 0


if __name__ == '__main__':
    sys.exit(main())
