"""Recording from inside the drive's process (bldc_launch --composed -o DIR): lossless by
construction. A real-time composed run of 10 s with one busy process per core beside it
(tests/cpu_hog.py) is recorded whole: every stop the plant counts, every reply, every telemetry
sample (duration x 20 kHz + 1), each publisher's sequence numbers without a gap; and
bldc_bag info, check and replay say so."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from node_harness import LAUNCH, Output, Processes, use_isolated_ros_domain  # noqa: E402

pytestmark = pytest.mark.ros        # every test starts processes

CPU_HOG = [sys.executable, str(Path(__file__).resolve().parents[1] / 'cpu_hog.py'), '--']
BAG = [sys.executable, '-m', 'bldc_sim_pkg.cli.bag']
DURATION = 10.0            # s of sim time, paced to the wall clock
SAMPLE_RATE = 20e3         # Hz, the plant's telemetry samples (default sample_rate_hz)


def bag_tool(*args: str) -> tuple[int, str]:
    done = subprocess.run(BAG + list(args), capture_output=True, text=True, timeout=600,
                          check=False)
    return done.returncode, done.stdout + done.stderr


def test_realtime_composed_recorded_in_process_under_load_holds_every_message(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from bldc_commutator_pkg.interface.wire import decode_gates, decode_stop, decode_telemetry
    from bldc_sim_pkg.analysis.bag_source import last_statuses
    from bldc_sim_pkg.bag import open_bag
    use_isolated_ros_domain()
    bag_dir = tmp_path / 'run'
    with Processes() as procs:
        child = procs.start(CPU_HOG + LAUNCH + ['--composed', '--mode', 'realtime',
                                                '--duration', f'{DURATION:g}', '-o',
                                                str(bag_dir)])
        out = Output(child)
        assert child.wait(timeout=600) == 0, out.text()
    text = out.text()
    finished = re.search(r'finished: .*?, (\d+) stops, (\d+) round trips.*', text)
    assert finished, text
    stops_sent = int(finished.group(1))
    assert f'to {bag_dir} (recorded in process)' in text, text

    bag = open_bag(bag_dir)
    seqs: dict[str, list[int]] = {}
    stop_seqs, reply_seqs, times = [], [], []
    for msg in bag.messages():
        publisher = msg.topic
        if msg.topic == '/diagnostics':         # two publishers: numbered apart
            array = deserialize_message(msg.data, DiagnosticArray)
            publisher += ' ' + array.status[0].hardware_id
        seqs.setdefault(publisher, []).append(msg.sequence)
        if msg.topic == '/hall':
            stop = decode_stop(msg.data)
            stop_seqs += [p[0] for p in stop.predicted] + [stop.seq]
        elif msg.topic == '/gates':
            reply_seqs.append(decode_gates(msg.data).seq)
        elif msg.topic == '/telemetry':
            columns, rows = decode_telemetry(msg.data)
            times.append(rows[:, columns.index('t')])
    # Every stop the plant sent, each answered, in order.
    assert stop_seqs == list(range(stops_sent)), (len(stop_seqs), stops_sent)
    assert reply_seqs == list(range(stops_sent)), (len(reply_seqs), stops_sent)
    # The plant's own count, in its last status (recorded too: the plant said it last).
    plant = last_statuses(bag, None, str(bag_dir))['bldc_plant']
    assert plant['state'] == 'finished' and int(plant['stops']) == stops_sent, plant
    # Every telemetry sample, 50 us apart from 0 to the end.
    t = np.concatenate(times)
    assert len(t) == round(DURATION * SAMPLE_RATE) + 1, len(t)
    np.testing.assert_allclose(np.diff(t), 1.0 / SAMPLE_RATE, rtol=0, atol=1e-9)
    # Each publisher's messages numbered 1, 2, ... without a gap.
    assert {'/diagnostics bldc_plant', '/diagnostics bldc_commutator'} <= set(seqs), set(seqs)
    for publisher, numbers in seqs.items():
        assert numbers == list(range(1, len(numbers) + 1)), publisher

    code, said = bag_tool('info', str(bag_dir))
    assert code == 0, said
    assert re.search(r'^Complete: +yes$', said, re.M), said
    assert re.search(r'^Lossless: +yes$', said, re.M), said
    code, said = bag_tool('check', str(bag_dir))
    assert code == 0 and said.strip().endswith(f'{bag_dir}: ok'), said
    code, said = bag_tool('replay', str(bag_dir))
    assert code == 0 and f'identical: {stops_sent} of {stops_sent} stops' in said, said
    print(f'{stops_sent} stops, {len(t)} telemetry samples recorded; {finished.group(0)}')
