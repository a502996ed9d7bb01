"""Repairing a bag: `reindex_bag` rewrites only what it can trust and says what it dropped.

A file that is not sound (cut short, a chunk that fails its CRC or does not decompress, an
unreadable record, a damaged summary or one that does not describe the chunks, bytes after the
end) is rewritten from the chunks and records that passed their checks (bag/scan.py), never
from a damaged chunk given a fresh CRC, and each message once: a chunk that repeats an earlier
one is dropped by the scan, a message that repeats one already written (the same channel,
sequence number, times and bytes) here, both counted; the original is kept beside it
(`<file>.unfinished` if it was only cut short, `<file>.damaged` otherwise). metadata.yaml is
then rebuilt from the files, the old one kept as `metadata.yaml.orig`. Any of these names
already there is refused before anything changes.

The recorder's loss counts (custom_data `bldc_bag.loss`) are kept as they are: they still say
what the recorder received. If messages were dropped (damaged or repeated parts, or a cut-off
tail that the old metadata.yaml counted), `bldc_bag.dropped` says how many per topic (added to
any earlier repair's) and `bldc_bag.lossless` becomes false: whatever was dropped, the bag is
no longer known to be the recording as it was made.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import IO, Any, cast

from mcap.writer import Writer

from .errors import BagError
from .metadata import (
    DROPPED_KEY,
    LOSS_KEY,
    LOSSLESS_KEY,
    UNKNOWN_TOPIC,
    bag_loss,
    dump_counts,
    load_metadata_file,
    load_yaml,
    validate_metadata,
)
from .reader import Bag, directory_files, metadata_problems
from .scan import FileScan, plural, read_segment, scan_file
from .writer import COMPRESSIONS, LIBRARY, DirectFile, TopicInfo, metadata_dict, write_metadata

OUR_KEYS = (LOSS_KEY, LOSSLESS_KEY, DROPPED_KEY)


def _rewrite(scan: FileScan, out_path: Path) -> tuple[int, dict[int, int]]:
    """A new, finished MCAP file with the trusted messages of `scan` in their file order,
    each once; the number written and the repeats left out, per channel. Metadata records
    and attachments (outside the chunks) are copied only if the data section CRC vouches
    for them."""
    compression = 'zstd' if 'zstd' in scan.compression else 'none'
    trusted = scan.data_crc == 'ok'
    stream = DirectFile(out_path)
    try:
        writer = Writer(cast(IO[bytes], stream), compression=COMPRESSIONS[compression],
                        enable_data_crcs=True)
        writer.start(profile='ros2', library=scan.library if trusted else LIBRARY)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for cid, channel in scan.channels.items():
            schema_id = 0
            schema = scan.schemas.get(channel.schema_id)
            if schema is not None:
                if channel.schema_id not in schema_ids:
                    schema_ids[channel.schema_id] = writer.register_schema(
                        name=schema.name, encoding=schema.encoding, data=schema.data)
                schema_id = schema_ids[channel.schema_id]
            channel_ids[cid] = writer.register_channel(
                topic=channel.topic, message_encoding=channel.message_encoding,
                schema_id=schema_id, metadata=dict(channel.metadata))
        written = 0
        seen: set[tuple[int, int, int, int, int, int]] = set()
        repeats: dict[int, int] = {}
        with open(scan.path, 'rb') as source:
            for segment in sorted(scan.segments, key=lambda s: s.offset):
                for msg in read_segment(source, scan, segment):
                    if msg.channel_id not in channel_ids:
                        continue
                    key = (msg.channel_id, msg.sequence, msg.log_time, msg.publish_time,
                           len(msg.data), zlib.crc32(msg.data))
                    if key in seen:
                        repeats[msg.channel_id] = repeats.get(msg.channel_id, 0) + 1
                        continue
                    seen.add(key)
                    writer.add_message(channel_id=channel_ids[msg.channel_id],
                                       log_time=msg.log_time, data=msg.data,
                                       publish_time=msg.publish_time, sequence=msg.sequence)
                    written += 1
        if trusted:
            for record in scan.metadata_records:
                writer.add_metadata(record.name, dict(record.metadata))
            for a in scan.attachments:
                writer.add_attachment(create_time=a.create_time, log_time=a.log_time,
                                      name=a.name, media_type=a.media_type, data=a.data)
        writer.finish()
    finally:
        stream.close()
    return written, repeats


def _dropped_by_topic(scan: FileScan) -> dict[str, int]:
    out: dict[str, int] = {}
    for drop in scan.dropped:
        if not drop.channels:
            out.setdefault(UNKNOWN_TOPIC, 0)
        for cid, n in drop.channels.items():
            topic = scan.topic_of(cid) or UNKNOWN_TOPIC
            out[topic] = out.get(topic, 0) + n
    return out


def _custom_from_records(scans: list[FileScan]) -> dict[str, str]:
    """custom_data from the rosbag2 metadata record of the last file that has a trusted one
    (what a bag without metadata.yaml still says about itself)."""
    for scan in reversed(scans):
        record = scan.metadata.get('rosbag2')
        if record is None or scan.data_crc == 'mismatch':
            continue
        try:
            info = validate_metadata(load_yaml(record.get('serialized_metadata', ''),
                                               f'{scan.path.name} rosbag2 record'), '')
        except BagError:
            continue
        return dict(info['custom_data'])
    return {}


def _report_drops(scan: FileScan, repeats: dict[int, int]) -> list[str]:
    """What was wrong with a rewritten file and what of it was left out."""
    name = scan.path.name
    lines = scan.problems()
    if scan.dropped:
        chunks = sum(1 for d in scan.dropped if d.what == 'chunk')
        messages = sum(d.messages for d in scan.dropped)
        lines.append(f'{name}: dropped {plural(chunks, "chunk")} and '
                     f'{plural(messages, "message")} that failed their checks or repeat '
                     'others (not rewritten)')
    if repeats:
        lines.append(f'{name}: dropped {plural(sum(repeats.values()), "message")} written '
                     'twice (the same channel, sequence number, times and bytes; kept once)')
    if scan.metadata_records and scan.data_crc != 'ok':
        n = len(scan.metadata_records)
        lines.append(f'{name}: {plural(n, "metadata record")} not copied (no CRC vouches '
                     f'for {"them" if n != 1 else "it"})')
    return lines


def _count_against_metadata(meta: dict[str, Any], topics: dict[str, TopicInfo],
                            dropped: dict[str, int], cut: bool) -> list[str]:
    """Per topic, what the old metadata.yaml counted beyond what is left: in the cut-off
    tails, or among the dropped messages whose topic was unknown (`dropped` is updated; a
    report line if a tail was lost). Without a cut-off tail, only the unknown-topic drops
    can explain a shortfall (a count damaged in metadata.yaml is not taken for a loss)."""
    had_unknown = UNKNOWN_TOPIC in dropped
    unknown = dropped.pop(UNKNOWN_TOPIC, 0)
    extra = 0
    for entry in meta['topics_with_message_count']:
        name = entry['topic_metadata']['name']
        left = topics[name].count if name in topics else 0
        known = dropped.get(name, 0)
        more = entry['message_count'] - left - known
        if not cut:
            more = min(more, unknown - extra)
        if more > 0:
            dropped[name] = known + more
            extra += more
    explained = min(unknown, extra)
    if unknown > explained or (had_unknown and not explained):
        dropped[UNKNOWN_TOPIC] = unknown - explained
    tail = extra - explained
    if tail > 0:
        return [f'{plural(tail, "message")} that metadata.yaml counted were in the cut-off '
                'part: dropped']
    return []


def _sum_counts(*parts: dict[str, int]) -> dict[str, int]:
    out: dict[str, int] = {}
    for part in parts:
        for topic, n in part.items():
            out[topic] = out.get(topic, 0) + n
    return out


def reindex_bag(path: str | os.PathLike) -> list[str]:
    """Repair a bag whose recording was cut short or whose files are damaged (see the module
    docstring); what was done, line by line. A sound bag is left as it is."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if not path.is_dir():
        raise BagError(f'{path}: reindex works on a bag directory, not a bare .mcap file')
    meta_path = path / 'metadata.yaml'
    has_meta = meta_path.exists() or meta_path.is_symlink()
    meta: dict[str, Any] | None = None
    meta_problem = ''
    if has_meta:
        try:
            if not meta_path.is_file():
                raise BagError(f'{meta_path}: not a regular file')
            meta = load_metadata_file(meta_path)
        except BagError as exc:
            meta_problem = str(exc)
    if meta is not None:
        missing = [r for r in meta['relative_file_paths'] if not (path / r).is_file()]
        if missing:
            raise BagError(f'{path}: metadata.yaml lists missing files: {", ".join(missing[:5])}'
                           '; reindex cannot restore them (put them back, or move metadata.yaml'
                           ' away to rebuild it from the .mcap files there)')
        if not meta['relative_file_paths']:
            meta, meta_problem = None, f'{meta_path}: lists no files'
    files = [path / r for r in meta['relative_file_paths']] if meta else directory_files(path)
    try:
        scans = [scan_file(f) for f in files]
    except BagError as exc:
        raise BagError(f'{exc}; reindex cannot repair a file without its header') from None
    # what the bag said about itself, from the files as they were (before any rewrite)
    old_custom = dict(meta['custom_data']) if meta is not None else _custom_from_records(scans)
    bag = Bag(path, files, meta)
    bag._scans = scans
    info = bag.info()
    mismatch = metadata_problems(meta, info) if meta is not None else []
    broken = [s for s in scans if not s.sound]
    if any(info.counts.get(topic, 0) > counts.get('received', info.counts.get(topic, 0))
           for topic, counts in (info.loss or {}).items()):
        broken = scans            # more messages than the recorder received: some twice
    if meta is not None and not broken and not mismatch and not info.recorded.problems:
        return [f'{path}: every file is complete and sound and metadata.yaml agrees with them: '
                'nothing to repair (bldc_bag check validates it)']
    # Refuse before anything changes.
    plan = []
    for scan in broken:
        suffix = '.unfinished' if scan.cut_short and not scan.damaged else '.damaged'
        kept = scan.path.with_name(scan.path.name + suffix)
        if kept.exists() or kept.is_symlink():
            raise BagError(f'{kept} already exists: refusing to overwrite it')
        plan.append((scan, kept))
    orig = path / 'metadata.yaml.orig'
    if has_meta and (orig.exists() or orig.is_symlink()):
        raise BagError(f'{orig} already exists: refusing to overwrite it (move it away to '
                       'reindex again)')
    done: list[str] = []
    dropped: dict[str, int] = {}
    cut = False
    for scan, kept in plan:
        tmp = scan.path.with_name(scan.path.name + '.reindex')
        if tmp.exists():
            tmp.unlink()                  # left by a reindex that was itself interrupted
        written, repeats = _rewrite(scan, tmp)
        os.replace(scan.path, kept)
        os.replace(tmp, scan.path)
        done.append(f'{scan.path.name}: rewritten with {written} messages (original kept as '
                    f'{kept.name})')
        done.extend(_report_drops(scan, repeats))
        dropped = _sum_counts(dropped, _dropped_by_topic(scan), {
            scan.topic_of(cid) or UNKNOWN_TOPIC: n for cid, n in repeats.items()})
        cut = cut or bool(scan.cut)
    scans = [scan_file(f) for f in files]
    topics: dict[str, TopicInfo] = {}
    for scan in scans:
        for name, topic in scan.topics.items():
            topics.setdefault(name, TopicInfo(topic.name, topic.type, topic.offered_qos,
                                              topic.type_hash, topic.definition))
            topics[name].count += scan.counts[name]
    if meta is not None and (cut or dropped):
        done.extend(_count_against_metadata(meta, topics, dropped, cut))
    recorded = bag_loss(old_custom)
    custom = {k: v for k, v in old_custom.items() if k not in OUR_KEYS}
    for problem in recorded.problems:
        done.append(f'{problem}: not kept')
    if recorded.loss is not None:
        custom[LOSS_KEY] = old_custom[LOSS_KEY]
    if dropped or recorded.dropped:
        custom[DROPPED_KEY] = dump_counts(_sum_counts(recorded.dropped, dropped))
        custom[LOSSLESS_KEY] = 'false'
        if dropped:
            done.append(f'metadata.yaml: {plural(sum(dropped.values()), "message")} dropped '
                        f'({", ".join(f"{t} {n}" for t, n in sorted(dropped.items()))}): the '
                        f'bag is no longer known lossless ({LOSSLESS_KEY} false, {DROPPED_KEY} '
                        'counts them)')
    elif recorded.lossless_flag is not None:
        custom[LOSSLESS_KEY] = old_custom[LOSSLESS_KEY]
    if recorded.loss is not None:
        done.append("metadata.yaml: the recorder's loss counts kept")
    files_meta = [{
        'path': s.path.name,
        'starting_time': {'nanoseconds_since_epoch': s.start or 0},
        'duration': {'nanoseconds': (s.end or 0) - (s.start or 0)},
        'message_count': s.message_count,
    } for s in scans]
    if meta_problem:
        done.append(f'{meta_problem}: rebuilt from the .mcap files')
    elif mismatch and not broken:
        done.append(f'metadata.yaml: {mismatch[0]}' + (f' (and {len(mismatch) - 1} more)'
                                                        if len(mismatch) > 1 else ''))
    if has_meta:
        os.replace(meta_path, orig)
    write_metadata(path, metadata_dict(files=files_meta, topics=list(topics.values()),
                                       custom_data=custom))
    done.append(f'metadata.yaml: rebuilt ({sum(t.count for t in topics.values())} messages on '
                f'{len(topics)} topics in {len(files_meta)} files)'
                + (f'; the old one kept as {orig.name}' if has_meta else ''))
    return done


__all__ = ['reindex_bag']
