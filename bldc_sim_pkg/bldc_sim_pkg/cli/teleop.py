"""bldc_teleop: drive the base from the keyboard, in the shape of teleop_twist_keyboard.

Its keys and speed steps, and since Jazzy its stamped commands: geometry_msgs/TwistStamped on
cmd_vel by default (base_node's use_stamped_vel), geometry_msgs/Twist with --unstamped. One
command per key, as teleop_twist_keyboard sends them; the base stops cmd_vel_timeout (0.5 s)
after the last one, so hold the key (the terminal repeats it) or give --repeat-rate. The stamp
is this node's clock (`--ros-args -p use_sim_time:=true` for the base's /clock). Ctrl-C sends
a stop and quits.

Moving around:
   u    i    o
   j    k    l
   m    ,    .

For Holonomic mode (strafing), hold down the shift key:
   U    I    O
   J    K    L
   M    <    >

t : up (+z)
b : down (-z)
anything else : stop
q/z : increase/decrease max speeds by 10%
w/x : increase/decrease only linear speed by 10%
e/c : increase/decrease only angular speed by 10%
CTRL-C to quit
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import termios
import tty
from dataclasses import dataclass

from ..argtypes import OneLineParser, at_most, positive_float, user_error

BANNER = __doc__[__doc__.index('Moving around:'):].rstrip()
CTRL_C = '\x03'

# teleop_twist_keyboard's bindings: key -> (x, y, z, th) and key -> (speed, turn) factors.
MOVE_BINDINGS: dict[str, tuple[int, int, int, int]] = {
    'i': (1, 0, 0, 0), 'o': (1, 0, 0, -1), 'j': (0, 0, 0, 1), 'l': (0, 0, 0, -1),
    'u': (1, 0, 0, 1), ',': (-1, 0, 0, 0), '.': (-1, 0, 0, 1), 'm': (-1, 0, 0, -1),
    'O': (1, -1, 0, 0), 'I': (1, 0, 0, 0), 'J': (0, 1, 0, 0), 'L': (0, -1, 0, 0),
    'U': (1, 1, 0, 0), '<': (-1, 0, 0, 0), '>': (-1, -1, 0, 0), 'M': (-1, 1, 0, 0),
    't': (0, 0, 1, 0), 'b': (0, 0, -1, 0),
}
SPEED_BINDINGS: dict[str, tuple[float, float]] = {
    'q': (1.1, 1.1), 'z': (0.9, 0.9), 'w': (1.1, 1.0), 'x': (0.9, 1.0),
    'e': (1.0, 1.1), 'c': (1.0, 0.9),
}


@dataclass
class Keyboard:
    """The teleop's state, without ROS or a terminal: key(k) -> the command to send (linear
    x, y, z, angular z) and the lines to print, as teleop_twist_keyboard does it."""

    speed: float = 0.5
    turn: float = 1.0
    x: int = 0
    y: int = 0
    z: int = 0
    th: int = 0
    status: int = 0
    quit: bool = False

    def speeds(self) -> str:
        return f'currently:\tspeed {self.speed:g}\tturn {self.turn:g} '

    def key(self, key: str) -> tuple[tuple[float, float, float, float], list[str]]:
        said: list[str] = []
        if key in MOVE_BINDINGS:
            self.x, self.y, self.z, self.th = MOVE_BINDINGS[key]
        elif key in SPEED_BINDINGS:
            factor_speed, factor_turn = SPEED_BINDINGS[key]
            self.speed *= factor_speed
            self.turn *= factor_turn
            said.append(self.speeds())
            if self.status == 14:
                said.append(BANNER)
            self.status = (self.status + 1) % 15
        else:
            self.x = self.y = self.z = self.th = 0
            self.quit = key == CTRL_C
        return (self.x * self.speed, self.y * self.speed, self.z * self.speed,
                self.th * self.turn), said


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    ros_args: list[str] = []
    if '--ros-args' in argv:
        at = argv.index('--ros-args')
        argv, ros_args = argv[:at], argv[at:]
    ap = OneLineParser(prog='bldc_teleop', description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--speed', type=at_most(positive_float, 100.0), default=0.5,
                    help='linear speed a move key asks for [m/s] (default 0.5, as '
                         'teleop_twist_keyboard)')
    ap.add_argument('--turn', type=at_most(positive_float, 1000.0), default=1.0,
                    help='yaw rate a turn key asks for [rad/s] (default 1.0)')
    ap.add_argument('--unstamped', action='store_true',
                    help='send geometry_msgs/Twist (a base with use_stamped_vel false) instead '
                         'of TwistStamped')
    ap.add_argument('--frame-id', default='',
                    help='header.frame_id of the stamped commands (default empty)')
    ap.add_argument('--topic', default='cmd_vel', help='topic to publish on (default cmd_vel)')
    ap.add_argument('--repeat-rate', type=at_most(positive_float, 100.0), default=None,
                    metavar='HZ', help='send the last command again this often while no key '
                                       'comes (default: once per key, as teleop_twist_keyboard)')
    return ap.parse_args(argv), ros_args


def read_key(fd: int, timeout: float | None) -> str | None:
    """One key from the terminal in raw mode ('' at end of input; None after timeout s)."""
    settings = termios.tcgetattr(fd)
    try:
        tty.setraw(fd, termios.TCSANOW)      # keys typed ahead are kept, not flushed
        ready, _, _ = select.select([fd], [], [], timeout)
        return os.read(fd, 1).decode(errors='replace') if ready else None
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, settings)


def main(argv: list[str] | None = None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        return user_error('bldc_teleop', 'standard input is not a terminal (it reads keys)')
    import rclpy
    from geometry_msgs.msg import Twist, TwistStamped
    from rclpy.utilities import remove_ros_args

    from bldc_commutator_pkg.node.discovery import keep_discovery_local
    from bldc_commutator_pkg.node.spin import wait_until_acked
    keep_discovery_local('bldc_teleop')
    try:
        rclpy.init(args=['bldc_teleop', *ros_args])
    except Exception as exc:         # a malformed --ros-args: rclpy's own words, one line
        return user_error('bldc_teleop', str(exc).splitlines()[0])
    remove_ros_args(ros_args)
    node = rclpy.create_node('bldc_teleop')
    kind = Twist if args.unstamped else TwistStamped
    pub = node.create_publisher(kind, args.topic, 10)
    keyboard = Keyboard(speed=args.speed, turn=args.turn)
    period = 1.0 / args.repeat_rate if args.repeat_rate else None

    def send(command: tuple[float, float, float, float]) -> None:
        msg = kind()
        twist = msg if args.unstamped else msg.twist
        if not args.unstamped:
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = args.frame_id
        twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z = command
        pub.publish(msg)

    def say(line: str) -> None:          # between keys: the terminal is not raw then
        print(line, flush=True)

    say(BANNER)
    say(f'publishing {"geometry_msgs/Twist" if args.unstamped else "geometry_msgs/TwistStamped"}'
        f' on {node.resolve_topic_name(args.topic)}')
    say(keyboard.speeds())
    command = (0.0, 0.0, 0.0, 0.0)
    try:
        while True:
            key = read_key(fd, period)
            if key is None:              # --repeat-rate: no key within the period
                send(command)
                continue
            if key == '':                # end of input: as Ctrl-C
                key = CTRL_C
            command, said = keyboard.key(key)
            for line in said:
                say(line)
            send(command)
            if keyboard.quit:
                break
    except KeyboardInterrupt:
        pass
    finally:
        send((0.0, 0.0, 0.0, 0.0))
        wait_until_acked((pub,))         # the stop reaches the base before the writer goes
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
