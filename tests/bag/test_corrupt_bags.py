"""Every bag command on corrupted copies of a recorded bag (tests/bag/corrupt.py): bit flips,
truncations, zeroed ranges, garbage appended, absurd footer and record fields, moved log times,
hostile metadata.yaml, missing files.

For every case: the exit code is 0 or 2, nothing prints a traceback, an error is one line on
stderr, nothing hangs (a timeout fails the test), the read commands (info, check, export, play,
bldc_compare) leave every file of the bag as it was, and `reindex` keeps only messages whose
bytes are the recording's (compared with the uncorrupted bag by topic, sequence and log time),
keeps every original file under another name, and says what it dropped. rosbags and mcap's
indexed reader are the oracle of what is readable: `check` fails every case either refuses,
and a case it calls sound both read whole, message for message as the bag layer does. The
commands run in-process on every case (their main functions, output captured) and as real
processes on one case of each class (play and bldc_compare only so, on an isolated ROS
domain). Hypothesis tries the pure parsers (metadata validation, the loss keys, the bounded
YAML loader)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml
from bag_oracles import mcap_raw, rosbags_raw
from corrupt import (
    Case,
    Corruptor,
    Outcome,
    file_hashes,
    recorded_messages,
    run_in_process,
    sample_bag,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from ros_isolation import Processes, ros_env  # noqa: E402

from bldc_sim_pkg.bag import BagError, open_bag
from bldc_sim_pkg.bag.metadata import (
    DROPPED_KEY,
    LOSS_KEY,
    LOSSLESS_KEY,
    MAX_YAML_DEPTH,
    bag_loss,
    load_yaml,
    validate_metadata,
)
from bldc_sim_pkg.cli.bag import main as bag_main

pytestmark = pytest.mark.slow          # seconds of CPU per test: make test only

BIN = Path(sys.executable).parent
REFERENCE = Path(__file__).resolve().parents[2] / 'bags' / 'rated_3hall'
TIMEOUT = 60.0               # s: a command that takes longer has hung (it takes well under 1 s)
PLAY_ARGS = ('--rate', '1000')


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp('recorded')
    bag = sample_bag(root / 'run')
    return bag, recorded_messages(bag)


@pytest.fixture(scope='module')
def cases(recorded, tmp_path_factory) -> list[Case]:
    bag, _ = recorded
    return list(Corruptor(bag, tmp_path_factory.mktemp('cases'), seed=1).every_class())


def assert_clean(case: Case, command: str, code: int | None, stdout: str, stderr: str,
                 prog: str = '') -> None:
    """Exit 0 or 2, no traceback, an error in one line; play's stderr otherwise only its
    warnings and its count."""
    where = (case.cls, case.name, command, code, stderr[-2000:])
    prog = prog or f'bldc_bag {command}'
    assert code in (0, 2), where
    assert 'Traceback' not in stdout + stderr, where
    lines = stderr.strip().splitlines()
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith(f'{prog}: error: '), where
    elif command == 'play':
        assert all(line.startswith(('bldc_bag play: warning: ', 'published ')) or
                   '[WARN]' in line for line in lines), where
    else:
        assert not lines, where


def in_process(argv: list[str]) -> Outcome:
    outcome = run_in_process(bag_main, argv, timeout=TIMEOUT)
    assert not outcome.hang, ('hang', argv)
    assert not outcome.crash, (argv, outcome.crash)
    return outcome


def test_the_sample_is_every_class(cases):
    assert {c.cls for c in cases} >= {
        'bitflip-any', 'bitflip-summary', 'bitflip-chunk', 'bitflip-outside',
        'truncate-boundary', 'truncate-random', 'zeroed', 'appended', 'footer',
        'record-fields', 'log-time', 'stale-times', 'relaid', 'repeated-message',
        'telemetry-layout', 'metadata-types', 'metadata-hostile', 'metadata-bitflip',
        'missing'}
    assert len(cases) >= 100


def read_by(reader, bag: Path) -> list[tuple[str, int, bytes]] | Exception:
    """What an independent reader reads of the bag, sorted, or why it refused it."""
    try:
        return sorted(reader(bag))
    except Exception as exc:  # noqa: BLE001 (any refusal, as the reader says it)
        return exc


def test_check_agrees_with_rosbags_and_mcap(cases):
    """A case rosbags or mcap's indexed reader refuses, check fails; a case check calls
    sound, both read whole, each message as the bag layer reads it. (rosbags is not given the
    hostile metadata.yaml that check refuses: its loader would expand a billion laughs.)"""
    refused = 0
    for case in cases:
        verdict = in_process(['check', str(case.path)])
        assert verdict.code in (0, 2), (case.cls, case.name, verdict.stderr)
        if verdict.code == 2 and case.cls == 'metadata-hostile':
            continue
        readers = {'rosbags': read_by(rosbags_raw, case.path),
                   'mcap': read_by(mcap_raw, case.path)}
        if any(isinstance(got, Exception) for got in readers.values()):
            refused += 1
            assert verdict.code == 2, (case.cls, case.name, readers, verdict.stdout)
        if verdict.code == 0:
            ours = sorted((m.topic, m.log_time, m.data) for m in open_bag(case.path).messages())
            for name, got in readers.items():
                assert got == ours, (case.cls, case.name, name, verdict.stdout,
                                     got if isinstance(got, Exception) else len(got), len(ours))
    assert refused >= 10                  # the oracle does refuse what it cannot read


def test_two_chunks_swapped_with_the_data_crc_recomputed_are_refused_everywhere(cases):
    """The summary's index then points at the wrong chunks: rosbags says its checksum does
    not match, and every command refuses the bag in one line, naming the index."""
    case = next(c for c in cases if c.cls == 'relaid' and 'data-section CRC' in c.name)
    assert 'Chunk checksum mismatch' in str(read_by(rosbags_raw, case.path))
    assert isinstance(read_by(mcap_raw, case.path), Exception)
    for argv in (['info', str(case.path)], ['check', str(case.path)],
                 ['export', str(case.path), '/text'], ['play', str(case.path)],
                 ['replay', str(case.path)]):
        outcome = in_process(argv)
        assert outcome.code == 2, (argv, outcome)
        assert "the summary's chunk index does not match the chunk" in outcome.stderr, outcome
    sound = next(c for c in cases if c.cls == 'relaid' and 'every CRC' in c.name)
    assert in_process(['check', str(sound.path)]).code == 0


def test_reindex_keeps_each_message_once(cases, recorded, tmp_path):
    """A chunk repeated (indexed or not) or one message written twice: check fails it (the
    repeat, or more messages than the recorder received); reindex keeps each message once,
    counts the repeats as dropped and calls the bag lossless no more; rosbags then reads the
    recording, each message once."""
    _, messages = recorded
    chosen = [c for c in cases if c.cls == 'repeated-message'
              or c.cls == 'relaid' and 'repeated' in c.name]
    assert len(chosen) == 3
    for case in chosen:
        work = tmp_path / case.path.parent.name
        shutil.copytree(case.path.parent, work)
        bag = work / case.path.name
        before = in_process(['check', str(bag)])
        assert before.code == 2, case.name
        assert 'repeats an earlier chunk' in before.stderr or (
            'the files hold 41 messages, the recorder received 40' in before.stderr), before
        outcome = in_process(['reindex', str(bag)])
        assert outcome.code == 0, outcome
        assert 'repeats an earlier chunk' in outcome.stdout or (
            'dropped 1 message written twice' in outcome.stdout), outcome.stdout
        assert 'no longer known lossless' in outcome.stdout, outcome.stdout
        assert surviving_messages_are_recorded(bag, messages) == len(messages)
        assert len(rosbags_raw(bag)) == len(messages)
        after = in_process(['check', str(bag)])
        assert after.code == 2 and 'dropped from damaged parts by bldc_bag reindex' in after.stderr
        info = in_process(['info', str(bag)])
        assert info.code == 0 and 'Lossless:     no (' in info.stdout, info.stdout


def test_export_refuses_a_telemetry_batch_that_does_not_match_its_layout(cases, tmp_path):
    """Telemetry of the older layout (Float64MultiArray, the columns in a label) whose batch
    does not describe its data, or names other columns than the first: exit 2, naming the
    message by its log time, no CSV left behind."""
    chosen = [c for c in cases if c.cls == 'telemetry-layout']
    assert len(chosen) == 3
    for k, case in enumerate(chosen):
        out = tmp_path / f'{k}.csv'
        outcome = in_process(['export', str(case.path), '/telemetry', '-o', str(out)])
        assert outcome.code == 2, (case.name, outcome)
        line = outcome.stderr.strip()
        assert 'the /telemetry message at log time 17' in line, line
        assert ('does not match its 6 values' in line if 'rows' in case.name
                else 'the columns t,ia,ic, the first one t,ia,ib' in line), line
        assert not out.exists()


def test_read_commands_leave_the_bag_as_it_was(cases):
    for case in cases:
        before = file_hashes(case.path.parent)
        for argv in (['info', str(case.path)], ['check', str(case.path)],
                     ['export', str(case.path), '/text'],
                     ['export', str(case.path), '/telemetry']):
            outcome = in_process(argv)
            assert_clean(case, argv[0], outcome.code, outcome.stdout, outcome.stderr)
        assert file_hashes(case.path.parent) == before, (case.cls, case.name)


def surviving_messages_are_recorded(bag: Path, recorded: dict, case: Case | None = None) -> int:
    """Every message left in the bag's .mcap files has the recording's bytes; how many."""
    got = recorded_messages(bag)
    for key, data in got.items():
        assert key in recorded and recorded[key] == data, (case, key)
    return len(got)


def test_reindex_keeps_only_what_it_can_trust(cases, recorded, tmp_path):
    _, messages = recorded
    for case in cases:
        work = tmp_path / case.path.parent.name
        shutil.copytree(case.path.parent, work, symlinks=True)
        bag = work / case.path.name
        originals = {v for v in file_hashes(work).values() if v[0] != 'dir'}
        outcome = in_process(['reindex', str(bag)])
        assert_clean(case, 'reindex', outcome.code, outcome.stdout, outcome.stderr)
        # nothing is lost: every original file is still there, under its name or another
        assert originals <= set(file_hashes(work).values()), (case.cls, case.name)
        after = in_process(['check', str(bag)])
        assert_clean(case, 'check', after.code, after.stdout, after.stderr)
        if outcome.code != 0:
            continue
        if not case.hostile:
            kept = surviving_messages_are_recorded(bag, messages, case)
            if kept < len(messages) and after.code == 0:
                # A clean check after a repair that lost messages: only a bag that had no
                # metadata.yaml to count them can say nothing about what it lost.
                assert not (bag / 'metadata.yaml.orig').exists(), (case.cls, case.name)
        if case.cls == 'bitflip-chunk':
            assert 'dropped 1 chunk' in outcome.stdout, (case.name, outcome.stdout)
            assert after.code == 2 and 'dropped from damaged parts' in after.stderr, after


def cut_and_flipped(source: Path, bag: Path, chunk: int) -> bytes:
    """`source` copied to `bag`, its file cut short inside the last chunk and one bit flipped
    in chunk number `chunk`; the damaged file's bytes."""
    shutil.copytree(source, bag)
    mcap = bag / f'{source.name}_0.mcap'
    chunks = Corruptor(source, bag.parent / 'unused')._chunks(mcap.name)
    data = bytearray(mcap.read_bytes()[:chunks[-1].offset + 20])
    data[chunks[chunk].end - 10] ^= 0x10
    mcap.write_bytes(bytes(data))
    return bytes(data)


@pytest.mark.parametrize('chunk', [0, 1])
def test_reindex_of_a_cut_short_bag_with_a_flipped_bit_is_no_laundering(recorded, tmp_path,
                                                                         chunk):
    """A recording cut short with one bit flipped inside a chunk: the chunk is dropped and
    counted, never rewritten with a fresh CRC, and check does not call the bag sound. The
    first chunk also holds the channels: without a summary, the later messages have no
    trusted topic and are dropped too."""
    source, messages = recorded
    bag = tmp_path / source.name
    data = cut_and_flipped(source, bag, chunk)
    mcap = bag / f'{source.name}_0.mcap'
    outcome = in_process(['reindex', str(bag)])
    assert outcome.code == 0, outcome.stderr
    assert 'dropped 1 chunk' in outcome.stdout and 'fails its CRC' in outcome.stdout
    assert 'no longer known lossless' in outcome.stdout
    assert (bag / f'{mcap.name}.damaged').read_bytes() == data
    assert (bag / 'metadata.yaml.orig').is_file()
    kept = surviving_messages_are_recorded(bag, messages)
    if chunk == 0:
        assert kept == 0 and 'on channels that no trusted record defines' in outcome.stdout
    else:
        assert 0 < kept < len(messages)
    check = in_process(['check', str(bag)])
    assert check.code == 2 and 'dropped from damaged parts by bldc_bag reindex' in check.stderr
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    assert custom[LOSSLESS_KEY] == 'false' and LOSS_KEY in custom
    dropped = yaml.safe_load(custom[DROPPED_KEY])
    assert sum(dropped.values()) == len(messages) - kept
    info = in_process(['info', str(bag)])
    assert info.code == 0 and 'Lossless:     no (' in info.stdout and 'dropped' in info.stdout
    # a second reindex finds nothing to repair, and the drop counts stay
    again = in_process(['reindex', str(bag)])
    assert again.code == 0 and 'nothing to repair' in again.stdout


def test_reindex_refuses_to_overwrite_a_kept_metadata_file(recorded, tmp_path):
    source, _ = recorded
    bag = tmp_path / source.name
    shutil.copytree(source, bag)
    mcap = bag / f'{source.name}_0.mcap'
    mcap.write_bytes(mcap.read_bytes()[:-100])
    (bag / 'metadata.yaml.orig').write_text('kept from before\n')
    before = file_hashes(bag)
    outcome = in_process(['reindex', str(bag)])
    assert outcome.code == 2 and 'metadata.yaml.orig already exists' in outcome.stderr
    assert file_hashes(bag) == before


def test_reindex_keeps_loss_counts_when_nothing_was_dropped(recorded, tmp_path):
    source, messages = recorded
    bag = tmp_path / source.name
    shutil.copytree(source, bag)
    mcap = bag / f'{source.name}_0.mcap'
    damaged = mcap.read_bytes() + b'\x00' * 5000               # garbage after the end
    mcap.write_bytes(damaged)
    old = (bag / 'metadata.yaml').read_text()
    outcome = in_process(['reindex', str(bag)])
    assert outcome.code == 0 and "loss counts kept" in outcome.stdout, outcome
    assert (bag / 'metadata.yaml.orig').read_text() == old
    assert (bag / f'{mcap.name}.damaged').read_bytes() == damaged
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    assert custom[LOSSLESS_KEY] == 'true' and DROPPED_KEY not in custom
    assert custom[LOSS_KEY] == yaml.safe_load(old)['rosbag2_bagfile_information'][
        'custom_data'][LOSS_KEY]
    assert in_process(['check', str(bag)]).code == 0
    assert len(recorded_messages(bag)) == len(messages)


def test_export_and_play_refuse_a_crc_failure_pointing_at_check(cases):
    chunk = next(c for c in cases if c.cls == 'bitflip-chunk')
    for argv in (['export', str(chunk.path), '/text'], ['play', str(chunk.path)]):
        outcome = in_process(argv)          # play refuses before it starts ROS
        assert outcome.code == 2, outcome
        assert 'a CRC check failed: bldc_bag check gives the details' in outcome.stderr


def run_process(argv: list[str], procs: Processes) -> tuple[int | None, str, str]:
    child = procs.start(argv, env=ros_env(), stderr=subprocess.PIPE)
    try:
        stdout, stderr = child.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        Processes.stop(child)
        return None, '', f'hang: {argv}'
    return child.returncode, stdout, stderr


def one_of_each_class(cases: list[Case]) -> list[Case]:
    seen: dict[str, Case] = {}
    for case in cases:
        seen.setdefault(case.cls, case)
    return list(seen.values())


FULL = ('bitflip-chunk', 'truncate-random', 'footer', 'appended', 'relaid',
        'metadata-hostile', 'missing')   # the classes every command runs on as a process
                                         # (play runs on all)


@pytest.mark.ros
def test_every_command_as_a_process(cases, tmp_path):
    chosen = one_of_each_class(cases)
    chosen += [c for c in cases if c.cls == 'log-time' and c not in chosen]

    def run_case(case: Case) -> list[tuple[Case, str, int | None, str, str]]:
        path = str(case.path)
        commands = [['play', path, *PLAY_ARGS]]
        if case.cls in FULL:
            commands += [['info', path], ['check', path], ['export', path, '/text']]
        out = []
        with Processes() as procs:
            before = file_hashes(case.path.parent)
            for command in commands:
                out.append((case, command[0], *run_process([str(BIN / 'bldc_bag'), *command],
                                                           procs)))
            assert file_hashes(case.path.parent) == before, (case.cls, case.name)
            if case.cls in FULL:
                work = tmp_path / case.path.parent.name
                shutil.copytree(case.path.parent, work, symlinks=True)
                for command in ('reindex', 'check'):
                    out.append((case, command, *run_process(
                        [str(BIN / 'bldc_bag'), command, str(work / case.path.name)], procs)))
        return out

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = [r for batch in pool.map(run_case, chosen) for r in batch]
    for case, command, code, stdout, stderr in results:
        assert code is not None, (case.cls, case.name, command, 'hang')
        assert_clean(case, command, code, stdout, stderr)
    plays = {case.name: (code, stderr) for case, command, code, _, stderr in results
             if command == 'play' and case.cls == 'log-time'}
    assert len(plays) == 5
    for name, (code, stderr) in plays.items():
        if '90 s later' in name:
            assert code == 0 and 'bldc_bag play: warning: no message for 90' in stderr, stderr
        else:                             # spans of days or years, or a log time of 0
            assert code == 2 and '--max-span' in stderr, (name, stderr)


def test_play_max_span_0_lifts_the_limit_and_bad_values_are_refused(cases):
    long = next(c for c in cases if c.cls == 'log-time' and '26 days' in c.name)
    outcome = in_process(['play', str(long.path), '--max-span', '-1'])
    assert outcome.code == 2 and '--max-span' in outcome.stderr
    refused = in_process(['play', str(long.path), '--max-span', '86400'])
    assert refused.code == 2 and 'about 26 days' in refused.stderr
    assert '--max-span 0 plays it anyway' in refused.stderr


@pytest.mark.ros
def test_compare_on_a_damaged_reference_bag(tmp_path):
    copy = tmp_path / 'reference' / REFERENCE.name
    shutil.copytree(REFERENCE, copy)
    corruptor = Corruptor(copy, tmp_path / 'cases', seed=3)
    chosen = [*corruptor.bit_flips(1, 'chunk'), *corruptor.truncations_at_random(1),
              next(corruptor.appended()), *list(corruptor.metadata_hostile())[:3]]
    with Processes() as procs:
        for case in chosen:
            before = file_hashes(case.path.parent)
            code, stdout, stderr = run_process(
                [str(BIN / 'bldc_compare'), str(case.path), str(REFERENCE)], procs)
            assert code is not None, ('hang', case.name)
            assert_clean(case, 'compare', code, stdout, stderr, prog='bldc_compare')
            # (a flipped bit in a zstd chunk can decompress to the same bytes: the reference
            # bags predate the data-section CRC, so nothing then says the file changed)
            assert code == 2 and str(case.path) in stderr or code == 0 and 'Hall' in stdout, (
                case.name, stderr)
            assert file_hashes(case.path.parent) == before


# -- the pure parsers ----------------------------------------------------------------------
scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False),
                    st.text(max_size=20))
documents = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=12), inner, max_size=4)),
    max_leaves=30)
FIELDS = ('storage_identifier', 'relative_file_paths', 'topics_with_message_count',
          'message_count', 'custom_data', 'version', 'files')


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(FIELDS), documents, max_size=len(FIELDS)))
def test_metadata_validation_accepts_or_names_the_field(fields):
    document = {'rosbag2_bagfile_information': {'storage_identifier': 'mcap', **fields}}
    try:
        info = validate_metadata(document, 'metadata.yaml')
    except BagError as exc:
        text = str(exc)
        assert '\n' not in text and text.startswith('metadata.yaml: ')
        return
    assert all(isinstance(p, str) and '..' not in p for p in info['relative_file_paths'])
    assert all(isinstance(v, str) for v in info['custom_data'].values())
    for entry in info['topics_with_message_count']:
        assert isinstance(entry['topic_metadata']['name'], str)
        assert isinstance(entry['message_count'], int) and entry['message_count'] >= 0
    assert info['message_count'] is None or info['message_count'] >= 0


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from((LOSS_KEY, DROPPED_KEY, LOSSLESS_KEY, 'other')),
                       st.one_of(st.text(max_size=40),
                                 documents.map(lambda d: yaml.safe_dump(d))), max_size=4))
def test_loss_keys_are_read_or_said_unreadable(custom):
    recorded = bag_loss(custom)
    assert all('\n' not in p for p in recorded.problems)
    assert recorded.lossless in (True, False, None)
    assert all(n >= 0 for n in recorded.dropped.values())
    if recorded.loss is not None:
        assert all(v >= 0 for counts in recorded.loss.values() for v in counts.values())


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=200), st.binary(max_size=200),
                 st.integers(1, 5000).map(lambda n: '[' * n + ']' * n),
                 st.integers(1, 3000).map(lambda n: '{a: ' * n + '1' + '}' * n)))
def test_bounded_yaml_loads_or_refuses_in_one_line(text):
    nested = isinstance(text, str) and text.startswith(('[' * (MAX_YAML_DEPTH + 1),
                                                         '{a: ' * (MAX_YAML_DEPTH + 1)))
    try:
        load_yaml(text, 'x')
    except BagError as exc:
        assert '\n' not in str(exc) and str(exc).startswith('x: ')
    else:
        assert not nested


def test_reindex_rebuilds_an_unreadable_metadata_file_keeping_it(recorded, tmp_path):
    """metadata.yaml nested 20,000 deep: every read command refuses it in one line; reindex
    rebuilds it from the files (the loss counts from the file's rosbag2 record) and keeps
    the old one."""
    source, messages = recorded
    bag = tmp_path / source.name
    shutil.copytree(source, bag)
    hostile = '[' * 20_000 + ']' * 20_000
    (bag / 'metadata.yaml').write_text(hostile)
    for argv in (['info', str(bag)], ['check', str(bag)], ['export', str(bag), '/text'],
                 ['play', str(bag)]):
        outcome = in_process(argv)
        assert outcome.code == 2 and 'metadata.yaml: ' in outcome.stderr, outcome
    outcome = in_process(['reindex', str(bag)])
    assert outcome.code == 0 and 'rebuilt from the .mcap files' in outcome.stdout, outcome
    assert (bag / 'metadata.yaml.orig').read_text() == hostile
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    assert custom[LOSSLESS_KEY] == 'true' and LOSS_KEY in custom
    assert in_process(['check', str(bag)]).code == 0
    assert len(recorded_messages(bag)) == len(messages)
