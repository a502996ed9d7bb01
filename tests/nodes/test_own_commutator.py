"""The guide's own commutator (docs/examples/six_step_commutator.py), a plain rclpy node,
against plant_node in lock-step, recorded by bldc_bag record: the run is the in-process run of
the same table, sample for sample; the rotor reaches the speed the project's commutator
reaches at that duty; and `bldc_bag replay --node` into the same node again is identical."""

from __future__ import annotations

import importlib.util
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from node_harness import PLANT, Output, Processes

from bldc_commutator_pkg import Commutator, CommutatorParams
from bldc_commutator_pkg.interface.lockstep import CommutatorSide
from bldc_commutator_pkg.interface.wire import TELEMETRY_COLUMNS, decode_telemetry
from bldc_sim_pkg.bag import open_bag
from bldc_sim_pkg.cosim import ClosedLoop, LockstepPlant, run_in_process
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

EXAMPLE = Path(__file__).resolve().parents[2] / 'docs' / 'examples' / 'six_step_commutator.py'
BAG_CMD = str(Path(sys.executable).parent / 'bldc_bag')
DUTY = 0.4
DURATION = 0.4


def example_module():
    spec = importlib.util.spec_from_file_location('six_step_commutator', EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class SameTable:
    """The example's table as a commutator for the in-process loop (no wake time)."""

    current_params = SimpleNamespace(regulated=False)

    def __init__(self, hall_count: int) -> None:
        self.duties_for = example_module().duties_for
        self.hall_count = hall_count

    def update(self, t, code, currents=None):
        return SimpleNamespace(duties=tuple(self.duties_for(code, self.hall_count, DUTY)),
                               wake_time=math.inf)


def telemetry(bag: Path) -> dict[str, np.ndarray]:
    table = np.vstack([decode_telemetry(m.data)[1] for m in open_bag(bag).messages(
        ['/telemetry'])])
    columns = {name: table[:, k] for k, name in enumerate(TELEMETRY_COLUMNS)}
    columns['hall_code'] = columns['hall_code'].astype(np.int64)
    return columns


def in_process(hall_count: int) -> dict[str, np.ndarray]:
    lockstep = LockstepPlant(Plant(load_params(), PlantOptions(hall_count=hall_count)))
    run_in_process(lockstep, CommutatorSide(SameTable(hall_count)), DURATION)
    return lockstep.plant.samples()


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """The example node and plant_node (3 Halls), recorded; the bag and the plant's output."""
    bag = tmp_path_factory.mktemp('own') / 'six_step'
    with Processes() as procs:
        recorder = procs.start([BAG_CMD, 'record', '-o', str(bag), '--topics', '/hall',
                                '/gates', '/telemetry'])
        commutator = procs.start([sys.executable, str(EXAMPLE), '--ros-args', '-p',
                                  f'duty:={DUTY}'])
        plant = procs.start(PLANT + ['--ros-args', '-p', f'duration:={DURATION}',
                                     '-p', 'hall_count:=3', '-p', 'hall_readers:=2',
                                     '-p', 'telemetry_readers:=1'])
        out = Output(plant)
        assert plant.wait(timeout=300) == 0, out.text()
        assert commutator.poll() is None
        time.sleep(1.0)                                 # the last batches reach the recorder
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=60) == 0
    return bag, out.text()


def test_the_run_is_the_in_process_run_of_the_same_table(recorded):
    bag, text = recorded
    stops = int(re.search(r'finished: .* (\d+) stops', text).group(1))
    got = telemetry(bag)
    expected = in_process(3)
    for column in TELEMETRY_COLUMNS:
        np.testing.assert_array_equal(got[column], expected[column], err_msg=column)
    assert stops > 50                                   # Hall edges, each a round trip


def test_the_rotor_reaches_the_speed_the_duty_gives(recorded):
    bag, _ = recorded
    got = telemetry(bag)
    params = load_params()
    reference = Commutator(CommutatorParams(hall_count=3, pole_pairs=params.pole_pairs))
    reference.set_duty(DUTY)
    loop = ClosedLoop(params, reference)
    loop.run_until(DURATION)
    want = loop.plant.samples()
    late = got['t'] >= DURATION - 0.05
    assert got['omega_m'][late].mean() == pytest.approx(
        want['omega_m'][want['t'] >= DURATION - 0.05].mean(), rel=0.02)
    assert got['omega_m'][late].mean() > 0.5 * DUTY * params.bus_voltage / (2 * params.ke)


def test_a_replay_into_the_node_again_is_identical(recorded):
    bag, _ = recorded
    with Processes() as procs:
        procs.start([sys.executable, str(EXAMPLE), '--ros-args', '-p', f'duty:={DUTY}'])
        replay = procs.start([BAG_CMD, 'replay', str(bag), '--node', '--timeout', '60'],
                             stderr=subprocess.PIPE)
        out, err = replay.communicate(timeout=300)
    assert replay.returncode == 0, out + err
    assert re.search(r'^identical: (\d+) of \1 stops$', out, re.M), out
    assert 'no commutator_description' in out
