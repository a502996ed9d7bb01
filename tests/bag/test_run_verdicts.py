"""What the bag tools say about the runs a bag holds, and what replay refuses.

Each case is a copy of a reference bag (a real lock-step recording, bags/rated_3hall) changed
as a recording goes wrong: it starts after the run's first stop (the recorder joined late), it
ends before the plant's last stop (the plant's last status says more were sent), or while the
plant still ran; its lock-step topics had two publishers (two drives on one domain); its
replies, its description or its stops cannot be read. `info` and `check` say so (check fails a
part of a run unless --partial-ok), `replay` refuses what it cannot replay with exit code 2
and one line, `bldc_compare` refuses two drives mixed and warns of a part of a run. Then real
processes: two drives on one domain recorded together, and `bldc_bag record`'s line saying
when it records (or what it waits for). No timing is asserted.
"""

from __future__ import annotations

import json
import re
import signal
import sys
from pathlib import Path

import pytest
import yaml
from corrupt import run_in_process
from node_harness import COMMUTATOR, PLANT, Output, Processes  # noqa: E402

from bldc_commutator_pkg.interface import legacy
from bldc_commutator_pkg.interface.cdr import codec
from bldc_sim_pkg.bag import BagWriter, open_bag
from bldc_sim_pkg.bag.metadata import LOSS_KEY, LOSSLESS_KEY
from bldc_sim_pkg.cli.bag import main as bag_main
from bldc_sim_pkg.cli.compare import main as compare_main

REFERENCE = Path(__file__).resolve().parents[2] / 'bags'
SOURCE = REFERENCE / 'rated_3hall'
STOPS = 1543                     # the stops of the reference run (bags/README.md)
BAG_CMD = str(Path(sys.executable).parent / 'bldc_bag')
STRING = codec('std_msgs/msg/String')


def earliest_seq(data: bytes) -> int:
    return min(one.stop.seq for one in legacy.read_stops('bldc_interfaces/msg/HallStop', data))


def plant_status(stops: int, state: str) -> bytes:
    """A /diagnostics message as the plant publishes it, saying it sent `stops`."""
    from rclpy.serialization import serialize_message

    from bldc_commutator_pkg.node.messages import diagnostic_array
    return serialize_message(diagnostic_array(
        '/bldc_plant: plant', 'bldc_plant', ('ok', state, {'state': state, 'stops': str(stops)}),
        0))


def copy_of(dest: Path, *, keep=lambda m: True, change=lambda m: m.data, status: bytes = b'',
            publishers: dict[str, int] | None = None, without: tuple[str, ...] = ()) -> Path:
    """The reference bag rewritten: the messages `keep` keeps, their data through `change`,
    a plant status last if given, the recorder's loss report of what is written (with the
    `publishers` given per topic); the topics in `without` not even declared."""
    source = open_bag(SOURCE)
    written: dict[str, int] = {}
    with BagWriter(dest) as writer:
        for name, topic in source.topics.items():
            if name not in without:
                writer.add_topic(name, topic.type, offered_qos=topic.offered_qos)
        last = 0
        for m in source.messages():
            if not keep(m):
                continue
            writer.write(m.topic, change(m), m.log_time, m.publish_time, m.sequence)
            written[m.topic] = written.get(m.topic, 0) + 1
            last = max(last, m.log_time)
        if status:
            writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
            writer.write('/diagnostics', status, last + 1, last + 1)
            written['/diagnostics'] = 1
        report = {t: {'received': n, 'published': n, 'lost': 0,
                      'publishers': (publishers or {}).get(t, 1)} for t, n in written.items()}
        writer.custom_data[LOSS_KEY] = yaml.safe_dump(report, default_flow_style=True)
        writer.custom_data[LOSSLESS_KEY] = 'true'
    return dest


def run(main, *argv: str):
    outcome = run_in_process(main, list(argv), timeout=120)
    assert not outcome.crash and not outcome.hang, (argv, outcome.crash)
    return outcome


def one_line(outcome, prog: str) -> str:
    lines = outcome.stderr.strip().splitlines()
    assert outcome.code == 2 and len(lines) == 1, (outcome.code, outcome.stderr)
    assert lines[0].startswith(f'{prog}: error: ') and 'Traceback' not in outcome.stderr
    return lines[0]


# -- where a recording starts and ends in its run -------------------------------------------------
@pytest.mark.parametrize('name', ['rated_3hall', 'rated_6hall'])
def test_the_reference_bags_hold_their_whole_runs(name):
    check = run(bag_main, 'check', str(REFERENCE / name))
    assert check.code == 0 and check.stdout.strip().endswith(': ok'), check
    info = run(bag_main, 'info', str(REFERENCE / name))
    assert info.code == 0 and re.search(r'^Complete: +yes$', info.stdout, re.M), info.stdout
    assert re.search(r'^Run: +/hall: stops 0 to \d+; no plant status', info.stdout, re.M)


def test_a_recording_that_starts_inside_the_run(tmp_path):
    """The stops before stop 500 left out, with their replies and telemetry: a recorder that
    subscribed after the run began. Replay refuses it (a fresh commutator starts at stop 0)."""
    hall = [m for m in open_bag(SOURCE).messages(['/hall']) if earliest_seq(m.data) >= 500]
    start = hall[0].log_time
    bag = copy_of(tmp_path / 'late', keep=lambda m: m.log_time >= start
                  or m.topic.endswith('description'))
    first = earliest_seq(hall[0].data)
    check = run(bag_main, 'check', str(bag))
    line = one_line(check, 'bldc_bag check')
    assert f'a part of its run only: /hall starts at stop {first}, not 0' in line, line
    assert '--partial-ok accepts it' in line and 'hall_readers' in line
    accepted = run(bag_main, 'check', str(bag), '--partial-ok')
    assert accepted.code == 0, accepted
    assert f'a part of its run (accepted by --partial-ok): /hall starts at stop {first}' in (
        accepted.stdout) and accepted.stdout.strip().endswith(': ok')
    info = run(bag_main, 'info', str(bag))
    assert info.code == 0, info
    assert f'Complete:     no (a part of its run: /hall starts at stop {first}' in info.stdout
    assert f'Run:          /hall: stops {first} to {STOPS - 1}' in info.stdout
    assert f'starts at stop {first}' in one_line(run(bag_main, 'replay', str(bag)),
                                                 'bldc_bag replay')


@pytest.mark.parametrize(('stops', 'state', 'says'), [
    (STOPS + 300, 'finished', f'/hall ends at stop {STOPS - 1}, but the plant sent '
                              f'{STOPS + 300} stops (its last status)'),
    (1000, 'running', '/hall ends while the plant was still running: its last status in the '
                      f'bag (1000 stops, running) is older than the last stop, {STOPS - 1}'),
    (STOPS, 'finished', ''),
])
def test_where_a_recording_ends_in_its_run(tmp_path, stops, state, says):
    """The plant's last status counts the stops it sent: more than the recording holds, or a
    status older than the last stop that says the plant still ran, is a recording that ended
    inside the run; the same count as the recording's is the whole run."""
    bag = copy_of(tmp_path / 'ended', status=plant_status(stops, state))
    check = run(bag_main, 'check', str(bag))
    info = run(bag_main, 'info', str(bag))
    assert f'the plant sent {stops} (its last status: {state})' in info.stdout, info.stdout
    if not says:
        assert check.code == 0, check
        assert re.search(r'^Complete: +yes$', info.stdout, re.M), info.stdout
        return
    assert says in one_line(check, 'bldc_bag check')
    assert f'Complete:     no (a part of its run: {says}' in info.stdout
    replay = run(bag_main, 'replay', str(bag))        # what is there replays; the end is said
    assert replay.code == 0 and f'identical: {STOPS} of {STOPS} stops' in replay.stdout
    assert f'the recording is not the whole run ({says})' in replay.stderr, replay.stderr


def test_a_part_of_a_run_is_compared_with_a_warning(tmp_path):
    """bldc_compare says on stderr that a run is a part of its run; one too short to settle
    is no comparison, with its reason on stderr, and exit code 1."""
    hall = list(open_bag(SOURCE).messages(['/hall']))
    start = hall[int(len(hall) * 0.9)].log_time
    short = copy_of(tmp_path / 'short', keep=lambda m: m.log_time >= start
                    or m.topic.endswith('description'))
    outcome = run(compare_main, str(short), str(REFERENCE / 'rated_6hall'))
    assert outcome.code == 1, outcome
    warnings = outcome.stderr.strip().splitlines()
    assert all(w.startswith('bldc_compare: warning: 3-Hall: ') for w in warnings), warnings
    assert any('never reached steady state' in w for w in warnings), warnings
    assert any(f'{short} is a part of its run only (/hall starts at stop' in w
               for w in warnings), warnings
    assert 'no comparison: 3-Hall did not do what was asked (the warnings say why)' in (
        outcome.stdout)
    whole = run(compare_main, str(SOURCE), str(REFERENCE / 'rated_6hall'))
    assert whole.code == 0 and not whole.stderr, whole


# -- one drive per bag ---------------------------------------------------------------------------
@pytest.mark.parametrize('topic', ['/hall', '/gates'])
def test_two_publishers_on_a_lockstep_topic_are_two_drives_mixed(tmp_path, topic):
    bag = copy_of(tmp_path / 'mixed', publishers={topic: 2})
    said = f'{topic} had 2 publishers while it was recorded'
    assert said in one_line(run(bag_main, 'check', str(bag)), 'bldc_bag check')
    assert said in one_line(run(bag_main, 'check', str(bag), '--partial-ok'), 'bldc_bag check')
    assert said in one_line(run(bag_main, 'replay', str(bag)), 'bldc_bag replay')
    line = one_line(run(compare_main, str(bag), str(REFERENCE / 'rated_6hall')), 'bldc_compare')
    assert said in line and 'one run of one drive' in line
    info = run(bag_main, 'info', str(bag))
    assert info.code == 0 and f'Run:          {said}' in info.stdout, info.stdout


# -- what replay cannot read ---------------------------------------------------------------------
def described(text: str):
    def change(m):
        return STRING.encode({'data': text}) if m.topic == '/commutator_description' else m.data
    return change


@pytest.mark.parametrize(('case', 'words'), [
    ('description 20,000 levels deep', ['commutator_description', 'nested too deeply']),
    ('description of arrays 20,000 deep', ['commutator_description', 'nested too deeply']),
    ('description not JSON', ['is not a JSON description']),
    ('description without parameters', ['holds no "parameters" mapping']),
    ('description with a gain that is text', ["'kp'", 'must be a number']),
    ('description with a huge hall_count', ["'hall_count'"]),
    ('replies topic without a message', ['/gates holds no message']),
    ('no replies topic', ['no /gates topic to replay']),
    ('stops that do not decode', ['no stop on /hall to replay']),
])
def test_replay_refuses_what_it_cannot_read(tmp_path, case, words):
    changes = {
        'description 20,000 levels deep': dict(change=described(
            '{"parameters": ' + '{"a": ' * 20_000 + '1' + '}' * 20_000 + '}')),
        'description of arrays 20,000 deep': dict(change=described('[' * 20_000 + ']' * 20_000)),
        'description not JSON': dict(change=described('{parameters')),
        'description without parameters': dict(change=described('{"parameters": [1]}')),
        'description with a gain that is text': dict(change=described(
            json.dumps({'parameters': {'kp': 'fast'}}))),
        'description with a huge hall_count': dict(change=described(
            json.dumps({'parameters': {'hall_count': 10**30}}))),
        'replies topic without a message': dict(keep=lambda m: m.topic != '/gates'),
        'no replies topic': dict(keep=lambda m: m.topic != '/gates', without=('/gates',)),
        'stops that do not decode': dict(change=lambda m: m.data[:9] if m.topic == '/hall'
                                         else m.data),
    }
    bag = copy_of(tmp_path / 'bad', **changes[case])
    line = one_line(run(bag_main, 'replay', str(bag)), 'bldc_bag replay')
    for word in words:
        assert word in line, line
    if case == 'stops that do not decode':
        check = one_line(run(bag_main, 'check', str(bag)), 'bldc_bag check')
        assert re.search(r'/hall: \d+ messages the decoder refuses \(first: log time', check)


# -- every command on each case -----------------------------------------------------------------
@pytest.mark.slow
def test_every_command_on_each_case(tmp_path):
    """The probe's cases (a recording started late, one that ended early, two drives mixed, a
    description 20,000 levels deep, no replies) through every command that reads a bag: each
    answers as documented, a refusal in one line, never a traceback; their files are sound,
    and rosbags reads each whole, as the bag layer does. (check judges the record, not a
    description's contents or whether replies were recorded: replay refuses those.)"""
    from bag_oracles import rosbags_raw
    hall = [m for m in open_bag(SOURCE).messages(['/hall']) if earliest_seq(m.data) >= 500]
    cases = {      # name: (bag, check's exit code, replay's)
        'late': (copy_of(tmp_path / 'late', keep=lambda m: m.log_time >= hall[0].log_time
                         or m.topic.endswith('description')), 2, 2),
        'ended': (copy_of(tmp_path / 'ended', status=plant_status(STOPS + 300, 'finished')),
                  2, 0),
        'mixed': (copy_of(tmp_path / 'mixed', publishers={'/hall': 2}), 2, 2),
        'deep': (copy_of(tmp_path / 'deep', change=described('[' * 20_000 + ']' * 20_000)),
                 0, 2),
        'no replies': (copy_of(tmp_path / 'no_replies', keep=lambda m: m.topic != '/gates'),
                       0, 2),
    }
    for name, (bag, check_code, replay_code) in cases.items():
        info = run(bag_main, 'info', str(bag))
        assert info.code == 0 and 'Bag:' in info.stdout, (name, info)
        check = run(bag_main, 'check', str(bag))
        if check_code:
            one_line(check, 'bldc_bag check')
        else:
            assert check.code == 0 and check.stdout.strip().endswith(': ok'), (name, check)
        csv = tmp_path / f'{name}.csv'
        export = run(bag_main, 'export', str(bag), '/telemetry', '-o', str(csv))
        assert export.code == 0 and csv.stat().st_size > 0, (name, export)
        replay = run(bag_main, 'replay', str(bag))
        assert replay.code == replay_code, (name, replay)
        if replay_code == 2:
            one_line(replay, 'bldc_bag replay')
        compare = run(compare_main, str(bag), str(REFERENCE / 'rated_6hall'))
        if name in ('mixed', 'deep'):         # no one run's record; no description to read
            one_line(compare, 'bldc_compare')
        else:
            assert compare.code in (0, 1) and 'figure' in compare.stdout, (name, compare)
        reindex = run(bag_main, 'reindex', str(bag))
        assert reindex.code == 0 and 'nothing to repair' in reindex.stdout, (name, reindex)
        assert sorted(rosbags_raw(bag)) == sorted(
            (m.topic, m.log_time, m.data) for m in open_bag(bag).messages()), name


# -- over DDS ------------------------------------------------------------------------------------
@pytest.mark.ros
def test_two_drives_on_one_domain_recorded_together_are_refused(tmp_path):
    """Two plants and two commutators in one namespace on one domain (a leftover run, or
    another drive): the recorder counts two publishers on hall and on gates, and check,
    replay and bldc_compare refuse the bag as no one run's record."""
    bag = tmp_path / 'two_drives'
    with Processes() as procs:
        recorder = procs.start([BAG_CMD, 'record', '-o', str(bag), '--topics', '/hall', '/gates',
                                '/telemetry', '/plant_description', '/commutator_description'])
        out = Output(recorder)
        drive = ['--ros-args', '-p', 'duration:=0.0', '-p', 'watchdog_timeout:=600.0']
        for _ in range(2):
            procs.start(COMMUTATOR)
            procs.start(PLANT + drive)
        out.wait_for(r'^recording to .*: 5 topics', timeout=120)
        for topic in ('/hall', '/gates'):       # said as soon as the recorder sees them
            out.wait_for(rf'^bldc_bag record: warning: {topic} has had 2 publishers while '
                         'recorded: two drives', timeout=120)
        for child in procs.children[1:]:
            Processes.stop(child)
        assert Processes.stop(recorder) == 0, out.text()
    report = yaml.safe_load(yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data'][LOSS_KEY])
    assert report['/hall']['publishers'] == 2 and report['/gates']['publishers'] == 2, report
    check = one_line(run(bag_main, 'check', str(bag)), 'bldc_bag check')
    assert '/gates had 2 publishers' in check and '/hall had 2 publishers' in check, check
    assert 'publishers' in one_line(run(bag_main, 'replay', str(bag)), 'bldc_bag replay')


@pytest.mark.ros
def test_record_says_when_it_records_and_what_it_waits_for(tmp_path):
    """A topic named that is not there yet: after a second the recorder says it waits for it;
    once its publisher (a running drive) is matched, that it records it, naming it; what it
    records from then on is in the bag. With -a on a domain where the drive runs, the line
    names its topics."""
    bag, everything = tmp_path / 'hall_only', tmp_path / 'all'
    with Processes() as procs:
        recorder = procs.start([BAG_CMD, 'record', '-o', str(bag), '--topics', 'hall'])
        out = Output(recorder)
        out.wait_for(r'^bldc_bag record: waiting for /hall \(not on the graph yet\)',
                     timeout=120)
        procs.start(COMMUTATOR)
        procs.start(PLANT + ['--ros-args', '-p', 'duration:=0.0', '-p',
                             'watchdog_timeout:=600.0', '-p', 'hall_readers:=2'])
        line = out.wait_for(r'^recording to ', timeout=120)
        assert re.match(rf'recording to {re.escape(str(bag))}: 1 topic \(/hall\), '
                        r'[\d.]+ s after the start$', line), line
        everything_rec = procs.start([BAG_CMD, 'record', '-o', str(everything), '-a'])
        all_out = Output(everything_rec)
        line = all_out.wait_for(r'^recording to ', timeout=120)
        assert '/hall' in line and '/gates' in line and '/telemetry' in line, line
        recorder.send_signal(signal.SIGINT)
        everything_rec.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=60) == 0 and everything_rec.wait(timeout=60) == 0
    assert open_bag(bag).info().counts['/hall'] > 0
    assert open_bag(everything).info().counts['/hall'] > 0
