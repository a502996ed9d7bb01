"""A stack-like run: a plain rclpy waypoint follower (pure pursuit on odom, TwistStamped out,
written here and not part of the product) drives the real-time base_node, a real process on an
isolated domain, around a 2 m square while bldc_bag records it. Every waypoint is reached
within 3 cm, and the base ends within 3 cm and 2 deg of where it started. The bag opens in an
independent reader (rosbags) with the odometry the follower saw, and bldc_compare says in one
line why a base's bag is no drive comparison.

The follower is event-driven: it answers each odom message (50 Hz of the base's sim time) with
a command stamped with that odom's stamp, so a loaded machine slows the run down but does not
change it."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from bag_oracles import rosbags_messages  # noqa: E402
from node_harness import Listener, Output, Processes, ros_env  # noqa: E402

pytestmark = pytest.mark.ros        # every test starts processes

BASE_NODE = [sys.executable, '-m', 'bldc_sim_pkg.nodes.base_node']
BIN = Path(sys.executable).parent
SIDE = 2.0                                   # m
SQUARE = [(SIDE, 0.0), (SIDE, SIDE), (0.0, SIDE), (0.0, 0.0)]
REACHED = 0.03                               # m: the goal for each waypoint and the end
FINAL_HEADING = math.radians(2.0)


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class WaypointFollower:
    """Turn toward the next waypoint in place, then pure pursuit along the segment to it,
    slowing down to stop on it; at the end turn back to the start heading and wait until the
    base stands. One command per odom message: step(x, y, yaw, moving) -> (v, w); `phase` is
    'done' at the end."""

    SPEED, TURN = 0.4, 1.0           # m/s, rad/s: cruise
    LOOKAHEAD = 0.3                  # m
    DECEL, ANGULAR_DECEL = 0.5, 1.0  # m/s^2, rad/s^2: well within the base's limits
    ARRIVED, ALIGNED = 0.005, math.radians(0.3)

    def __init__(self, waypoints, final_heading: float) -> None:
        self.waypoints = list(waypoints)
        self.final_heading = final_heading
        self.index = 0
        self.start = (0.0, 0.0)
        self.phase = 'turn'
        self.reached: list[tuple[float, float]] = []     # the pose where each was reached
        self.end = (0, 0.0, 0.0, 0.0)    # (stamp ns, x, y, yaw) where it stood, done

    def _turn_toward(self, error: float) -> float | None:
        if abs(error) < self.ALIGNED:
            return None
        rate = min(self.TURN, math.sqrt(2 * self.ANGULAR_DECEL * abs(error)), 4.0 * abs(error))
        return math.copysign(max(rate, 0.03), error)

    def step(self, x: float, y: float, yaw: float, moving: bool = False
             ) -> tuple[float, float]:
        if self.phase == 'done':
            return 0.0, 0.0
        if self.phase == 'final':
            w = self._turn_toward(wrap(self.final_heading - yaw))
            if w is None:
                # done once the base stands aligned (the odometry it answers may lag the base
                # on a loaded machine: it may still be turning)
                self.phase = 'final' if moving else 'done'
                return 0.0, 0.0
            return 0.0, w
        gx, gy = self.waypoints[self.index]
        if self.phase == 'turn':
            w = self._turn_toward(wrap(math.atan2(gy - y, gx - x) - yaw))
            if w is not None:
                return 0.0, w
            self.phase = 'drive'
        # pure pursuit on the segment start -> goal: the point LOOKAHEAD ahead of the
        # base's projection on it, the goal itself near the end
        sx, sy = self.start
        length = math.hypot(gx - sx, gy - sy)
        ux, uy = (gx - sx) / length, (gy - sy) / length
        along = (x - sx) * ux + (y - sy) * uy
        left = length - along
        if left < self.ARRIVED:
            self.reached.append((x, y))
            self.start = (gx, gy)
            self.index += 1
            self.phase = 'turn' if self.index < len(self.waypoints) else 'final'
            return 0.0, 0.0
        ahead = min(along + self.LOOKAHEAD, length)
        px, py = sx + ahead * ux, sy + ahead * uy
        distance = math.hypot(px - x, py - y)
        alpha = wrap(math.atan2(py - y, px - x) - yaw)
        v = min(self.SPEED, math.sqrt(2 * self.DECEL * left), 2.0 * left)
        v = max(v, 0.02)
        return v, v * 2.0 * math.sin(alpha) / max(distance, 1e-3)


def test_a_waypoint_follower_drives_the_base_around_a_square(ros, tmp_path):
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    bag = tmp_path / 'square'
    follower = WaypointFollower(SQUARE, 0.0)
    seen: list[tuple[int, float, float, float]] = []    # (stamp ns, x, y, yaw) of each odom
    done = threading.Event()
    with Processes() as procs:
        base = procs.start(BASE_NODE)
        out = Output(base)
        out.wait_for('base on left_wheel and right_wheel, paced at 1 x the wall clock', 60)
        recorder = procs.start([str(BIN / 'bldc_bag'), 'record', '-o', str(bag), '--topics',
                                '/odom', '/tf', '/cmd_vel', '/joint_states'])
        listener = Listener('waypoint_follower')
        try:
            pub = listener.node.create_publisher(TwistStamped, 'cmd_vel', 10)
            listener.wait(lambda: pub.get_subscription_count() >= 2, 60,
                          'the base and the recorder on cmd_vel')
            node = listener.node
            listener.wait(lambda: all(node.count_subscribers(topic) >= 1 for topic in
                                      ('/odom', '/tf', '/joint_states')), 60,
                          'the recorder on odom, /tf and joint_states')

            def on_odom(msg):
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                yaw = 2.0 * math.atan2(q.z, q.w)
                stamp = msg.header.stamp
                seen.append((stamp.sec * 1_000_000_000 + stamp.nanosec, p.x, p.y, yaw))
                twist = msg.twist.twist
                moving = abs(twist.linear.x) > 1e-4 or abs(twist.angular.z) > 1e-3
                command = follower.step(p.x, p.y, yaw, moving)
                if follower.phase == 'done' and not done.is_set():
                    follower.end = seen[-1]
                    done.set()
                out_msg = TwistStamped()
                out_msg.header.stamp = msg.header.stamp
                out_msg.header.frame_id = 'base_link'
                out_msg.twist.linear.x, out_msg.twist.angular.z = command
                pub.publish(out_msg)
            listener.node.create_subscription(Odometry, 'odom', on_odom, 10)
            # about 40 s of sim time; a loaded machine paces it slower than the wall clock
            assert done.wait(600), f'the follower stopped at {follower.phase} {follower.index}'
            time.sleep(1.0)              # the last commands and odometry into the bag
        finally:
            listener.close()
        recorder.send_signal(signal.SIGINT)
        said, _ = recorder.communicate(timeout=60)
        assert recorder.returncode == 0, said
        assert Processes.stop(base) == 0
    # every waypoint within 3 cm, and back where it started within 3 cm and 2 deg
    assert len(follower.reached) == len(SQUARE)
    for (x, y), (gx, gy) in zip(follower.reached, SQUARE, strict=True):
        assert math.hypot(x - gx, y - gy) < REACHED, (x, y, gx, gy)
    _, x, y, yaw = follower.end
    assert math.hypot(x, y) < REACHED and abs(wrap(yaw)) < FINAL_HEADING, (x, y, yaw)
    print('waypoint errors [mm]:', ', '.join(
        f'{1e3 * math.hypot(x - gx, y - gy):.1f}'
        for (x, y), (gx, gy) in zip(follower.reached, SQUARE, strict=True)),
        f'; end {1e3 * math.hypot(x, y):.1f} mm, {math.degrees(wrap(yaw)):.3f} deg, '
        f'{follower.end[0] * 1e-9:.1f} s of sim time')
    # the bag, read by rosbags: the odometry the follower saw, and its commands, stamped
    messages = rosbags_messages(bag)
    topics = {topic for topic, _, _ in messages}
    assert {'/odom', '/tf', '/cmd_vel', '/joint_states'} <= topics
    odom = {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec:
            (m.pose.pose.position.x, m.pose.pose.position.y)
            for topic, _, m in messages if topic == '/odom'}
    kept = [s for s in seen if s[0] in odom]
    assert len(kept) >= len(seen) - 25          # all but (at most) the recorder's first 0.5 s
    assert all(odom[s[0]] == (s[1], s[2]) for s in kept)
    commands = [m for topic, _, m in messages if topic == '/cmd_vel']
    assert commands and max(m.twist.linear.x for m in commands) == pytest.approx(
        WaypointFollower.SPEED)
    # bldc_compare: a base's bag carries no drive telemetry to compare
    compare = subprocess.run([str(BIN / 'bldc_compare'), str(bag), str(bag)],
                             capture_output=True, text=True, timeout=300, env=ros_env())
    assert compare.returncode == 2, compare.stdout + compare.stderr
    assert compare.stderr.count('\n') == 1, compare.stderr
    assert 'no torque data: the bag has no telemetry topic' in compare.stderr
