"""Corrupted copies of a recorded bag, for the damaged-bag tests and the fuzz benchmark.

`Corruptor(bag, out)` takes a bag directory and writes corrupted copies of it under `out`,
one directory per case (the bag keeps its name inside it). Each generator method yields
`Case`s of one input class:

- `bit_flips(region)`: one bit flipped anywhere in an .mcap file, in the summary section, in
  a chunk's payload, or in the data section outside the chunk payloads;
- `truncations_at_boundaries()` (at every top-level record boundary of every file) and
  `truncations_at_random()`;
- `zeroed_ranges()`; `appended()` (garbage, zeros, another copy of the file after the end);
- `footer_fields()`: summary_start, summary_offset_start and summary_crc set to 0, 1, the
  file size, 2^63, 2^64-1 ..., with the summary CRC left stale or recomputed to match;
- `record_fields()`: record lengths and chunk fields (sizes, compression) set to absurd
  values;
- `log_times()`: one message's log time moved (18 years, 26 days, 90 s later; 0; 2^64-1),
  the file written again by the mcap writer: a well-formed bag whose span or gaps are absurd
  (`hostile`: its messages differ from the recording on purpose); `stale_times()`: the same
  moves in place, the CRCs recomputed but the chunk's stated times left as they were (rosbags
  leaves such a message out);
- `relaid()`: the data section laid out again, its CRCs recomputed: two chunks swapped with
  the summary left as it was (the summary's index then points at the wrong chunks: rosbags
  and mcap's indexed reader fail), or with the index moved along (a sound file); a chunk
  repeated after itself, not indexed, or indexed and counted in the statistics (its messages
  twice);
- `metadata_wrong_types()`: every field of metadata.yaml in turn given each wrong type;
  `metadata_hostile()`: deep nesting, huge, not YAML, aliases, hostile file names and loss
  keys; `metadata_bit_flips()`;
- `missing()`: an .mcap file or metadata.yaml deleted or replaced by a directory, an empty
  file, a dangling link.

`sample_bag(path)` writes a small bag as the recorder does (several chunks, loss counts in
custom_data); `recorded_messages(bag)` reads a bag's messages with the mcap package's own
reader (not the bag layer's), keyed by (topic, sequence, log_time), for comparing what
reindex keeps with the recording. `run_in_process(main, argv)` runs a command's main
function with its output captured and a timeout (the fuzz benchmark's harness).
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import shutil
import signal
import struct
import traceback
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader

MAGIC = b'\x89MCAP0\r\n'
OP_FOOTER, OP_MESSAGE, OP_CHUNK, OP_DATA_END = 0x02, 0x05, 0x06, 0x0F
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_SUMMARY_OFFSET = 0x07, 0x08, 0x0B, 0x0E
FOOTER_BYTES = 9 + 20 + 8                 # the footer record and the closing magic
ABSURD = (0, 1, 2**31, 2**32 - 1, 2**63, 2**64 - 1)
WRONG_VALUES: tuple[Any, ...] = (7, -1, 2**70, 1.5, True, None, 'x', [1, 2], {'a': 1})


@dataclass(frozen=True)
class Case:
    cls: str                 # the input class
    name: str                # what was done, for a failure message
    path: Path               # the corrupted bag directory
    hostile: bool = False    # CRCs recomputed: well formed, its messages differ on purpose


@dataclass(frozen=True)
class Record:
    offset: int
    opcode: int
    length: int

    @property
    def end(self) -> int:
        return self.offset + 9 + self.length


def records(data: bytes) -> list[Record]:
    """The top-level records of an MCAP file's bytes (up to the first that does not fit)."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if pos + 9 + length > len(data):
            break
        out.append(Record(pos, opcode, length))
        if opcode == OP_FOOTER:
            break
        pos += 9 + length
    return out


def _record_bytes(record: Any) -> bytes:
    """An mcap record (mcap.records) as its bytes, opcode and length included."""
    from mcap.data_stream import RecordBuilder
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def _read_record(cls: Any, data: bytes, record: Record) -> Any:
    from mcap.data_stream import ReadDataStream
    return cls.read(ReadDataStream(io.BytesIO(data[record.offset + 9:record.end])))


def relaid(data: bytes, arrange: Callable[[list[list[Record]]], list[list[Record]]], *,
           move_index: bool, index_repeats: bool = False) -> bytes:
    """An MCAP file's data section laid out again: `arrange` takes its units after the header
    (a chunk with the message indexes after it, or another record) and returns them in a new
    order, perhaps some twice. The data-section CRC is recomputed, and the summary moved along
    with the data end (its offsets records and the footer, its CRC recomputed). With
    `move_index` the summary's chunk index follows each chunk (its first copy) to where it is
    now, else it stays as it was; with `index_repeats` a repeated chunk is indexed too and
    counted in the statistics."""
    from mcap.records import ChunkIndex, Statistics
    layout = records(data)
    data_end = next(r for r in layout if r.opcode == OP_DATA_END)
    footer = next(r for r in layout if r.opcode == OP_FOOTER)
    units: list[list[Record]] = []
    for r in layout[1:layout.index(data_end)]:
        if r.opcode == OP_MESSAGE_INDEX and units and units[-1][0].opcode == OP_CHUNK:
            units[-1].append(r)
        else:
            units.append([r])
    out = bytearray(data[:layout[0].end])
    moved: dict[int, int] = {}
    repeats: list[tuple[int, int]] = []          # (first copy's old offset, new offset)
    for unit in arrange(units):
        if unit[0].offset in moved:
            repeats.append((unit[0].offset, len(out)))
        for r in unit:
            moved.setdefault(r.offset, len(out))
            out += data[r.offset:r.end]
    (crc,) = struct.unpack_from('<I', data, data_end.offset + 9)
    data_crc = zlib.crc32(bytes(out)) if crc else 0
    out += data[data_end.offset:data_end.offset + 9] + data_crc.to_bytes(4, 'little')
    out += data[data_end.offset + 13:data_end.end]
    summary_start = len(out)

    def chunk_index(entry: Any, at: dict[int, int]) -> Any:
        base = entry.chunk_start_offset
        entry.message_index_offsets = {c: o - base + at[base]
                                       for c, o in entry.message_index_offsets.items()}
        entry.chunk_start_offset = at[base]
        return entry

    groups: dict[int, list[int]] = {}          # opcode -> [start, length] in the new file
    offset_records = []
    for r in layout[layout.index(data_end) + 1:layout.index(footer)]:
        body = data[r.offset:r.end]
        if r.opcode == OP_SUMMARY_OFFSET:
            offset_records.append(r)
            continue
        if r.opcode == OP_CHUNK_INDEX and move_index:
            entry = _read_record(ChunkIndex, data, r)
            copies = [new for old, new in repeats if old == entry.chunk_start_offset]
            body = _record_bytes(chunk_index(entry, moved))
            for new in copies if index_repeats else ():
                again = _read_record(ChunkIndex, data, r)
                body += _record_bytes(chunk_index(again, {again.chunk_start_offset: new}))
        elif r.opcode == OP_STATISTICS and index_repeats and repeats:
            stats = _read_record(Statistics, data, r)
            for old, _ in repeats:
                chunk = next(c for c in layout if c.offset == old)
                for channel, n in _chunk_counts(data, chunk).items():
                    stats.message_count += n
                    stats.channel_message_counts[channel] += n
                stats.chunk_count += 1
            body = _record_bytes(stats)
        group = groups.setdefault(r.opcode, [len(out), 0])
        group[1] = len(out) + len(body) - group[0]
        out += body
    offsets_start = len(out)
    for r in offset_records:               # each group where it is now
        opcode = data[r.offset + 9]
        start, length = groups.get(opcode, (0, 0))
        out += data[r.offset:r.offset + 10] + struct.pack('<QQ', start, length)
    (start, offsets, _) = struct.unpack_from('<QQI', data, footer.offset + 9)
    foot = bytearray(data[footer.offset:footer.end])
    foot[9:25] = struct.pack('<QQ', summary_start if start else 0,
                             offsets_start if offsets else 0)
    summary_crc = zlib.crc32(bytes(out[summary_start:]) + bytes(foot[:25]))
    foot[25:29] = summary_crc.to_bytes(4, 'little')
    return bytes(out + foot + data[footer.end:])


def _chunk_counts(data: bytes, chunk: Record) -> dict[int, int]:
    """Messages per channel in an uncompressed chunk record."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    counts: dict[int, int] = {}
    for record in breakup_chunk(_read_record(Chunk, data, chunk)):
        if isinstance(record, Message):
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
    return counts


def rewritten(data: bytes, change: Callable[[int, Any, str], list[Any]]) -> bytes:
    """An MCAP file written again by the mcap writer (chunked, with every index and CRC),
    each message as the messages `change(k, message, topic)` returns (none, itself, changed
    or twice), k its place in the file."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=1500, enable_data_crcs=True)
    reader = make_reader(io.BytesIO(data))
    writer.start(profile=reader.get_header().profile, library=reader.get_header().library)
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    for k, (schema, channel, message) in enumerate(reader.iter_messages(log_time_order=False)):
        if schema is not None and schema.id not in schemas:
            schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                        schema.data)
        if channel.id not in channels:
            channels[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding,
                schemas[schema.id] if schema is not None else 0, dict(channel.metadata))
        for one in change(k, message, channel.topic):
            writer.add_message(channels[channel.id], one.log_time, one.data,
                               one.publish_time, one.sequence)
    writer.finish()
    return stream.getvalue()


def sample_bag(path: Path, *, n: int = 40, compression: str = 'none', chunk_size: int = 1500,
               max_bytes: int = 0) -> Path:
    """A bag as `bldc_bag record` writes it: telemetry batches, strings and joint states,
    several chunks, the recorder's loss counts in custom_data, sequence numbers set."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

    from bldc_sim_pkg.bag import BagWriter
    from bldc_sim_pkg.bag.reader import LOSS_KEY, LOSSLESS_KEY
    topics = {'/telemetry': 'std_msgs/msg/Float64MultiArray', '/text': 'std_msgs/msg/String',
              '/joint_states': 'sensor_msgs/msg/JointState'}
    with BagWriter(path, compression=compression, chunk_size=chunk_size,
                   max_bytes=max_bytes) as writer:
        for topic, msgtype in topics.items():
            writer.add_topic(topic, msgtype)
        for i in range(n):
            t = 1_700_000_000 * 10**9 + i * 5_000_000
            tm = Float64MultiArray(data=[i * 1e-3, 0.1 * i, -0.2, i * 1e-3 + 5e-5, 0.3, 0.4])
            tm.layout.dim = [MultiArrayDimension(label='samples', size=2, stride=6),
                             MultiArrayDimension(label='t,ia,ib', size=3, stride=3)]
            js = JointState(name=['rotor'], position=[0.01 * i], velocity=[1.0], effort=[0.5])
            js.header.stamp.sec = i
            writer.write('/telemetry', serialize_message(tm), t, sequence=i + 1)
            writer.write('/text', serialize_message(String(data=f'sample {i} ' + 'x' * (i % 7))),
                         t + 1000, sequence=i + 1)
            writer.write('/joint_states', serialize_message(js), t + 2000, sequence=i + 1)
        report = {name: {'received': n, 'published': n, 'lost': 0} for name in topics}
        writer.custom_data[LOSS_KEY] = yaml.safe_dump(report, default_flow_style=True,
                                                      sort_keys=True).strip()
        writer.custom_data[LOSSLESS_KEY] = 'true'
    return path


def mcap_files(bag: Path) -> list[Path]:
    return sorted(bag.glob('*.mcap'))


def recorded_messages(bag: Path) -> dict[tuple[str, int, int], bytes]:
    """(topic, sequence, log_time) -> data of every message, read by the mcap package."""
    out = {}
    for path in mcap_files(bag):
        with open(path, 'rb') as stream:
            for _, channel, message in make_reader(stream, validate_crcs=True).iter_messages(
                    log_time_order=False):
                out[(channel.topic, message.sequence, message.log_time)] = message.data
    return out


def file_hashes(directory: Path) -> dict[str, tuple[str, int]]:
    """Every entry of a directory tree: (kind or content CRC, size), to show nothing changed."""
    out = {}
    for path in sorted(directory.rglob('*')):
        rel = str(path.relative_to(directory))
        if path.is_symlink():
            out[rel] = (f'link {os.readlink(path)}', 0)
        elif path.is_file():
            data = path.read_bytes()
            out[rel] = (f'{zlib.crc32(data):08x}', len(data))
        else:
            out[rel] = ('dir', 0)
    return out


class Corruptor:
    """Corrupted copies of `bag` under `out` (see the module docstring)."""

    def __init__(self, bag: Path, out: Path, seed: int = 0) -> None:
        self.bag = bag
        self.out = out
        self.rng = random.Random(seed)
        self.count = 0
        self.files = {p.name: p.read_bytes() for p in mcap_files(bag)}
        self.layout = {name: records(data) for name, data in self.files.items()}
        self.metadata_text = (bag / 'metadata.yaml').read_text()

    # -- helpers --------------------------------------------------------------------------
    def _copy(self, cls: str) -> Path:
        self.count += 1
        dest = self.out / f'{self.count:05d}_{cls}' / self.bag.name
        shutil.copytree(self.bag, dest)
        return dest

    def _with_file(self, cls: str, name: str, file: str, data: bytes,
                   hostile: bool = False) -> Case:
        dest = self._copy(cls)
        (dest / file).write_bytes(data)
        return Case(cls, f'{file}: {name}', dest, hostile)

    def _with_metadata(self, cls: str, name: str, text: str | bytes) -> Case:
        dest = self._copy(cls)
        target = dest / 'metadata.yaml'
        if isinstance(text, bytes):
            target.write_bytes(text)
        else:
            target.write_text(text)
        return Case(cls, f'metadata.yaml: {name}', dest)

    def _pick_file(self) -> str:
        return self.rng.choice(sorted(self.files))

    def _summary(self, file: str) -> tuple[int, int]:
        """[start, end) of the summary section (after DataEnd, before the footer)."""
        layout = self.layout[file]
        data_end = next(r for r in layout if r.opcode == OP_DATA_END)
        footer = next(r for r in layout if r.opcode == OP_FOOTER)
        return data_end.end, footer.offset

    def _chunks(self, file: str) -> list[Record]:
        return [r for r in self.layout[file] if r.opcode == OP_CHUNK]

    @staticmethod
    def _flip(data: bytes, offset: int, bit: int) -> bytes:
        out = bytearray(data)
        out[offset] ^= 1 << bit
        return bytes(out)

    # -- the .mcap files ------------------------------------------------------------------
    def bit_flips(self, n: int, region: str = 'any') -> Iterator[Case]:
        """`region`: 'any', 'summary', 'chunk' (a chunk's payload) or 'outside' (the data
        section outside the chunk payloads: headers, indexes, the header record)."""
        for _ in range(n):
            file = self._pick_file()
            data = self.files[file]
            if region == 'any':
                offset = self.rng.randrange(len(data))
            elif region == 'summary':
                offset = self.rng.randrange(*self._summary(file))
            elif region == 'chunk':
                chunk = self.rng.choice(self._chunks(file))
                # the payload starts after the chunk's fixed fields and compression string
                (clen,) = struct.unpack_from('<I', data, chunk.offset + 9 + 28)
                begin = chunk.offset + 9 + 32 + clen + 8
                offset = self.rng.randrange(begin, chunk.end)
            else:
                spans = []
                chunks = {c.offset: c for c in self._chunks(file)}
                data_end = next(r for r in self.layout[file] if r.opcode == OP_DATA_END)
                for r in self.layout[file]:
                    if r.offset > data_end.offset:
                        break
                    if r.offset in chunks:
                        (clen,) = struct.unpack_from('<I', data, r.offset + 9 + 28)
                        spans.append((r.offset, r.offset + 9 + 32 + clen + 8))
                    else:
                        spans.append((r.offset, r.end))
                start, end = self.rng.choice(spans)
                offset = self.rng.randrange(start, end)
            bit = self.rng.randrange(8)
            yield self._with_file(f'bitflip-{region}', f'bit {bit} of byte {offset} flipped',
                                  file, self._flip(data, offset, bit))

    def truncations_at_boundaries(self, limit: int | None = None) -> Iterator[Case]:
        cuts = [(file, r.offset) for file in sorted(self.files)
                for r in self.layout[file]] + [
            (file, len(self.files[file]) - len(MAGIC)) for file in sorted(self.files)]
        if limit is not None and len(cuts) > limit:
            cuts = self.rng.sample(cuts, limit)
        for file, offset in cuts:
            yield self._with_file('truncate-boundary', f'cut at record boundary {offset}',
                                  file, self.files[file][:offset])

    def truncations_at_random(self, n: int) -> Iterator[Case]:
        for _ in range(n):
            file = self._pick_file()
            offset = self.rng.randrange(len(MAGIC), len(self.files[file]))
            yield self._with_file('truncate-random', f'cut at byte {offset}', file,
                                  self.files[file][:offset])

    def zeroed_ranges(self, n: int) -> Iterator[Case]:
        for _ in range(n):
            file = self._pick_file()
            data = self.files[file]
            start = self.rng.randrange(len(data))
            length = min(self.rng.choice((1, 8, 64, 512, 4096)), len(data) - start)
            out = data[:start] + bytes(length) + data[start + length:]
            yield self._with_file('zeroed', f'{length} bytes zeroed at {start}', file, out)

    def appended(self, n: int = 0) -> Iterator[Case]:
        """Garbage after the end: six kinds, then `n` random byte strings."""
        file = self._pick_file()
        data = self.files[file]
        tails = {'5000 random bytes': self.rng.randbytes(5000), '5000 zero bytes': bytes(5000),
                 'one byte': b'\x00', 'the magic': MAGIC, 'a copy of the file': data,
                 'a record header': struct.pack('<BQ', OP_CHUNK, 2**40)}
        for name, tail in tails.items():
            yield self._with_file('appended', f'{name} appended', file, data + tail)
        for _ in range(n):
            file = self._pick_file()
            tail = self.rng.randbytes(self.rng.randrange(1, 9000))
            yield self._with_file('appended', f'{len(tail)} random bytes appended', file,
                                  self.files[file] + tail)

    def footer_fields(self) -> Iterator[Case]:
        file = sorted(self.files)[0]
        data = self.files[file]
        footer = next(r for r in self.layout[file] if r.opcode == OP_FOOTER)
        body = footer.offset + 9
        values = (*ABSURD, len(data), len(data) - 1, footer.offset)
        for field, at, size in (('summary_start', 0, 8), ('summary_offset_start', 8, 8),
                                ('summary_crc', 16, 4)):
            for value in values:
                value &= (1 << (8 * size)) - 1
                out = bytearray(data)
                out[body + at:body + at + size] = value.to_bytes(size, 'little')
                yield self._with_file('footer', f'{field} = {value}', file, bytes(out))
                if field != 'summary_crc':
                    # the same with the summary CRC recomputed over what is now claimed
                    fixed = self._recompute_summary_crc(bytes(out), footer)
                    yield self._with_file('footer', f'{field} = {value}, CRC recomputed', file,
                                          fixed, hostile=True)

    @staticmethod
    def _recompute_summary_crc(data: bytes, footer: Record) -> bytes:
        body = footer.offset + 9
        (start,) = struct.unpack_from('<Q', data, body)
        begin = start if 0 < start <= footer.offset else footer.offset
        crc = zlib.crc32(data[begin:body + 16])
        out = bytearray(data)
        out[body + 16:body + 20] = crc.to_bytes(4, 'little')
        return bytes(out)

    def record_fields(self, n: int) -> Iterator[Case]:
        for _ in range(n):
            file = self._pick_file()
            data = self.files[file]
            record = self.rng.choice(self.layout[file])
            out = bytearray(data)
            choice = self.rng.randrange(4) if record.opcode == OP_CHUNK else 0
            value = self.rng.choice((*ABSURD, record.length + 1, max(record.length - 1, 0),
                                     len(data)))
            if choice == 0:                                   # the record's length
                out[record.offset + 1:record.offset + 9] = value.to_bytes(8, 'little')
                what = f'length of the record at {record.offset} = {value}'
            elif choice == 1:                                 # a chunk's uncompressed size
                out[record.offset + 25:record.offset + 33] = value.to_bytes(8, 'little')
                what = f'uncompressed size of the chunk at {record.offset} = {value}'
            elif choice == 2:                                 # its compression string length
                value &= 2**32 - 1
                out[record.offset + 37:record.offset + 41] = value.to_bytes(4, 'little')
                what = f'compression length of the chunk at {record.offset} = {value}'
            else:                                             # its compression
                name = self.rng.choice((b'zstd', b'lz4\x00', b'\xff\xfe\xfd\xfc', b'none'))
                (clen,) = struct.unpack_from('<I', data, record.offset + 37)
                if clen == 4:
                    out[record.offset + 41:record.offset + 45] = name
                else:
                    out[record.offset + 37:record.offset + 41] = (4).to_bytes(4, 'little')
                what = f'compression of the chunk at {record.offset} = {name!r}'
            yield self._with_file('record-fields', what, file, bytes(out))

    SHIFTS = {'18 years later': 18 * 365 * 86_400 * 10**9, '26 days later': 26 * 86_400 * 10**9,
              '90 s later': 90 * 10**9, 'set to 0': None, 'set to 2^64-1': -1}

    def log_times(self) -> Iterator[Case]:
        """A message's log time moved (the last one's later, a random one's to 0 or
        2^64-1), the file written again: a well-formed file."""
        file = sorted(self.files)[-1]
        data = self.files[file]
        total = sum(1 for r in self._chunks(file) for _ in range(sum(
            _chunk_counts(data, r).values())))
        for name, shift in self.SHIFTS.items():
            at = total - 1 if shift and shift > 0 else self.rng.randrange(total)

            def change(k: int, message: Any, topic: str, at: int = at,
                       shift: int | None = shift) -> list[Any]:
                if k == at:
                    message.log_time = 0 if shift is None else 2**64 - 1 if shift < 0 else (
                        message.log_time + shift)
                return [message]
            yield self._with_file('log-time', f'message {at} of the file {name}', file,
                                  rewritten(data, change), hostile=True)

    def stale_times(self) -> Iterator[Case]:
        """A message's log time moved in place, its chunk's and the data-section CRCs
        recomputed, the times its chunk and the summary state left as they were (needs
        uncompressed chunks)."""
        file = sorted(self.files)[-1]
        data = self.files[file]
        chunks = self._chunks(file)
        for name, shift in self.SHIFTS.items():
            chunk = chunks[-1] if shift and shift > 0 else self.rng.choice(chunks)
            moved = self._move_log_time(data, chunk, shift)
            if moved is None:
                return                                        # compressed chunks: not here
            yield self._with_file('stale-times', f'last message of the chunk at '
                                  f'{chunk.offset} {name}', file, moved, hostile=True)

    def repeated_message(self) -> Iterator[Case]:
        """One message written twice, in another chunk, the file written again (every index,
        CRC and statistic counting it twice)."""
        file = max(sorted(self.files), key=lambda f: len(self.files[f]))
        total = sum(1 for _ in make_reader(io.BytesIO(self.files[file])).iter_messages())
        if total < 4:
            return
        after = min(30, total - 1)
        yield self._with_file('repeated-message', f'message 3 written again after message '
                              f'{after}', file,
                              rewritten(self.files[file], self._repeat(3, after)), hostile=True)

    @staticmethod
    def _repeat(first: int, after: int) -> Callable[[int, Any, str], list[Any]]:
        held: list[Any] = []

        def change(k: int, message: Any, topic: str) -> list[Any]:
            if k == first:
                held.append(message)
            return [message, *held] if k == after else [message]
        return change

    def telemetry_layouts(self) -> Iterator[Case]:
        """The older recordings' telemetry (a Float64MultiArray whose dim[1] label names the
        columns) with a batch whose layout does not describe its data: the first one, a later
        one, or a later one of other columns (well formed: the file written again)."""
        from rclpy.serialization import deserialize_message, serialize_message
        from std_msgs.msg import Float64MultiArray
        file = max(sorted(self.files), key=lambda f: len(self.files[f]))
        found = [k for k, (_, channel, _) in enumerate(
            make_reader(io.BytesIO(self.files[file])).iter_messages(log_time_order=False))
            if channel.topic == '/telemetry']
        if len(found) < 11:
            return

        def lie(at: int, how: str) -> Callable[[int, Any, str], list[Any]]:
            def change(k: int, message: Any, topic: str) -> list[Any]:
                if k == at:
                    batch = deserialize_message(message.data, Float64MultiArray)
                    if how == 'rows':
                        batch.layout.dim[0].size += 1          # 3 x 3 said, 2 x 3 held
                    else:
                        batch.layout.dim[1].label = 't,ia,ic'   # consistent, other columns
                    message.data = serialize_message(batch)
                return [message]
            return change
        for name, at, how in (('the first batch says 3 rows, holds 2', found[0], 'rows'),
                              ('batch 10 says 3 rows, holds 2', found[10], 'rows'),
                              ('batch 10 names other columns', found[10], 'columns')):
            yield self._with_file('telemetry-layout', name, file,
                                  rewritten(self.files[file], lie(at, how)), hostile=True)

    def relaid(self) -> Iterator[Case]:
        """Chunks swapped or repeated, the CRCs recomputed (see `relaid`)."""
        file = max(sorted(self.files), key=lambda f: len(self._chunks(f)))
        data = self.files[file]
        if len(self._chunks(file)) < 2:
            return

        def swapped(units: list[list[Record]]) -> list[list[Record]]:
            chunks = [k for k, u in enumerate(units) if u[0].opcode == OP_CHUNK]
            first, second = chunks[0], chunks[1]
            out = list(units)
            out[first], out[second] = units[second], units[first]
            return out

        def repeated(units: list[list[Record]]) -> list[list[Record]]:
            k = [k for k, u in enumerate(units) if u[0].opcode == OP_CHUNK][1]
            return units[:k + 1] + [units[k]] + units[k + 1:]
        for name, arrange, move, index in (
                ('two chunks swapped, the data-section CRC recomputed', swapped, False, False),
                ('two chunks swapped, the index and every CRC recomputed', swapped, True,
                 False),
                ('a chunk repeated after itself, not indexed', repeated, True, False),
                ('a chunk repeated after itself, indexed and counted', repeated, True, True)):
            yield self._with_file('relaid', name, file,
                                  relaid(data, arrange, move_index=move, index_repeats=index),
                                  hostile=True)

    def _move_log_time(self, data: bytes, chunk: Record, shift: int | None) -> bytes | None:
        base = chunk.offset + 9
        (clen,) = struct.unpack_from('<I', data, base + 28)
        if data[base + 32:base + 32 + clen] not in (b'', b'none'):
            return None
        payload = base + 32 + clen + 8
        out = bytearray(data)
        last, pos = None, payload
        while pos < chunk.end:
            opcode, length = struct.unpack_from('<BQ', data, pos)
            if opcode == OP_MESSAGE:
                last = pos
            pos += 9 + length
        if last is None:
            return None
        at = last + 9 + 2 + 4
        (log_time,) = struct.unpack_from('<Q', data, at)
        new = 0 if shift is None else 2**64 - 1 if shift < 0 else log_time + shift
        out[at:at + 8] = new.to_bytes(8, 'little')
        crc = zlib.crc32(bytes(out[payload:chunk.end]))
        out[base + 24:base + 28] = crc.to_bytes(4, 'little')
        data_end = next(r for r in records(bytes(out)) if r.opcode == OP_DATA_END)
        if struct.unpack_from('<I', out, data_end.offset + 9)[0]:
            crc = zlib.crc32(bytes(out[:data_end.offset]))
            out[data_end.offset + 9:data_end.offset + 13] = crc.to_bytes(4, 'little')
        return bytes(out)

    # -- metadata.yaml --------------------------------------------------------------------
    def _paths(self, value: Any, prefix: tuple = ()) -> Iterator[tuple]:
        if isinstance(value, dict):
            for key, inner in value.items():
                yield (*prefix, key)
                yield from self._paths(inner, (*prefix, key))
        elif isinstance(value, list):
            for i, inner in enumerate(value):
                yield (*prefix, i)
                yield from self._paths(inner, (*prefix, i))

    def metadata_wrong_types(self, limit: int | None = None) -> Iterator[Case]:
        document = yaml.safe_load(self.metadata_text)
        combos = [(p, v) for p in self._paths(document) for v in WRONG_VALUES]
        if limit is not None and len(combos) > limit:
            combos = self.rng.sample(combos, limit)
        for path, value in combos:
            changed = yaml.safe_load(self.metadata_text)
            target = changed
            for key in path[:-1]:
                target = target[key]
            target[path[-1]] = value
            yield self._with_metadata('metadata-types', f'{".".join(map(str, path))} = '
                                      f'{value!r}', yaml.safe_dump(changed, sort_keys=False))

    def metadata_hostile(self) -> Iterator[Case]:
        info = yaml.safe_load(self.metadata_text)['rosbag2_bagfile_information']

        def with_info(**fields: Any) -> str:
            return yaml.safe_dump({'rosbag2_bagfile_information': {**info, **fields}},
                                  sort_keys=False)
        deep = 20_000
        texts: dict[str, str | bytes] = {
            f'flow sequences {deep} deep': '[' * deep + ']' * deep,
            f'flow mappings {deep} deep': '{a: ' * deep + '1' + '}' * deep,
            'block mappings 2000 deep': ''.join(' ' * i + 'a:\n' for i in range(2000)),
            'custom_data nested deep': self.metadata_text.replace(
                'custom_data:', 'custom_data: ' + '[' * 5000 + ']' * 5000 + '\n  x_custom:'),
            'a 20 MB document': 'rosbag2_bagfile_information:\n  pad: ' + 'x' * (20 << 20),
            'random bytes': self.rng.randbytes(3000),
            'invalid UTF-8': b'rosbag2_bagfile_information:\n  storage_identifier: \xff\xfe\n',
            'a NUL byte': self.metadata_text.replace('mcap', 'mc\x00ap', 1),
            'UTF-16': self.metadata_text.encode('utf-16'),
            'unbalanced brackets': '{[{[: x',
            'a tab in the indentation': self.metadata_text.replace('  version', '\tversion'),
            'empty': '', 'null': 'null\n', 'a list': '- 1\n- 2\n', 'a number': '7\n',
            'a python tag': '!!python/object/apply:os.system ["true"]\n',
            'an invalid date': self.metadata_text.replace('version: 9', 'version: 2001-13-45'),
            'an invalid float tag': 'x: !!float nope\n',
            'aliases (billion laughs)': 'a: &a ["x","x","x","x","x","x","x","x","x"]\n' + ''.join(
                f'{c}: &{c} [{",".join(["*" + p] * 9)}]\n'
                for p, c in zip('abcdefgh', 'bcdefghi', strict=True))
            + 'rosbag2_bagfile_information: {storage_identifier: mcap, '
              'relative_file_paths: *i}\n',
            'no storage': with_info(storage_identifier=None),
            'storage sqlite3': with_info(storage_identifier='sqlite3'),
            'a file outside the bag': with_info(relative_file_paths=['../../etc/passwd']),
            'an absolute file': with_info(relative_file_paths=['/etc/passwd']),
            'a file listed twice': with_info(relative_file_paths=info['relative_file_paths'] * 2),
            'metadata.yaml as a file': with_info(relative_file_paths=['metadata.yaml']),
            'no files': with_info(relative_file_paths=[]),
            'loss report not YAML': with_info(custom_data={**info['custom_data'],
                                                           'bldc_bag.loss': '{[: x'}),
            'loss report nested deep': with_info(custom_data={
                **info['custom_data'], 'bldc_bag.loss': '[' * 5000 + ']' * 5000}),
            'loss report a list': with_info(custom_data={**info['custom_data'],
                                                         'bldc_bag.loss': '[1, 2]'}),
            'loss counts negative': with_info(custom_data={
                **info['custom_data'], 'bldc_bag.loss': '{/text: {lost: -4}}'}),
            'lossless maybe': with_info(custom_data={**info['custom_data'],
                                                     'bldc_bag.lossless': 'maybe'}),
            'dropped not counts': with_info(custom_data={**info['custom_data'],
                                                         'bldc_bag.dropped': '{/text: x}'}),
            'custom_data a list': with_info(custom_data=[1, 2]),
            'custom_data a value a mapping': with_info(custom_data={'k': {'a': 1}}),
            'a topic without a name': with_info(topics_with_message_count=[
                {'topic_metadata': {'type': 'std_msgs/msg/String'}, 'message_count': 1}]),
            'counts off by one': with_info(message_count=info['message_count'] + 1),
        }
        for name, text in texts.items():
            yield self._with_metadata('metadata-hostile', name, text)

    def metadata_bit_flips(self, n: int) -> Iterator[Case]:
        raw = self.metadata_text.encode()
        for _ in range(n):
            offset, bit = self.rng.randrange(len(raw)), self.rng.randrange(8)
            yield self._with_metadata('metadata-bitflip', f'bit {bit} of byte {offset} flipped',
                                      self._flip(raw, offset, bit))

    # -- files missing --------------------------------------------------------------------
    def missing(self) -> Iterator[Case]:
        for file in sorted(self.files):
            dest = self._copy('missing')
            (dest / file).unlink()
            yield Case('missing', f'{file} deleted', dest)
            dest = self._copy('missing')
            (dest / file).unlink()
            (dest / file).mkdir()
            yield Case('missing', f'{file} a directory', dest)
            dest = self._copy('missing')
            (dest / file).write_bytes(b'')
            yield Case('missing', f'{file} empty', dest)
            dest = self._copy('missing')
            (dest / file).unlink()
            (dest / file).symlink_to(dest / 'nowhere.mcap')
            yield Case('missing', f'{file} a dangling link', dest)
        dest = self._copy('missing')
        (dest / 'metadata.yaml').unlink()
        yield Case('missing', 'metadata.yaml deleted', dest)
        dest = self._copy('missing')
        (dest / 'metadata.yaml').unlink()
        (dest / 'metadata.yaml').mkdir()
        yield Case('missing', 'metadata.yaml a directory', dest)
        dest = self._copy('missing')
        for path in dest.iterdir():
            path.unlink()
        yield Case('missing', 'every file deleted', dest)

    # -- all of it ------------------------------------------------------------------------
    def every_class(self, scale: int = 1) -> Iterator[Case]:
        """Each class once over; `scale` multiplies the random ones (and the samples)."""
        yield from self.bit_flips(4 * scale, 'any')
        yield from self.bit_flips(3 * scale, 'summary')
        yield from self.bit_flips(3 * scale, 'chunk')
        yield from self.bit_flips(3 * scale, 'outside')
        yield from self.truncations_at_boundaries(limit=6 * scale)
        yield from self.truncations_at_random(3 * scale)
        yield from self.zeroed_ranges(3 * scale)
        yield from self.appended()
        yield from self.footer_fields()
        yield from self.record_fields(4 * scale)
        yield from self.log_times()
        yield from self.stale_times()
        yield from self.relaid()
        yield from self.repeated_message()
        yield from self.telemetry_layouts()
        yield from self.metadata_wrong_types(limit=8 * scale)
        yield from self.metadata_hostile()
        yield from self.metadata_bit_flips(3 * scale)
        yield from self.missing()


# -- running a command in this process ------------------------------------------------------
class Hang(BaseException):  # noqa: N818 (a timeout, raised by the alarm)
    """The command ran past its timeout."""


@dataclass
class Outcome:
    code: int | None          # None: it raised (a crash) or hung
    stdout: str
    stderr: str
    crash: str = ''           # the traceback, if it raised
    hang: bool = False


def run_in_process(main: Callable[[list[str]], int], argv: list[str],
                   timeout: float = 30.0) -> Outcome:
    """`main(argv)` with stdout and stderr captured and SIGALRM after `timeout` seconds."""
    out, err = io.StringIO(), io.StringIO()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)}

    def on_alarm(signum, frame):
        raise Hang

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    code: int | None = None
    crash, hang = '', False
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
    except Hang:
        hang = True
    except BaseException:  # noqa: BLE001 (a crash is what this harness counts)
        crash = traceback.format_exc()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    return Outcome(code, out.getvalue(), err.getvalue(), crash, hang)
