"""bldc_bag replay: recorded lock-step runs fed back into a fresh commutator.

Four short runs (3 and 6 Halls, voltage and current mode, the current loop delegated to the
plant) are recorded together by `bldc_bag record` from real plant_node and commutator_node
processes on an isolated domain, one drive per namespace. Replayed in process, each is
identical stop for stop (as many stops as the plant sent); a changed gain or duty limit
diverges, and the report names the first divergent stop with both answers (exit 1); over DDS
(--node) a fresh commutator_node answers them identically; the reference bags replay
identical; stops recorded out of order or twice are put in order; every user mistake is one
line on stderr and exit code 2. No timing is asserted.
"""

from __future__ import annotations

import csv
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_isolation import Processes, ros_env  # noqa: E402

from bldc_commutator_pkg.interface.wire import decode_gates, decode_stop
from bldc_sim_pkg.bag import BagWriter, open_bag
from bldc_sim_pkg.cli.bag import main as bag_main
from bldc_sim_pkg.replay import InProcessCommutator, Recording, Summary, compare
from bldc_sim_pkg.replay import starting_values as start_values

pytestmark = pytest.mark.slow          # seconds of CPU per test: make test only

PY = sys.executable
BAG_CMD = str(Path(PY).parent / 'bldc_bag')
PLANT = [PY, '-m', 'bldc_sim_pkg.nodes.plant_node']
COMMUTATOR = [PY, '-m', 'bldc_commutator_pkg.node.commutator_node']
REFERENCE = Path(__file__).resolve().parents[2] / 'bags'
# The reference bags as recorded before bldc_interfaces (JointState stops, Float64MultiArray
# replies and telemetry): read through the legacy decoder.
LEGACY = Path(__file__).resolve().parents[1] / 'fixtures' / 'legacy_bags'
DURATION = 0.15
SPEED = 167.55
# namespace -> (Hall count, control mode)
DRIVES = {'v3': (3, 'voltage'), 'v6': (6, 'voltage'), 'c3': (3, 'current'),
          'c6': (6, 'current')}
TOPICS = ('hall', 'gates', 'commutator_description')


def commutator_args(ns: str) -> list[str]:
    halls, mode = DRIVES[ns]
    args = COMMUTATOR + ['--ros-args', '-r', f'__ns:=/{ns}', '-p', f'hall_count:={halls}',
                         '-p', f'speed_setpoint:={SPEED}']
    return args + (['-p', f'control_mode:={mode}'] if mode != 'voltage' else [])


def plant_args(ns: str) -> list[str]:
    halls, _ = DRIVES[ns]
    return PLANT + ['--ros-args', '-r', f'__ns:=/{ns}', '-p', f'hall_count:={halls}',
                    '-p', f'duration:={DURATION}', '-p', 'hall_readers:=2']


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> tuple[Path, dict[str, int]]:
    """One bag of the four drives' lock-step traffic; the stops each plant says it sent."""
    bag = tmp_path_factory.mktemp('replay') / 'four_drives'
    names = '|'.join(DRIVES)
    with Processes() as procs:
        recorder = procs.start([BAG_CMD, 'record', '-o', str(bag), '-e',
                                f'^/({names})/({"|".join(TOPICS)})$'])
        commutators = [procs.start(commutator_args(ns)) for ns in DRIVES]
        plants = {ns: procs.start(plant_args(ns)) for ns in DRIVES}   # wait for the recorder
        sent = {}
        for ns, plant in plants.items():
            out, _ = plant.communicate(timeout=240)
            assert plant.returncode == 0, out
            sent[ns] = int(re.search(r'finished: .* (\d+) stops', out).group(1))
        for child in commutators:                 # their last replies acknowledged first
            assert Processes.stop(child) == 0
        time.sleep(1.0)
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=60)
        assert recorder.returncode == 0, out
    return bag, sent


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    code = bag_main(['replay', *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line_error(code: int, err: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (code, err)
    assert lines[0].startswith('bldc_bag replay: error: ') and 'Traceback' not in err, err
    return lines[0]


def replayed(bag: Path, ns: str, **overrides) -> tuple[Summary, list]:
    recording = Recording(bag, ns)
    values = start_values(recording.description, overrides, recording.source)
    summary = Summary()
    comparisons = list(compare(recording, InProcessCommutator(values), summary))
    return summary, comparisons


# -- in process ----------------------------------------------------------------------------------
@pytest.mark.parametrize('ns', list(DRIVES))
def test_each_mode_replays_identical_stop_for_stop(recorded, ns, capsys):
    bag, sent = recorded
    code, out, err = run([str(bag), '--namespace', ns], capsys)
    assert code == 0, out + err
    assert f'identical: {sent[ns]} of {sent[ns]} stops' in out
    assert 'stops/s' in err
    summary, comparisons = replayed(bag, ns)
    assert summary.stops == sent[ns] and summary.differing == 0
    assert [c.seq for c in comparisons] == list(range(sent[ns]))
    assert all(c.recorded is not None and c.recorded == c.replayed for c in comparisons)
    if DRIVES[ns][1] == 'current':          # the plant ran the current loop on its shadow
        assert summary.ticks > 0 and summary.ticks_differing == 0
        assert any(c.ticks for c in comparisons)
    else:                                    # and with predictions, most stops got no reply
        assert sum(1 for m in open_bag(bag).messages(topics=[f'/{ns}/gates'])) < sent[ns]


@pytest.mark.parametrize(('ns', 'param'), [('v6', 'kp:=0.003'), ('v3', 'duty_max:=0.5'),
                                           ('c6', 'current_kp:=0.2')])
def test_a_changed_commutator_diverges_and_the_report_names_where(recorded, ns, param,
                                                                   capsys, tmp_path):
    bag, sent = recorded
    table = tmp_path / 'stops.csv'
    code, out, err = run([str(bag), '--namespace', ns, '-p', param, '--max-report', '3',
                          '-o', str(table)], capsys)
    assert code == 1, out + err
    name, value = param.split(':=')
    summary, comparisons = replayed(bag, ns, **{name: float(value)})
    first = summary.first
    assert first is not None and summary.differing > 0
    lines = out.splitlines()
    divergence = next(line for line in lines if line.startswith('first divergence'))
    assert divergence.startswith(f'first divergence at stop {first.seq}, t = '
                                 f'{first.stamp_ns // 10**9}.{first.stamp_ns % 10**9:09d} s')
    assert 'recorded Q1..Q6' in divergence and 'replayed Q1..Q6' in divergence
    if first.ticks_differing:
        assert 'current-loop ticks' in divergence
    else:
        assert first.recorded.text() in divergence and first.replayed.text() in divergence
    assert f'differing: {summary.differing} of {sent[ns]} stops' in out
    shown = [line for line in lines if line.startswith('stop ')]
    assert len(shown) == min(3, summary.differing)
    if summary.differing > 3:
        assert f'... and {summary.differing - 3} more differing stops' in out
    with table.open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == sent[ns]
    assert [int(r['stop']) for r in rows] == list(range(sent[ns]))
    assert sum(r['equal'] == '0' for r in rows) == summary.differing


def rewritten(bag: Path, copy: Path, ns: str, order) -> None:
    """A copy of one drive's stops and replies, in the order `order` gives the recorded
    messages: a list of (message, publish time)."""
    source = open_bag(bag)
    names = [f'/{ns}/{name}' for name in TOPICS]
    with BagWriter(copy) as writer:
        for name in names:
            writer.add_topic(name, source.topics[name].type)
        for k, (m, published) in enumerate(order(list(source.messages(topics=names)))):
            writer.write(m.topic, m.data, 1000 + k, published)


def test_a_stop_0_taken_after_later_stops_is_not_a_new_run(recorded, tmp_path, capsys):
    """A recorder that falls behind drains one topic after another: the hall stops of a
    current-mode run (0 and the first edges) can be taken after the replies that followed
    them. Their publish times say they came first: one run, replayed identical."""
    bag, sent = recorded
    copy = tmp_path / 'hall_last'
    rewritten(bag, copy, 'c6', lambda ms: [(m, m.publish_time) for m in ms
                                          if not m.topic.endswith('/hall')]
              + [(m, m.publish_time) for m in ms if m.topic.endswith('/hall')])
    code, out, err = run([str(copy)], capsys)
    assert code == 0, out + err
    assert f'identical: {sent["c6"]} of {sent["c6"]} stops' in out
    summary, _ = replayed(copy, 'c6')
    assert summary.runs == 1


def test_a_restarted_plant_is_a_new_run_replayed_from_power_on(recorded, tmp_path, capsys):
    """The same run recorded twice, the second published after the first (a plant started
    again against the same commutator): two runs, each replayed identical from power-on. The
    second run is stored as a recorder that fell behind would drain it, one topic after
    another: its replies (with the states of the delegated current loop) first, its hall
    stops (stop 0 among them) last. Publish times put each in its run."""
    bag, sent = recorded
    copy = tmp_path / 'twice'

    topics = ('/gates', '/hall')

    def drained(ms):
        return sorted(ms, key=lambda m: topics.index(m.topic[3:]) if m.topic[3:] in topics
                      else -1)
    rewritten(bag, copy, 'c6', lambda ms: [(m, m.publish_time) for m in ms]
              + [(m, m.publish_time + 10**10) for m in drained(ms)])
    code, out, err = run([str(copy)], capsys)
    assert code == 0, out + err
    summary, comparisons = replayed(copy, 'c6')
    assert summary.runs == 2 and summary.stops == 2 * sent['c6'] and summary.differing == 0
    assert all(c.recorded is not None for c in comparisons)
    assert [c.seq for c in comparisons] == 2 * list(range(sent['c6']))


def test_the_reference_bags_replay_identical(capsys):
    counts = {}
    for name in ('rated_3hall', 'rated_6hall'):
        code, out, err = run([str(REFERENCE / name)], capsys)
        assert code == 0, out + err
        found = re.search(r'^identical: (\d+) of \1 stops$', out, re.M)
        assert found, out
        counts[name] = int(found.group(1))
    assert counts == {'rated_3hall': 1543, 'rated_6hall': 1884}


def test_bags_made_before_the_speed_loop_changed_replay_every_stop_and_say_they_differ(capsys):
    """Recorded with the legacy layouts and the older speed loop: read whole, and the change
    in the commutator found at the first stop that carries a duty."""
    for name, stops in (('rated_3hall', 1549), ('rated_6hall', 1897)):
        code, out, err = run([str(LEGACY / name)], capsys)
        assert code == 1, out + err
        found = re.search(r'^differing: (\d+) of (\d+) stops$', out, re.M)
        assert found and int(found.group(2)) == stops, out
        assert int(found.group(1)) > stops // 2
        assert re.search(r'^first divergence at stop [12], t = 0\.000500000 s', out, re.M), out


def test_stops_recorded_out_of_order_or_twice_are_replayed_in_seq_order(recorded, tmp_path,
                                                                         capsys):
    """Arrival order is not seq order: the replies come from another process, so a recorder
    interleaves them with the stops as they come. A copy of a current-mode recording whose
    gates messages arrive up to 40 messages late, and with some stops sent twice (re-sends,
    right after the first), is replayed in seq order, each stop once."""
    bag, sent = recorded
    source = open_bag(bag)
    names = [f'/c3/{name}' for name in TOPICS]
    messages = list(source.messages(topics=names))
    rng = random.Random(5)
    keys = [k + (rng.uniform(0, 40) if m.topic.endswith('/gates') else 0)
            for k, m in enumerate(messages)]
    shuffled = [m for _, m in sorted(zip(keys, messages, strict=True), key=lambda p: p[0])]
    arrived = []
    twice = 0
    for k, m in enumerate(shuffled):
        arrived.append(m)
        if m.topic.endswith('/hall') and k % 3 == 0:
            arrived.append(m)
            twice += 1
    assert arrived != messages and twice
    copy = tmp_path / 'shuffled'
    with BagWriter(copy) as writer:
        for name in names:
            writer.add_topic(name, source.topics[name].type)
        for k, m in enumerate(arrived):       # as a recorder stores them: publish times kept
            writer.write(m.topic, m.data, 1000 + k, m.publish_time)
    code, out, err = run([str(copy)], capsys)
    assert code == 0, out + err
    assert f'identical: {sent["c3"]} of {sent["c3"]} stops' in out
    original = Recording(bag, 'c3')              # a plant re-sends a stop its answer missed
    assert sum(1 for _ in original.stops()) == sent['c3']
    assert f'{twice + original.duplicates} stops recorded twice' in err


def test_a_recording_that_starts_after_stop_0_is_refused(recorded, tmp_path, capsys):
    bag, _ = recorded
    source = open_bag(bag)
    copy = tmp_path / 'late'
    first = None
    with BagWriter(copy) as writer:
        for name in ('/v3/hall', '/v3/gates', '/v3/commutator_description'):
            writer.add_topic(name, source.topics[name].type)
        for m in source.messages(topics=['/v3/hall', '/v3/gates',
                                         '/v3/commutator_description']):
            if m.topic == '/v3/hall':
                stop = decode_stop(m.data)
                if stop.seq < 10:
                    continue
                if first is None:      # the stops predictions answered come with it
                    first = stop.predicted[0][0] if stop.predicted else stop.seq
            writer.write(m.topic, m.data, m.log_time)
    line = one_line_error(*run([str(copy)], capsys)[::2])
    assert f'starts at stop {first}' in line and 'not at stop 0' in line


def test_the_current_ticks_travel_in_the_current_mode_recordings(recorded):
    bag, _ = recorded
    stops = [decode_stop(m.data) for m in open_bag(bag).messages(topics=['/c6/hall'])]
    assert sum(1 for s in stops if s.ticks) > 10
    states = [decode_gates(m.data).delegation for m in open_bag(bag).messages(
        topics=['/c6/gates'])]
    assert any(d is not None and d.state is not None for d in states)


# -- over DDS ------------------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.parametrize('ns', ['v6', 'c3'])
def test_a_running_commutator_node_answers_the_recording_identically(recorded, ns):
    bag, sent = recorded
    with Processes() as procs:
        procs.start(commutator_args(ns))
        replay = procs.start([BAG_CMD, 'replay', str(bag), '--namespace', ns, '--node',
                              '--timeout', '60'], stderr=subprocess.PIPE)
        out, err = replay.communicate(timeout=300)
    assert replay.returncode == 0, out + err
    assert f'identical: {sent[ns]} of {sent[ns]} stops' in out
    assert 'into commutator_node over DDS' in out
    assert 'warning' not in err, err


@pytest.mark.ros
def test_no_commutator_to_answer_is_one_line_and_exit_2(recorded):
    bag, _ = recorded
    done = subprocess.run([BAG_CMD, 'replay', str(bag), '--namespace', 'v3', '--node',
                           '--timeout', '1', '--ros-args', '-r', '/v3/hall:=/nobody/hall'],
                          capture_output=True, text=True, env=ros_env(), timeout=120)
    line = one_line_error(done.returncode, done.stderr)
    assert 'no commutator on /v3/hall' in line and 'within 1 s' in line


# -- mistakes ------------------------------------------------------------------------------------
def telemetry_only_bag(path: Path) -> Path:
    with BagWriter(path) as writer:
        writer.add_topic('/telemetry', 'std_msgs/msg/Float64MultiArray')
        writer.write('/telemetry', b'\x00\x01\x00\x00' + bytes(12), 1)
    return path


@pytest.mark.parametrize(('argv', 'words'), [
    (['/nonexistent/bag'], ['no such file or directory']),
    (['{tmp}'], ['not a bag']),
    (['{telemetry}'], ['no /hall or /gates topic', 'its topics: /telemetry',
                       'reference bags in bags/ carry them']),
    (['{bag}'], ['4 drives', '--namespace']),
    (['{bag}', '--namespace', 'nowhere'], ['no /nowhere/hall']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=nan'], ["'kp'", 'must be finite, got nan']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=inf'], ["'kp'", 'must be finite']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=-.inf'], ["'kp'", 'must be finite']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=20.0'], ["'kp'", '[0, 10]', '20.0']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=1'], ["'kp'", 'must be a float']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=fast'], ["'kp'", 'must be a number']),
    (['{bag}', '--namespace', 'v3', '-p', 'kpp:=0.003'], ["unknown parameter 'kpp'",
                                                          'did you mean kp']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp=0.003'], ['NAME:=VALUE']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:='], ['no value']),
    (['{bag}', '--namespace', 'v3', '-p', 'kp:=[0.1'], ['not YAML']),
    (['{bag}', '--namespace', 'v3', '-p', 'hall_count:=4'], ["'hall_count'", '3, 6']),
    (['{bag}', '--namespace', 'v3', '-p', 'control_mode:=torque'], ['speed_setpoint']),
    (['{bag}', '--namespace', 'v3', '--commutator-params', '/nonexistent.yaml'],
     ['/nonexistent.yaml']),
    (['{bag}', '--namespace', 'v3', '--commutator-params', '{params}'],
     ['no parameters for /v3/bldc_commutator']),
    (['{bag}', '--namespace', 'v3', '-o', '{existing}'], ['already exists']),
    (['{bag}', '--namespace', 'v3', '--ros-args', '-r', 'a:=b'], ['--node']),
    (['{bag}', '--namespace', 'v3', '--max-report', '-1'], ['--max-report']),
    (['{damaged}', '--namespace', 'v3'], ['damaged', 'bldc_bag check']),
])
def test_each_mistake_is_one_line_and_exit_2(recorded, tmp_path, argv, words, capsys):
    bag, _ = recorded
    params = tmp_path / 'plant.yaml'
    params.write_text('bldc_plant:\n  ros__parameters:\n    duration: 1.0\n')
    existing = tmp_path / 'taken.csv'
    existing.write_text('keep me\n')
    damaged = tmp_path / 'damaged'
    if '{damaged}' in argv:
        shutil.copytree(bag, damaged)
        mcap = next(damaged.glob('*.mcap'))
        data = bytearray(mcap.read_bytes())
        data[len(data) // 2] ^= 0xFF
        mcap.write_bytes(bytes(data))
    fill = {'{tmp}': str(tmp_path), '{bag}': str(bag), '{params}': str(params),
            '{existing}': str(existing), '{damaged}': str(damaged),
            '{telemetry}': str(telemetry_only_bag(tmp_path / 'telemetry_only'))}
    try:
        code, _, err = run([fill.get(a, a) for a in argv], capsys)
    except SystemExit as exc:                 # argparse's own refusals
        code, err = exc.code, capsys.readouterr().err
    line = one_line_error(code, err)
    for word in words:
        assert word in line, line
    assert existing.read_text() == 'keep me\n'


def test_a_params_file_and_p_override_the_recording_in_that_order(recorded, tmp_path, capsys):
    bag, sent = recorded
    params = tmp_path / 'commutator.yaml'
    params.write_text('/**:\n  ros__parameters:\n    kp: 0.003\n    speed_edges: 0\n')
    code, out, _ = run([str(bag), '--namespace', 'v6', '--commutator-params', str(params)],
                       capsys)
    assert code == 1 and 'overridden: kp 0.003, speed_edges None' in out
    code, out, _ = run([str(bag), '--namespace', 'v6', '--commutator-params', str(params),
                        '-p', 'kp:=0.002'], capsys)         # back to the recorded gain
    assert code == 0 and f'identical: {sent["v6"]} of {sent["v6"]} stops' in out
