"""Real-time mode, plain gate commands from any publisher, and two drives side by side."""

from __future__ import annotations

import math
import re
import time

import pytest
from node_harness import COMMUTATOR, LAUNCH, PLANT, Listener, Output, Processes


@pytest.fixture
def listener(ros):  # noqa: F811
    node = Listener('rt_listener')
    yield node
    node.close()


def _values(diagnostics, suffix: str) -> dict[str, str]:
    for array_msg in reversed(diagnostics):
        for status in array_msg.status:
            if status.name.endswith(suffix):
                return {kv.key: kv.value for kv in status.values}
    return {}


def test_realtime_mode_paces_to_the_wall_clock_and_reports_latency(listener):
    from diagnostic_msgs.msg import DiagnosticArray

    from bldc_interfaces.msg import Telemetry
    diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics')
    listener.subscribe(Telemetry, '/rt/telemetry')     # the plant waits for it
    with Processes() as procs:
        procs.start(COMMUTATOR + ['--ros-args', '-p', 'speed_setpoint:=100.0',
                                  '-r', '__ns:=/rt'])
        plant = procs.start(PLANT + ['--ros-args', '-p', 'mode:=realtime',
                                     '-p', 'duration:=1.5', '-p', 'telemetry_readers:=1',
                                     '-r', '__ns:=/rt'])
        out = Output(plant)
        assert plant.wait(timeout=60) == 0, out.text()
    line = out.wait_for('finished')
    wall = float(re.search(r'in ([\d.]+) s wall', line).group(1))
    assert wall >= 1.45, line        # paced: never ahead of the wall clock (load makes it later)
    listener.wait(lambda: _values(diagnostics, '/rt/bldc_plant: plant').get('state') ==
                  'finished', timeout=10,
                  what='the final plant diagnostics')
    values = _values(diagnostics, '/rt/bldc_plant: plant')
    assert int(values['latency_count']) > 100
    median, p99 = float(values['latency_median [us]']), float(values['latency_p99 [us]'])
    assert 0 < median <= p99 < math.inf      # how late is the machine's: only that it is said


def test_plain_six_duty_gates_from_any_publisher_drive_the_plant(listener):
    from bldc_interfaces.msg import GateCommand, PhaseCurrents
    currents = listener.subscribe(PhaseCurrents, '/plain/phase_currents')
    pub = listener.node.create_publisher(GateCommand, '/plain/gates', 10)
    with Processes() as procs:
        plant = procs.start(PLANT + ['--ros-args', '-p', 'mode:=realtime',
                                     '-p', 'hall_readers:=0', '-r', '__ns:=/plain'])
        out = Output(plant)
        out.wait_for('realtime run', timeout=60)
        listener.wait(lambda: pub.get_subscription_count() > 0, timeout=20, what='the plant')
        msg = GateCommand(duties=[1.0, 0.0, 0.0, 0.0, 0.0, 1.0])        # Q1 A+ and Q6 B-
        for _ in range(50):
            pub.publish(msg)
            if currents and currents[-1].ia > 1.0:
                break
            time.sleep(0.1)
        listener.wait(lambda: currents and currents[-1].ia > 1.0, timeout=10,
                      what='current from A to B')
        last = currents[-1]
        assert last.ia + last.ib + last.ic == pytest.approx(0.0, abs=1e-6)   # star point
        assert plant.poll() is None


def test_two_drives_side_by_side_under_two_namespaces():
    with Processes() as procs:
        launchers = {ns: procs.start(LAUNCH + ['--namespace', ns, '--duration', '0.1'])
                     for ns in ('left_wheel', 'right_wheel')}
        outputs = {ns: Output(child) for ns, child in launchers.items()}
        for ns, child in launchers.items():
            assert child.wait(timeout=90) == 0, outputs[ns].text()
    for ns, out in outputs.items():
        assert re.search(rf'\[plant\] .*\[{ns}\.bldc_plant\]: finished: 0.1 s sim', out.text()), \
            out.text()
