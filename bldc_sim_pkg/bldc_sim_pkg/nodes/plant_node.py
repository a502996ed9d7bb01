"""plant_node: the BLDC plant on ROS 2; it owns sim time and publishes /clock.

Lock-step mode (default): the plant advances to the next stop (a Hall edge, the wake time of
the last reply), publishes it on `hall` (with the stops a prediction answered and the ticks
its shadow of a delegated current loop ran since the last one) and waits for the `gates`
reply carrying the same sequence number. Nothing depends on when a message arrives: the same
parameters give the same telemetry every run. Watchdog: no reply within `watchdog_timeout`
wall seconds turns the bridge off and reports the fault; the stop is sent again every
`resend_period` meanwhile.

Real-time mode: sim time follows the wall clock times `rate`; gate commands (a reply, or six
plain duties from any publisher) are applied when they arrive; the Hall-edge-to-applied-gates
latency is reported in /diagnostics.

Also published: `joint_states`, `phase_currents`, `telemetry` (the 20 kHz samples in batches),
`plant_description` and `/diagnostics`. docs/nodes-and-protocol.md has the layouts; the run's
logic is cosim/plant_run.py's, this module moves its messages.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from bldc_commutator_pkg.interface.cdr import codec
from bldc_commutator_pkg.interface.lockstep import PlantStop
from bldc_commutator_pkg.interface.wire import (
    GATES_TOPIC,
    HALL_TOPIC,
    OK,
    PHASE_CURRENTS_TOPIC,
    PLANT_DESCRIPTION,
    TELEMETRY_TOPIC,
    WARN,
    WireError,
    decode_gates,
    description,
    encode_phase_currents,
    encode_stop,
    encode_telemetry,
    stop_ns,
)
from bldc_commutator_pkg.node import ros_params
from bldc_commutator_pkg.node.messages import (
    DESCRIPTION_QOS,
    LOCKSTEP_QOS,
    RECORDED_LOCKSTEP_QOS,
    RECORDED_TELEMETRY_QOS,
    TELEMETRY_QOS,
    diagnostic_array,
)
from bldc_commutator_pkg.node.spin import DriveNode, wait_until_acked
from bldc_commutator_pkg.node.spin import main as run_main
from bldc_interfaces.msg import GateCommand, HallStop, PhaseCurrents, Telemetry

from ..cosim.lockstep_run import LockstepRun
from ..cosim.plant_run import NODE_OPTIONS, PLANT_RUN_SPECS, Local, Outputs, PlantRun, make_plant
from ..cosim.realtime_run import RealtimeRun
from ..plant import PARAM_SPECS, Measurement, load_params
from ..plant.params import SPECS_BY_NAME

WATCH_PERIOD = 0.1         # s of wall time between looks for readers of the stops (composed)
CLOCK = codec('rosgraph_msgs/msg/Clock')
JOINT_STATE = codec('sensor_msgs/msg/JointState')
PLANT_PARAMETER_SPECS = {**SPECS_BY_NAME, **{s.name: s for s in NODE_OPTIONS}, **PLANT_RUN_SPECS}



def make_run(plant: Any, opts: dict[str, Any], outputs: Outputs, *,
             local: Local | None = None) -> PlantRun:
    """The run `mode` asks for; composed (`local`), always the lock-step loop (real time paces
    it to the wall clock)."""
    if opts['mode'] == 'lockstep' or local is not None:
        return LockstepRun(plant, opts, outputs, local=local)
    return RealtimeRun(plant, opts, outputs)

class PlantNode(DriveNode):
    def __init__(self, *, local=None, local_gates_readers: Callable[[], int] | None = None,
                 **kwargs: Any) -> None:
        """local: a commutator in this process (composed), StopMessage -> Reply or None; the
        lock-step loop then runs without DDS between the two. local_gates_readers: how many
        read that commutator's replies (its gates), counted and kept as it publishes them."""
        super().__init__('bldc_plant', **kwargs)
        opts = ros_params.declare(self, [*NODE_OPTIONS, *PLANT_RUN_SPECS.values()])
        base = load_params(opts['motor_file'] or None)
        motor = ros_params.declare(self, PARAM_SPECS, defaults=base.as_dict())
        params = base.replace(source='ROS parameter', **motor)
        self.run = make_run(make_plant(params, opts), opts, self, local=local)
        self.local = local
        self._local_gates_readers = local_gates_readers
        self._hall_count = opts['hall_count']
        self._stop_msg = b''                      # the last stop as sent, for re-sending
        self._joint_name = (opts['joint_name'],)
        self._clock_ns = 0
        stops_qos = RECORDED_LOCKSTEP_QOS if opts['hall_readers'] > 1 else LOCKSTEP_QOS
        self.hall_pub = self.own(self.create_publisher(HallStop, HALL_TOPIC, stops_qos),
                                 'another plant')
        self.clock_pub = self.own(self.create_publisher(ClockMsg, '/clock', 10),
                                  'another plant, or a player of a bag with --clock')
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.currents_pub = self.create_publisher(PhaseCurrents, PHASE_CURRENTS_TOPIC, 10)
        self.telemetry_pub = self.create_publisher(
            Telemetry, TELEMETRY_TOPIC,
            RECORDED_TELEMETRY_QOS if opts['telemetry_readers'] else TELEMETRY_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.description_pub = self.create_publisher(String, PLANT_DESCRIPTION, DESCRIPTION_QOS)
        self.publish_description()
        # Composed, both modes run the lock-step loop (real time paces it to the wall clock).
        self.lockstep = opts['mode'] == 'lockstep' or local is not None
        self.gates_sub = None
        if self.lockstep and local is None:      # the replies, taken as they arrive
            self.gates_sub = self.take_directly(GateCommand, GATES_TOPIC, self._on_gates,
                                                LOCKSTEP_QOS)
        elif not self.lockstep:                  # real time: gates whenever they come
            self.gates_sub = self.create_subscription(GateCommand, GATES_TOPIC,
                                                      self._on_gates, LOCKSTEP_QOS, raw=True)
        self.create_subscription(Float64, 'load_torque', self._on_load_torque, 10)
        self.create_service(Trigger, '~/clear_fault', self._on_clear_fault)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start_timer = self.create_timer(0.02, self._try_start, clock=self._steady)
        self.create_timer(0.05, self._check_watchdog, clock=self._steady)
        self.create_timer(1.0, self.status, clock=self._steady)
        self._watched = False       # composed: someone besides the commutator reads the stops
        self.recorded = False       # composed: recorded in process, every stop published
        if local is not None:
            self.create_timer(WATCH_PERIOD, self._watch, clock=self._steady)
            self._watch()

    def publish_description(self) -> None:
        self.description_pub.publish(String(data=description(self.run.description())))

    def _watch(self) -> None:
        """Composed: whether a recorder or a tool subscribes to the stops (counting at every
        stop would cost more than the stop)."""
        self._watched = self.recorded or bool(self.hall_pub.get_subscription_count())

    # -- start and the run ---------------------------------------------------------------------
    def _try_start(self) -> None:
        opts = self.run.opts
        ready = self.telemetry_pub.get_subscription_count() >= opts['telemetry_readers']
        readers = self.hall_pub.get_subscription_count()
        if self.lockstep and self.local is not None:           # the commutator is here
            # A recorder must read the replies too, and the run may be over before the
            # watch timers would see it: both watches are taken again here.
            others = opts['hall_readers'] - 1
            ready = ready and readers >= others
            if self._local_gates_readers is not None:
                ready = ready and self._local_gates_readers() >= others
            self._watch()
        elif self.lockstep:
            ready = ready and readers >= max(opts['hall_readers'], 1) \
                and self.count_publishers(self._gates_topic()) > 0
        else:                       # real time: the commutator too, unless told not to wait
            ready = ready and readers >= opts['hall_readers']
        if self.run.try_start(ready):
            self._start_timer.cancel()
            if not self.lockstep and self.run.state == 'running':
                self.create_timer(opts['realtime_step'], self._pace, clock=self._steady)

    def _gates_topic(self) -> str:
        return self.gates_sub.topic_name if self.gates_sub is not None else GATES_TOPIC

    def work(self, budget: float) -> float | None:
        return self.run.work(budget)

    def _pace(self) -> None:
        self.run.pace()

    def _check_watchdog(self) -> None:
        if self.run.check_watchdog():
            self.hall_pub.publish(self._stop_msg)
        if self.run.state == 'fault' and self.lockstep and self.local is None:
            self.run.commutators_seen(self.count_publishers(self._gates_topic()))

    can_finish = True

    @property
    def done(self) -> bool:                  # type: ignore[override]
        """A finished run ends the process; a faulted one idles until stopped, unless
        exit_on_fault."""
        return self.run.ends_process

    @property
    def exit_code(self) -> int:              # type: ignore[override]
        return 1 if self.run.state == 'fault' else 0

    # -- messages in ---------------------------------------------------------------------------
    def _on_gates(self, raw: bytes) -> None:
        try:
            msg = decode_gates(raw)
        except WireError as exc:
            self.run.refused_gates += 1
            self.get_logger().warning(str(exc), throttle_duration_sec=5.0)
            return
        self.run.receive_gates(msg, time.perf_counter())

    def _on_load_torque(self, msg: Float64) -> None:
        try:
            self.run.plant.set_load_torque(msg.data)
        except ValueError as exc:
            self.get_logger().warning(f'load_torque refused: {exc}')

    def _on_clear_fault(self, request: Trigger.Request, response: Trigger.Response):
        try:
            response.success, response.message = True, self.run.clear_trip()
        except Exception as exc:
            response.success, response.message = False, f'{type(exc).__name__}: {exc}'
        self.get_logger().info(response.message)
        self.status()
        return response

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            values = ros_params.check_update(PLANT_PARAMETER_SPECS, params)
            if 'load_torque' in values:
                self.run.plant.set_load_torque(values.pop('load_torque'))
        except Exception as exc:       # every refusal is answered with its reason
            return SetParametersResult(successful=False, reason=str(exc))
        if 'rate' in values:
            self.run.set_rate(values.pop('rate'))
        self.run.opts.update(values)
        return SetParametersResult(successful=True)

    # -- messages out (PlantRun's Outputs) -------------------------------------------------
    def stop(self, stop: PlantStop) -> None:
        if self.local is not None and not self._watched:
            return                  # composed, and no one else reads the stops
        self._stop_msg = encode_stop(stop.stamp, stop.code, stop.seq, self._hall_count,
                                     stop.currents, stop.state_version, stop.predicted_stops,
                                     stop.ticks)
        self.hall_pub.publish(self._stop_msg)

    def state(self, m: Measurement) -> None:
        stamp = self._clock_ns = stop_ns(m.t)
        sec_nanosec = divmod(stamp, 1_000_000_000)
        self.clock_pub.publish(CLOCK.encode({'clock': sec_nanosec}))
        self.joint_pub.publish(JOINT_STATE.encode({
            'header': (sec_nanosec, ''), 'name': self._joint_name, 'position': (m.theta_m,),
            'velocity': (m.omega_m,), 'effort': (m.torque,)}))
        self.currents_pub.publish(encode_phase_currents(stamp, m.ia, m.ib, m.ic))

    def telemetry(self, table: np.ndarray) -> None:
        self.telemetry_pub.publish(encode_telemetry(table))

    def status(self) -> None:
        level, message, pairs = self.run.diagnostics()
        pairs['callback_errors'] = str(self.callback_errors)
        others = self.other_publishers()
        pairs['other_publishers'] = '; '.join(others) or 'none'
        if others and level == OK:
            level, message = WARN, others[0]
        self.diag_pub.publish(diagnostic_array(
            f'{self.get_fully_qualified_name()}: plant', 'bldc_plant', (level, message, pairs),
            self._clock_ns))

    def finish(self) -> None:
        """Wait (bounded) until the reliable readers acknowledged everything sent."""
        self.status()
        wait_until_acked((self.telemetry_pub, self.hall_pub, self.diag_pub))


def main(args: list[str] | None = None) -> int:
    return run_main('plant_node', lambda: [PlantNode()], args)


if __name__ == '__main__':
    sys.exit(main())
