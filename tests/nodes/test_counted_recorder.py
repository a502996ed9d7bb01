"""A recorder counted by the drive is kept its messages on both sides: bldc_launch -o DIR
counts it in the plant's hall_readers and the commutator's gates_readers, so the plant keeps
its last 1000 stops and the commutator its last 1000 replies for it. A recorder held off the
CPU for half a second (SIGSTOP, then SIGCONT) in the middle of a lock-step run loses no stop,
reply or telemetry batch. With the commutator keeping 100 (gates_readers 1, as before) the same
run lost 99 of 3774 replies, and none of the stops."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

from node_harness import LAUNCH, Output, Processes

STALL_S = 0.5             # s the recorder is held stopped: about 600 replies at rated speed


def recorded_run(tmp_path: Path, config: Path | None = None) -> tuple[Path, str]:
    bag = tmp_path / 'run'
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ([str(config)] if config else [])
                               + ['--duration', '3', '-o', str(bag)])
        out = Output(launcher)
        recorder = int(out.wait_for(r'started record \(pid (\d+)\)', 60).split('pid ')[1]
                       .rstrip(')'))
        out.wait_for(r'\[bldc_plant\]: lockstep run', 120)
        time.sleep(0.2)
        os.kill(recorder, signal.SIGSTOP)
        try:
            time.sleep(STALL_S)
        finally:
            os.kill(recorder, signal.SIGCONT)
        assert launcher.wait(timeout=180) == 0, out.text()
    return bag, out.text()


def test_a_stalled_counted_recorder_loses_no_reply(tmp_path, ros):  # noqa: F811
    from bldc_sim_pkg.bag import open_bag
    bag, text = recorded_run(tmp_path)
    info = open_bag(bag).info()
    sent = int(re.search(r'finished: .* (\d+) stops', text).group(1))
    assert info.complete, text
    loss = info.loss or {}
    # /clock, joint_states and phase_currents keep 10 and may lose some: no recorder needs
    # every one (docs/bags.md, loss).
    for topic in ('/gates', '/hall', '/telemetry'):
        assert loss[topic]['lost'] == 0, (topic, loss)
    assert info.counts['/gates'] == loss['/gates']['received'] > 0
    from bldc_commutator_pkg.interface.wire import decode_stop
    stops = [decode_stop(m.data) for m in open_bag(bag).messages(['/hall'])]
    # A stop re-sent after resend_period (a loaded machine) is recorded twice: count each once.
    seqs = {stop.seq for stop in stops} | {p[0] for stop in stops for p in stop.predicted}
    assert len(seqs) == sent
    assert seqs == set(range(sent))
