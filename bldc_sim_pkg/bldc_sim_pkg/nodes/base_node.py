"""base_node: a differential-drive base on two simulated wheel drives, in one process.

Three nodes: the two wheels' commutators as CommutatorNode(local=True) under the namespaces
`left_wheel` and `right_wheel` (their topics, `~/enable` and `~/reset` services and
parameters as for one drive: `left_wheel/bldc_commutator/enable`, ...), and the base
(`bldc_base`), which runs both wheels' plants against them (base/run.py's BaseRun, paced to
the wall clock x `rate`), subscribes `cmd_vel` (geometry_msgs/TwistStamped as Jazzy's
diff_drive_controller takes it, or geometry_msgs/Twist with use_stamped_vel false: linear.x
and angular.z; the other components are ignored, as diff_drive_controller does) and publishes
`odom` (nav_msgs/Odometry), `/tf` (odom -> base_link, tf2_msgs/TFMessage), `joint_states`
(both wheels in one message), `robot_description` (the URDF, transient local), `/clock` and
`/diagnostics`. A publisher on cmd_vel of another type than the one taken is named in the
diagnostics (DDS does not match it, so nothing else would say so). With `storage.uri` (a new
bag directory, as rosbag2's composable recorder names it) every message the three nodes
publish is also written into a bag from inside the process (nodes/inprocess_recorder.py).
The logic is base/'s; this module moves its messages.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from bldc_commutator_pkg.interface.specs import ParameterError
from bldc_commutator_pkg.interface.wire import OK, WARN, ns_to_s, stop_ns
from bldc_commutator_pkg.node import ros_params
from bldc_commutator_pkg.node.commutator_node import CommutatorNode
from bldc_commutator_pkg.node.messages import diagnostic_array
from bldc_commutator_pkg.node.spin import DriveNode, wait_until_acked
from bldc_commutator_pkg.node.spin import main as run_main

from ..base import (
    BASE_NODE_SPECS,
    BASE_SPECS,
    RUN_SPECS,
    WHEEL_DRIVE_DEFAULTS,
    WHEELS,
    BaseParams,
    BaseRun,
    BaseRunState,
    BaseState,
    RunOptions,
    hall_covariances,
    yaw_quaternion,
)
from ..base.urdf import robot_description
from ..plant import load_params
from .inprocess_recorder import STORAGE_URI, InProcessRecorder

BASE_PARAMETER_SPECS = {**BASE_SPECS, **RUN_SPECS, **BASE_NODE_SPECS}
DESCRIBE_PERIOD = 0.5      # s of wall time between refreshes of the wheels' descriptions
TWIST_TYPES = {True: 'geometry_msgs/msg/TwistStamped', False: 'geometry_msgs/msg/Twist'}
# robot_description as robot_state_publisher offers it: kept for late joiners.
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def _stamp(msg: Any, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


class BaseNode(DriveNode):
    """The base: cmd_vel in; odom, joint_states, /clock and /diagnostics out (BaseRun's
    Outputs)."""

    can_finish = True

    def __init__(self, left: CommutatorNode, right: CommutatorNode, **kwargs: Any) -> None:
        super().__init__('bldc_base', **kwargs)
        values = ros_params.declare(self, BASE_PARAMETER_SPECS.values())
        motor = load_params(values['motor_file'] or None)
        self.wheel_nodes = (left, right)
        self.run = BaseRun(left.drive, right.drive,
                           BaseParams(**{k: values[k] for k in BASE_SPECS}), motor=motor,
                           options=RunOptions(**{k: values[k] for k in RUN_SPECS}),
                           outputs=self)
        pose, twist = hall_covariances(self.run.base, motor.pole_pairs,
                                       left.drive.params.inputs, values['publish_rate'])
        if any(values['pose_covariance_diagonal']):
            pose = values['pose_covariance_diagonal']
        if any(values['twist_covariance_diagonal']):
            twist = values['twist_covariance_diagonal']
        self._pose_covariance = [0.0] * 36
        self._twist_covariance = [0.0] * 36
        for i in range(6):
            self._pose_covariance[7 * i] = float(pose[i])
            self._twist_covariance[7 * i] = float(twist[i])
        self._frames = (values['odom_frame_id'], values['base_frame_id'])
        self._joints = [values['left_wheel_name'], values['right_wheel_name']]
        self._clock_ns = 0
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self.tf_pub = (self.create_publisher(TFMessage, '/tf', 100)
                       if values['enable_odom_tf'] else None)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.description_pub = self.create_publisher(String, 'robot_description', LATCHED)
        self.publish_description()
        self.stamped = values['use_stamped_vel']
        self._cmd_vel_type = TWIST_TYPES[self.stamped]
        self.other_cmd_vel_types: list[str] = []    # publishers' types we do not take
        if self.stamped:
            self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_vel_stamped, 10)
        else:
            self.create_subscription(Twist, 'cmd_vel', self._on_cmd_vel, 10)
        self._cmd_vel_topic = self.resolve_topic_name('cmd_vel')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self.status, clock=steady)
        self.create_timer(DESCRIBE_PERIOD, self._describe_wheels, clock=steady)
        rate = self.run.opts.rate
        pacing = f'paced at {rate:g} x the wall clock' if rate else 'unpaced'
        until = ('until stopped' if math.isinf(self.run.t_end)
                 else f'{self.run.t_end:g} s of sim time')
        self.log(OK, f'base on {WHEELS[0]} and {WHEELS[1]}, {pacing}, {until}')

    def publish_description(self) -> None:
        self.description_pub.publish(String(data=robot_description(
            self.run.base, base_frame=self._frames[1], left_joint=self._joints[0],
            right_joint=self._joints[1])))

    # -- the run ----------------------------------------------------------------------------
    def work(self, budget: float) -> float | None:
        return self.run.work(budget)

    @property
    def done(self) -> bool:                  # type: ignore[override]
        """A finished run ends the process; a faulted one idles until stopped."""
        return self.run.state is BaseRunState.FINISHED

    @property
    def exit_code(self) -> int:              # type: ignore[override]
        return 1 if self.run.state is BaseRunState.FAULT else 0

    def _describe_wheels(self) -> None:
        """The wheels' descriptions, where the base's set-points changed them."""
        for node in self.wheel_nodes:
            node.publish_description()

    # -- messages in -------------------------------------------------------------------------
    def _on_cmd_vel(self, msg: Twist) -> None:
        refused = self.run.command(msg.linear.x, msg.angular.z)
        if refused:
            self.warn_throttled(refused)

    def _on_cmd_vel_stamped(self, msg: TwistStamped) -> None:
        stamp = msg.header.stamp
        refused = self.run.command(msg.twist.linear.x, msg.twist.angular.z,
                                   ns_to_s(stamp.sec * 1_000_000_000 + stamp.nanosec))
        if refused:
            self.warn_throttled(refused)

    def _check_cmd_vel_types(self) -> None:
        """The types of cmd_vel's publishers that this base does not take (they never
        match its subscription); a change is logged."""
        others = sorted({info.topic_type for info in
                         self.get_publishers_info_by_topic(self._cmd_vel_topic)}
                        - {self._cmd_vel_type})
        if others != self.other_cmd_vel_types:
            self.other_cmd_vel_types = others
            if others:
                self.get_logger().warning(self._mismatch())

    def _mismatch(self) -> str:
        switch = 'false' if self.stamped else 'true'
        return (f'cmd_vel has a publisher of another type ({", ".join(self.other_cmd_vel_types)}'
                f'): this base takes {self._cmd_vel_type} (use_stamped_vel:={switch} for the '
                'other)')

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            values = ros_params.check_update(BASE_PARAMETER_SPECS, params)
            if 'rate' in values:
                self.run.set_rate(values['rate'])
            if 'duration' in values:
                self.run.opts = dataclasses.replace(self.run.opts, duration=values['duration'])
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # -- messages out (BaseRun's Outputs) ------------------------------------------------------
    def joint_states(self, state: BaseState) -> None:
        ns = self._clock_ns = stop_ns(state.t)
        clock = ClockMsg()
        clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock_pub.publish(clock)
        msg = JointState()
        _stamp(msg, ns)
        msg.name = self._joints
        msg.position = [w.position for w in state.wheels]
        msg.velocity = [w.velocity for w in state.wheels]
        msg.effort = [w.effort for w in state.wheels]
        self.joint_pub.publish(msg)

    def odom(self, state: BaseState) -> None:
        msg = Odometry()
        _stamp(msg, stop_ns(state.t))
        msg.header.frame_id, msg.child_frame_id = self._frames
        pose = msg.pose.pose
        pose.position.x, pose.position.y = state.x, state.y
        q = pose.orientation
        q.x, q.y, q.z, q.w = yaw_quaternion(state.yaw)
        msg.pose.covariance = self._pose_covariance
        msg.twist.twist.linear.x = state.v
        msg.twist.twist.angular.z = state.w
        msg.twist.covariance = self._twist_covariance
        self.odom_pub.publish(msg)
        if self.tf_pub is not None:
            tf = TransformStamped()
            tf.header = msg.header
            tf.child_frame_id = msg.child_frame_id
            tf.transform.translation.x, tf.transform.translation.y = state.x, state.y
            tf.transform.rotation = pose.orientation
            self.tf_pub.publish(TFMessage(transforms=[tf]))

    def status(self) -> None:
        self._check_cmd_vel_types()
        level, message, pairs = self.run.diagnostics()
        pairs['callback_errors'] = str(self.callback_errors)
        pairs['cmd_vel type'] = self._cmd_vel_type
        if self.other_cmd_vel_types:
            pairs['cmd_vel publishers of another type'] = ', '.join(self.other_cmd_vel_types)
            level = WARN if level == OK else level
            message = f'{message}; {self._mismatch()}'
        self.diag_pub.publish(diagnostic_array(
            f'{self.get_fully_qualified_name()}: base', 'bldc_base', (level, message, pairs),
            stop_ns(self.run.t)))

    def finish(self) -> None:
        """The last diagnostics out, and wait (bounded) until the reliable readers have
        them."""
        self.status()
        wait_until_acked((self.diag_pub, self.odom_pub, self.joint_pub))


def wheel_node(namespace: str) -> CommutatorNode:
    """A wheel's commutator, with WHEEL_DRIVE_DEFAULTS where the command line gives none
    (set as a live parameter, so they go through the node's own checks)."""
    node = CommutatorNode(local=True, namespace=namespace)
    given = getattr(node, '_parameter_overrides', {})
    defaults = [Parameter(name, value=value) for name, value in WHEEL_DRIVE_DEFAULTS.items()
                if name not in given]
    if defaults:
        for result in node.set_parameters(defaults):
            if not result.successful:
                raise ParameterError(f'{namespace}: {result.reason}')
    return node


def build() -> list[DriveNode]:
    nodes: list[DriveNode] = []
    try:
        left = wheel_node(WHEELS[0])
        nodes.append(left)
        expected = f'/{WHEELS[0]}/bldc_commutator'
        if left.get_fully_qualified_name() != expected:
            raise ParameterError(f'the left wheel\'s commutator is named '
                                 f'{left.get_fully_qualified_name()!r}, not {expected!r}: a '
                                 '__ns or __node remap applies to every node of the process '
                                 '(both wheels would share one name); remap the topics instead')
        right = wheel_node(WHEELS[1])
        nodes.append(right)
        base = BaseNode(left, right)
        nodes.append(base)
        bag = ros_params.declare(base, [STORAGE_URI])[STORAGE_URI.name]
        if bag:
            # Last in the list: its finish() closes the bag after the nodes said their last.
            nodes.append(InProcessRecorder(bag, nodes))
            # What they published before it was there (kept for late joiners over DDS).
            for wheel in (left, right):
                wheel.publish_description(again=True)
            base.publish_description()
    except Exception:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


def main(args: list[str] | None = None) -> int:
    return run_main('base_node', build, args)


if __name__ == '__main__':
    sys.exit(main())
