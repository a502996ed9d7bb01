"""bldc_topic pub/info/type, bldc_param, bldc_service and bldc_node against a running lock-step
drive: commutator_node (speed set-point 150) and plant_node (until stopped) as real processes
on an isolated ROS domain, each tool a real process as a user runs it, and a listener in this
process that sees what the nodes say (descriptions, /diagnostics, joint_states).

Every mistake is one line on stderr and exit code 2 (a node refusing a parameter: exit code 1
with its reason); no assertion depends on how fast the machine is, only on what happens.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

import pytest
import yaml
from node_harness import (  # noqa: E402
    COMMUTATOR,
    PLANT,
    Listener,
    Output,
    Processes,
    ros_env,
    use_isolated_ros_domain,
)
from ros_isolation import second_ros_domain  # noqa: E402

PY = sys.executable
TOPIC = [PY, '-m', 'bldc_sim_pkg.cli.topic']
PARAM = [PY, '-m', 'bldc_sim_pkg.cli.param']
SERVICE = [PY, '-m', 'bldc_sim_pkg.cli.service']
NODE = [PY, '-m', 'bldc_sim_pkg.cli.node']
START = 120          # s: the longest start of a node (numba may compile on a cold cache)
TOOL = 60            # s: the longest run of one tool (their own waits are 5 s by default)


def run(argv: list[str], *, env: dict[str, str] | None = None,
        timeout: float = TOOL) -> subprocess.CompletedProcess:
    """One tool run to its end (killed by its PID if it outlives `timeout`)."""
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                          env=env if env is not None else ros_env())


def refused(done: subprocess.CompletedProcess, code: int = 2) -> str:
    """The one line a refused run printed on stderr (asserting that shape)."""
    assert done.returncode == code, (done.returncode, done.stdout, done.stderr)
    assert 'Traceback' not in done.stderr + done.stdout, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    return lines[0]


def ok(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 0, (done.returncode, done.stdout, done.stderr)
    assert 'Traceback' not in done.stderr, done.stderr
    return done.stdout


def ok_once(argv: list[str], shows: Callable[[str], bool], within: float = 60.0) -> str:
    """The output of a good run that `shows` what is asked for, running it again while it
    does not: a tool prints the graph as discovery knows it, and on a loaded machine an
    endpoint can be announced after the tool's view has settled."""
    end = time.monotonic() + within
    out = ok(run(argv))
    while not shows(out) and time.monotonic() < end:
        time.sleep(0.5)
        out = ok(run(argv))
    return out


class Drive:
    """The running drive and what the listener has seen of it."""

    def __init__(self, listener: Listener) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        self.listener = listener
        self.outputs: dict[str, Output] = {}
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.descriptions = listener.subscribe(String, '/commutator_description', latched)
        self.diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics')
        self.joint_states = listener.subscribe(JointState, '/joint_states')
        # Nothing here subscribes speed_command: pub's -w 1 is the commutator's subscription.
        self.description_times: list[tuple[float, float]] = []  # (speed_setpoint, when)
        listener.node.create_subscription(
            String, '/commutator_description',
            lambda m: self.description_times.append(
                (json.loads(m.data)['speed_setpoint'], time.monotonic())), latched)

    def description(self) -> dict:
        return json.loads(self.descriptions[-1].data) if self.descriptions else {}

    def wait(self, predicate, what: str, timeout: float = 60) -> None:
        """Until `predicate()`; the nodes' last output in the failure."""
        try:
            self.listener.wait(predicate, timeout=timeout, what=what)
        except AssertionError as exc:
            raise AssertionError(f'{exc}; the nodes said:\n{self.said()}') from None

    def said(self) -> str:
        return '\n'.join(f'[{name}] {line}' for name, out in self.outputs.items()
                         for line in out.lines[-15:])

    def wait_description(self, predicate, what: str) -> dict:
        self.wait(lambda: bool(self.descriptions) and predicate(self.description()), what)
        return self.description()

    def commutator_statuses(self, since: int = 0) -> list:
        return [s for msg in self.diagnostics[since:] for s in msg.status
                if s.hardware_id == 'bldc_commutator']


@pytest.fixture(scope='module')
def drive():
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    listener = Listener('ros_tools_listener')
    try:
        with Processes() as procs:
            commutator = procs.start(COMMUTATOR + ['--ros-args', '-p', 'speed_setpoint:=150.0'])
            plant = procs.start(PLANT + ['--ros-args', '-p', 'duration:=0.0'])
            watched = Drive(listener)
            watched.outputs = {'commutator': Output(commutator), 'plant': Output(plant)}
            watched.outputs['plant'].wait_for('lockstep run', timeout=START)
            watched.wait_description(lambda d: d.get('speed_setpoint') == 150.0,
                                     'the commutator at 150 rad/s')
            watched.wait(lambda: len(watched.joint_states) > 10, 'the plant running', START)
            yield watched
            assert commutator.poll() is None and plant.poll() is None, watched.said()
    finally:
        listener.close()
        rclpy.try_shutdown()


# -- bldc_topic pub ----------------------------------------------------------------------
def test_pub_commands_the_speed_and_the_latency_is_measured(drive):
    """`bldc_topic pub speed_command` reaches the commutator: its description shows the new
    set-point, and so does its diagnostics' 'set-point [rad/s]' once the loop is there. The
    latency from the publish (pub's 'publishing #1' line read) to the set-point applied (the
    description seen here) is printed, never asserted."""
    latencies, whole = [], []
    for speed in (120.0, 125.0, 130.0, 135.0, 140.0):
        with Processes() as procs:
            launched = time.monotonic()
            pub = procs.start(TOPIC + ['pub', 'speed_command', 'std_msgs/msg/Float64',
                                       f'{{data: {speed}}}', '--once'])
            published = None
            for line in pub.stdout:
                if line.startswith('publishing #1: '):
                    published = time.monotonic()
                    assert f'std_msgs.msg.Float64(data={speed})' in line
            assert pub.wait(timeout=TOOL) == 0 and published is not None
        drive.wait_description(lambda d, s=speed: d['speed_setpoint'] == s, f'{speed} applied')
        applied = next(t for v, t in drive.description_times if v == speed)
        latencies.append(applied - published)
        whole.append(applied - launched)
    print(f'\npublished to the set-point applied (description seen): median '
          f'{statistics.median(latencies) * 1e3:.1f} ms, min {min(latencies) * 1e3:.1f}, max '
          f'{max(latencies) * 1e3:.1f} ms; bldc_topic pub started to applied: median '
          f'{statistics.median(whole):.2f} s, min {min(whole):.2f}, max {max(whole):.2f} s')
    since = len(drive.diagnostics)
    drive.wait(lambda: any(
        {v.key: v.value for v in s.values}.get('set-point [rad/s]') == '140'
        for s in drive.commutator_statuses(since)), "the diagnostics' set-point 140")


def test_pub_of_the_load_torque_reaches_the_plant(drive):
    """The plant's constant load (2 N*m, rated) dropped to 0.2: the speed loop follows and the
    electromagnetic torque (joint_states effort) falls to the new load."""
    ok(run(TOPIC + ['pub', 'load_torque', 'std_msgs/msg/Float64', '{data: 0.2}', '-1']))

    def torque_fell() -> bool:
        recent = [m.effort[0] for m in drive.joint_states[-40:]]
        return len(recent) == 40 and statistics.mean(recent) < 1.0
    try:
        drive.wait(torque_fell, 'the torque to follow the load', timeout=90)
    finally:
        ok(run(TOPIC + ['pub', 'load_torque', 'std_msgs/msg/Float64', '{data: 2.0}', '-1']))


def test_pub_at_a_rate_n_times(drive):
    out = ok(run(TOPIC + ['pub', 'speed_command', 'std_msgs/msg/Float64', '{data: 150.0}',
                          '-t', '3', '-r', '20']))
    assert [line.split(':')[0] for line in out.splitlines() if line.startswith('publishing')] \
        == ['publishing #1', 'publishing #2', 'publishing #3']


BAD_PUB = [
    ['{dat: 120.0}'],                                   # no such field
    ['{data: abc}'],                                    # a string for a float
    ["{data: '120'}"],
    ['{data: true}'],
    ['{data: 1e400}'],                                  # beyond a double
    ['{data: [1'],                                      # not YAML
    ['[120.0]'],                                        # not a mapping
    ['{data: 120.0}', '-r', '0'],
    ['{data: 120.0}', '-r', '-5'],
    ['{data: 120.0}', '-r', 'inf'],
    ['{data: 120.0}', '-r', 'nan'],
    ['{data: 120.0}', '-r', '1e300'],
    ['{data: 120.0}', '-t', '-1'],
    ['{data: 120.0}', '-t', '1.5'],
    ['{data: 120.0}', '--once', '-t', '2'],
    ['{data: 120.0}', '--qos-depth', '0'],
    ['{data: 120.0}', '--qos-depth', '1e9'],
    ['{data: 120.0}', '--qos-reliability', 'sometimes'],
    ['{data: 120.0}', '--wait', '-1'],
    ['{data: 120.0}', '--keep-alive', 'nan'],
    ['{data: 120.0}', '--ros-args', '-r'],              # a malformed --ros-args
]


@pytest.mark.parametrize('extra', BAD_PUB, ids=[' '.join(b) for b in BAD_PUB])
def test_pub_refuses_a_mistake_before_publishing(drive, extra):
    before = drive.description()['speed_setpoint']
    line = refused(run(TOPIC + ['pub', 'speed_command', 'std_msgs/msg/Float64', *extra]))
    assert line.startswith('bldc_topic') and ': error: ' in line
    assert drive.description()['speed_setpoint'] == before, 'a refused pub published'


@pytest.mark.parametrize('argv,said', [
    (['pub', 'speed_command', 'std_msgs/msg/Int8', '{data: 300}'],
     'data: an int8 must be a whole number in [-128, 127], got 300'),
    (['pub', 'speed_command', 'std_msgs/msg/UInt8', '{data: -1}'], 'a uint8'),
    (['pub', 'speed_command', 'std_msgs/msg/Float32', '{data: 1e300}'], 'a float32 must lie'),
    (['pub', 'speed_command', 'std_msgs/msg/Bool', '{data: abc}'], 'a bool must be true'),
    (['pub', 'speed_command', 'std_msgs/msg/Int32', '{data: nan}'], 'got a float (nan)'),
    (['pub', 'speed_command', 'std_msgs/msg/Int32', '{data: 2.5}'], 'got a float (2.5)'),
    (['pub', 'x', 'geometry_msgs/msg/PoseStamped', '{header: {stamp: {nanosec: -1}}}'],
     'header.stamp.nanosec: a uint32'),
    (['pub', 'x', 'std_msgs/msg/NoSuch'], "package 'std_msgs' has no msg 'NoSuch'"),
    (['pub', 'x', 'no_pkg/msg/X'], "no interface package 'no_pkg'"),
    (['pub', 'x', 'Float64'], "'Float64' is not a message type"),
    (['pub', 'speed_command', 'std_msgs/msg/String', "{data: '1'}", '--wait', '20'],
     '/speed_command is std_msgs/msg/Float64, not std_msgs/msg/String'),
    (['pub', 'nobody_reads_this', 'std_msgs/msg/Float64', '--wait', '1'],
     '0 of 1 subscription(s) matched on /nobody_reads_this within 1 s; nothing published'),
    (['pub', 'speed_command', 'std_msgs/msg/Float64', '-w', '5', '--wait', '1'],
     'of 5 subscription(s) matched'),
    (['pub', 'speed_command', 'std_msgs/msg/Float64', '--qos-reliability', 'best_effort',
      '--wait', '20'], 'reliab'),
])
def test_pub_says_what_is_wrong_in_one_line(drive, argv, said):
    before = drive.description()['speed_setpoint']
    assert said in refused(run(TOPIC + argv))
    assert drive.description()['speed_setpoint'] == before


# -- bldc_topic info, type -----------------------------------------------------------------
def test_topic_info_and_type(drive):
    expected = ['Type: std_msgs/msg/Float64', 'Publisher count: 0', 'Subscription count: 1']
    out = ok_once(TOPIC + ['info', 'load_torque'], lambda out: out.splitlines() == expected)
    assert out.splitlines() == expected
    out = ok_once(TOPIC + ['info', '/load_torque', '-v'], lambda out: 'bldc_plant' in out)
    assert 'Node name: bldc_plant' in out and 'Endpoint type: SUBSCRIPTION' in out
    assert 'Reliability: RELIABLE' in out and 'Durability: VOLATILE' in out
    out = ok_once(TOPIC + ['info', 'hall', '--verbose'],
                  lambda out: 'Node name: bldc_commutator' in out and 'Publisher count: 1' in out)
    assert 'Publisher count: 1' in out and 'Node name: bldc_plant' in out
    assert 'Node name: bldc_commutator' in out
    assert ok(run(TOPIC + ['type', 'hall'])).strip() == 'bldc_interfaces/msg/HallStop'
    assert ok(run(TOPIC + ['type', 'hall', '--ros-args', '-r', '__ns:=/'])).strip() == (
        'bldc_interfaces/msg/HallStop')
    # What the graph holds may still be arriving after 1 s: only the refusal is certain.
    assert 'no topic /hal within 1 s' in refused(run(TOPIC + ['type', 'hal', '--wait', '1']))
    assert 'no topic /nothing within 1 s' in refused(
        run(TOPIC + ['info', 'nothing', '--wait', '1']))
    refused(run(TOPIC + ['info']))
    refused(run(TOPIC + ['info', 'hall', '--settle', '-1']))
    refused(run(TOPIC + ['type', 'bad name!', '--wait', '1']))


@pytest.mark.parametrize(('topic', 'fields'), [
    ('hall', ('seq:', 'hall_code:', 'hall_levels:', 'ia:', 'state_version:',
              'predicted_stops:')),
    ('gates', ('duties:', 'reply: True', 'seq:', 'wake_ns:', 'predictions:')),
    ('telemetry', ('t: [', 'ia: [', 'torque: [', 'omega_m: [', 'hall_code: [')),
    ('phase_currents', ("frame_id: 'phases_abc'", 'ia:', 'ib:', 'ic:')),
])
def test_echo_of_a_drive_topic_prints_its_named_fields(drive, topic, fields):
    out = ok(run(TOPIC + ['echo', topic, '--count', '1', '--max-items', '3']))
    for field in fields:
        assert field in out, out


def test_echo_reads_a_latched_description(drive):
    out = ok(run(TOPIC + ['echo', 'commutator_description', '--count', '1']))
    assert '"control_mode": "voltage"' in out and out.rstrip().endswith('---')


# -- bldc_param --------------------------------------------------------------------------------
def test_param_list_get_describe(drive):
    names = [line.strip() for line in ok(run(PARAM + ['list', 'bldc_commutator'])).splitlines()]
    assert {'kp', 'ki', 'hall_count', 'speed_setpoint', 'use_sim_time'} <= set(names)
    typed = ok(run(PARAM + ['list', '/bldc_commutator', '--param-type']))
    assert '  kp (type: double)' in typed and '  hall_count (type: integer)' in typed
    assert ok(run(PARAM + ['get', 'bldc_commutator', 'hall_count'])).strip() == (
        'Integer value is: 6')
    assert ok(run(PARAM + ['get', 'bldc_commutator', 'speed_setpoint', '--hide-type'])
              ).strip() == '150.0'
    assert ok(run(PARAM + ['get', 'bldc_commutator', 'control_mode'])).strip() == (
        'String value is: voltage')
    described = ok(run(PARAM + ['describe', 'bldc_commutator', 'kp']))
    assert 'Parameter name: kp\n  Type: double\n  Description: proportional gain' in described
    assert 'Min value: 0.0' in described and 'Max value: 10.0' in described
    assert 'Read only: true' in ok(run(PARAM + ['describe', 'bldc_commutator', 'hall_count']))


def test_param_set_retunes_kp_and_the_node_refuses_with_its_reason(drive):
    assert ok(run(PARAM + ['set', 'bldc_commutator', 'kp', '0.003'])).strip() == (
        'Set parameter successful')
    drive.wait_description(lambda d: d['parameters']['kp'] == 0.003, 'kp 0.003 in force')
    assert ok(run(PARAM + ['get', 'bldc_commutator', 'kp'])).strip() == 'Double value is: 0.003'
    # The node's refusals: exit code 1, its reason on stderr, kp unchanged.
    line = refused(run(PARAM + ['set', 'bldc_commutator', 'hall_count', '3']), code=1)
    assert line.startswith('Setting parameter failed: ') and 'read-only' in line
    for value, reason in (('50.0', 'out of range'), ('-1.0', 'out of range'),
                          ('nan', 'out of range'), ('inf', 'out of range'),
                          ('1', 'a double is written with a point'),
                          ("'abc'", 'Wrong parameter type')):
        line = refused(run(PARAM + ['set', 'bldc_commutator', 'kp', value]), code=1)
        assert line.startswith('Setting parameter failed: ') and reason in line, line
    assert drive.description()['parameters']['kp'] == 0.003
    ok(run(PARAM + ['set', 'bldc_commutator', 'kp', '0.002']))


def test_param_set_takes_a_negative_number_as_its_value(drive):
    # As ros2 param set: -1e2 is VALUE, not an unknown flag; it reaches the node, which
    # refuses it for kp's range and names the value it got.
    kp = drive.description()['parameters']['kp']
    for value, got in (('-1e2', '-100.0'), ('-0.5', '-0.5'), ('-inf', '-inf'),
                       ('-1_0.0', '-10.0')):
        line = refused(run(PARAM + ['set', 'bldc_commutator', 'kp', value]), code=1)
        assert 'out of range' in line and f'value: {got}' in line, line
    assert drive.description()['parameters']['kp'] == kp


@pytest.mark.parametrize('argv,said', [
    (['set', 'no_such_node', 'kp', '1.0', '--wait', '1'], 'no node /no_such_node within 1 s'),
    (['set', 'bldc_commutator', 'kpp', '1.0'], "no parameter 'kpp' (did you mean kp"),
    (['get', 'bldc_commutator', 'nope'], "no parameter 'nope'"),
    (['describe', 'bldc_commutator', 'nope'], "no parameter 'nope'"),
    (['set', 'bldc_commutator', 'kp', '[1'], 'VALUE is not YAML'),
    (['set', 'bldc_commutator', 'kp', ''], 'VALUE is empty'),
    (['set', 'bldc_commutator', 'kp', '{a: 1}'], 'a ROS parameter is a bool, integer'),
    (['set', 'bldc_commutator', 'kp', '[1, a]'], 'all of one type'),
    (['set', 'bldc_commutator', 'kp', '[]'], 'an empty list'),
    (['set', 'bldc_commutator', 'kp', str(2 ** 70)], "out of a ROS integer's range"),
    (['set', 'bldc_commutator', 'kp', '1e400'], "out of a double's range"),
    (['set', 'bldc_commutator', 'kp'], 'the following arguments are required: VALUE'),
    (['get', 'bldc_commutator', 'kp', '--timeout', '0'], 'must be > 0'),
    (['get', 'a//b', 'kp'], "'a//b' is not a node name"),
    (['list'], 'required'),
    (['frobnicate'], 'invalid choice'),
    (['dump', 'bldc_commutator', '-o', '/no/such/dir/p.yaml'], 'cannot write /no/such/dir'),
])
def test_param_mistakes_are_one_line(drive, argv, said):
    assert said in refused(run(PARAM + argv))


def test_param_dump_is_a_params_file_a_node_starts_from(drive, tmp_path):
    ok(run(PARAM + ['set', 'bldc_commutator', 'kp', '0.0025']))
    dumped = tmp_path / 'commutator.yaml'
    out = ok(run(PARAM + ['dump', 'bldc_commutator', '-o', str(dumped)]))
    assert f'to {dumped}' in out
    values = yaml.safe_load(dumped.read_text())['/bldc_commutator']['ros__parameters']
    assert values['kp'] == 0.0025 and values['speed_setpoint'] == 150.0
    assert values['hall_count'] == 6 and values['control_mode'] == 'voltage'
    assert ok(run(PARAM + ['dump', 'bldc_commutator'])) == dumped.read_text()
    ok(run(PARAM + ['set', 'bldc_commutator', 'kp', '0.002']))
    # A commutator started from the file, on a domain of its own, has those values.
    other = ros_env(ROS_DOMAIN_ID=str(second_ros_domain()))
    with Processes() as procs:
        copy = procs.start(COMMUTATOR + ['--ros-args', '--params-file', str(dumped)], env=other)
        copy_out = Output(copy)
        got = run(PARAM + ['dump', 'bldc_commutator', '--wait', str(START)], env=other,
                  timeout=START + TOOL)
        assert copy.poll() is None, copy_out.text()
    assert yaml.safe_load(ok(got)) == yaml.safe_load(dumped.read_text())


# -- bldc_service ------------------------------------------------------------------------------
def test_service_call_disables_and_enables_the_gates(drive):
    services = ok(run(SERVICE + ['list', '--expect', 'bldc_commutator/enable']))
    assert '/bldc_commutator/enable' in services.splitlines()
    assert '/bldc_commutator/enable [std_srvs/srv/SetBool]' in ok(
        run(SERVICE + ['list', '-t', '--expect', '/bldc_commutator/reset']))
    assert ok(run(SERVICE + ['type', 'bldc_commutator/enable'])).strip() == (
        'std_srvs/srv/SetBool')
    since = len(drive.diagnostics)
    out = ok(run(SERVICE + ['call', 'bldc_commutator/enable', '{data: false}']))
    assert 'requester: making request: std_srvs.srv.SetBool_Request(data=False)' in out
    assert 'response:\nsuccess: True\nmessage: \'gates disabled' in out
    drive.wait(lambda: any(s.message == 'gates disabled'
                           for s in drive.commutator_statuses(since)),
               "the diagnostics' 'gates disabled'")
    since = len(drive.diagnostics)
    out = ok(run(SERVICE + ['call', '/bldc_commutator/enable', 'std_srvs/srv/SetBool',
                            '{data: true}']))
    assert 'success: True' in out and "message: 'gates enabled" in out
    drive.wait(lambda: any(s.message == 'running' and
                           {v.key: v.value for v in s.values}['gates_enabled'] == 'true'
                           for s in drive.commutator_statuses(since)), 'the gates enabled again')
    out = ok(run(SERVICE + ['call', 'bldc_commutator/reset']))
    assert "message: 'reset; no active fault" in out


@pytest.mark.parametrize('argv,said', [
    (['call', 'bldc_commutator/enable', 'std_srvs/srv/Trigger'],
     '/bldc_commutator/enable is std_srvs/srv/SetBool, not std_srvs/srv/Trigger'),
    (['call', 'bldc_commutator/enable', '{data: 1}'], 'data: a bool must be true or false'),
    (['call', 'bldc_commutator/enable', 'std_srvs/srv/SetBool', '{dta: true}'],
     "dta: std_srvs/srv/SetBool_Request has no field 'dta'"),
    (['call', 'bldc_commutator/enable', '{data: [1'], 'VALUES is not YAML'),
    (['call', 'bldc_commutator/enabl', '--wait', '1'], 'no service /bldc_commutator/enabl'),
    (['call', 'x', 'std_msgs/msg/Float64'], "'std_msgs/msg/Float64' is not a service type"),
    (['call', 'x', 'std_srvs/srv/SetBool', '{data: true}', 'extra'], 'call takes NAME'),
    (['call', 'bldc_commutator/enable', '--timeout', '-1'], 'must be > 0'),
    (['type', 'no_service', '--wait', '0'], 'no service /no_service within 0 s'),
    (['call'], 'required'),
])
def test_service_mistakes_are_one_line(drive, argv, said):
    assert said in refused(run(SERVICE + argv))


# -- bldc_node ---------------------------------------------------------------------------------
def test_node_list_and_info(drive):
    names = ok(run(NODE + ['list', '--expect', 'bldc_commutator', '--expect', '/bldc_plant']))
    assert {'/bldc_commutator', '/bldc_plant'} <= set(names.splitlines())
    assert not any(n.startswith('/_') for n in names.splitlines())   # hidden: the tools' own
    assert any(n.startswith('/_bldc_node_') for n in ok(run(
        NODE + ['list', '-a', '--expect', 'bldc_plant'])).splitlines())
    lines = ('    /speed_command: std_msgs/msg/Float64',
             '    /hall: bldc_interfaces/msg/HallStop', '  Publishers:',
             '    /gates: bldc_interfaces/msg/GateCommand',
             '  Service Servers:', '    /bldc_commutator/enable: std_srvs/srv/SetBool',
             '    /bldc_commutator/set_parameters: rcl_interfaces/srv/SetParameters')
    # The node is known before all its endpoints may be: run again until they are announced.
    info = ok_once(NODE + ['info', 'bldc_commutator'],
                   lambda out: set(lines) <= set(out.splitlines()))
    assert info.startswith('/bldc_commutator\n  Subscribers:\n')
    for line in lines:
        assert line in info.splitlines(), info
    load = '    /load_torque: std_msgs/msg/Float64'
    plant = ok_once(NODE + ['info', '/bldc_plant'], lambda out: load in out.splitlines())
    assert load in plant.splitlines()
    assert 'no node /bldc_comutator within 1 s' in refused(
        run(NODE + ['info', 'bldc_comutator', '--wait', '1']))
    refused(run(NODE + ['info']))
    refused(run(NODE + ['list', '--wait', 'inf']))
    refused(run(NODE + ['info', 'x/', '--wait', '1']))


def test_a_missing_name_comes_with_the_closest_ones():
    from bldc_sim_pkg.cli.ros_tool import close_matches, is_hidden, listing
    known = ['/bldc_commutator', '/bldc_plant', '/_bldc_node_12']
    assert close_matches('/bldc_comutator', known) == ' (did you mean /bldc_commutator?)'
    assert close_matches('/xyz', known) == ''
    assert listing([f'/n{i}' for i in range(10)], limit=3) == '/n0, /n1, /n2, ... (7 more)'
    assert listing([]) == 'none'
    assert is_hidden('/_bldc_node_12') and is_hidden('/a/_action/x') and not is_hidden('/a/b')


# -- every command and subcommand -------------------------------------------------------------
@pytest.mark.parametrize('argv', [
    TOPIC, *[TOPIC + [c] for c in ('list', 'echo', 'hz', 'pub', 'info', 'type')],
    PARAM, *[PARAM + [c] for c in ('list', 'get', 'set', 'describe', 'dump')],
    SERVICE, *[SERVICE + [c] for c in ('list', 'type', 'call')],
    NODE, *[NODE + [c] for c in ('list', 'info')],
], ids=lambda argv: ' '.join(argv[2:]))
def test_every_command_has_help(argv):
    done = run(argv + ['--help'], timeout=TOOL)
    assert done.returncode == 0 and done.stdout.startswith('usage:'), done.stderr
