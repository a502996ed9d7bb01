"""A commutator of your own against the simulator's plant: plain rclpy, 3-Hall six-step table,
fixed duty. Run plant_node beside it; see docs/write-your-own-commutator.md.

    python six_step_commutator.py [--ros-args -p duty:=0.5]
"""

import sys

import rclpy
from bldc_interfaces.msg import GateCommand, HallStop
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

# Hall code HA HB HC -> (high switch, low switch), forward; switches Q1 A+, Q2 C-, Q3 B+,
# Q4 A-, Q5 C+, Q6 B- are indices 0..5.
SIX_STEP = {0b101: (0, 5), 0b100: (0, 1), 0b110: (2, 1),
            0b010: (2, 3), 0b011: (4, 3), 0b001: (4, 5)}


def duties_for(hall_code: int, hall_count: int, duty: float) -> list[float]:
    """H-PWM-L-ON: the high switch chops at `duty`, the low one is on; an invalid code
    (000, 111) turns every switch off."""
    code = hall_code >> 3 if hall_count == 6 else hall_code   # HA HB HC of six sensors
    duties = [0.0] * 6
    if code in SIX_STEP:
        high, low = SIX_STEP[code]
        duties[high], duties[low] = duty, 1.0
    return duties


class SixStepCommutator(Node):
    def __init__(self):
        super().__init__('six_step_commutator')
        self.duty = self.declare_parameter('duty', 0.5).value
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.gates = self.create_publisher(GateCommand, 'gates', qos)
        self.create_subscription(HallStop, 'hall', self.on_stop, qos)

    def on_stop(self, stop: HallStop):
        reply = GateCommand()
        reply.header.stamp = stop.header.stamp       # the stop this answers
        reply.reply = True
        reply.seq = stop.seq
        reply.duties = duties_for(stop.hall_code, stop.hall_count, self.duty)
        reply.wake_ns = GateCommand.NO_WAKE           # ask me again at the next Hall edge
        self.gates.publish(reply)


def main(args=None):
    rclpy.init(args=args)
    node = SixStepCommutator()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):     # Ctrl-C
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
