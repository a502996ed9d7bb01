"""BagWriter: a rosbag2 bag directory (metadata.yaml + chunked MCAP files), no rclpy.

Lifecycle (as in rosbags): `BagWriter(path, ...)`, `add_topic(...)` for each topic, `write(...)`
for each message, `close()`. Every finished chunk goes straight to the OS (no user-space
buffer), so a process killed mid-recording loses at most the chunk in progress; `flush()`
closes that chunk early (the recorder does it every second). `close()` writes the MCAP
summary and `metadata.yaml`; a bag without them is repaired by `reindex_bag`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, cast

import yaml
from mcap.writer import CompressionType, Writer

from bldc_commutator_pkg.interface.msgdef import DefinitionError, message_definition, type_hash

from .errors import BagError
from .qos import default_qos, normalize_qos, qos_to_yaml

LIBRARY = 'bldc_sim_pkg.bag'
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD}


class DirectFile:
    """A file whose writes go to the OS at once (the mcap Writer wraps raw files in a
    BufferedWriter, which would keep finished chunks in user space until close)."""

    def __init__(self, path: Path) -> None:
        self._raw = open(path, 'xb', buffering=0)  # noqa: SIM115 (closed in close())
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = self._raw.write(view)
            view = view[written:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._raw.close()


@dataclass
class TopicInfo:
    name: str
    type: str
    offered_qos: list[dict[str, Any]]
    type_hash: str
    definition: str
    count: int = 0


@dataclass
class _FileInfo:
    path: str
    start: int | None = None
    end: int | None = None
    count: int = 0
    channel_ids: dict[str, int] = field(default_factory=dict)


def metadata_dict(*, files: list[dict], topics: list[TopicInfo],
                  custom_data: dict[str, str]) -> dict:
    """The `rosbag2_bagfile_information` document (version 9); the chunk compression is
    recorded in the MCAP chunks themselves, not here."""
    starts = [f['starting_time']['nanoseconds_since_epoch'] for f in files if f['message_count']]
    ends = [f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
            for f in files if f['message_count']]
    start = min(starts) if starts else 0
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(t.count for t in topics),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t.name, 'type': t.type, 'serialization_format': 'cdr',
                'offered_qos_profiles': [normalize_qos(q) for q in t.offered_qos],
                'type_description_hash': t.type_hash,
            },
            'message_count': t.count,
        } for t in topics],
        # Chunk compression is the MCAP storage's own (as with rosbag2's mcap storage
        # preset): rosbag2's file/message compression fields stay empty, or readers would
        # try to decompress every message again.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': files,
        'custom_data': dict(custom_data),
        'ros_distro': 'jazzy',
    }}


def write_metadata(bag_dir: Path, document: dict) -> None:
    """Write metadata.yaml atomically (a temporary file, then a rename)."""
    tmp = bag_dir / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump(document, default_flow_style=False, sort_keys=False))
    os.replace(tmp, bag_dir / 'metadata.yaml')


class BagWriter:
    """Write a rosbag2 MCAP bag into the new directory `path` (refused if it exists)."""

    def __init__(self, path: str | os.PathLike, *, compression: str = 'none',
                 chunk_size: int = 1 << 20, max_bytes: int = 0, max_duration_ns: int = 0,
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if compression not in COMPRESSIONS:
            raise BagError(f'unknown compression {compression!r} (choose none or zstd)')
        if self.path.exists():
            raise BagError(f'{self.path} already exists: refusing to overwrite it '
                           '(choose a new output directory)')
        if not self.path.parent.is_dir():
            raise BagError(f'{self.path.parent} is not a directory')
        self.path.mkdir()
        self.compression = compression
        self.chunk_size = chunk_size
        self.max_bytes = max_bytes
        self.max_duration_ns = max_duration_ns
        self.custom_data: dict[str, str] = dict(custom_data or {})
        self.topics: dict[str, TopicInfo] = {}
        self._schema_ids: dict[str, int] = {}
        self._files: list[_FileInfo] = []
        self._stream: DirectFile | None = None
        self._mcap: Writer | None = None
        self._open_file()

    # -- files ------------------------------------------------------------------------------
    def _open_file(self) -> None:
        name = f'{self.path.name}_{len(self._files)}.mcap'
        self._stream = DirectFile(self.path / name)
        # CRCs of the chunks, the summary and (enable_data_crcs) the records between the chunks:
        # every bit of a finished file is covered by one, which `bldc_bag check` verifies.
        self._mcap = Writer(cast(IO[bytes], self._stream), chunk_size=self.chunk_size,
                            compression=COMPRESSIONS[self.compression], enable_data_crcs=True)
        self._mcap.start(profile='ros2', library=LIBRARY)
        self._files.append(_FileInfo(path=name))
        self._schema_ids = {}
        for topic in self.topics.values():
            self._register(topic)

    def _open(self) -> tuple[Writer, DirectFile]:
        """The MCAP writer and stream of the current file (BagError once closed)."""
        if self._mcap is None or self._stream is None:
            raise BagError(f'{self.path}: the bag is closed')
        return self._mcap, self._stream

    def _finish_file(self) -> None:
        if self._mcap is None or self._stream is None:
            return
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            self._metadata(), default_flow_style=False, sort_keys=False)})
        self._mcap.finish()
        self._stream.close()
        self._mcap = self._stream = None

    def _register(self, topic: TopicInfo) -> None:
        current = self._files[-1]
        mcap, _ = self._open()
        if topic.type not in self._schema_ids:
            self._schema_ids[topic.type] = mcap.register_schema(
                name=topic.type, encoding='ros2msg', data=topic.definition.encode())
        current.channel_ids[topic.name] = mcap.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=self._schema_ids[topic.type],
            metadata={'offered_qos_profiles': qos_to_yaml(topic.offered_qos),
                      'topic_type_hash': topic.type_hash})

    def _metadata(self) -> dict:
        files = [{
            'path': f.path,
            'starting_time': {'nanoseconds_since_epoch': f.start or 0},
            'duration': {'nanoseconds': (f.end or 0) - (f.start or 0)},
            'message_count': f.count,
        } for f in self._files]
        return metadata_dict(files=files, topics=list(self.topics.values()),
                             custom_data=self.custom_data)

    # -- public -----------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, *,
                  offered_qos: list[dict[str, Any]] | None = None,
                  definition: str | None = None, type_hash_: str | None = None) -> None:
        """Declare a topic ('pkg/msg/Type'); the definition and hash default to the installed
        ones."""
        if name in self.topics:
            if self.topics[name].type != msgtype:
                raise BagError(f'topic {name} added twice with types {self.topics[name].type} '
                               f'and {msgtype}')
            return
        try:
            text = message_definition(msgtype) if definition is None else definition
        except DefinitionError as exc:
            raise BagError(str(exc)) from None
        topic = TopicInfo(
            name=name, type=msgtype, offered_qos=list(offered_qos or [default_qos()]),
            type_hash=type_hash(msgtype) if type_hash_ is None else type_hash_,
            definition=text)
        self.topics[name] = topic
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Append one CDR-serialised message; times in integer nanoseconds."""
        current = self._files[-1]
        mcap, stream = self._open()
        if current.count and (
                (self.max_bytes and stream.tell() >= self.max_bytes)
                or (self.max_duration_ns
                    and log_time - (current.start or 0) >= self.max_duration_ns)):
            self._finish_file()
            self._open_file()
            current = self._files[-1]
            mcap, stream = self._open()
        mcap.add_message(channel_id=current.channel_ids[topic], log_time=log_time,
                               data=data, publish_time=log_time if publish_time is None
                               else publish_time, sequence=sequence & 0xFFFFFFFF)
        if current.start is None or log_time < current.start:
            current.start = log_time
        if current.end is None or log_time > current.end:
            current.end = log_time
        current.count += 1
        self.topics[topic].count += 1

    def flush(self) -> None:
        """Close the chunk in progress (written to the OS at once)."""
        if self._mcap is not None:
            self._mcap.flush()

    @property
    def file_paths(self) -> list[Path]:
        return [self.path / f.path for f in self._files]

    @property
    def bytes_written(self) -> int:
        return sum((self.path / f.path).stat().st_size for f in self._files[:-1]) + (
            self._stream.tell() if self._stream else 0)

    def close(self) -> None:
        """Finish the current file (summary, footer) and write metadata.yaml."""
        if self._mcap is None:
            return
        self._finish_file()
        write_metadata(self.path, self._metadata())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ['BagWriter', 'DirectFile', 'TopicInfo', 'metadata_dict', 'write_metadata']
