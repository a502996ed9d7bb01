"""Reading and checking rosbag2 MCAP bags, no rclpy.

`open_bag(path)` takes a bag directory (metadata.yaml + .mcap files), a directory whose
recording was cut short (only .mcap files: readable, but `complete` is False), or a bare .mcap
file. Anything else raises `BagError` with one line saying what is wrong. Every file is read
record by record with its CRCs checked (bag/scan.py); messages are read back only from the
chunks and records that passed, so a damaged bag can be summarised, and
`require_complete` refuses it (with what `bldc_bag check` and `reindex` do about it) before
anything is published or exported. Nothing here writes into a bag.
"""

from __future__ import annotations

import heapq
import os
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

from mcap.records import Channel

from .drive_runs import PARTIAL_HINT, DriveRun, drive_runs
from .errors import BagError
from .metadata import (
    DROPPED_KEY,
    LOSS_KEY,
    LOSSLESS_KEY,
    UNKNOWN_TOPIC,
    BagLoss,
    bag_loss,
    kind,
    load_metadata_file,
    other_field_problems,
)
from .qos import normalize_qos, qos_from_yaml, qos_problems
from .scan import MAGIC, FileScan, Segment, check_magic, plural, read_segment, scan_file
from .writer import TopicInfo


@dataclass
class BagMessage:
    topic: str
    type: str
    data: bytes
    log_time: int
    publish_time: int
    sequence: int


def _file_number(path: Path) -> tuple[int, str]:
    match = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(match.group(1)) if match else -1, path.name)


@dataclass
class BagInfo:
    path: Path
    files: list[FileScan]
    topics: dict[str, TopicInfo]
    counts: dict[str, int]
    start: int
    end: int
    size: int
    compression: str
    has_metadata: bool
    complete: bool
    problems: list[str]
    loss: dict[str, dict[str, int]] | None
    custom_data: dict[str, str]
    recorded: BagLoss = field(default_factory=BagLoss)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def duration(self) -> int:
        return self.end - self.start if self.message_count else 0

    @property
    def lossless(self) -> bool | None:
        """True: every message the recorder was sent is in the bag; False: some were lost
        while recording or dropped by reindex; None: unknown (no recorder counts)."""
        return self.recorded.lossless

    @property
    def dropped(self) -> dict[str, int]:
        """Messages `bldc_bag reindex` dropped from damaged parts, by topic."""
        return self.recorded.dropped


class Bag:
    """An opened bag: its files, topics and metadata (see `open_bag`)."""

    def __init__(self, path: Path, files: list[Path], metadata: dict | None) -> None:
        self.path = path
        self.file_paths = files
        self.metadata = metadata
        self._scans: list[FileScan] | None = None
        self._validated = True

    def scans(self, *, validate_crcs: bool = True) -> list[FileScan]:
        """Every file read record by record (CRCs checked unless `validate_crcs` is False)."""
        if self._scans is None or (validate_crcs and not self._validated):
            self._scans = [scan_file(p, validate_crcs=validate_crcs) for p in self.file_paths]
            self._validated = validate_crcs
        return self._scans

    @property
    def topics(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        for scan in self.scans():
            for name, topic in scan.topics.items():
                out.setdefault(name, topic)
        return out

    def info(self) -> BagInfo:
        scans = self.scans()
        counts: dict[str, int] = {}
        for scan in scans:
            for name, n in scan.counts.items():
                counts[name] = counts.get(name, 0) + n
        starts = [s.start for s in scans if s.start is not None]
        ends = [s.end for s in scans if s.end is not None]
        compression = set().union(*(s.compression for s in scans)) or {'none'}
        problems = [p for s in scans for p in s.problems()]
        bare = self.path.is_file()
        custom: dict[str, str] = {}
        if self.metadata is not None:
            custom = dict(self.metadata['custom_data'])
        elif not bare:
            problems.append('no metadata.yaml (recording was cut short)')
        recorded = bag_loss(custom)
        problems.extend(recorded.problems)
        return BagInfo(
            path=self.path, files=scans, topics=self.topics, counts=counts,
            start=min(starts) if starts else 0, end=max(ends) if ends else 0,
            size=sum(s.size for s in scans), compression=','.join(sorted(compression)),
            has_metadata=self.metadata is not None,
            complete=(self.metadata is not None or bare) and not problems,
            problems=problems, loss=recorded.loss, custom_data=custom, recorded=recorded)

    def require_complete(self) -> None:
        """Raise BagError if the bag was cut short or is damaged, saying what to do."""
        info = self.info()
        if not info.problems:
            return
        scans = self.scans()
        if any(s.crc_failed for s in scans):
            hint = ('a CRC check failed: bldc_bag check gives the details, bldc_bag reindex '
                    'drops what is damaged')
        elif any(s.damaged for s in scans):
            hint = 'bldc_bag check gives the details, bldc_bag reindex drops what is damaged'
        elif any(not s.complete for s in scans) or self.metadata is None:
            hint = 'bldc_bag reindex repairs a cut-short recording'
        else:
            hint = 'bldc_bag check gives the details'
        more = f' and {len(info.problems) - 1} more' if len(info.problems) > 1 else ''
        raise BagError(f'{self.path}: incomplete or damaged bag ({info.problems[0]}{more}); '
                       f'{hint}')

    def messages(self, topics: Iterable[str] | None = None,
                 start_time: int | None = None) -> Iterator[BagMessage]:
        """Every message in log_time order (within each file; files follow each other), from
        the parts of the files that passed their checks."""
        wanted = None if topics is None else set(topics)
        for path, scan in zip(self.file_paths, self.scans(), strict=True):
            yield from _file_messages(path, scan, wanted, start_time)


def _file_messages(path: Path, scan: FileScan, wanted: set[str] | None,
                   start_time: int | None) -> Iterator[BagMessage]:
    """One file's messages in log_time order: its segments merged as the mcap reader merges
    its chunks (a segment is read once no message still waiting can come after its start)."""
    chosen: dict[int, Channel] = {cid: ch for cid, ch in scan.channels.items()
                                  if wanted is None or ch.topic in wanted}
    segments = sorted((s for s in scan.segments
                       if any(c in chosen for c in s.channels)
                       and (start_time is None or s.end >= start_time)),
                      key=lambda s: (s.start, s.offset))
    if not segments:
        return
    types = {cid: scan.schemas[ch.schema_id].name if ch.schema_id in scan.schemas else ''
             for cid, ch in chosen.items()}
    waiting: list[tuple[int, int, int, Any]] = []

    def load(segment: Segment) -> list[Any]:
        return [m for m in read_segment(stream, scan, segment) if m.channel_id in chosen
                and (start_time is None or m.log_time >= start_time)]

    def message(msg: Any) -> BagMessage:
        return BagMessage(chosen[msg.channel_id].topic, types[msg.channel_id], msg.data,
                          msg.log_time, msg.publish_time, msg.sequence)

    with open(path, 'rb') as stream:
        i = 0
        while i < len(segments) or waiting:
            if not waiting:
                # The usual case: a segment in order that ends before the next one starts
                # is given as it is, without the merge.
                segment = segments[i]
                i += 1
                messages = load(segment)
                following = segments[i] if i < len(segments) else None
                if all(a.log_time <= b.log_time for a, b in pairwise(messages)) and (
                        following is None or not messages
                        or messages[-1].log_time < following.start):
                    for msg in messages:
                        yield message(msg)
                    continue
                for k, msg in enumerate(messages):
                    heapq.heappush(waiting, (msg.log_time, segment.offset, k, msg))
            while i < len(segments) and (not waiting or segments[i].start <= waiting[0][0]):
                segment = segments[i]
                i += 1
                for k, msg in enumerate(load(segment)):
                    heapq.heappush(waiting, (msg.log_time, segment.offset, k, msg))
            if waiting:
                yield message(heapq.heappop(waiting)[3])


def _metadata_path(path: Path) -> Path | None:
    """path/metadata.yaml if there is one (BagError if it is there but not a file)."""
    meta = path / 'metadata.yaml'
    if meta.is_file():
        return meta
    if meta.exists() or meta.is_symlink():
        raise BagError(f'{meta}: not a regular file')
    return None


def listed_files(path: Path, info: dict[str, Any]) -> list[Path]:
    """The files metadata.yaml lists (BagError if one is missing or it lists none)."""
    files = [path / r for r in info['relative_file_paths']]
    missing = [r for r, f in zip(info['relative_file_paths'], files, strict=True)
               if not f.is_file()]
    if missing:
        raise BagError(f'{path}: metadata.yaml lists missing files: {", ".join(missing[:5])}'
                       + (f' and {len(missing) - 5} more' if len(missing) > 5 else ''))
    if not files:
        raise BagError(f'{path}: metadata.yaml lists no files')
    return files


def directory_files(path: Path) -> list[Path]:
    """The .mcap files of a bag directory without metadata.yaml, in their split order."""
    files = sorted((p for p in path.glob('*.mcap') if p.is_file()), key=_file_number)
    if not files:
        raise BagError(f'{path}: not a bag (no metadata.yaml and no .mcap file)')
    return files


def open_bag(path: str | os.PathLike) -> Bag:
    """Open a bag directory, a cut-short bag directory or a bare .mcap file."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if path.is_file():
        if path.name == 'metadata.yaml':
            return open_bag(path.parent)
        check_magic(path)
        return Bag(path, [path], None)
    if not path.is_dir():
        raise BagError(f'{path}: not a file or directory')
    meta_path = _metadata_path(path)
    if meta_path is not None:
        info = load_metadata_file(meta_path)
        files = listed_files(path, info)
    else:
        info = None
        files = directory_files(path)
    for f in files:
        check_magic(f)
    return Bag(path, files, info)


def metadata_problems(meta: dict[str, Any], info: BagInfo) -> list[str]:
    """Where a validated metadata.yaml disagrees with the files."""
    problems: list[str] = []
    listed: dict[str, tuple[dict[str, Any], int]] = {}
    for entry in meta['topics_with_message_count']:
        tm = entry['topic_metadata']
        if tm['name'] in listed:
            problems.append(f'metadata.yaml lists topic {tm["name"]} twice')
        listed[tm['name']] = (tm, entry['message_count'])
    for name, topic in info.topics.items():
        if name not in listed:
            problems.append(f'metadata.yaml does not list topic {name}')
            continue
        tm, count = listed[name]
        if tm['type'] != topic.type:
            problems.append(f'{name}: type {tm["type"][:80]} in metadata.yaml, {topic.type} in '
                            'the file')
        if tm.get('serialization_format', 'cdr') != 'cdr':
            problems.append(f'{name}: serialization_format in metadata.yaml is '
                            f'{kind(tm.get("serialization_format"))}, expected cdr')
        hash_ = tm.get('type_description_hash', '')
        if not isinstance(hash_, str):
            problems.append(f'{name}: type_description_hash in metadata.yaml is {kind(hash_)}, '
                            'expected a string')
        elif hash_ and topic.type_hash and hash_ != topic.type_hash:
            problems.append(f'{name}: type_description_hash {hash_[:80]} in metadata.yaml, '
                            f'{topic.type_hash} in the channel')
        if count != info.counts.get(name, 0):
            problems.append(f'{name}: {count} messages in metadata.yaml, '
                            f'{info.counts.get(name, 0)} in the files')
        problems.extend(qos_problems(tm['offered_qos_profiles'],
                                     f'metadata.yaml {name} offered_qos_profiles'))
        if qos_from_yaml(tm['offered_qos_profiles']) != \
                [normalize_qos(q) for q in topic.offered_qos]:
            problems.append(f'{name}: offered_qos_profiles differ between metadata.yaml and the '
                            'channel (rosbags would read no messages)')
    for name in sorted(set(listed) - set(info.topics)):
        problems.append(f'metadata.yaml lists topic {name[:80]}, absent from the files')
    if meta['message_count'] != info.message_count:
        said = 'no message_count' if meta['message_count'] is None else \
            f'message_count {meta["message_count"]}'
        problems.append(f'{said} in metadata.yaml, {info.message_count} messages in the files')
    other = other_field_problems(meta)
    problems.extend(other)
    if other:
        return problems
    if info.message_count:
        start = meta['starting_time']['nanoseconds_since_epoch']
        duration = meta['duration']['nanoseconds']
        if (start, duration) != (info.start, info.duration):
            problems.append(f'metadata.yaml says the bag starts at {start} ns and lasts '
                            f'{duration} ns, the files {info.start} ns and {info.duration} ns')
    entries = {e['path']: e for e in meta.get('files') or []}
    for scan in info.files:
        entry = entries.get(scan.path.name)
        if entry is not None and entry['message_count'] != scan.message_count:
            problems.append(f'{scan.path.name}: {entry["message_count"]} messages in '
                            f'metadata.yaml, {scan.message_count} in the file')
    return problems


def loss_problems(info: BagInfo) -> list[str]:
    if info.dropped:
        total = info.recorded.dropped_total
        topics = ', '.join(f'{t} {n}' for t, n in sorted(info.dropped.items())[:5])
        return [f'{plural(total, "message")} dropped from damaged parts by bldc_bag reindex'
                + (f' ({topics})' if topics else '') + ': the bag is not the whole recording']
    lost = info.recorded.lost_by_topic
    if lost:
        topics = ', '.join(f'{t} {n}' for t, n in sorted(lost.items())[:5])
        more = f' and {len(lost) - 5} more topics' if len(lost) > 5 else ''
        return [f'{plural(sum(lost.values()), "message")} lost while recording ({topics}{more}; '
                'see bldc_bag info)']
    if info.lossless is False:
        return ['metadata.yaml says messages were lost while recording (see bldc_bag info)']
    return []


def count_problems(info: BagInfo) -> list[str]:
    """Where the files do not hold what the recorder says it received: more messages (some
    twice), or fewer than it received less what was lost and what reindex dropped."""
    out = []
    dropped_unknown = info.dropped.get(UNKNOWN_TOPIC, 0)
    for topic, counts in sorted((info.loss or {}).items()):
        received = counts.get('received')
        if received is None:
            continue
        held = info.counts.get(topic, 0)
        if held > received:
            out.append(f'{topic}: the files hold {held} messages, the recorder received '
                       f'{received} (some are there twice)')
        elif held + info.dropped.get(topic, 0) + dropped_unknown < received:
            out.append(f'{topic}: the recorder received {received} messages, the files hold '
                       f'{held}' + (f' and reindex dropped {info.dropped[topic]}'
                                    if info.dropped.get(topic) else ''))
    return out


@dataclass
class Check:
    """What `check` found: `problems` fail the bag; `notes` are said and do not (a loss
    that could not be counted, a partial recording that was accepted); `drives` are the
    drive runs it read."""
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    drives: list[DriveRun] = field(default_factory=list)


def drive_problems(bag: Bag, info: BagInfo) -> tuple[list[DriveRun], list[str]]:
    """The bag's drive runs and what is wrong with them as records of one run each (two
    publishers on a lock-step topic, stops the decoder refuses); partial runs are not among
    the problems (DriveRun.partial)."""
    try:
        drives = drive_runs(bag, info.recorded, str(bag.path))
    except BagError as exc:
        return [], [str(exc)]
    return drives, [p for d in drives for p in d.mixed() + d.unreadable()]


def check(path: str | os.PathLike, *, partial_ok: bool = False) -> Check:
    """Every problem found in the bag (none: the bag is sound, the whole record of its
    runs). Reads every record with CRC checks, compares metadata.yaml with the files and the
    recorder's counts with the messages, and reads where each drive's recording starts and
    ends in its run; a part of a run is a problem unless `partial_ok`."""
    bag = open_bag(path)
    scans = bag.scans(validate_crcs=True)
    info = bag.info()
    out = Check(problems=list(info.problems))
    for scan in scans:
        for topic in scan.topics.values():
            if not topic.type or not topic.definition:
                out.problems.append(f'{scan.path.name}: topic {topic.name} has no schema')
    if bag.metadata is not None:
        out.problems.extend(metadata_problems(bag.metadata, info))
    out.problems.extend(loss_problems(info))
    out.problems.extend(count_problems(info))
    out.drives, problems = drive_problems(bag, info)
    out.problems.extend(problems)
    partial = [p for d in out.drives for p in d.partial()]
    if partial and partial_ok:
        out.notes.append('a part of its run (accepted by --partial-ok): ' + '; '.join(partial))
    elif partial:
        out.problems.append('a part of its run only: ' + '; '.join(partial) + f' ({PARTIAL_HINT}'
                            '; bldc_bag check --partial-ok accepts it)')
    return out


def check_bag(path: str | os.PathLike, *, partial_ok: bool = False) -> list[str]:
    """Every problem `check` finds in the bag (an empty list: the bag is sound)."""
    return check(path, partial_ok=partial_ok).problems


__all__ = ['DROPPED_KEY', 'LOSSLESS_KEY', 'LOSS_KEY', 'MAGIC', 'Bag', 'BagInfo', 'BagMessage',
           'Check', 'FileScan', 'check', 'check_bag', 'count_problems', 'directory_files',
           'drive_problems', 'listed_files', 'metadata_problems', 'open_bag', 'scan_file']
