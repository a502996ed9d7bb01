"""metadata.yaml and the other YAML a bag holds, read within limits and checked field by field.

A bag's YAML (metadata.yaml, the channels' `offered_qos_profiles`, the recorder's loss report
in `custom_data`) comes from a file that may be damaged or hostile. `load_yaml` refuses a
document bigger than MAX_YAML_BYTES or nested deeper than MAX_YAML_DEPTH (PyYAML would
recurse into it) before loading it; `validate_metadata` checks the type of every field the bag
layer reads and names the field that is wrong; `bag_loss` reads the loss keys of
`custom_data`. All of them raise `BagError` with one line, or return what is wrong.

The recorder's loss report (LOSS_KEY) holds, per topic, `received`, `lost` and `publishers`
(how many publishers the topic had while it was recorded), and `published` (received + lost)
where the loss was counted; `lost: unknown` where it could not be: the publication sequence
numbers that show a gap are per publisher, and rclpy's message info does not say which
publisher sent a message, so a topic with several publishers is not counted. Reports written
before `publishers` existed ({received, published, lost}) are read as counted.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import yaml

from .errors import BagError, one_line

MAX_YAML_BYTES = 16 << 20    # a metadata.yaml of 10,000 topics is about 10 MB
MAX_YAML_DEPTH = 64          # metadata.yaml nests 7 deep
MAX_VERSION = 9              # rosbag2's metadata version in Jazzy; rosbags reads none later
LOSS_KEY = 'bldc_bag.loss'           # the recorder's counts: {topic: {received, lost, ...}}
LOSSLESS_KEY = 'bldc_bag.lossless'   # 'true' or 'false'
DROPPED_KEY = 'bldc_bag.dropped'     # what `bldc_bag reindex` dropped: {topic: messages}
UNKNOWN_TOPIC = '(unknown topic)'    # a dropped message whose channel no trusted record names
UNKNOWN_LOSS = 'unknown'            # `lost` of a topic whose loss could not be counted
LOSS_FIELDS = ('received', 'published', 'lost', 'publishers')
_LOADER: Any = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_OPEN = (yaml.MappingStartEvent, yaml.SequenceStartEvent)
_CLOSE = (yaml.MappingEndEvent, yaml.SequenceEndEvent)


def _one_line(text: object, limit: int = 120) -> str:
    line = ' '.join(str(text).split())
    return line if len(line) <= limit else line[:limit - 3] + '...'


def load_yaml(text: str | bytes, what: str) -> Any:
    """The document in `text`; BagError('<what>: ...') if it is not YAML, too big or too
    deeply nested."""
    if len(text) > MAX_YAML_BYTES:
        raise BagError(f'{what}: more than {MAX_YAML_BYTES >> 20} MiB of YAML, more than a bag '
                       'needs (not loaded)')
    try:
        depth = 0
        for event in yaml.parse(text, Loader=_LOADER):      # events: no recursion
            if isinstance(event, _OPEN):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise BagError(f'{what}: YAML nested more than {MAX_YAML_DEPTH} levels deep '
                                   '(not loaded)')
            elif isinstance(event, _CLOSE):
                depth -= 1
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 (a safe loader)
    except BagError:
        raise
    except yaml.YAMLError as exc:
        raise BagError(f'{what}: not YAML ({_one_line(exc)})') from None
    except RecursionError:
        raise BagError(f'{what}: YAML nested too deeply (not loaded)') from None
    except (ValueError, TypeError, OverflowError) as exc:      # e.g. a date 2001-13-45
        raise BagError(f'{what}: unreadable YAML ({_one_line(exc)})') from None


def load_metadata_file(path: Path) -> dict[str, Any]:
    """metadata.yaml read (at most MAX_YAML_BYTES) and validated: its
    `rosbag2_bagfile_information` mapping."""
    try:
        with open(path, 'rb') as stream:
            text = stream.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise BagError(f'{path}: unreadable metadata ({exc.strerror or type(exc).__name__})') \
            from None
    try:
        text.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise BagError(f'{path}: not UTF-8 text (byte {exc.start}); rosbag2 and rosbags read '
                       'metadata.yaml as UTF-8') from None
    return validate_metadata(load_yaml(text, str(path)), str(path))


def kind(value: object) -> str:
    """What a YAML value is, for a message: 'an integer (7)', 'a list', ..."""
    if value is None:
        return 'null'
    if isinstance(value, bool):
        return f'a boolean ({str(value).lower()})'
    if isinstance(value, int):
        text = str(value) if abs(value) < 10**30 else f'{len(str(value))} digits'
        return f'an integer ({text})'
    if isinstance(value, float):
        return f'a number ({value!r})'
    if isinstance(value, str):
        return f'a string ({_one_line(repr(value), 40)})'
    if isinstance(value, bytes):
        return 'binary data'
    if isinstance(value, list):
        return 'a list'
    if isinstance(value, dict):
        return 'a mapping'
    if isinstance(value, datetime.date):
        return 'a date'
    return f'a {type(value).__name__}'


class _Fields:
    """Typed reads of one mapping, each failure naming the field in `source`."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, name: str, value: object, expected: str) -> BagError:
        return BagError(f'{self.source}: field {name} is {kind(value)}, expected {expected}')

    def mapping(self, value: object, name: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(name, value, 'a mapping')
        for key in value:
            if not isinstance(key, str):
                raise BagError(f'{self.source}: field {name} has a key that is {kind(key)}, '
                               'expected a string')
        return value

    def string(self, value: object, name: str) -> str:
        if not isinstance(value, str):
            raise self.fail(name, value, 'a string')
        return value

    def count(self, value: object, name: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise self.fail(name, value, 'a non-negative integer')
        return value

    def items(self, value: object, name: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(name, value, 'a list')
        return value


def _file_name(fields: _Fields, value: object, name: str) -> str:
    text = fields.string(value, name)
    parts = PurePosixPath(text).parts
    if not text or '\x00' in text or text.startswith('/') or '..' in parts or '\\' in text:
        raise BagError(f'{fields.source}: field {name} is {kind(value)}, expected the name of a '
                       'file in the bag directory')
    return text


def _custom_value(fields: _Fields, value: object, name: str) -> str:
    """custom_data is string to string in rosbag2; a YAML scalar another tool wrote unquoted
    (7, true) is taken as its text."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str | int | float):
        return str(value)
    raise fields.fail(name, value, 'a string')


def validate_metadata(document: object, source: str) -> dict[str, Any]:
    """The `rosbag2_bagfile_information` of a loaded metadata.yaml, with every field the bag
    layer reads checked: `relative_file_paths` (file names), `topics_with_message_count`
    (names, types, counts, QoS), `message_count`, `custom_data` (string values). Absent
    fields get their empty value (message_count None). BagError names the first bad field."""
    if not isinstance(document, dict) or not isinstance(
            document.get('rosbag2_bagfile_information'), dict):
        raise BagError(f'{source}: no rosbag2_bagfile_information mapping (not a rosbag2 '
                       'metadata file)')
    fields = _Fields(source)
    info = fields.mapping(document['rosbag2_bagfile_information'],
                          'rosbag2_bagfile_information')
    storage = info.get('storage_identifier')
    if storage != 'mcap':
        shown = repr(storage) if isinstance(storage, str) else kind(storage)
        raise BagError(f'{source}: storage {_one_line(shown, 60)} is not supported (only mcap)')
    out = dict(info)
    paths = [_file_name(fields, p, f'relative_file_paths[{i}]') for i, p in enumerate(
        fields.items(info.get('relative_file_paths') or [], 'relative_file_paths'))]
    if len(set(paths)) != len(paths):
        twice = next(p for p in paths if paths.count(p) > 1)
        raise BagError(f'{source}: field relative_file_paths lists {_one_line(twice, 60)} twice')
    out['relative_file_paths'] = paths
    topics = []
    for i, entry in enumerate(fields.items(info.get('topics_with_message_count') or [],
                                           'topics_with_message_count')):
        where = f'topics_with_message_count[{i}]'
        entry = fields.mapping(entry, where)
        meta = fields.mapping(entry.get('topic_metadata'), f'{where}.topic_metadata')
        qos = meta.get('offered_qos_profiles')
        if qos is not None and not isinstance(qos, list | str):
            raise fields.fail(f'{where}.topic_metadata.offered_qos_profiles', qos,
                              'a list (or a string, before version 9)')
        topics.append({
            'topic_metadata': {
                **meta,
                'name': fields.string(meta.get('name'), f'{where}.topic_metadata.name'),
                'type': fields.string(meta.get('type'), f'{where}.topic_metadata.type'),
                'offered_qos_profiles': qos,
            },
            'message_count': fields.count(entry.get('message_count'), f'{where}.message_count'),
        })
    out['topics_with_message_count'] = topics
    if info.get('message_count') is not None:
        out['message_count'] = fields.count(info['message_count'], 'message_count')
    else:
        out['message_count'] = None
    custom = info.get('custom_data')
    custom = {} if custom is None else fields.mapping(custom, 'custom_data')
    out['custom_data'] = {key: _custom_value(fields, value, f'custom_data.{key}')
                          for key, value in custom.items()}
    return out


def other_field_problems(info: dict[str, Any]) -> list[str]:
    """What is wrong with the fields of metadata.yaml the bag layer does not need but other
    readers (ros2 bag, rosbags) do: version, times, files, compression, ros_distro."""
    problems: list[str] = []

    def need(value: object, name: str, ok: bool, expected: str) -> None:
        if not ok:
            problems.append(f'metadata.yaml field {name} is {kind(value)}, expected {expected}')

    def nanoseconds(value: object, name: str, key: str) -> None:
        inner = value.get(key) if isinstance(value, dict) else None
        need(inner, f'{name}.{key}', isinstance(inner, int) and not isinstance(inner, bool)
             and inner >= 0, 'a non-negative integer')

    version = info.get('version')
    need(version, 'version', isinstance(version, int) and not isinstance(version, bool)
         and 0 < version <= MAX_VERSION, f'a version from 1 to {MAX_VERSION} (Jazzy\'s)')
    nanoseconds(info.get('duration'), 'duration', 'nanoseconds')
    nanoseconds(info.get('starting_time'), 'starting_time', 'nanoseconds_since_epoch')
    for name in ('compression_format', 'compression_mode', 'ros_distro'):
        if name in info:
            need(info[name], name, isinstance(info[name], str), 'a string')
    mode = info.get('compression_mode')
    if isinstance(mode, str) and mode.lower() not in ('', 'none'):
        problems.append(f'metadata.yaml field compression_mode is {kind(mode)}: rosbag2\'s file '
                        'or message compression, which these tools do not read (they read '
                        'compressed MCAP chunks)')
    for i, entry in enumerate(info.get('topics_with_message_count') or []):
        meta = entry.get('topic_metadata') if isinstance(entry, dict) else None
        if isinstance(meta, dict) and 'serialization_format' not in meta:
            problems.append(f'metadata.yaml field topics_with_message_count[{i}].topic_metadata'
                            '.serialization_format is missing (rosbags needs it)')
    files = info.get('files')
    if 'files' in info:
        need(files, 'files', isinstance(files, list), 'a list')
        for i, entry in enumerate(files if isinstance(files, list) else []):
            where = f'files[{i}]'
            if not isinstance(entry, dict):
                need(entry, where, False, 'a mapping')
                continue
            need(entry.get('path'), f'{where}.path', isinstance(entry.get('path'), str),
                 'a string')
            count = entry.get('message_count')
            need(count, f'{where}.message_count', isinstance(count, int)
                 and not isinstance(count, bool) and count >= 0, 'a non-negative integer')
            nanoseconds(entry.get('starting_time'), f'{where}.starting_time',
                        'nanoseconds_since_epoch')
            nanoseconds(entry.get('duration'), f'{where}.duration', 'nanoseconds')
    return problems


@dataclass
class BagLoss:
    """The loss keys of custom_data: the recorder's counts and what reindex dropped.

    `loss` holds each topic's integer counts (received, published, lost, publishers; a topic
    whose loss is unknown has no published or lost); `unknown` names those topics, with the
    number of publishers that made their loss uncountable (0: not said)."""
    loss: dict[str, dict[str, int]] | None = None     # LOSS_KEY, None if absent or unreadable
    dropped: dict[str, int] = field(default_factory=dict)      # DROPPED_KEY
    lossless_flag: bool | None = None                  # LOSSLESS_KEY, None if absent
    problems: list[str] = field(default_factory=list)  # keys present but unreadable
    unknown: dict[str, int] = field(default_factory=dict)      # topic -> publishers

    @property
    def lossless(self) -> bool | None:
        """True: no counted topic lost a message and nothing was dropped since (the topics
        whose loss is unknown are in `unknown`); False: messages are missing; None: unknown
        (no loss counts, or not one topic whose loss could be counted)."""
        if self.dropped or self.lossless_flag is False:
            return False
        if self.loss is None:
            return None
        if self.lost_by_topic:
            return False
        if self.unknown and len(self.unknown) == len(self.loss):
            return None
        return True

    @property
    def lost(self) -> int:
        return sum(self.lost_by_topic.values())

    @property
    def lost_by_topic(self) -> dict[str, int]:
        """The counted topics that lost messages while recording: topic -> messages lost."""
        return {t: v['lost'] for t, v in (self.loss or {}).items()
                if t not in self.unknown and v.get('lost', 0) > 0}

    @property
    def counted(self) -> list[str]:
        """The topics whose loss was counted."""
        return [t for t in (self.loss or {}) if t not in self.unknown]

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


def _counts_mapping(value: object, what: str, keys: tuple[str, ...] | None) -> str:
    """'' if `value` is {topic: counts} (counts: {key: int} for keys, `lost` may also be
    UNKNOWN_LOSS; or an int if keys is None), else what is wrong."""
    if not isinstance(value, dict):
        return f'{what} is {kind(value)}, expected a mapping of topics'
    for topic, counts in value.items():
        if not isinstance(topic, str):
            return f'{what} has a topic that is {kind(topic)}'
        if keys is None:
            if isinstance(counts, bool) or not isinstance(counts, int) or counts < 0:
                return f'{what} {topic} is {kind(counts)}, expected a non-negative integer'
            continue
        if not isinstance(counts, dict):
            return f'{what} {topic} is {kind(counts)}, expected a mapping'
        for key in keys:
            n = counts.get(key, 0)
            if key == 'lost' and n == UNKNOWN_LOSS:
                continue
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                return f'{what} {topic}.{key} is {kind(n)}, expected a non-negative integer'
    return ''


def bag_loss(custom: dict[str, str]) -> BagLoss:
    """The loss keys of a validated custom_data; unreadable ones are left out and said."""
    out = BagLoss()
    for key in (LOSS_KEY, DROPPED_KEY):
        if key not in custom:
            continue
        what = f'metadata.yaml custom_data {key}'
        try:
            value = load_yaml(custom[key], what)
        except BagError as exc:
            out.problems.append(str(exc))
            continue
        wrong = _counts_mapping(value, what, LOSS_FIELDS if key == LOSS_KEY else None)
        if wrong:
            out.problems.append(one_line(wrong))
        elif key == LOSS_KEY:
            out.loss = {t: {k: int(v) for k, v in c.items() if k in LOSS_FIELDS
                            and isinstance(v, int) and not isinstance(v, bool)}
                        for t, c in value.items()}
            out.unknown = {t: out.loss[t].get('publishers', 0) for t, c in value.items()
                           if c.get('lost') == UNKNOWN_LOSS}
            for t in out.unknown:
                out.loss[t].pop('published', None)
        else:
            out.dropped = dict(value)
    if LOSSLESS_KEY in custom:
        flag = custom[LOSSLESS_KEY].strip().lower()
        if flag in ('true', 'false'):
            out.lossless_flag = flag == 'true'
        else:
            out.problems.append(f'metadata.yaml custom_data {LOSSLESS_KEY} is '
                                f'{_one_line(repr(custom[LOSSLESS_KEY]), 40)}, expected true '
                                'or false')
    return out


def dump_counts(counts: dict[str, Any]) -> str:
    """A custom_data value: counts as one line of YAML (as the recorder writes its report)."""
    return yaml.safe_dump(counts, default_flow_style=True, sort_keys=True, width=1 << 20).strip()


__all__ = ['DROPPED_KEY', 'LOSSLESS_KEY', 'LOSS_FIELDS', 'LOSS_KEY', 'MAX_YAML_BYTES',
           'MAX_YAML_DEPTH', 'UNKNOWN_LOSS', 'UNKNOWN_TOPIC', 'BagLoss', 'bag_loss',
           'dump_counts', 'kind', 'load_metadata_file', 'load_yaml', 'other_field_problems',
           'validate_metadata']
