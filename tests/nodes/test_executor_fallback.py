"""Without rclpy's internals (node/rcl_access.py; BLDC_SPIN=executor turns them off) every
node spins on rclpy's public SingleThreadedExecutor: a lock-step run of the two nodes gives
the same telemetry, number for number, as the in-process run of the same logic, and the
commutator still answers its parameter services and `~/enable`. The recorder, which takes
raw messages itself, says in one line that it needs the internals."""

from __future__ import annotations

import numpy as np
import pytest
from node_harness import COMMUTATOR, PY, Listener, Output, Processes, ros_env, telemetry_table
from test_lockstep_nodes import SPEED, in_process, plant_run

EXECUTOR = ros_env(BLDC_SPIN='executor')


@pytest.fixture
def listener(ros):
    node = Listener('fallback_listener')
    yield node
    node.close()


def call(listener, client, request):
    future = client.call_async(request)
    listener.wait(future.done, timeout=60, what=f'an answer from {client.srv_name}')
    return future.result()


def test_lockstep_on_the_public_executor_equals_in_process(listener):
    from rcl_interfaces.srv import GetParameters
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_srvs.srv import SetBool

    from bldc_interfaces.msg import HallStop, Telemetry
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    topics = {'telemetry': listener.subscribe(Telemetry, 'telemetry', qos),
              'hall': listener.subscribe(HallStop, 'hall', 1000)}    # hall_readers 2
    with Processes() as procs:
        commutator = procs.start(COMMUTATOR + ['--ros-args', '-p', f'speed_setpoint:={SPEED}'],
                                 env=EXECUTOR)
        plant_run(procs, listener, topics, 'fallback', env=EXECUTOR)
        np.testing.assert_array_equal(telemetry_table(topics['telemetry']), in_process())
        params = listener.node.create_client(GetParameters, 'bldc_commutator/get_parameters')
        enable = listener.node.create_client(SetBool, 'bldc_commutator/enable')
        for client in (params, enable):
            assert client.wait_for_service(timeout_sec=60), client.srv_name
        got = call(listener, params, GetParameters.Request(names=['speed_setpoint']))
        assert got.values[0].double_value == SPEED
        assert call(listener, enable, SetBool.Request(data=False)).success
        assert commutator.poll() is None
        assert Processes.stop(commutator) == 0


def test_the_recorder_says_it_needs_the_internals(tmp_path):
    with Processes() as procs:
        recorder = procs.start([PY, '-m', 'bldc_sim_pkg.cli.bag', 'record', '-a', '-o',
                                str(tmp_path / 'bag')], env=EXECUTOR)
        out = Output(recorder)
        code = recorder.wait(timeout=60)
    text = out.text()
    assert code != 0, text
    assert 'rcl wait set' in text and 'BLDC_SPIN=executor' in text, text
    assert 'Traceback' not in text, text


def test_this_rclpy_has_the_internals_so_the_fast_spin_is_the_one_that_runs():
    from bldc_commutator_pkg.node import rcl_access
    assert rcl_access.INTERNALS, rcl_access.internals_missing('the spin')
