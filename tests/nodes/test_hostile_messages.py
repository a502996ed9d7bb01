"""Hostile single messages and absurd commands against a running lock-step drive (real plant
and commutator processes): each is refused with a warning that names what was wrong, neither
node ends, no run is reset, and the run goes on."""

from __future__ import annotations

import math

import pytest
from node_harness import COMMUTATOR, PLANT, Listener, Output, Processes, use_isolated_ros_domain

from bldc_commutator_pkg.interface import cdr
from bldc_commutator_pkg.interface.wire import GATES_TYPE, HALL_TYPE, encode_stop

SPEED = 150.0


@pytest.fixture(scope='module')
def drive():
    """A lock-step drive at 150 rad/s running until stopped, and a listener beside it."""
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    listener = Listener('hostile')
    from diagnostic_msgs.msg import DiagnosticArray
    diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics')
    with Processes() as procs:
        commutator = procs.start(COMMUTATOR + ['--ros-args', '-p', f'speed_setpoint:={SPEED}',
                                               '-p', 'diagnostics_period:=0.2'])
        plant = procs.start(PLANT + ['--ros-args', '-p', 'watchdog_timeout:=30.0'])
        outputs = {'commutator': Output(commutator), 'plant': Output(plant)}
        outputs['plant'].wait_for('lockstep run', timeout=90)
        yield {'listener': listener, 'procs': {'commutator': commutator, 'plant': plant},
               'out': outputs, 'diagnostics': diagnostics}
    listener.close()
    rclpy.try_shutdown()


def status(drive, hardware_id: str) -> dict[str, str]:
    for msg in reversed(drive['diagnostics']):
        for s in msg.status:
            if s.hardware_id == hardware_id:
                return {**{kv.key: kv.value for kv in s.values}, 'message': s.message}
    return {}


def stops(drive) -> int:
    return int(status(drive, 'bldc_plant').get('stops', '0'))


def still_running(drive) -> None:
    """Both nodes alive and the run going on: more stops than a moment ago."""
    listener = drive['listener']
    before = stops(drive)
    listener.wait(lambda: stops(drive) > before + 10, timeout=30, what='the run going on')
    for name, child in drive['procs'].items():
        assert child.poll() is None, f'{name} ended:\n{drive["out"][name].text()}'
    assert status(drive, 'bldc_plant')['state'] == 'running'


def publisher(drive, msg_type, topic: str):
    # Reliable and deep enough for every burst below: a keep-last 10 writer overwrote
    # unacknowledged messages of a 12-message burst on a loaded machine.
    pub = drive['listener'].node.create_publisher(msg_type, topic, 100)
    drive['listener'].wait(lambda: pub.get_subscription_count() > 0, timeout=20,
                           what=f'a reader of {topic}')
    return pub


def hall(**fields) -> bytes:
    return cdr.encode(HALL_TYPE, {'header': {'stamp': {'nanosec': 1000}}, 'hall_count': 6,
                                  'hall_code': 0b101001, 'seq': 7, **fields})


def test_bad_hall_messages_are_refused_by_name_and_counted(drive):
    from bldc_interfaces.msg import HallStop
    pub = publisher(drive, HallStop, 'hall')
    pub.publish(encode_stop(10**12, 0b101001, 10**6, 6))   # a stamp far ahead: refused too
    drive['out']['commutator'].wait_for('s after the last one', timeout=20)
    cases = [hall(hall_code=99), hall(hall_code=64), hall(ia=math.nan), hall(ib=math.inf),
             hall(seq=2 ** 64 - 1), hall(state_version=-3),
             hall(header={'stamp': {'sec': -5}}),
             hall(current_ticks=[{'duties': (math.nan,) * 6}]),
             hall(predicted_stops=[{'hall_code': 200}]),
             hall()[:30], b'\x00\x01\x00\x00' + b'\xff' * 20]
    for raw in cases:
        pub.publish(raw)
    drive['listener'].wait(lambda: int(status(drive, 'bldc_commutator').get(
        'bad_messages', '0')) >= len(cases) + 1, timeout=30, what='every bad message counted')
    still_running(drive)


def test_bad_gates_messages_are_refused_and_counted(drive):
    from bldc_interfaces.msg import GateCommand

    def gates(**fields) -> bytes:
        return cdr.encode(GATES_TYPE, fields)
    pub = publisher(drive, GateCommand, 'gates')
    cases = [gates(duties=(math.nan,) * 6), gates(duties=(math.inf,) * 6),
             gates(duties=(-1.0,) * 6), gates(duties=(2.0,) * 6),
             gates(reply=True, wake_ns=-9), gates(reply=True, seq=2 ** 64 - 1),
             gates(reply=True, predictions=[{'duties': (math.nan,) * 6}]),
             gates(reply=True, predictions=[{'wake_ns': -5}]),
             gates(reply=True, delegation=[{'state_version': -1}]),
             gates(reply=True, header={'stamp': {'sec': -1}}),
             gates()[:20], b'\x00\x01\x00\x00' + b'\x7f' * 64]
    for raw in cases:
        pub.publish(raw)
    listener = drive['listener']
    listener.wait(lambda: int(status(drive, 'bldc_plant').get('bad_gates', '0')) >= len(cases)
                  - 1, timeout=30, what='the plant counting the bad gates')
    still_running(drive)
    assert 'gates message refused' in drive['out']['plant'].text()


def test_absurd_commands_are_refused_by_the_parameters_ranges(drive):
    from std_msgs.msg import Float64
    load = publisher(drive, Float64, 'load_torque')
    speed = publisher(drive, Float64, 'speed_command')
    for value in (1e300, -1e300, math.nan):
        load.publish(Float64(data=value))
        speed.publish(Float64(data=value))
    drive['out']['plant'].wait_for(r"load_torque refused.*'load_torque'.*\[-1000, 1000\]",
                                   timeout=20)
    drive['out']['commutator'].wait_for(r"speed_command .*refused.*'speed_setpoint'", timeout=20)
    still_running(drive)
    assert status(drive, 'bldc_commutator')['set-point [rad/s]'] == f'{SPEED:g}'


def test_a_stale_stop_is_refused_and_does_not_reset_the_commutator(drive):
    from std_msgs.msg import Float64

    from bldc_interfaces.msg import HallStop
    speed = publisher(drive, Float64, 'speed_command')
    speed.publish(Float64(data=120.0))
    listener = drive['listener']
    listener.wait(lambda: status(drive, 'bldc_commutator').get('set-point [rad/s]') == '120',
                  timeout=30, what='the new set-point')
    pub = publisher(drive, HallStop, 'hall')
    pub.publish(encode_stop(1000, 0b101001, 5, 6))                 # in the past, seq 5
    drive['out']['commutator'].wait_for('before the last one', timeout=20)
    still_running(drive)
    values = status(drive, 'bldc_commutator')
    assert values['set-point [rad/s]'] == '120' and int(values['stale_stops']) >= 1
    assert values['new_runs'] == '0'
