"""A set-point the drive cannot reach is said on /diagnostics: speed_command 1600 (1600 rpm
typed as rad/s) over DDS to a real-time composed drive gives level warn with the reason and the
speed it saturates at; a reachable set-point gives ok again."""

from __future__ import annotations

import re

from node_harness import COMPOSED, Listener, Output, Processes

UNREACHABLE = re.compile(r'^set-point 1600 rad/s unreachable: duty saturated at '
                         r'(\d+\.\d) rad/s$')


def test_unreachable_setpoint_warns_with_its_reason_and_a_reachable_one_clears_it(ros):  # noqa: F811
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64
    listener = Listener('unreachable_setpoint')
    try:
        diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics', 1000)
        command = listener.node.create_publisher(Float64, 'speed_command', 10)

        def commutator_statuses():
            return [s for array in list(diagnostics) for s in array.status
                    if s.hardware_id == 'bldc_commutator']

        def last_is(level: bytes, pattern: re.Pattern | str):
            statuses = commutator_statuses()
            if not statuses:
                return None
            last = statuses[-1]
            if last.level != level:
                return None
            return re.search(pattern, last.message) and last

        with Processes() as procs:
            child = procs.start(COMPOSED + ['--ros-args', '-p', 'mode:=realtime',
                                            '-p', 'speed_setpoint:=150.0',
                                            '-p', 'diagnostics_period:=0.2'])
            out = Output(child)
            listener.wait(lambda: last_is(b'\x00', '^running$'), timeout=60,
                          what='the commutator running, level ok')
            listener.wait(lambda: command.get_subscription_count() > 0, timeout=30,
                          what='the commutator subscribed to speed_command')
            command.publish(Float64(data=1600.0))
            listener.wait(lambda: last_is(b'\x01', UNREACHABLE), timeout=60,
                          what='level warn: set-point 1600 rad/s unreachable')
            warned = last_is(b'\x01', UNREACHABLE)
            values = {kv.key: kv.value for kv in warned.values}
            speed = float(UNREACHABLE.match(warned.message).group(1))
            # The speed said is the estimate the status reports, at the 6-Hall ceiling of
            # the default motor at its rated load (176.5 rad/s once settled).
            assert speed == round(float(values['omega_m_estimate [rad/s]']), 1)
            assert 170.0 < speed < 178.0, warned.message
            assert values['unreachable'] == 'duty saturated'
            assert float(values['duty']) == 1.0
            assert float(values['set-point [rad/s]']) == 1600.0
            command.publish(Float64(data=150.0))
            listener.wait(lambda: last_is(b'\x00', '^running$'), timeout=60,
                          what='level ok again at a reachable set-point')
            ok = last_is(b'\x00', '^running$')
            assert {kv.key: kv.value for kv in ok.values}['unreachable'] == 'none'
            assert procs.stop(child) == 0, out.text()
        text = out.text()
        assert 'set-point 1600 rad/s unreachable: duty saturated at' in text
        assert 'follows its set-point again at' in text
    finally:
        listener.close()
