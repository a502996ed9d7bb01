"""Runs read back from bags: the same figures as the in-process samples they were made from,
and clear refusals of bags that cannot be analysed."""

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from test_metrics import closed_loop

from bldc_sim_pkg.analysis.bag_source import run_from_bag
from bldc_sim_pkg.analysis.compare import analyse
from bldc_sim_pkg.analysis.runs import RunError, from_samples
from bldc_sim_pkg.bag import BagError, BagWriter

COLUMNS = ('t', 'ia', 'ib', 'ic', 'va', 'vb', 'vc', 'vn', 'torque', 'omega_m', 'theta_e',
           'hall_code')


def write_bag(path, samples, params, hall_count, *, batch=40, describe=True, namespace=''):
    table = np.column_stack([samples[c].astype(float) for c in COLUMNS])
    with BagWriter(path) as writer:
        topic = f'{namespace}/telemetry'
        writer.add_topic(topic, 'std_msgs/msg/Float64MultiArray')
        if describe:
            plant = String(data=yaml.safe_dump({'parameters': params.as_dict(),
                                                'options': {'pwm': 'averaged'}}))
            commutator = String(data=yaml.safe_dump({'parameters': {'hall_count': hall_count},
                                                     'speed_setpoint': params.rated_speed}))
            for name, msg in (('plant_description', plant),
                              ('commutator_description', commutator)):
                writer.add_topic(f'{namespace}/{name}', 'std_msgs/msg/String')
                writer.write(f'{namespace}/{name}', serialize_message(msg), 1)
        for k in range(0, len(table), batch):
            block = table[k:k + batch]
            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(label='samples', size=len(block),
                                                  stride=block.size),
                              MultiArrayDimension(label=','.join(COLUMNS), size=len(COLUMNS),
                                                  stride=len(COLUMNS))]
            msg.data = block.ravel().tolist()
            writer.write(topic, serialize_message(msg), 2 + k)


@pytest.fixture(scope='module')
def rated_3hall():
    return closed_loop(3, 0.6)


def test_a_bag_gives_the_figures_of_the_samples_it_holds(rated_3hall, tmp_path):
    samples, params = rated_3hall
    write_bag(tmp_path / 'run', samples, params, 3)
    from_bag = analyse(run_from_bag(tmp_path / 'run'))
    direct = analyse(from_samples('3-Hall', samples, params, 3, speed_setpoint=params.rated_speed))
    assert from_bag.valid and from_bag.run.hall_count == 3 and from_bag.run.label == '3-Hall'
    assert from_bag.figures.table_row() == direct.figures.table_row()


def test_bags_that_cannot_be_analysed_say_why(rated_3hall, tmp_path):
    samples, params = rated_3hall
    write_bag(tmp_path / 'bare', samples, params, 3, describe=False)
    with pytest.raises(RunError, match='no plant_description: the motor of the run is unknown'):
        run_from_bag(tmp_path / 'bare')
    with BagWriter(tmp_path / 'empty') as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String')
    with pytest.raises(RunError, match=r'no torque data: the bag has no telemetry topic'):
        run_from_bag(tmp_path / 'empty')
    with pytest.raises(BagError):
        run_from_bag(tmp_path / 'absent')


def test_two_drives_in_one_bag_need_a_namespace(rated_3hall, tmp_path):
    samples, params = rated_3hall
    write_bag(tmp_path / 'left', samples, params, 3, namespace='/left_wheel')
    assert run_from_bag(tmp_path / 'left', namespace='/left_wheel').hall_count == 3
    assert run_from_bag(tmp_path / 'left').source.endswith('left')


@pytest.mark.ros
def test_the_compare_command(rated_3hall, tmp_path):
    import subprocess
    import sys
    six, params = closed_loop(6, 0.6)
    write_bag(tmp_path / 'three', rated_3hall[0], params, 3)
    write_bag(tmp_path / 'six', six, params, 6)
    run = [sys.executable, '-m', 'bldc_sim_pkg.cli.compare']
    done = subprocess.run(run + [str(tmp_path / 'three'), str(tmp_path / 'six'), '-o',
                                 str(tmp_path / 'report')], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'p-p ripple 6-Hall vs 3-Hall: -15.' in done.stdout
    assert (tmp_path / 'report' / 'report.md').exists()
    for argv, message in (([str(tmp_path / 'three')], 'two or more bags'),
                          ([str(tmp_path / 'three'), str(tmp_path / 'nothing')], 'nothing'),
                          ([str(tmp_path / 'three'), str(tmp_path / 'six'), '--start', 'nan'],
                           'must be finite')):
        bad = subprocess.run(run + argv, capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and message in bad.stderr and 'Traceback' not in bad.stderr
