"""commutator_node: the commutator on ROS 2 (Hall in, gate duties out).

Subscribes `hall` (the stops of the lock-step protocol), `speed_command`
(std_msgs/Float64, rad/s mechanical; voltage and current modes), `duty_command` (signed
open-loop duty; voltage mode) and `torque_command` (N*m; torque mode); with `vesc_topics` also
`commands/motor/speed` (electrical RPM) and `commands/motor/duty_cycle` ([-1, 1]). Publishes
`gates` (the replies, with its state for a plant's shadow when it delegates the current loop),
`commutator_description` and `/diagnostics`. Services `~/reset` (std_srvs/Trigger: clears a
latched fault) and `~/enable` (std_srvs/SetBool). docs/nodes-and-protocol.md has the layouts.
Time is the stop's stamp, never the receive time, so a replay of recorded hall messages gives
the same gate commands. The logic is control/drive.py's; this module moves its messages.
"""

from __future__ import annotations

import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Float64, String
from std_srvs.srv import SetBool, Trigger

from bldc_interfaces.msg import GateCommand, HallStop

from ..control.drive import COMMUTATOR_PARAMETER_SPECS, CommutatorDrive
from ..interface.lockstep import ProtocolError
from ..interface.wire import (
    COMMUTATOR_DESCRIPTION,
    ERROR,
    GATES_TOPIC,
    HALL_TOPIC,
    OK,
    WARN,
    Delegation,
    Reply,
    StopMessage,
    WireError,
    decode_stop,
    encode_reply,
)
from . import ros_params
from .messages import DESCRIPTION_QOS, LOCKSTEP_QOS, RECORDED_LOCKSTEP_QOS, diagnostic_array
from .spin import DriveNode, wait_until_acked
from .spin import main as run_main


class CommutatorNode(DriveNode):
    def __init__(self, *, local: bool = False, **kwargs: Any) -> None:
        """local: the plant is in this process and hands each stop to `reply_local`."""
        super().__init__('bldc_commutator', **kwargs)
        values = ros_params.declare(self, COMMUTATOR_PARAMETER_SPECS.values())
        self.drive = CommutatorDrive(values, local=local)
        self.bad_messages = 0
        replies_qos = RECORDED_LOCKSTEP_QOS if values['gates_readers'] > 1 else LOCKSTEP_QOS
        self.gates_pub = self.own(self.create_publisher(GateCommand, GATES_TOPIC, replies_qos),
                                  'another commutator')
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.description_pub = self.create_publisher(String, COMMUTATOR_DESCRIPTION,
                                                     DESCRIPTION_QOS)
        self._described = ''
        self._described_version = -1
        self._description_due = False   # a command taken since the last description
        self.publish_description()
        if not local:
            self.take_directly(HallStop, HALL_TOPIC, self._on_hall, LOCKSTEP_QOS)
        commands = [('speed_command', self.drive.command_speed),
                    ('duty_command', self.drive.command_duty),
                    ('torque_command', self.drive.command_torque)]
        if values['vesc_topics']:
            commands += [('commands/motor/speed', self.drive.command_erpm),
                         ('commands/motor/duty_cycle',
                          lambda v: self.drive.command_duty(v, 'commands/motor/duty_cycle', 1.0))]
        for topic, command in commands:
            self.create_subscription(Float64, topic, self._commanded(command), 10)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.gates_watched = False      # local: someone reads the replies (a recorder)
        self.recorded = False           # local: recorded in process, every reply published
        if local:
            self.create_timer(0.1, self.watch_gates, clock=self._steady)
            self.watch_gates()
        self._diag_timer = self.create_timer(values['diagnostics_period'],
                                             self.publish_diagnostics, clock=self._steady)

    def watch_gates(self) -> int:
        """Local: how many subscribe to the replies, kept as whether anything does (counting
        at every stop would cost more than the stop)."""
        readers = self.gates_pub.get_subscription_count()
        self.gates_watched = self.recorded or bool(readers)
        return readers

    # -- stops ------------------------------------------------------------------------------
    def _on_hall(self, raw: bytes) -> None:
        try:
            stop = decode_stop(raw)
        except WireError as exc:
            self._refused(exc)
            return
        self.publish_reply(stop, self.reply_local(stop))

    def _refused(self, exc: Exception | str) -> None:
        """A message refused: counted (bad_messages), said (at most every 5 s)."""
        self.bad_messages += 1
        self.get_logger().warning(f'{exc} ({self.bad_messages} refused so far)',
                                  throttle_duration_sec=5)

    def reply_local(self, stop: StopMessage) -> Reply | None:
        """The reply to a stop (None: none due, or refused with a warning)."""
        try:
            reply = self.drive.on_stop(stop)
        except ProtocolError as exc:
            self._refused(f'stop {stop.seq} refused: {exc}')
            return None
        news = self.drive.news()
        log = self.get_logger()       # one call site per severity, as rclpy's logger asks
        for level, text in news:
            if level == ERROR:
                log.error(text, throttle_duration_sec=5)
            elif level == OK:
                log.info(text)
            else:
                log.warning(text, throttle_duration_sec=5)
        if news:
            self.publish_diagnostics()
        if self.drive.side.version != self._described_version:
            self.publish_description()
        return reply

    def publish_reply(self, stop: StopMessage, reply: Reply | None) -> None:
        if reply is None:
            return
        delegation = reply.delegation
        if delegation is not None and delegation.shared and delegation.state is not None:
            # Composed: the plant's shadow is this commutator; a recorder gets its state.
            reply = reply._replace(delegation=Delegation(delegation.version,
                                                         delegation.state.state()))
        self.gates_pub.publish(encode_reply(reply, stop.seq or 0, stop.stamp))

    # -- commands, services and parameters -----------------------------------------------------
    def _commanded(self, command):
        def on_message(msg: Float64) -> None:
            refused = command(msg.data)
            if refused:
                self.warn_throttled(refused)
            else:
                self._description_due = True
        return on_message

    def work(self, budget: float) -> float | None:
        """The description once per turn at most, however many commands came (under a flood,
        describing each would cost the turn tens of times what taking them does)."""
        if self._description_due:
            self.publish_description()
        return None

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        return self._answer(response, self.drive.reset)

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response):
        return self._answer(response, lambda: self.drive.enable(bool(request.data)))

    def _answer(self, response: Any, act: Any) -> Any:
        """A service's response: success and what was done, or failure and why (every call
        is answered)."""
        try:
            response.success, response.message = True, act()
        except Exception as exc:
            response.success, response.message = False, f'{type(exc).__name__}: {exc}'
        self.get_logger().info(response.message)
        self.publish_diagnostics()
        return response

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            values = ros_params.check_update(COMMUTATOR_PARAMETER_SPECS, params)
            self.drive.retune(values)
        except Exception as exc:       # every refusal is answered with its reason
            return SetParametersResult(successful=False, reason=str(exc))
        if 'diagnostics_period' in values:
            self._diag_timer.cancel()
            self._diag_timer = self.create_timer(values['diagnostics_period'],
                                                 self.publish_diagnostics, clock=self._steady)
        self.publish_description()
        return SetParametersResult(successful=True)

    # -- what it says ------------------------------------------------------------------------
    def publish_description(self, again: bool = False) -> None:
        """The description, when it changed (`again`: also when it did not)."""
        self._description_due = False
        self._described_version = self.drive.side.version
        text = self.drive.description()
        if again or text != self._described:
            self._described = text
            self.description_pub.publish(String(data=text))

    def publish_diagnostics(self) -> None:
        level, message, pairs = self.drive.diagnostics()
        pairs['callback_errors'] = str(self.callback_errors)
        pairs['bad_messages'] = str(self.bad_messages)
        others = self.other_publishers()
        pairs['other_publishers'] = '; '.join(others) or 'none'
        if others and level == OK:
            level, message = WARN, others[0]
        self.diag_pub.publish(diagnostic_array(
            f'{self.get_fully_qualified_name()}: commutator', 'bldc_commutator',
            (level, message, pairs), self.drive.side.last_stamp))

    def finish(self) -> None:
        """The last diagnostics (and the summary of a current-regulated run) out, and wait
        (bounded) until the reliable readers have them."""
        summary = self.drive.summary()
        if summary:
            print(f'commutator_node: {summary}', flush=True)
        self.publish_diagnostics()
        wait_until_acked((self.diag_pub, self.gates_pub))


def main(args: list[str] | None = None) -> int:
    return run_main('commutator_node', lambda: [CommutatorNode()], args)


if __name__ == '__main__':
    sys.exit(main())
