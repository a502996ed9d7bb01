"""base_node as a ROS stack drives it: a real process on an isolated domain, cmd_vel in over
DDS (TwistStamped by default, as Jazzy's diff_drive_controller; Twist with use_stamped_vel
false), odom, /tf, joint_states and robot_description out; a stale stamp is ignored and a
cmd_vel publisher of the other type is named in /diagnostics; ~/enable false on a wheel stops
the base and /diagnostics says why; SIGINT ends it with exit code 0; a bad parameter is one
line and exit code 2."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest
from node_harness import Listener, Output, Processes, ros_env  # noqa: E402

pytestmark = pytest.mark.ros        # every test starts processes

BASE_NODE = [sys.executable, '-m', 'bldc_sim_pkg.nodes.base_node']
# A publisher of another cmd_vel type, in a process of its own (one DDS participant cannot
# hold two types on one topic): it publishes nothing, being there is what the base must see.
OTHER_PUBLISHER = """
import importlib, sys, time
import rclpy
rclpy.init()
module, name = sys.argv[1].rsplit('/msg/', 1)
node = rclpy.create_node('other_cmd_vel')
node.create_publisher(getattr(importlib.import_module(module + '.msg'), name), 'cmd_vel', 10)
print('publishing', flush=True)
while True:
    rclpy.spin_once(node, timeout_sec=0.1)
"""
RADIUS = 0.1                       # m, the default wheel_radius


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def said(diags, predicate) -> bool:
    """Whether a base status among the diagnostics received satisfies predicate."""
    return any(predicate(s) for msg in list(diags) for s in msg.status
               if s.name.endswith(': base'))


def values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_twist_stamped_in_odom_tf_joint_states_and_the_model_out_and_a_wheel_disabled(ros):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import SetBool
    from tf2_msgs.msg import TFMessage
    with Processes() as procs:
        child = procs.start(BASE_NODE)
        out = Output(child)
        out.wait_for('base on left_wheel and right_wheel, paced at 1 x the wall clock', 60)
        listener = Listener('base_test')
        try:
            odom = listener.subscribe(Odometry, 'odom')
            tf = listener.subscribe(TFMessage, '/tf')
            joints = listener.subscribe(JointState, 'joint_states')
            diags = listener.subscribe(DiagnosticArray, '/diagnostics')
            model = listener.subscribe(String, 'robot_description', QoSProfile(
                depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            pub = listener.node.create_publisher(TwistStamped, 'cmd_vel', 10)
            listener.wait(lambda: pub.get_subscription_count() > 0, 30, 'a cmd_vel reader')
            listener.wait(lambda: odom, 30, 'odom')
            command = TwistStamped()
            command.twist.linear.x = 0.5
            deadline = time.monotonic() + 60
            while not (odom and odom[-1].pose.pose.position.x > 0.3):
                assert time.monotonic() < deadline, 'odom never reached 0.3 m'
                command.header.stamp = odom[-1].header.stamp     # the base's (sim) time
                pub.publish(command)                 # 20 Hz, well within cmd_vel_timeout
                time.sleep(0.05)
            last = odom[-1]
            assert (last.header.frame_id, last.child_frame_id) == ('odom', 'base_link')
            assert last.twist.twist.linear.x == pytest.approx(0.5, rel=0.05)
            assert last.pose.pose.position.y == 0.0 and last.pose.pose.orientation.w == 1.0
            assert last.pose.covariance[0] > 0.0 and last.twist.covariance[35] > 0.0
            # /tf: odom -> base_link, the odometry's pose at the odometry's stamps
            by_time = {stamp(o): o for o in list(odom)}
            transforms = [t for msg in list(tf) for t in msg.transforms]
            matched = [(t, by_time[stamp(t)]) for t in transforms if stamp(t) in by_time]
            assert len(matched) > 10
            for t, o in matched:
                assert (t.header.frame_id, t.child_frame_id) == ('odom', 'base_link')
                assert t.transform.translation.x == o.pose.pose.position.x
                assert t.transform.rotation.w == o.pose.pose.orientation.w
            # robot_description, kept for a late joiner: the wheels' joints are joint_states'
            listener.wait(lambda: model, 30, 'robot_description')
            assert 'name="left_wheel_joint" type="continuous"' in model[0].data
            # joint_states: both wheels, and the odometry is their arc (straight: r phi)
            by_stamp = {stamp(j): j for j in list(joints)}
            same = [(o, by_stamp[stamp(o)]) for o in list(odom) if stamp(o) in by_stamp]
            assert len(same) > 10
            for o, j in same:
                assert list(j.name) == ['left_wheel_joint', 'right_wheel_joint']
                assert o.pose.pose.position.x == pytest.approx(
                    RADIUS * 0.5 * (j.position[0] + j.position[1]), rel=1e-9, abs=1e-12)
            efforts = [j.effort[0] for j in list(joints)[-50:]]
            assert max(efforts) - min(efforts) > 1.0              # N*m at the wheel: ripple
            # a stamp older than cmd_vel_timeout (0.5 s) is ignored, and said so
            command.header.stamp.sec = max(0, odom[-1].header.stamp.sec - 2)
            pub.publish(command)
            out.wait_for('ignored: older than cmd_vel_timeout', 30)
            # a Twist publisher does not match: the diagnostics name it
            wrong = procs.start([sys.executable, '-c', OTHER_PUBLISHER,
                                 'geometry_msgs/msg/Twist'])
            Output(wrong).wait_for('publishing', 60)
            listener.wait(lambda: said(diags, lambda s: 'cmd_vel has a publisher of another '
                                       'type (geometry_msgs/msg/Twist)' in s.message
                                       and s.level == DiagnosticStatus.WARN), 30,
                          'the diagnostics naming the Twist publisher')
            out.wait_for(re.escape('cmd_vel has a publisher of another type'), 30)
            Processes.stop(wrong)
            # ~/enable false on the left wheel: the base stops and says why
            client = listener.node.create_client(SetBool, '/left_wheel/bldc_commutator/enable')
            assert client.wait_for_service(timeout_sec=30)
            future = client.call_async(SetBool.Request(data=False))
            listener.wait(future.done, 20, 'the enable response')
            assert future.result().success
            reason = 'left_wheel gates off (~/enable false): base stopped'
            listener.wait(lambda: said(diags, lambda s: s.message == reason
                                       and s.level == DiagnosticStatus.WARN), 30,
                          'the base saying it stopped')
            command.header.stamp = odom[-1].header.stamp
            pub.publish(command)
            out.wait_for(re.escape(f'cmd_vel refused: {reason}'), 30)
        finally:
            listener.close()
        assert Processes.stop(child) == 0


def test_twist_drives_a_base_told_use_stamped_vel_false(ros):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    with Processes() as procs:
        child = procs.start([*BASE_NODE, '--ros-args', '-p', 'use_stamped_vel:=false',
                             '-p', 'enable_odom_tf:=false'])
        out = Output(child)
        out.wait_for('base on left_wheel and right_wheel', 60)
        listener = Listener('base_test_twist')
        try:
            odom = listener.subscribe(Odometry, 'odom')
            diags = listener.subscribe(DiagnosticArray, '/diagnostics')
            pub = listener.node.create_publisher(Twist, 'cmd_vel', 10)
            listener.wait(lambda: pub.get_subscription_count() > 0, 30, 'a cmd_vel reader')
            assert listener.node.count_publishers('/tf') == 0          # enable_odom_tf false
            command = Twist()
            command.angular.z = 1.0
            deadline = time.monotonic() + 60
            while not (odom and odom[-1].pose.pose.orientation.z > 0.2):
                assert time.monotonic() < deadline, 'the base never turned'
                pub.publish(command)
                time.sleep(0.05)
            assert odom[-1].twist.twist.angular.z == pytest.approx(1.0, rel=0.05)
            wrong = procs.start([sys.executable, '-c', OTHER_PUBLISHER,
                                 'geometry_msgs/msg/TwistStamped'])
            Output(wrong).wait_for('publishing', 60)
            listener.wait(lambda: said(diags, lambda s: 'cmd_vel has a publisher of another '
                                       'type (geometry_msgs/msg/TwistStamped)' in s.message
                                       and values(s).get('cmd_vel type')
                                       == 'geometry_msgs/msg/Twist'), 30,
                          'the diagnostics naming the TwistStamped publisher')
            Processes.stop(wrong)
        finally:
            listener.close()
        assert Processes.stop(child) == 0


@pytest.mark.parametrize('argv, line', [
    (['--ros-args', '-p', 'wheel_radius:=-1.0'],
     "base_node: ROS parameter: parameter 'wheel_radius' [m] must be in (0, 10], got -1.0"),
    (['--ros-args', '-p', 'publish_rate:=5000.0'],
     "base_node: RunOptions: parameter 'publish_rate' [Hz] must be at most 1 / chunk = 1000"),
    (['--ros-args', '-r', '__ns:=/robot'],
     "base_node: the left wheel's commutator is named '/robot/bldc_commutator', not "
     "'/left_wheel/bldc_commutator'"),
])
def test_a_bad_start_is_one_line_and_exit_code_2(argv, line):
    done = subprocess.run([*BASE_NODE, *argv], capture_output=True, text=True, timeout=120,
                          env=ros_env())
    errors = [x for x in done.stderr.splitlines() if not x.startswith('compiling')]
    assert done.returncode == 2, done.stderr
    assert len(errors) == 1 and errors[0].startswith(line), done.stderr


def test_storage_uri_records_every_message_of_the_base_from_inside_its_process(tmp_path, ros):
    """base_node with storage.uri: a bag of every message its three nodes publish (nothing
    over DDS between them and the file), which info and check call complete and lossless;
    odom and joint_states at their rates from t = 0 to the end."""
    from bldc_sim_pkg.bag import open_bag
    bag = tmp_path / 'base'
    with Processes() as procs:
        child = procs.start(BASE_NODE + ['--ros-args', '-p', 'duration:=1.0',
                                         '-p', f'storage.uri:={bag}'])
        out = Output(child)
        assert child.wait(timeout=120) == 0, out.text()
    assert re.search(rf'wrote \d+ messages on 10 topics to {bag} \(recorded in process\)',
                     out.text()), out.text()
    info = open_bag(bag).info()
    assert info.complete and info.lossless, info
    assert info.counts['/odom'] == 50 + 1                  # publish_rate 50 Hz, 1 s
    assert info.counts['/joint_states'] == 100 + 1         # joint_states_rate 100 Hz
    assert info.counts['/robot_description'] == 1
    assert info.counts['/left_wheel/commutator_description'] >= 1
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.bag', 'check', str(bag)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
