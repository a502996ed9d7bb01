"""The bags open in Foxglove: every schema is one its ROS 2 reader decodes.

Foxglove reads a rosbag2 MCAP file by its `ros2` profile, `cdr` messages and `ros2msg` schemas:
the type's .msg text, then for every nested type a line of 80 `=`, `MSG: pkg/Type` and that
type's text. A nested type left out, or a section it cannot parse, and the topic shows no
messages. Checked here for the reference bags and for a fresh recording of every topic of a
running drive (bldc_launch -o, which records with `bldc_bag record`):

- the file's profile, every channel's encoding and every schema's encoding and name;
- the schema text is the installed definition with every nested type, each section parsed by
  this test's own reading of the .msg grammar (every field type a primitive or a section);
- mcap-ros2-support, an independent ros2msg parser and CDR decoder, decodes every message,
  and for bags/rated_3hall what it decodes equals the project's own decoders.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from node_harness import LAUNCH, Output, Processes  # noqa: E402

from bldc_commutator_pkg.interface import cdr, wire  # noqa: E402
from bldc_commutator_pkg.interface.msgdef import message_definition  # noqa: E402

BAGS = Path(__file__).resolve().parents[2] / 'bags'
SEPARATOR = '=' * 80
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
FIELD = re.compile(r'^([A-Za-z][\w/]*)(?:<=\d+)?(?:\[(?:<=)?\d*\])?\s+([A-Za-z]\w*)\s*(=)?')


def mcap_files(bag: Path) -> list[Path]:
    return sorted(bag.glob('*.mcap'), key=lambda p: int(p.stem.rsplit('_', 1)[1]))


def sections(name: str, text: str) -> dict[str, str]:
    """'pkg/Type' -> its definition text, for the top-level type and every MSG: section."""
    parts = text.split('\n' + SEPARATOR + '\n')
    pkg, _, type_name = name.split('/')
    found = {f'{pkg}/{type_name}': parts[0]}
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        assert head.startswith('MSG: '), head
        found[head[len('MSG: '):].strip()] = body
    return found


def check_schema(name: str, text: str) -> None:
    assert re.fullmatch(r'\w+/msg/\w+', name), name
    assert '\r' not in text
    defined = sections(name, text)
    for section, body in defined.items():
        pkg = section.split('/')[0]
        for raw in body.splitlines():
            line = raw.split('#', 1)[0].strip()
            if not line:
                continue
            match = FIELD.match(line)
            assert match, (section, line)
            base, is_constant = match.group(1), match.group(3)
            if base in PRIMITIVES or is_constant:
                continue
            full = base if '/' in base else ('builtin_interfaces/' + base if base in
                                             ('Time', 'Duration') else f'{pkg}/{base}')
            full = full.replace('/msg/', '/')
            assert full in defined, f'{name}: {section} uses {full}, which is not in the schema'


def check_bag(bag: Path) -> dict[str, list]:
    """Every schema checked, every message decoded by mcap-ros2-support; topic -> (raw bytes,
    decoded) pairs."""
    out: dict[str, list] = {}
    files = mcap_files(bag)
    assert files, bag
    for path in files:
        with open(path, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            assert reader.get_header().profile == 'ros2'
            summary = reader.get_summary()
            assert summary is not None
            for schema in summary.schemas.values():
                assert schema.encoding == 'ros2msg', schema.name
                check_schema(schema.name, schema.data.decode())
                assert schema.data.decode() == message_definition(schema.name), schema.name
            for channel in summary.channels.values():
                assert channel.message_encoding == 'cdr', channel.topic
                assert channel.schema_id in summary.schemas, channel.topic
            counts = dict(summary.statistics.channel_message_counts)
            got: dict[int, int] = {}
            for _schema, channel, message, decoded in reader.iter_decoded_messages():
                got[channel.id] = got.get(channel.id, 0) + 1
                out.setdefault(channel.topic, []).append((message.data, decoded))
            assert got == counts, path
    return out


def same(record, decoded) -> bool:
    """A record of the project's codec holds what mcap-ros2-support decoded."""
    if hasattr(record, '_fields'):
        return all(same(getattr(record, f), getattr(decoded, f)) for f in record._fields)
    if isinstance(record, (tuple, list, bytes, np.ndarray)):
        a, b = list(record), list(decoded)
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return record == decoded


def check_decoded(messages: dict[str, list], types: dict[str, str]) -> None:
    """Every message the project's codec decodes equals what the independent reader did."""
    for topic, pairs in messages.items():
        codec = cdr.Codec(types[topic])
        for raw, decoded in pairs:
            assert same(codec.decode(raw), decoded), topic


def topic_types(bag: Path) -> dict[str, str]:
    from bldc_sim_pkg.bag import open_bag
    return {name: topic.type for name, topic in open_bag(bag).topics.items()}


@pytest.mark.parametrize('name', ['rated_3hall', 'rated_6hall'])
def test_the_reference_bags_decode_in_a_ros2_reader(name):
    messages = check_bag(BAGS / name)
    assert set(messages) == {'/telemetry', '/plant_description', '/commutator_description',
                             '/hall', '/gates'}
    check_decoded(messages, topic_types(BAGS / name))
    for topic in ('/plant_description', '/commutator_description'):
        for _, decoded in messages[topic]:
            assert isinstance(json.loads(decoded.data), dict)
    samples = 0
    for raw, decoded in messages['/telemetry']:
        columns, table = wire.decode_telemetry(raw)
        for k, column in enumerate(columns):
            assert np.array_equal(np.asarray(list(getattr(decoded, column)), dtype=float),
                                  table[:, k]), column
        samples += table.shape[0]
    if name == 'rated_3hall':
        assert samples >= 12000                           # 0.6 s at 20 kHz, every sample
    for raw, decoded in messages['/hall']:
        assert decoded.seq == wire.decode_stop(raw).seq


@pytest.mark.ros
def test_a_recording_of_every_topic_decodes_in_a_ros2_reader(tmp_path):
    bag = tmp_path / 'all_topics'
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ['--composed', '--duration', '0.1', '-o', str(bag)])
        out = Output(launcher)
        assert launcher.wait(timeout=180) == 0, out.text()
    messages = check_bag(bag)
    # the drive's topics of every kind: its own messages (hall, gates, telemetry,
    # phase_currents), JointState, the descriptions, Clock, DiagnosticArray
    assert {'/hall', '/gates', '/telemetry', '/joint_states', '/phase_currents', '/clock',
            '/diagnostics', '/plant_description', '/commutator_description'} <= set(messages)
    check_decoded(messages, topic_types(bag))
