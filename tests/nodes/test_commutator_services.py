"""The commutator node's services and VESC topics in a real process on an isolated domain; the
test is the plant: it sends hall messages over DDS and reads the gates answers."""

from __future__ import annotations

import json
import math

from node_harness import COMMUTATOR, Listener, Processes

from bldc_commutator_pkg.interface.wire import encode_stop, gates_of


class FakePlant:
    def __init__(self, listener: Listener):
        from bldc_interfaces.msg import GateCommand, HallStop
        self.listener = listener
        self.gates = listener.subscribe(GateCommand, 'gates')
        self.pub = listener.node.create_publisher(HallStop, 'hall', 100)
        self.seq = 0

    def stop(self, t: float, code: int) -> list[float]:
        """Send a stop at t [s] with `code`; the duties answered to it."""
        self.seq += 1
        seq = self.seq
        self.pub.publish(encode_stop(round(t * 1e9), code, seq, 3))
        found: list = []

        def answered():
            for msg in self.gates:
                got = gates_of(msg)
                if got.seq == seq:
                    found.append(list(got.duties))
                    return True
            return False
        self.listener.wait(answered, timeout=20, what=f'the answer to stop {seq}')
        return found[0]


def _call(listener: Listener, client, request):
    assert client.wait_for_service(timeout_sec=30)
    future = client.call_async(request)
    listener.wait(future.done, timeout=20, what='a service response')
    return future.result()


def test_reset_enable_and_vesc_topics(ros):
    from std_msgs.msg import Float64, String
    from std_srvs.srv import SetBool, Trigger
    listener = Listener('services_listener')
    try:
        with Processes() as procs:
            procs.start(COMMUTATOR + ['--ros-args', '-p', 'hall_count:=3', '-p',
                                      'chatter_edges:=2', '-p', 'vesc_topics:=true'])
            plant = FakePlant(listener)
            listener.wait(lambda: plant.pub.get_subscription_count() > 0, what='the commutator')
            node = listener.node
            duty_pub = node.create_publisher(Float64, 'commands/motor/duty_cycle', 10)
            erpm_pub = node.create_publisher(Float64, 'commands/motor/speed', 10)
            listener.wait(lambda: duty_pub.get_subscription_count() > 0
                          and erpm_pub.get_subscription_count() > 0, what='VESC subscribers')
            # VESC duty in [-1, 1]: 0.5 is taken, 1.5 refused (the duty stays 0.5).
            duty_pub.publish(Float64(data=0.5))
            t = [0.0]

            def next_stop(code: int) -> list[float]:
                t[0] += 1e-3
                return plant.stop(t[0], code)
            listener.wait(lambda: 0.5 in next_stop(0b110), what='duty 0.5 in the gates')
            duty_pub.publish(Float64(data=1.5))
            for _ in range(3):
                assert 0.5 in next_stop(0b110)
            # Hall rocking with a duty command: a latched wiring fault, gates off.
            for code in (0b100, 0b110, 0b100, 0b110, 0b100):
                next_stop(code)
            assert not any(next_stop(0b100))
            reset = _call(listener, node.create_client(Trigger, 'bldc_commutator/reset'),
                          Trigger.Request())
            assert reset.success and 'cleared' in reset.message, reset.message
            assert 0.5 in next_stop(0b100)
            # Enable false: all off; true: on again.
            enable = node.create_client(SetBool, 'bldc_commutator/enable')
            assert _call(listener, enable, SetBool.Request(data=False)).success
            assert not any(next_stop(0b100)) and not any(next_stop(0b101))
            assert _call(listener, enable, SetBool.Request(data=True)).success
            assert 0.5 in next_stop(0b101)
            # VESC speed in electrical RPM: the set-point in rad/s mechanical (4 pole pairs).
            descriptions = listener.subscribe(String, 'commutator_description')
            erpm_pub.publish(Float64(data=4000.0))
            want = 4000.0 * 2.0 * math.pi / 60.0 / 4

            def set_point():
                next_stop(0b101)
                return any(math.isclose(json.loads(m.data)['speed_setpoint'], want)
                           for m in descriptions)
            listener.wait(set_point, what='the VESC speed as set-point')
    finally:
        listener.close()
