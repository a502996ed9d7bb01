"""One MCAP file read record by record, trusting only what checks out.

`scan_file` walks the records from the magic to the footer itself (not through the mcap
package's readers, which trust the summary section and record lengths): every record must fit
in the file, every chunk must decompress to its stated size and match its CRC, the data
section must match the CRC in DataEnd and the summary the CRC in the footer (when the writer
wrote them), and nothing may follow the closing magic. The summary must describe the data
section as the independent readers (rosbags, mcap's indexed reader) take it: they read the
chunks through the summary's chunk index, so every chunk must be indexed once, at its offset,
with its times, sizes, compression and message index, its messages inside the times it
states; the message indexes must list each chunk's messages, the statistics count them, the
summary's channels be the data section's, and a file without a chunk index hold its messages
in log-time order. A chunk that repeats an earlier one (the same bytes and times) is dropped:
its messages would be read twice. What passes becomes `segments` (a chunk, or a run of
messages outside chunks) that `read_segment` reads back; what fails is `dropped` (with the
messages it held, from its message index where there is one) or a problem. A damaged record
never stops the scan if the records around it can still be told apart; a record whose length
runs past the end of the file, or an opcode no writer uses, ends it (`cut`).
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)

from .errors import BagError
from .qos import qos_from_yaml
from .writer import TopicInfo

MAGIC = b'\x89MCAP0\r\n'
RECORD_LIMIT = 4 << 30          # bytes: the mcap package's own limit for one record
RUN_BYTES = 1 << 20             # bytes: messages outside chunks are read back in runs this long
_HEAD = struct.Struct('<BQ')
_MESSAGE = struct.Struct('<HIQQ')      # channel id, sequence, log time, publish time
_INDEX_HEAD = struct.Struct('<HI')     # a message index: channel id, entries' length
_INDEX_ENTRY = struct.Struct('<QQ')    # ... then (log time, offset) each
_NAMES = {op.value: op.name.lower().replace('_', ' ') for op in Opcode}
_READERS: dict[int, Any] = {
    Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read, Opcode.DATA_END: DataEnd.read, Opcode.FOOTER: Footer.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.METADATA: Metadata.read,
    Opcode.ATTACHMENT: Attachment.read,
}
_SUMMARY_READERS: dict[int, Any] = {
    Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.STATISTICS: Statistics.read,
}
SUMMARY_PROBLEMS = 5            # summary mismatches said per file (then how many more)


class Damaged(Exception):  # noqa: N818 (a reason, said in the scan's problems)
    """Why a chunk or record cannot be trusted."""


@dataclass
class ChunkSeen:
    """A chunk of the data section that passed its checks, as the summary's chunk index must
    describe it, and the message indexes after it (checked against `positions`, which are
    then let go)."""
    offset: int
    length: int                              # the whole record, opcode and length included
    start: int                               # message_start_time, as the record says
    end: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    messages: int
    positions: dict[int, list[tuple[int, int]]] | None    # channel -> [(log time, offset)]
    index_offsets: dict[int, int] = field(default_factory=dict)   # channel -> its message
    index_end: int = 0                       # index record's offset; where the last one ends
    unindexed: list[int] = field(default_factory=list)    # channels without a message index
    misindexed: list[int] = field(default_factory=list)   # channels whose index is not theirs

    @property
    def index_length(self) -> int:
        return self.index_end - (self.offset + self.length) if self.index_offsets else 0


@dataclass
class Segment:
    """Messages read back in one go: a chunk (`chunk` True) or a run of message records
    outside chunks, at [offset, offset + length) of the file."""
    offset: int
    length: int
    chunk: bool
    channels: dict[int, list[int]] = field(default_factory=dict)   # id -> [count, first, last]

    @property
    def start(self) -> int:
        return min(c[1] for c in self.channels.values())

    @property
    def end(self) -> int:
        return max(c[2] for c in self.channels.values())

    def add(self, message: Message) -> None:
        entry = self.channels.get(message.channel_id)
        if entry is None:
            self.channels[message.channel_id] = [1, message.log_time, message.log_time]
        else:
            entry[0] += 1
            entry[1] = min(entry[1], message.log_time)
            entry[2] = max(entry[2], message.log_time)


@dataclass
class Dropped:
    """Messages that cannot be trusted: a damaged chunk, an unreadable message record, or
    messages on a channel no trusted record defines."""
    offset: int
    what: str                    # 'chunk', 'message', 'channel'
    reason: str
    channels: dict[int, int] = field(default_factory=dict)    # id -> messages, as far as known
    counted: str = ''            # 'index', 'parse' or '' (how the messages were counted)

    @property
    def messages(self) -> int:
        return sum(self.channels.values())


@dataclass
class FileScan:
    """What one .mcap file holds, and what of it can be trusted."""
    path: Path
    size: int
    validated: bool = True          # CRCs were checked
    profile: str = ''
    library: str = ''
    complete: bool = False          # footer and closing magic read, nothing after them
    cut: str = ''                   # why the records stop before the footer, if they do
    cut_short: bool = False         # ... because the file ends (not because a record is bad)
    data_crc: str = ''              # 'ok', 'mismatch', 'none' (not written), '' (not reached)
    summary_crc: str = ''           # likewise, for the summary section
    damage: list[str] = field(default_factory=list)    # other problems, one line each
    segments: list[Segment] = field(default_factory=list)
    dropped: list[Dropped] = field(default_factory=list)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata_records: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    # derived by _resolve
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    start: int | None = None
    end: int | None = None
    compression: set[str] = field(default_factory=set)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def damaged(self) -> bool:
        """Something in the file fails a check (as opposed to a file that only ends early)."""
        return bool(self.dropped or self.damage or 'mismatch' in (self.data_crc,
                                                                   self.summary_crc)
                    or (self.cut and not self.cut_short))

    @property
    def sound(self) -> bool:
        return self.complete and not self.damaged

    @property
    def crc_failed(self) -> bool:
        return 'mismatch' in (self.data_crc, self.summary_crc) or any(
            d.reason == 'fails its CRC' for d in self.dropped)

    def topic_of(self, channel_id: int) -> str | None:
        channel = self.channels.get(channel_id)
        return None if channel is None else channel.topic

    def problems(self) -> list[str]:
        """What is wrong with the file, one line each (damage first, then a cut-short end)."""
        name = self.path.name
        out: list[str] = []
        groups: dict[tuple[str, str], list[Dropped]] = {}
        for drop in self.dropped:
            groups.setdefault((drop.what, drop.reason), []).append(drop)
        for (what, reason), drops in groups.items():
            messages = sum(d.messages for d in drops)
            if what == 'chunk':
                where = ', '.join(str(d.offset) for d in drops[:5]) + (
                    f' and {len(drops) - 5} more' if len(drops) > 5 else '')
                held = plural(messages, 'message')
                if not all(d.counted for d in drops):
                    held = f'at least {held}'
                out.append(f'{name}: {plural(len(drops), "chunk")} {reason} (at byte {where}; '
                           f'{held})')
            elif what == 'message':
                out.append(f'{name}: {plural(len(drops), "message record")} outside chunks '
                           f'{reason} (first at byte {drops[0].offset})')
            else:
                out.append(f'{name}: {plural(messages, "message")} {reason}')
        if self.data_crc == 'mismatch':
            chunks = any(d.what == 'chunk' for d in self.dropped)
            out.append(f'{name}: the data section fails its CRC ' + (
                '(the damaged chunks are in it)' if chunks else
                '(records outside the chunks are damaged)'))
        if self.summary_crc == 'mismatch':
            out.append(f'{name}: the summary section fails its CRC (the index at the end of '
                       'the file is damaged)')
        out.extend(f'{name}: {d}' for d in self.damage)
        if self.cut:
            out.append(f'{name}: {self.cut}')
        return out


def plural(n: int, word: str) -> str:
    """'1 message', '2 messages'."""
    return f'{n} {word}' + ('s' if n != 1 else '')


def check_magic(path: Path) -> int:
    """The size of `path`, which must be a regular file starting with the MCAP magic."""
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror})') from None
    if not path.is_file():
        raise BagError(f'{path}: not a regular file')
    if size == 0:
        raise BagError(f'{path}: empty file (not an MCAP file)')
    try:
        with open(path, 'rb') as stream:
            head = stream.read(len(MAGIC))
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror})') from None
    if head != MAGIC:
        raise BagError(f'{path}: not an MCAP file (bad magic bytes)')
    return size


class _Exact(io.BytesIO):
    """A record's bytes, where a field that claims more bytes than are left is an error."""

    def read(self, size: int | None = -1, /) -> bytes:
        data = super().read(size)
        if size is not None and size >= 0 and len(data) < size:
            raise Damaged('is unreadable (a field runs past its end)')
        return data


def _parse(opcode: int, body: bytes) -> Any:
    """The record in `body` (exactly its bytes); Damaged if they do not make one."""
    stream = ReadDataStream(_Exact(body))
    try:
        if opcode == Opcode.MESSAGE:
            if len(body) < 22:
                raise Damaged('is too short for a message')
            return Message.read(stream, len(body))
        record = _READERS[opcode](stream)
    except Damaged:
        raise
    except Exception as exc:  # noqa: BLE001 (any decoding failure: the record is damaged)
        raise Damaged(f'is unreadable ({type(exc).__name__})') from None
    return record


def _message_index(body: bytes) -> MessageIndex:
    """A message index record, read at once (the mcap package reads it field by field, which
    costs more than the rest of the scan); Damaged if its length is not its entries'."""
    if len(body) < 6:
        raise Damaged('is unreadable (a field runs past its end)')
    channel_id, length = _INDEX_HEAD.unpack_from(body)
    if length % 16 or 6 + length != len(body):
        raise Damaged(f'is unreadable (its entries take {length} bytes of {len(body) - 6})')
    return MessageIndex(channel_id, list(_INDEX_ENTRY.iter_unpack(body[6:])))


def _decompress(chunk: Chunk) -> bytes:
    size = chunk.uncompressed_size
    if chunk.compression in ('', 'none'):
        data = chunk.data
    elif chunk.compression == 'zstd':
        import zstandard
        if size > RECORD_LIMIT:
            raise Damaged(f'claims {size} bytes uncompressed')
        try:
            framed = zstandard.frame_content_size(chunk.data)
            if framed not in (-1, size):
                raise Damaged(f'holds {framed} bytes, its record says {size}')
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
        except zstandard.ZstdError:
            raise Damaged('cannot be decompressed') from None
    elif chunk.compression == 'lz4':
        try:
            import lz4.frame
        except ImportError:
            raise Damaged('is compressed with lz4, which is not installed') from None
        try:
            data = lz4.frame.decompress(chunk.data)
        except Exception:  # noqa: BLE001 (lz4 raises RuntimeError on bad data)
            raise Damaged('cannot be decompressed') from None
    else:
        raise Damaged(f'has an unknown compression {chunk.compression[:20]!r}')
    if len(data) != size:
        raise Damaged(f'decompresses to {len(data)} bytes, its record says {size}')
    return data


def _chunk_data(chunk: Chunk, validate_crc: bool) -> bytes:
    data = _decompress(chunk)
    if validate_crc and chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise Damaged('fails its CRC')
    return data


def _walk_chunk(data: bytes, messages: list[Message] | None,
                stats: dict[int, list[int]] | None,
                positions: dict[int, list[tuple[int, int]]] | None = None,
                times: list[int] | None = None) -> list[Schema | Channel]:
    """The schemas and channels of a chunk's records; its messages appended to `messages`
    (or only counted into `stats`: id -> [count, first, last], with each message's (log time,
    offset) per channel into `positions` and its log time into `times`, in file order).
    Damaged if a record is."""
    out: list[Schema | Channel] = []
    pos, size = 0, len(data)
    unpack_head, unpack_message = _HEAD.unpack_from, _MESSAGE.unpack_from
    while pos < size:
        if size - pos < 9:
            raise Damaged('holds a cut-off record')
        opcode, length = unpack_head(data, pos)
        record = pos
        start = pos + 9
        pos = start + length
        if pos > size:
            raise Damaged('holds a record longer than the chunk')
        if opcode == Opcode.MESSAGE:
            if length < 22:
                raise Damaged('holds a message record that is too short')
            channel_id, sequence, log_time, publish_time = unpack_message(data, start)
            if messages is not None:
                messages.append(Message(channel_id=channel_id, sequence=sequence,
                                        log_time=log_time, publish_time=publish_time,
                                        data=data[start + 22:pos]))
            elif stats is not None:
                entry = stats.get(channel_id)
                if entry is None:
                    stats[channel_id] = [1, log_time, log_time]
                else:
                    entry[0] += 1
                    if log_time < entry[1]:
                        entry[1] = log_time
                    if log_time > entry[2]:
                        entry[2] = log_time
                if positions is not None:
                    positions.setdefault(channel_id, []).append((log_time, record))
                if times is not None:
                    times.append(log_time)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            try:
                out.append(_parse(opcode, data[start:pos]))
            except Damaged as exc:
                raise Damaged(f'holds a {_NAMES[opcode]} record that {exc}') from None
    return out


def chunk_messages(chunk: Chunk, *, validate_crc: bool) -> list[Message]:
    """The messages of a chunk, in their order; Damaged if it fails a check."""
    messages: list[Message] = []
    _walk_chunk(_chunk_data(chunk, validate_crc), messages, None)
    return messages


def _salvage_count(chunk: Chunk) -> dict[int, int]:
    """Messages per channel in a damaged chunk, as far as its records still parse."""
    counts: dict[int, int] = {}
    try:
        data = chunk.data if chunk.compression in ('', 'none') else _decompress(chunk)
    except Damaged:
        return counts
    pos = 0
    while len(data) - pos >= 9:
        opcode, length = _HEAD.unpack_from(data, pos)
        if length > len(data) - pos - 9:
            break
        if opcode == Opcode.MESSAGE and length >= 22:
            (channel_id,) = struct.unpack_from('<H', data, pos + 9)
            counts[channel_id] = counts.get(channel_id, 0) + 1
        pos += 9 + length
    return counts


class _Pass:
    """The walk through one file's records."""

    def __init__(self, scan: FileScan, stream: Any) -> None:
        self.scan = scan
        self.stream = stream
        self.crc = zlib.crc32(MAGIC)          # of the data section so far
        self.summary_crc = 0
        self.summary_begin: int | None = None
        self.summary_offsets: int | None = None   # where the first summary offset record is
        self.chunks = 0
        # Records outside chunks: trusted once the data section CRC vouches for them (or the
        # file has no chunks and no CRC, as rosbag2's fastwrite preset writes).
        self.top_schemas: dict[int, Schema] = {}
        self.top_channels: dict[int, Channel] = {}
        self.summary_schemas: dict[int, Schema] = {}
        self.summary_channels: dict[int, Channel] = {}
        self.run: Segment | None = None
        self.last_drop: Dropped | None = None
        # What the summary must describe: the chunks that passed (by offset), every chunk
        # record's offset, and whether the messages are in log-time order in the file.
        self.seen: dict[int, ChunkSeen] = {}
        self.chunk_offsets: set[int] = set()
        self.last_chunk: ChunkSeen | None = None       # the chunk message indexes follow
        self.first_of: dict[tuple[int, int, int, int], int] = {}   # a chunk's bytes -> offset
        self.in_order = True
        self.last_time = -1
        self.chunk_indexes: list[ChunkIndex] = []
        self.statistics: Statistics | None = None
        self.summary_unreadable = False
        # A file that still ends in the magic was not cut short: a record that runs past its
        # end has a damaged length.
        stream.seek(max(scan.size - len(MAGIC), 0))
        self.ends_in_magic = scan.size >= 2 * len(MAGIC) and stream.read(len(MAGIC)) == MAGIC
        self.ending = 'damaged' if self.ends_in_magic else 'cut short'
        stream.seek(len(MAGIC))

    def _end_run(self) -> None:
        if self.run is not None and self.run.channels:
            self.scan.segments.append(self.run)
        self.run = None

    def walk(self) -> None:
        scan, pos = self.scan, len(MAGIC)
        first = True
        while True:
            if pos == scan.size:
                scan.cut, scan.cut_short = 'no summary (recording was cut short)', True
                break
            head = self.stream.read(9)
            if len(head) < 9:
                scan.cut = f'{self.ending} at byte {pos} (inside a record header)'
                scan.cut_short = not self.ends_in_magic
                break
            opcode, length = _HEAD.unpack(head)
            name = _NAMES.get(opcode, f'opcode {opcode:#04x}')
            if not (Opcode.HEADER <= opcode <= Opcode.DATA_END or opcode >= 0x80):
                scan.cut = f'no record at byte {pos} ({name} is not an MCAP record type)'
                break
            if length > min(scan.size - pos - 9, RECORD_LIMIT):
                scan.cut = (f'{self.ending} at byte {pos} (a record ({name}) of {length} bytes '
                            f'does not fit in the {scan.size}-byte file)')
                scan.cut_short = not self.ends_in_magic
                break
            body = self.stream.read(length)
            if first and opcode != Opcode.HEADER:
                scan.cut = f'the first record is a {name}, not a header'
                break
            if opcode == Opcode.FOOTER:
                self._footer(pos, head, body)
                self.settle()
                return
            if opcode == Opcode.DATA_END:
                self._data_end(pos, body)
            elif self.summary_begin is None:
                self.crc = zlib.crc32(body, zlib.crc32(head, self.crc))
                self._data_record(pos, opcode, name, body)
            else:
                self.summary_crc = zlib.crc32(body, zlib.crc32(head, self.summary_crc))
                self._summary_record(pos, opcode, name, body)
            if first:
                first = False
                if not scan.profile:
                    break
            pos += 9 + length
        self._end_run()
        self.settle()

    def settle(self) -> None:
        """Keep the records outside chunks if something vouches for them, else drop their
        messages (counted)."""
        scan = self.scan
        trusted = scan.data_crc in ('ok', 'unchecked') or (
            scan.data_crc in ('none', '') and not self.chunks)
        if trusted:
            for sid, schema in self.top_schemas.items():
                scan.schemas.setdefault(sid, schema)
            for cid, channel in self.top_channels.items():
                scan.channels.setdefault(cid, channel)
            return
        for segment in [s for s in scan.segments if not s.chunk]:
            scan.segments.remove(segment)
            scan.dropped.append(Dropped(segment.offset, 'run', 'outside chunks, where no CRC '
                                        'vouches for them',
                                        {c: v[0] for c, v in segment.channels.items()},
                                        counted='parse'))

    def _data_record(self, pos: int, opcode: int, name: str, body: bytes) -> None:
        scan = self.scan
        if opcode != Opcode.MESSAGE_INDEX:
            self._close_chunk()
        if opcode == Opcode.MESSAGE:
            self.last_drop = None
            try:
                message = _parse(opcode, body)
            except Damaged as exc:
                scan.dropped.append(Dropped(pos, 'message', str(exc)))
                return
            self._follow(message.log_time, message.log_time, True)
            if self.run is None:
                self.run = Segment(offset=pos, length=0, chunk=False)
            self.run.add(message)
            self.run.length = pos + 9 + len(body) - self.run.offset
            if self.run.length >= RUN_BYTES:
                self._end_run()
            return
        if opcode == Opcode.MESSAGE_INDEX:
            drop, seen = self.last_drop, self.last_chunk
            if drop is None and seen is None:
                return
            try:
                index = _message_index(body)
            except Damaged as exc:
                if seen is not None:
                    scan.damage.append(f'the message index record at byte {pos} {exc}')
                    self._close_chunk()
                return
            if drop is not None:
                if drop.counted != 'index':
                    drop.channels, drop.counted = {}, 'index'
                drop.channels[index.channel_id] = drop.channels.get(index.channel_id, 0) + len(
                    index.records)
            elif seen is not None:
                self._index_of(seen, pos, 9 + len(body), index)
            return
        self.last_drop = None
        if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL):
            self._end_run()
        if opcode not in _READERS:
            return                          # indexes, statistics, private records: not needed
        try:
            record = _parse(opcode, body)
        except Damaged as exc:
            if opcode == Opcode.CHUNK:
                scan.dropped.append(Dropped(pos, 'chunk', f'whose record {exc}'))
                self.last_drop = scan.dropped[-1]
            elif opcode == Opcode.HEADER:
                scan.cut = f'the header record {exc}'
            else:
                scan.damage.append(f'the {name} record at byte {pos} {exc}')
            return
        if isinstance(record, Header):
            scan.profile, scan.library = record.profile, record.library
            if record.profile != 'ros2':
                raise BagError(f'{scan.path}: MCAP profile {record.profile[:40]!r}, expected '
                               "'ros2' (not a rosbag2 file)")
        elif isinstance(record, Chunk):
            self._chunk(pos, record, len(body))
        elif isinstance(record, Schema):
            self.top_schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.top_channels.setdefault(record.id, record)
        elif isinstance(record, Metadata):
            scan.metadata_records.append(record)
        elif isinstance(record, Attachment):
            scan.attachments.append(record)

    def _chunk(self, pos: int, chunk: Chunk, length: int) -> None:
        scan = self.scan
        self.chunks += 1
        self.chunk_offsets.add(pos)
        scan.compression.add(chunk.compression or 'none')
        segment = Segment(offset=pos, length=length, chunk=True)
        positions: dict[int, list[tuple[int, int]]] = {}
        times: list[int] = []
        try:
            data = _chunk_data(chunk, scan.validated)
            records = _walk_chunk(data, None, segment.channels, positions, times)
        except Damaged as exc:
            scan.dropped.append(Dropped(pos, 'chunk', str(exc), _salvage_count(chunk),
                                        counted=''))
            self.last_drop = scan.dropped[-1]
            return
        counts = {cid: entry[0] for cid, entry in segment.channels.items()}
        if counts:
            crc = chunk.uncompressed_crc if scan.validated and chunk.uncompressed_crc \
                else zlib.crc32(data)
            key = (crc, len(data), chunk.message_start_time, chunk.message_end_time)
            if key in self.first_of:
                scan.dropped.append(Dropped(pos, 'chunk', 'repeats an earlier chunk (the same '
                                            'bytes and times: its messages twice)', counts,
                                            counted='parse'))
                self.last_drop = scan.dropped[-1]
                return
            self.first_of[key] = pos
            if segment.start < chunk.message_start_time or segment.end > chunk.message_end_time:
                scan.damage.append(f'the chunk at byte {pos} holds messages logged outside the '
                                   f'times it states ({chunk.message_start_time} to '
                                   f'{chunk.message_end_time} ns), which rosbags does not read')
            self._follow(times[0], times[-1], all(a <= b for a, b in pairwise(times)))
        self.last_chunk = self.seen[pos] = ChunkSeen(
            pos, 9 + length, chunk.message_start_time, chunk.message_end_time,
            chunk.compression, len(chunk.data), chunk.uncompressed_size, sum(counts.values()),
            positions)
        for record in records:
            if isinstance(record, Schema):
                scan.schemas.setdefault(record.id, record)
            else:
                scan.channels.setdefault(record.id, record)
        if segment.channels:
            scan.segments.append(segment)

    def _follow(self, first: int, last: int, ordered: bool) -> None:
        """Messages from `first` to `last` (log times) come next in the file."""
        if not ordered or first < self.last_time:
            self.in_order = False
        self.last_time = max(self.last_time, last)

    def _index_of(self, seen: ChunkSeen, pos: int, length: int, index: MessageIndex) -> None:
        """A message index record after the chunk `seen`, checked against its messages."""
        if pos != (seen.index_end if seen.index_offsets else seen.offset + seen.length):
            self._close_chunk()                # not right after the chunk and its indexes
            return
        seen.index_offsets[index.channel_id] = pos
        seen.index_end = pos + length
        listed = (seen.positions or {}).get(index.channel_id, [])
        if index.records != listed and sorted(index.records) != sorted(listed):
            seen.misindexed.append(index.channel_id)

    def _close_chunk(self) -> None:
        """The records after the last chunk are no longer its message indexes."""
        seen, self.last_chunk = self.last_chunk, None
        if seen is not None:
            seen.unindexed = sorted(set(seen.positions or {}) - set(seen.index_offsets))
            seen.positions = None

    def _summary_problems(self, data_channels: dict[int, Channel],
                          data_schemas: dict[int, Schema]) -> list[str]:
        """Where the summary does not describe the data section as the readers that use it
        (rosbags, mcap's indexed reader) take it."""
        out: list[str] = []
        indexed: dict[int, ChunkIndex] = {}
        for entry in self.chunk_indexes:
            at = entry.chunk_start_offset
            if at in indexed:
                out.append(f"the summary's chunk index lists the chunk at byte {at} twice")
                continue
            indexed[at] = entry
            seen = self.seen.get(at)
            if seen is None:
                if at not in self.chunk_offsets:
                    out.append(f"the summary's chunk index points at byte {at}, where no chunk "
                               'begins')
                continue                       # a chunk dropped for its own damage is said
            wrong = [name for name, said, real in (
                ('length', entry.chunk_length, seen.length),
                ('start time', entry.message_start_time, seen.start),
                ('end time', entry.message_end_time, seen.end),
                ('compression', entry.compression, seen.compression),
                ('compressed size', entry.compressed_size, seen.compressed_size),
                ('uncompressed size', entry.uncompressed_size, seen.uncompressed_size),
                ('message index offsets', entry.message_index_offsets, seen.index_offsets),
                ('message index length', entry.message_index_length, seen.index_length),
            ) if said != real]
            if wrong:
                out.append(f"the summary's chunk index does not match the chunk at byte {at} "
                           f'(its {", ".join(wrong)})')
        for at, seen in self.seen.items():
            if seen.misindexed:
                out.append(f'the message index of channel {seen.misindexed[0]} after the chunk '
                           f'at byte {at} does not list its messages')
            if not self.chunk_indexes:
                continue
            if at not in indexed and seen.messages:
                out.append(f"the chunk at byte {at} is not in the summary's chunk index (its "
                           f'{plural(seen.messages, "message")} are not read by readers that use '
                           'the index, as rosbags and mcap do)')
            elif seen.unindexed:
                out.append(f'the chunk at byte {at} has no message index for channel '
                           f'{seen.unindexed[0]} (rosbags reads none of its messages there)')
        if not self.chunk_indexes and not self.in_order:
            out.append('messages out of log-time order in a file without a chunk index (rosbags '
                       'refuses it)')
        out.extend(self._statistics_problems())
        for what, summary, data in (('channel', self.summary_channels, data_channels),
                                    ('schema', self.summary_schemas, data_schemas)):
            for key, record in summary.items():
                if key in data and data[key] != record:
                    out.append(f'the summary\'s {what} {key} differs from the data section\'s')
        if self.summary_channels:
            used = {cid for s in self.scan.segments for cid in s.channels}
            absent = sorted(used - set(self.summary_channels))
            if absent:
                out.append(f'channel {absent[0]} has messages but is not in the summary (mcap\'s '
                           'indexed reader refuses them, rosbags leaves them out)')
        return out

    def _statistics_problems(self) -> list[str]:
        """Where the summary's statistics (what rosbags takes the message counts and the
        bag's times from) do not count the messages."""
        stats = self.statistics
        if stats is None or self.scan.dropped:
            return []                          # a dropped part is said already
        counts: dict[int, int] = {}
        first, last = None, None
        for segment in self.scan.segments:
            for cid, (n, start, end) in segment.channels.items():
                counts[cid] = counts.get(cid, 0) + n
                first = start if first is None else min(first, start)
                last = end if last is None else max(last, end)
        total = sum(counts.values())
        wrong = []
        if stats.message_count != total:
            wrong.append(f'{stats.message_count} messages, the file {total}')
        if {c: n for c, n in stats.channel_message_counts.items() if n} != counts:
            wrong.append('other counts per channel')
        if total and (stats.message_start_time, stats.message_end_time) != (first, last):
            wrong.append(f'the times {stats.message_start_time} to {stats.message_end_time} ns, '
                         f'the messages {first} to {last} ns')
        if not wrong:
            return []
        return [f"the summary's statistics do not count the messages ({'; '.join(wrong)})"]

    def _data_end(self, pos: int, body: bytes) -> None:
        self._close_chunk()
        self._end_run()
        self.last_drop = None
        scan = self.scan
        try:
            record = _parse(Opcode.DATA_END, body)
        except Damaged as exc:
            scan.damage.append(f'the data end record at byte {pos} {exc}')
            scan.data_crc = 'mismatch'
        else:
            if not record.data_section_crc:
                scan.data_crc = 'none'
            elif not scan.validated:
                scan.data_crc = 'unchecked'
            else:
                scan.data_crc = 'ok' if record.data_section_crc == self.crc else 'mismatch'
        self.summary_begin = pos + 9 + len(body)

    def _summary_record(self, pos: int, opcode: int, name: str, body: bytes) -> None:
        if opcode == Opcode.SUMMARY_OFFSET and self.summary_offsets is None:
            self.summary_offsets = pos
        reader = _SUMMARY_READERS.get(opcode)
        if reader is None:
            return
        try:
            record = reader(ReadDataStream(_Exact(body)))
        except Exception:  # noqa: BLE001 (any decoding failure: the record is damaged)
            self.summary_unreadable = True
            self.scan.damage.append(f'the {name} record at byte {pos} (in the summary) is '
                                    'unreadable')
            return
        if isinstance(record, Schema):
            self.summary_schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.summary_channels.setdefault(record.id, record)
        elif isinstance(record, ChunkIndex):
            self.chunk_indexes.append(record)
        elif self.statistics is None:
            self.statistics = record

    def _footer(self, pos: int, head: bytes, body: bytes) -> None:
        self._close_chunk()
        self._end_run()
        scan = self.scan
        if self.summary_begin is None:
            scan.damage.append('no data end record before the footer')
            begin = pos
        else:
            begin = self.summary_begin
        try:
            footer = _parse(Opcode.FOOTER, body)
        except Damaged as exc:
            scan.damage.append(f'the footer {exc}')
            scan.summary_crc = 'mismatch'
            return
        expected = 0 if begin == pos else begin
        if footer.summary_start != expected:
            scan.damage.append(f'the footer says the summary starts at byte '
                               f'{footer.summary_start}, it starts at byte {expected}')
        offsets = self.summary_offsets or 0
        if footer.summary_offset_start != offsets:
            scan.damage.append(f'the footer says the summary offsets start at byte '
                               f'{footer.summary_offset_start}, they start at byte {offsets}')
        if not footer.summary_crc:
            scan.summary_crc = 'none'
        elif not scan.validated:
            scan.summary_crc = 'unchecked'
        else:
            crc = zlib.crc32(head + body[:16], self.summary_crc)
            scan.summary_crc = 'ok' if crc == footer.summary_crc else 'mismatch'
        if scan.summary_crc != 'mismatch' and not scan.damage:
            data_channels = {**self.top_channels, **scan.channels}
            data_schemas = {**self.top_schemas, **scan.schemas}
            found = self._summary_problems(data_channels, data_schemas)
            scan.damage.extend(found[:SUMMARY_PROBLEMS])
            if len(found) > SUMMARY_PROBLEMS:
                scan.damage.append(f'and {len(found) - SUMMARY_PROBLEMS} more places where the '
                                   'summary does not describe the data section')
        if scan.summary_crc != 'mismatch' and not scan.damage:
            for cid, channel in self.summary_channels.items():
                scan.channels.setdefault(cid, channel)
            for sid, schema in self.summary_schemas.items():
                scan.schemas.setdefault(sid, schema)
        end = pos + 9 + len(body)
        tail = self.stream.read(len(MAGIC))
        if len(tail) < len(MAGIC) and MAGIC.startswith(tail):
            scan.cut = f'cut short at byte {scan.size} (in the closing magic)'
            scan.cut_short = True
            return
        if tail != MAGIC:
            scan.damage.append(f'no closing magic after the footer (byte {end})')
            return
        if scan.size > end + len(MAGIC):
            scan.damage.append(f'{scan.size - end - len(MAGIC)} bytes after the end of the '
                               f'MCAP data (byte {end + len(MAGIC)})')
            return
        scan.complete = True


def _resolve(scan: FileScan) -> None:
    """Topics, counts and times from the trusted segments and channels; messages on a
    channel nothing defines become dropped."""
    unknown: dict[int, int] = {}
    for channel in scan.channels.values():
        if channel.topic not in scan.topics:
            schema = scan.schemas.get(channel.schema_id)
            scan.topics[channel.topic] = TopicInfo(
                name=channel.topic, type=schema.name if schema else '',
                offered_qos=qos_from_yaml(channel.metadata.get('offered_qos_profiles')),
                type_hash=channel.metadata.get('topic_type_hash', ''),
                definition=schema.data.decode(errors='replace') if schema else '')
            scan.counts[channel.topic] = 0
    for segment in scan.segments:
        for cid, (count, first, last) in segment.channels.items():
            topic = scan.topic_of(cid)
            if topic is None:
                unknown[cid] = unknown.get(cid, 0) + count
                continue
            scan.counts[topic] += count
            scan.start = first if scan.start is None else min(scan.start, first)
            scan.end = last if scan.end is None else max(scan.end, last)
    if unknown:
        scan.dropped.append(Dropped(0, 'channel', 'on channels that no trusted record defines',
                                    unknown, counted='parse'))
    scan.metadata = {m.name: dict(m.metadata) for m in scan.metadata_records}


def scan_file(path: str | os.PathLike, *, validate_crcs: bool = True) -> FileScan:
    """Every record of `path`, checked (CRCs too unless `validate_crcs` is False); what is
    wrong is in the FileScan, not raised. BagError if it is not a rosbag2 MCAP file at all
    (no magic, no header, another profile)."""
    path = Path(path)
    scan = FileScan(path=path, size=check_magic(path), validated=validate_crcs)
    try:
        with open(path, 'rb') as stream:
            _Pass(scan, stream).walk()
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror})') from None
    if not scan.profile:
        raise BagError(f'{path}: no MCAP header (truncated or corrupt file)')
    _resolve(scan)
    return scan


def read_segment(stream: Any, scan: FileScan, segment: Segment) -> Iterator[Message]:
    """The messages of a trusted segment, in file order (read again and checked again: a
    file changed since the scan is a BagError)."""
    stream.seek(segment.offset)
    data = stream.read(segment.length + (9 if segment.chunk else 0))
    if segment.chunk:
        try:
            opcode, length = _HEAD.unpack_from(data, 0)
            if opcode != Opcode.CHUNK or length != segment.length:
                raise Damaged('moved')
            messages = chunk_messages(_parse(opcode, data[9:]), validate_crc=scan.validated)
        except (Damaged, struct.error):
            raise BagError(f'{scan.path}: the chunk at byte {segment.offset} changed since the '
                           'bag was opened') from None
        yield from messages
        return
    pos = 0
    while len(data) - pos >= 9:
        opcode, length = _HEAD.unpack_from(data, pos)
        if opcode == Opcode.MESSAGE and length <= len(data) - pos - 9:
            try:
                message = _parse(opcode, data[pos + 9:pos + 9 + length])
            except Damaged:
                message = None                  # counted as dropped by the scan
            if message is not None:
                yield message
        pos += 9 + length


__all__ = ['MAGIC', 'Damaged', 'Dropped', 'FileScan', 'Segment', 'check_magic',
           'chunk_messages', 'plural', 'read_segment', 'scan_file']
