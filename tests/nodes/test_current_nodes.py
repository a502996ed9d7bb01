"""The current-regulated drive over ROS 2, in real processes on an isolated domain.

- lock-step in torque mode (dc_link) and in the cascade (torque_estimate), with a round trip per
  current-loop tick and with the delegated current loop (the plant's shadow), two processes and
  composed: the same telemetry number for number as the in-process lock-step logic
  (cosim.run_in_process), the same status counters, and the in-process ClosedLoop's figures to
  the ns rounding; the shadow and the replay never disagree;
- the torque command topic, commands that do not fit the mode, the mode in the description;
- bad current-mode parameters: one line and exit 2 at start-up, refused at run time.
"""

from __future__ import annotations

import json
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

from bldc_commutator_pkg import Commutator, CommutatorParams, CurrentLoopParams, SpeedLoopParams
from bldc_commutator_pkg.interface.lockstep import CommutatorSide
from bldc_commutator_pkg.interface.wire import TELEMETRY_COLUMNS
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process
from bldc_sim_pkg.cosim.closed_loop import ClosedLoop, torque_figures
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

DURATION = 0.03
COUNTERS = ('current_ticks', 'saturated_ticks', 'commutations', 'saturated_commutations')
# (Hall count, control_mode, current_feedback, plant overrides, command, pretorque N*m)
TORQUE = (6, 'torque', 'dc_link', {'load_mode': 'fixed_speed', 'fixed_speed': 100.0},
          ('torque_setpoint', 2.0), 0.0)
CASCADE = (3, 'current', 'torque_estimate', {'load_torque': 0.0}, ('speed_setpoint', 167.55),
           0.0)
# The rated load from standstill, preloaded (the pretorque parameter, Commutator.set_pretorque).
PRELOADED = (6, 'current', 'dc_link', {'load_torque': 2.0}, ('speed_setpoint', 167.55), 2.0)


@pytest.fixture(scope='module')
def listener(ros):
    node = Listener('current_listener')
    yield node
    node.close()


def drive_parts(case):
    halls, mode, feedback, plant_overrides, (command, value), pretorque = case
    params = load_params(overrides_from='test', **plant_overrides)
    commutator = Commutator(CommutatorParams(hall_count=halls, pole_pairs=params.pole_pairs),
                            SpeedLoopParams(), current_loop=CurrentLoopParams(
                                control_mode=mode, current_feedback=feedback, ke=params.ke))
    if command == 'torque_setpoint':
        commutator.set_torque(value)
    else:
        commutator.set_speed(value)
    if pretorque:
        commutator.set_pretorque(pretorque)
    return params, commutator


def in_process(case) -> tuple[np.ndarray, Commutator]:
    params, commutator = drive_parts(case)
    lockstep = LockstepPlant(Plant(params, PlantOptions(hall_count=case[0])))
    run_in_process(lockstep, CommutatorSide(commutator), DURATION)
    samples = lockstep.plant.samples()
    return np.column_stack([samples[n] for n in TELEMETRY_COLUMNS]).astype(float), commutator


def ros_args(case, delegate: bool) -> tuple[list[str], list[str]]:
    halls, mode, feedback, plant_overrides, (command, value), pretorque = case
    plant = ['-p', f'duration:={DURATION}', '-p', f'hall_count:={halls}',
             '-p', 'telemetry_readers:=1', '-p', f'current_loop_in_plant:={str(delegate).lower()}']
    for name, v in plant_overrides.items():
        plant += ['-p', f'{name}:={v}']
    commutator = ['-p', f'hall_count:={halls}', '-p', f'control_mode:={mode}',
                  '-p', f'current_feedback:={feedback}', '-p', f'ke:={load_params().ke}',
                  '-p', f'{command}:={value}', '-p', 'diagnostics_period:=0.1',
                  '-p', f'current_loop_in_plant:={str(delegate).lower()}']
    if pretorque:
        commutator += ['-p', f'pretorque:={pretorque}']
    return plant, commutator


def run_drive(listener: Listener, tag: str, case, delegate: bool, composed: bool = False):
    """One run under /tag: (telemetry, the commutator's final diagnostics, the plant's)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from bldc_interfaces.msg import Telemetry
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)   # counted: volatile
    telemetry = listener.subscribe(Telemetry, f'/{tag}/telemetry', qos)
    diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics', 1000)
    plant_args, commutator_args = ros_args(case, delegate)
    ns = ['-r', f'__ns:=/{tag}']
    end = f'{DURATION:.9f}'

    def final(node: str):
        for msg in reversed(list(diagnostics)):
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == f'/{tag}/{node}' and values.get('sim_time [s]') == end:
                    return values
        return None

    with Processes() as procs:
        if composed:
            child = procs.start(COMPOSED + ['--ros-args', *plant_args, *commutator_args, *ns])
        else:
            commutator = procs.start(COMMUTATOR + ['--ros-args', *commutator_args, *ns])
            child = procs.start(PLANT + ['--ros-args', *plant_args, *ns])
        out = Output(child)
        assert child.wait(timeout=120) == 0, out.text()
        listener.wait(lambda: final('bldc_commutator: commutator') is not None, timeout=20,
                      what='the commutator diagnostics at the end of the run')
        if not composed:
            assert commutator.poll() is None
    listener.wait(lambda: telemetry and telemetry_table(telemetry)[-1, 0] >= DURATION - 1e-4,
                  timeout=10, what='the last telemetry batch')
    plant = final('bldc_plant: plant')
    assert plant is not None
    return telemetry_table(telemetry), final('bldc_commutator: commutator'), plant, out.text()


@pytest.fixture(scope='module')
def runs(listener):
    return {
        'torque, a round trip per tick': run_drive(listener, 'per_tick', TORQUE, False),
        'torque, delegated': run_drive(listener, 'delegated', TORQUE, True),
        'cascade, delegated': run_drive(listener, 'cascade', CASCADE, True),
        'cascade, composed, delegated': run_drive(listener, 'composed', CASCADE, True, True),
        'cascade preloaded, delegated': run_drive(listener, 'preloaded', PRELOADED, True),
    }


@pytest.mark.parametrize(('name', 'case'), [
    ('torque, a round trip per tick', TORQUE), ('torque, delegated', TORQUE),
    ('cascade, delegated', CASCADE), ('cascade, composed, delegated', CASCADE),
    ('cascade preloaded, delegated', PRELOADED)])
def test_lockstep_current_modes_equal_in_process(runs, name, case):
    table, commutator, plant, text = runs[name]
    expected, reference = in_process(case)
    assert table.shape == expected.shape and table.shape[0] > 0.9 * DURATION * 20e3
    np.testing.assert_array_equal(table, expected)
    status = reference.status
    assert status.current_ticks > 500
    if case is TORQUE:
        assert status.commutations > 5 and status.saturated_commutations > 0
    for counter in COUNTERS:
        assert int(commutator[counter]) == getattr(status, counter), counter
    assert commutator['control_mode'] == case[1]
    assert commutator['replay_mismatches'] == '0' and plant['shadow_mismatches'] == '0'
    if 'delegated' in name:
        # The ticks ran in the plant, between a few round trips (one per Hall edge).
        shadow = int(plant['shadow_ticks'])
        assert shadow > 0.9 * status.current_ticks
        assert int(commutator['replayed_ticks']) == shadow
        assert int(plant['stops']) < status.current_ticks / 10
        assert 'current-loop ticks run here on the shadow' in text
    else:
        assert plant['shadow_ticks'] == '0' and int(plant['stops']) > status.current_ticks
    # The float-time in-process loop: the same figures to the ns rounding of stops and wakes.
    params, commutator_object = drive_parts(case)
    loop = ClosedLoop(params, commutator_object)
    loop.run_until(DURATION)
    ref = torque_figures(loop.plant.samples(), DURATION / 2)
    got = torque_figures({n: table[:, j] for j, n in enumerate(TELEMETRY_COLUMNS)},
                         DURATION / 2)
    assert got['mean'] == pytest.approx(ref['mean'], rel=1e-6)
    assert got['ripple_pp'] == pytest.approx(ref['ripple_pp'], rel=1e-4)


def test_torque_command_topic_mode_refusals_and_description(listener):
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64, String
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    descriptions = listener.subscribe(String, '/torque_cmd/commutator_description', latched)
    logs = listener.subscribe(Log, '/rosout', 1000)
    torque = listener.node.create_publisher(Float64, '/torque_cmd/torque_command', 10)
    speed = listener.node.create_publisher(Float64, '/torque_cmd/speed_command', 10)
    with Processes() as procs:
        child = procs.start(COMMUTATOR + ['--ros-args', '-p', 'control_mode:=torque',
                                          '-p', 'torque_setpoint:=1.5',
                                          '-r', '__ns:=/torque_cmd'])

        def described(key, want):
            return any(json.loads(m.data).get(key) == want for m in descriptions)
        listener.wait(lambda: described('torque_setpoint', 1.5), timeout=60,
                      what='the description with the start-up torque')
        document = json.loads(descriptions[-1].data)
        assert document['control_mode'] == 'torque' and document['speed_setpoint'] is None
        assert document['parameters']['current_feedback'] == 'dc_link'
        listener.wait(lambda: torque.get_subscription_count() > 0, timeout=30,
                      what='the torque_command subscription')
        torque.publish(Float64(data=-0.75))
        listener.wait(lambda: described('torque_setpoint', -0.75), timeout=20,
                      what='the new torque command in the description')
        speed.publish(Float64(data=100.0))
        listener.wait(lambda: any('speed_command 100.0 refused' in m.msg
                                  and "control_mode is 'torque'" in m.msg for m in logs),
                      timeout=20, what='the speed_command refusal in torque mode')
        assert json.loads(descriptions[-1].data)['torque_setpoint'] == -0.75
        assert child.poll() is None


@pytest.mark.parametrize(('argv', 'words'), [
    (['-p', 'control_mode:=bogus'], ['control_mode', 'voltage, current, torque']),
    (['-p', 'control_mode:=current', '-p', 'current_rate_hz:=1500.0'],
     ['current_rate_hz', 'whole multiple', 'control_rate_hz']),
    (['-p', 'control_mode:=torque', '-p', 'speed_setpoint:=10.0'],
     ['speed_setpoint', 'torque_setpoint']),
    (['-p', 'torque_setpoint:=1.0'], ['torque_setpoint', "control_mode 'torque'"]),
    (['-p', 'control_mode:=torque', '-p', 'pretorque:=1.0'],
     ['pretorque', "control_mode 'current'"]),
    (['-p', 'current_limit:=0.0'], ['current_limit', '(0, 10000]']),
])
def test_bad_current_mode_parameter_at_start_up_is_one_line_and_exit_2(argv, words):
    with Processes() as procs:
        child = procs.start(COMMUTATOR + ['--ros-args', *argv])
        out = Output(child)
        assert child.wait(timeout=60) == 2
        text = out.text().strip()
    assert 'Traceback' not in text and len(text.splitlines()) == 1, text
    for word in words:
        assert word in text, text


def test_bad_current_mode_parameter_at_run_time_is_refused(listener):
    from rclpy.parameter_client import AsyncParameterClient
    with Processes() as procs:
        child = procs.start(COMMUTATOR + ['--ros-args', '-p', 'control_mode:=current',
                                          '-r', '__node:=current_params'])
        client = AsyncParameterClient(listener.node, 'current_params')
        assert client.wait_for_services(timeout_sec=60)

        def set_one(name, value):
            return listener.set_parameter(client, name, value)

        # The current loop is chosen at start-up: its parameters are declared read-only.
        for value in (1e9, 0.2):
            fixed = set_one('current_kp', value)
            assert not fixed.successful and 'read-only parameter: current_kp' in fixed.reason
        wrong_mode = set_one('torque_setpoint', 1.0)
        assert not wrong_mode.successful and "control_mode 'torque'" in wrong_mode.reason
        kp = set_one('kp', 3e-3)      # the voltage speed loop's gain: not live in current mode
        assert not kp.successful and 'kp' in kp.reason
        live = set_one('speed_setpoint', 50.0)
        assert live.successful, live.reason
        time.sleep(0.1)
        assert child.poll() is None
