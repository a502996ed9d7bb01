"""bldc_launch and bldc_topic in real processes: children stopped by PID, one-line errors."""

from __future__ import annotations

import os
import re
import signal
import time

import pytest
from node_harness import COMPOSED, LAUNCH, TOPIC, Output, Processes


def _pids(out: Output, count: int) -> dict[str, int]:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        found = dict(re.findall(r'\[launch\] started (\w+) \(pid (\d+)\)', '\n'.join(out.lines)))
        if len(found) >= count:
            return {k: int(v) for k, v in found.items()}
        time.sleep(0.05)
    raise AssertionError(out.text())


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f'/proc/{pid}/stat') as f:          # a zombie not yet reaped counts as gone
        return f.read().rsplit(')', 1)[1].split()[0] == 'Z'


def test_launcher_stops_every_child_on_sigint():
    with Processes() as procs:
        # A grace above the nodes' wait at the end for their readers' acknowledgements (4 s,
        # FINISH_ACK_S): with 3 s a loaded machine had the plant terminated mid-wait.
        launcher = procs.start(LAUNCH + ['--namespace', 'left_wheel', '--grace', '10'])
        out = Output(launcher)
        pids = _pids(out, 2)
        out.wait_for(r'\[plant\] .*lockstep run', timeout=60)
        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(timeout=30) == 0, out.text()
    assert '[launch] stopped by SIGINT; every child stopped' in out.text()
    assert all(_gone(pid) for pid in pids.values())


def test_launcher_stops_the_others_and_fails_when_a_child_dies():
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ['--namespace', 'right_wheel', '--grace', '3'])
        out = Output(launcher)
        pids = _pids(out, 2)
        out.wait_for(r'\[plant\] .*lockstep run', timeout=60)
        os.kill(pids['commutator'], signal.SIGKILL)
        assert launcher.wait(timeout=30) != 0
    assert '[launch] commutator exited with code -9 (SIGKILL): ' in out.text()
    assert all(_gone(pid) for pid in pids.values())


def test_a_plant_at_a_fault_ends_the_run_saying_why(tmp_path):
    # Regression: the faulted plant idled with the bridge off and the launcher waited for ever
    # (bldc_demo --load 1000 hung); now the plant ends its process (exit_on_fault, set by the
    # launcher) and the launcher names it, its exit code and its error, and stops the others.
    config = tmp_path / 'overload.yaml'
    config.write_text('plant: {load_torque: 1000.0, duration: 0.6}\n')
    with Processes() as procs:
        launcher = procs.start(LAUNCH + [str(config), '-o', str(tmp_path / 'bag')])
        out = Output(launcher)
        pids = _pids(out, 3)
        assert launcher.wait(timeout=120) == 1, out.text()
    assert re.search(r'\[launch\] plant exited with code 1: over-speed at t=.* bridge off; '
                     r'stopped the others$', out.text(), re.M), out.text()
    assert all(_gone(pid) for pid in pids.values())
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()     # the recorder, stopped last


def test_a_node_that_refuses_its_config_ends_the_run_saying_why(tmp_path):
    config = tmp_path / 'absurd.yaml'
    config.write_text('commutator: {speed_setpoint: 1.0e9}\n')
    with Processes() as procs:
        launcher = procs.start(LAUNCH + [str(config)])
        out = Output(launcher)
        pids = _pids(out, 2)
        assert launcher.wait(timeout=120) == 2, out.text()
    line = out.wait_for(r'^\[launch\] commutator exited with code 2: .*stopped the others$')
    assert "parameter 'speed_setpoint' [rad/s] must be in [-10000, 10000]" in line, line
    assert all(_gone(pid) for pid in pids.values())


def test_launcher_composed_run_to_the_end():
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ['--composed', '--duration', '0.05'])
        out = Output(launcher)
        assert launcher.wait(timeout=60) == 0, out.text()
    assert re.search(r'\[composed\] .*finished: 0.05 s sim', out.text())


def test_launcher_real_time_composed_is_paced_and_says_its_lag():
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ['--composed', '--mode', 'realtime', '--duration', '0.2'])
        out = Output(launcher)
        assert launcher.wait(timeout=60) == 0, out.text()
    assert '[composed]' in out.text() and 'realtime run, 6 Halls' in out.text(), out.text()
    assert re.search(r'finished: 0.2 s sim in .* paced to the wall clock: lag median', out.text())


@pytest.mark.parametrize('argv', [
    LAUNCH + ['/nonexistent/config.yaml'],
    LAUNCH + ['--duration', '-1'],
    LAUNCH + ['--duration', 'nan'],
    LAUNCH + ['--duration', 'inf'],
    LAUNCH + ['--duration', '1e300'],
    LAUNCH + ['--duration', 'soon'],
    LAUNCH + ['--grace', '0'],
    LAUNCH + ['--grace', '-1'],
    LAUNCH + ['--grace', '1e9'],
    LAUNCH + ['--grace', 'nan'],
    LAUNCH + ['--grace', 'inf'],
    LAUNCH + ['--grace', 'later'],
    LAUNCH + ['-o', '/tmp'],                          # exists: a bag is never overwritten
    LAUNCH + ['--composed', '-o', '/tmp'],
    COMPOSED + ['--ros-args', '-p', 'storage.uri:=/tmp'],
    COMPOSED + ['--ros-args', '-p', 'storage.uri:=/nonexistent/bag'],
    LAUNCH + ['--record', '--output'],
    LAUNCH + ['--bogus'],
    LAUNCH + ['--mode', 'fast'],
    TOPIC + ['echo'],
    TOPIC + ['hz', '/x', '--window', '0'],
    TOPIC + ['frobnicate'],
])
def test_user_mistakes_are_one_line_and_exit_2(argv):
    with Processes() as procs:
        child = procs.start(argv)
        out = Output(child)
        code = child.wait(timeout=60)
        text = out.text().strip()
    assert code == 2, text
    assert 'Traceback' not in text
    assert len(text.splitlines()) == 1, text


@pytest.mark.parametrize('composed', [True, False])
def test_launcher_output_records_the_run_whole(tmp_path, composed, capsys):
    """Two processes: the plant waits for the recorder (over DDS) on its telemetry and its
    stops; composed: the run is recorded from inside its process. Either way the bag holds
    the run from stop 0, every stop and every reply, and replays identical."""
    from bldc_sim_pkg.bag import open_bag
    from bldc_sim_pkg.cli.bag import main as bag_main
    bag = tmp_path / 'run'
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ['--composed'] * composed
                               + ['--duration', '0.05', '-o', str(bag)])
        out = Output(launcher)
        assert launcher.wait(timeout=120) == 0, out.text()
    recorder = r'\[composed\] wrote \d+ messages .*\(recorded in process\)' if composed \
        else r'\[record\] .*wrote \d+ messages'
    assert re.search(recorder, out.text()), out.text()
    assert ('started record' in out.text()) != composed, out.text()
    sent = int(re.search(r'finished: .* (\d+) stops', out.text()).group(1))
    info = open_bag(bag).info()
    assert info.complete and info.lossless, out.text()
    assert {'/telemetry', '/diagnostics', '/hall', '/gates'} <= set(info.topics)
    # Every stop: those the plant waited for, each with the stops predictions answered.
    from bldc_commutator_pkg.interface.wire import decode_stop
    recorded = [decode_stop(m.data) for m in open_bag(bag).messages(['/hall'])]
    assert info.counts['/telemetry'] > 0
    assert sum(1 + len(stop.predicted) for stop in recorded) == sent
    assert info.counts['/gates'] == len(recorded)       # a reply to every stop waited for
    if composed:                        # no predictions
        assert len(recorded) == sent
    capsys.readouterr()
    assert bag_main(['replay', str(bag)]) == 0
    assert f'identical: {sent} of {sent} stops' in capsys.readouterr().out


@pytest.mark.parametrize('argv', [LAUNCH, TOPIC, TOPIC + ['list'], TOPIC + ['echo'],
                                  TOPIC + ['hz']])
def test_every_command_has_help(argv):
    with Processes() as procs:
        child = procs.start(argv + ['--help'])
        out = Output(child)
        assert child.wait(timeout=60) == 0
    assert 'usage:' in out.text()


def test_topic_list_echo_and_hz_against_a_running_plant():
    from node_harness import PLANT
    with Processes() as procs:
        plant = procs.start(PLANT + ['--ros-args', '-p', 'mode:=realtime',
                                     '-p', 'hall_readers:=0', '-r', '__ns:=/tt'])
        Output(plant).wait_for('realtime run', timeout=60)
        runs = {}
        for name, argv in (('list', ['list', '--wait', '20', '--expect', '/tt/hall',
                                     '--expect', 'telemetry', '--ros-args', '-r', '__ns:=/tt']),
                           ('echo', ['echo', '/tt/joint_states', '--count', '2']),
                           ('hz', ['hz', 'clock', '--duration', '2.5', '--ros-args', '-r',
                                   '__ns:=/'])):
            child = procs.start(TOPIC + argv)
            out = Output(child)
            assert child.wait(timeout=60) == 0, out.text()
            runs[name] = out.text()
    assert '/tt/hall [bldc_interfaces/msg/HallStop]' in runs['list']
    assert '/tt/telemetry [bldc_interfaces/msg/Telemetry]' in runs['list']
    assert runs['echo'].count('---') == 2 and "name: ['rotor']" in runs['echo']
    rate = float(re.search(r'average rate ([\d.e+]+) Hz', runs['hz']).group(1))
    # /clock every 5 ms of sim time, paced at 1x: at most 200 Hz (a loaded machine only lowers
    # it), and a rate is measured at all.
    assert 0 < rate < 400


def test_the_commutator_decides_whether_the_plant_runs_its_current_loop(tmp_path):
    # The plant always offers to run the current loop; the commutator's current_loop_in_plant
    # (declared there only) takes the offer or not.
    lines = {}
    for in_plant in (True, False):
        config = tmp_path / f'torque_{in_plant}.yaml'
        config.write_text(
            'plant: {hall_count: 3, load_mode: fixed_speed, fixed_speed: 100.0}\n'
            'commutator: {hall_count: 3, control_mode: torque, torque_setpoint: 2.0, '
            f'current_loop_in_plant: {str(in_plant).lower()}}}\n')
        with Processes() as procs:
            launcher = procs.start(LAUNCH + [str(config), '--composed', '--duration', '0.02'])
            out = Output(launcher)
            assert launcher.wait(timeout=60) == 0, out.text()
        lines[in_plant] = out.text()
    assert 'current-loop ticks run here on the shadow' in lines[True]
    assert 'current-loop ticks' not in lines[False]
    for text in lines.values():      # the commutator's summary of its current loop
        assert re.search(r'\[composed\] commutator_node: torque control, dc_link feedback: '
                         r'\d+ of \d+ commutations saturated', text), text


def test_a_key_the_launcher_does_not_know_is_named(tmp_path):
    from bldc_sim_pkg.cli import launch
    config = tmp_path / 'bad.yaml'
    config.write_text('current_loop_in_plant: true\n')
    with pytest.raises(launch.UsageError, match=r'unknown key\(s\) current_loop_in_plant'):
        launch.read_config(config)
