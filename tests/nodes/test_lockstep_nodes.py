"""The plant and commutator nodes in real processes on an isolated domain.

- lock-step over DDS gives the same telemetry in every run, equal number for number to the
  in-process run of the same lock-step logic, and the in-process loop's torque figures;
- a fresh commutator fed the recorded hall messages answers with the recorded gates;
- the watchdog turns the bridge off when the commutator dies, and the plant neither hangs nor
  spins; bad parameters are refused at start-up (one line, exit 2) and at run time.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from node_harness import (
    COMMUTATOR,
    COMPOSED,
    PLANT,
    Listener,
    Output,
    Processes,
    telemetry_table,
)

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_commutator_pkg.interface.lockstep import CommutatorSide
from bldc_commutator_pkg.interface.wire import TELEMETRY_COLUMNS, gates_of, stop_of
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process
from bldc_sim_pkg.cosim.closed_loop import ClosedLoop, torque_figures
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

DURATION = 0.12
SPEED = 167.55


@pytest.fixture
def listener(ros):
    node = Listener()
    yield node
    node.close()


def in_process(duration: float = DURATION) -> dict[str, np.ndarray]:
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=6, pole_pairs=params.pole_pairs),
                            SpeedLoopParams())
    commutator.set_speed(SPEED)
    lockstep = LockstepPlant(Plant(params, PlantOptions(hall_count=6)))
    run_in_process(lockstep, CommutatorSide(commutator), duration)
    samples = lockstep.plant.samples()
    return np.column_stack([samples[name] for name in TELEMETRY_COLUMNS]).astype(float)


def plant_run(procs: Processes, listener: Listener, topics: dict, tag: str,
              env: dict[str, str] | None = None) -> None:
    for box in topics.values():
        box.clear()
    plant = procs.start(PLANT + ['--ros-args', '-p', f'duration:={DURATION}',
                                 '-p', 'hall_readers:=2', '-p', 'telemetry_readers:=1',
                                 '-r', f'__node:=plant_{tag}'], env=env)
    out = Output(plant)
    assert plant.wait(timeout=60) == 0, out.text()
    out.wait_for('finished')
    # The telemetry is reliable and sent before the plant exits; give the listener a moment.
    listener.wait(lambda: telemetry_table(topics['telemetry']).shape[0] and
                  telemetry_table(topics['telemetry'])[-1, 0] >= DURATION - 1e-4,
                  timeout=10, what='the last telemetry batch')


@pytest.fixture(scope='module')
def recorded(ros):
    """Two lock-step runs over DDS against one commutator process (restarted by sim time)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from bldc_interfaces.msg import GateCommand, HallStop, Telemetry
    listener = Listener('recorder')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)   # counted: volatile
    topics = {'telemetry': listener.subscribe(Telemetry, 'telemetry', qos),
              'hall': listener.subscribe(HallStop, 'hall', 1000),
              'gates': listener.subscribe(GateCommand, 'gates', 1000)}
    runs = []
    with Processes() as procs:
        commutator = procs.start(COMMUTATOR + ['--ros-args', '-p', f'speed_setpoint:={SPEED}'])
        # The plant waits for its hall readers only: a gates reader the commutator has not
        # matched yet would miss the first replies (a loaded machine discovers slowly).
        listener.wait(lambda: listener.node.count_publishers('gates') > 0, timeout=60,
                      what="the commutator's gates")
        time.sleep(1.0)
        for tag in ('a', 'b'):
            plant_run(procs, listener, topics, tag)
            runs.append({k: list(v) for k, v in topics.items()})
        assert commutator.poll() is None
        assert Processes.stop(commutator) == 0
    listener.close()
    return runs


def test_lockstep_over_dds_is_repeatable_and_equals_in_process(recorded):
    first, second = (telemetry_table(run['telemetry']) for run in recorded)
    expected = in_process()
    assert first.shape == expected.shape and first.shape[0] > 0.9 * DURATION * 20e3
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, expected)
    # The in-process loop (exact float times, no ns rounding) gives the same figures, to the
    # ns quantisation of stop and wake times (1e-8 relative in this start-up transient).
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=6, pole_pairs=params.pole_pairs),
                            SpeedLoopParams())
    commutator.set_speed(SPEED)
    loop = ClosedLoop(params, commutator)
    loop.run_until(DURATION)
    ref = torque_figures(loop.plant.samples(), DURATION / 2)
    got = torque_figures({name: first[:, j] for j, name in enumerate(TELEMETRY_COLUMNS)},
                         DURATION / 2)
    assert got['mean'] == pytest.approx(ref['mean'], rel=1e-7)
    assert got['omega_mean'] == pytest.approx(ref['omega_mean'], rel=1e-7)
    assert got['ripple_pp'] == pytest.approx(ref['ripple_pp'], rel=1e-4)


def test_replayed_hall_messages_give_the_recorded_gates(recorded, listener):
    from bldc_interfaces.msg import GateCommand, HallStop
    hall = recorded[0]['hall']
    answers = {}
    for msg in recorded[0]['gates']:
        got = gates_of(msg)
        answers.setdefault(got.seq, (got.duties, got.wake, got.stamp_ns))
    hall = hall[:200]
    gates = listener.subscribe(GateCommand, 'gates', 1000)
    pub = listener.node.create_publisher(HallStop, 'hall', 1000)
    with Processes() as procs:
        child = procs.start(COMMUTATOR + ['--ros-args', '-p', f'speed_setpoint:={SPEED}'])
        listener.wait(lambda: pub.get_subscription_count() > 0 and
                      listener.node.count_publishers('gates') > 0, timeout=30,
                      what='the commutator')
        time.sleep(0.3)
        # Each message is a stop the plant waited for, with the stops predictions answered
        # before it: each gets its answer, and those it carries none.
        assert any(stop_of(msg).predicted for msg in hall)
        for n, msg in enumerate(hall, 1):
            pub.publish(msg)
            listener.wait(lambda n=n: len(gates) >= n, timeout=10, what=f'answer {n}')
        time.sleep(0.3)
        assert child.poll() is None
    assert len(gates) == len(hall)
    last = stop_of(hall[-1]).seq
    assert {seq for seq in answers if seq <= last} == {
        stop_of(m).seq for m in hall}                         # as recorded: the same stops
    for msg_in, msg_out in zip(hall, gates, strict=True):
        seq = stop_of(msg_in).seq
        got = gates_of(msg_out)
        duties, got_seq, wake, stamp = got.duties, got.seq, got.wake, got.stamp_ns
        assert got_seq == seq
        assert (duties, wake, stamp) == answers[seq]


def test_watchdog_turns_the_bridge_off_without_hanging_or_spinning(listener):
    from diagnostic_msgs.msg import DiagnosticArray
    diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics')
    with Processes() as procs:
        commutator = procs.start(COMMUTATOR + ['--ros-args', '-p', f'speed_setpoint:={SPEED}',
                                               '-r', '__node:=wd_commutator'])
        plant = procs.start(PLANT + ['--ros-args', '-p', 'watchdog_timeout:=0.5',
                                     '-r', '__node:=wd_plant'])
        out = Output(plant)
        out.wait_for('lockstep run', timeout=60)
        time.sleep(0.5)
        commutator.kill()
        line = out.wait_for('watchdog', timeout=20)
        assert 'bridge off' in line
        listener.wait(lambda: any(s.level == s.ERROR and 'watchdog' in s.message
                                  for d in diagnostics for s in d.status), timeout=10,
                      what='the watchdog fault on /diagnostics')
        ticks = _cpu_ticks(plant.pid)
        time.sleep(1.0)
        assert _cpu_ticks(plant.pid) - ticks < 30      # < 0.3 s CPU in 1 s: idle, no spinning
        assert plant.poll() is None                     # still up, reporting
        assert Processes.stop(plant, grace=10) == 1     # stops on Ctrl-C, reports the failure


def _cpu_ticks(pid: int) -> int:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])


@pytest.mark.parametrize(('argv', 'words'), [
    (PLANT + ['--ros-args', '-p', 'resistance:=-1.0'], ['resistance', 'ohm', '> 0']),
    (PLANT + ['--ros-args', '-p', 'hall_count:=4'], ['hall_count', '3, 6']),
    (COMMUTATOR + ['--ros-args', '-p', 'kp:=20.0'], ['kp', '[0, 10]']),
    (COMMUTATOR + ['--ros-args', '-p', 'pwm_scheme:=bogus'], ['pwm_scheme', 'h_pwm_l_on']),
])
def test_bad_start_up_parameter_is_one_line_and_exit_2(argv, words):
    with Processes() as procs:
        child = procs.start(argv)
        out = Output(child)
        assert child.wait(timeout=60) == 2
        text = out.text().strip()
    assert 'Traceback' not in text and len(text.splitlines()) == 1, text
    for word in words:
        assert word in text


def test_bad_run_time_parameter_is_refused_and_the_node_keeps_running(listener):
    from rclpy.parameter_client import AsyncParameterClient
    with Processes() as procs:
        child = procs.start(COMMUTATOR + ['--ros-args', '-r', '__node:=param_commutator'])
        client = AsyncParameterClient(listener.node, 'param_commutator')
        assert client.wait_for_services(timeout_sec=60)

        def set_one(name, value):
            return listener.set_parameter(client, name, value)

        bad = set_one('kp', 20.0)
        assert not bad.successful and 'kp' in bad.reason and '10' in bad.reason   # the range
        live = set_one('chatter_edges', 5)           # a fault rule: live (Commutator.retune)
        assert live.successful, live.reason
        fixed = set_one('hall_count', 3)
        assert not fixed.successful and 'read-only' in fixed.reason.lower()
        good = set_one('kp', 3e-3)
        assert good.successful
        future = client.get_parameters(['kp'])
        listener.wait(future.done, timeout=10, what='get kp')
        assert future.result().values[0].double_value == 3e-3
        assert child.poll() is None


def test_motor_file_and_a_ros_params_file_are_accepted(tmp_path):
    from bldc_sim_pkg.plant.params import default_motor_path
    params = tmp_path / 'plant.yaml'
    params.write_text('/**:\n  ros__parameters:\n    mode: realtime\n    duration: 0.02\n'
                      '    hall_readers: 0\n'
                      f'    motor_file: {default_motor_path()}\n    resistance: 0.25\n')
    with Processes() as procs:
        child = procs.start(PLANT + ['--ros-args', '--params-file', str(params)])
        out = Output(child)
        assert child.wait(timeout=60) == 0, out.text()
    assert 'finished: 0.02 s sim' in out.text()


def test_a_missing_motor_file_is_one_line_and_exit_2():
    with Processes() as procs:
        child = procs.start(PLANT + ['--ros-args', '-p', 'motor_file:=/nonexistent.yaml'])
        out = Output(child)
        assert child.wait(timeout=60) == 2
    text = out.text().strip()
    assert len(text.splitlines()) == 1 and '/nonexistent.yaml' in text, text


def test_composed_lockstep_gives_the_same_telemetry(listener):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from bldc_interfaces.msg import Telemetry
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)   # counted: volatile
    telemetry = listener.subscribe(Telemetry, '/composed/telemetry', qos)
    with Processes() as procs:
        child = procs.start(COMPOSED + ['--ros-args', '-p', f'duration:={DURATION}',
                                        '-p', f'speed_setpoint:={SPEED}',
                                        '-p', 'telemetry_readers:=1', '-r', '__ns:=/composed'])
        out = Output(child)
        assert child.wait(timeout=60) == 0, out.text()
    listener.wait(lambda: telemetry and telemetry_table(telemetry)[-1, 0] >= DURATION - 1e-4,
                  timeout=10, what='the last telemetry batch')
    np.testing.assert_array_equal(telemetry_table(telemetry), in_process())
