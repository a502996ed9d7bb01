"""Real-time composed: the lock-step loop in one process paced to the wall clock. Exact (the
telemetry is the lock-step run's, sample for sample), never ahead of the wall clock, and its
lag behind it reported."""

from __future__ import annotations

import numpy as np
from node_harness import COMPOSED, Listener, Output, Processes, telemetry_table
from test_lockstep_nodes import SPEED, in_process

DURATION = 0.6


def test_real_time_composed_is_the_lockstep_run_paced_to_the_wall_clock(ros):  # noqa: F811
    from bldc_interfaces.msg import Telemetry
    listener = Listener('rt_composed')
    try:
        telemetry = listener.subscribe(Telemetry, 'telemetry')
        with Processes() as procs:
            child = procs.start(COMPOSED + ['--ros-args', '-p', 'mode:=realtime',
                                            '-p', f'duration:={DURATION}',
                                            '-p', f'speed_setpoint:={SPEED}',
                                            '-p', 'telemetry_readers:=1'])
            out = Output(child)
            assert child.wait(timeout=120) == 0, out.text()
            listener.wait(lambda: len(telemetry_table(telemetry)) >= DURATION * 20e3,
                          timeout=20, what='every sample')
    finally:
        listener.close()
    line = out.wait_for('finished')
    wall = float(line.split(' s sim in ')[1].split()[0])
    assert wall >= 0.95 * DURATION, line               # paced: never ahead of the wall clock
    assert 'paced to the wall clock: lag median' in line
    np.testing.assert_array_equal(telemetry_table(telemetry), in_process(DURATION))
