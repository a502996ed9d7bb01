"""Independent readers of the bags (test oracles): rosbags and mcap-ros2-support."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def rosbags_decode(raw: bytes, msgtype: str):
    """rosbags' CDR decoder. Known trap: Fast-CDR pads 4 bytes after a trailing empty float64[]
    (JointState with effort=[]) and rosbags' size check refuses that: retry without them."""
    try:
        return TYPESTORE.deserialize_cdr(raw, msgtype)
    except SerdeError:
        return TYPESTORE.deserialize_cdr(raw[:-4], msgtype)


def rosbags_messages(bag: Path) -> list[tuple[str, int, object]]:
    """(topic, log_time, decoded) through rosbags.rosbag2.Reader."""
    out = []
    with Reader(bag) as reader:
        for conn, log_time, raw in reader.messages():
            out.append((conn.topic, log_time, rosbags_decode(raw, conn.msgtype)))
    return out


def rosbags_raw(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log_time, bytes) of every message as rosbags.rosbag2.Reader reads them (a
    ReaderError or another exception if it refuses the bag)."""
    with Reader(bag) as reader:
        return [(conn.topic, log_time, bytes(raw)) for conn, log_time, raw in reader.messages()]


def mcap_raw(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log_time, bytes) of every message as mcap's indexed reader reads them, CRCs
    validated, file by file (an exception if it refuses one)."""
    out = []
    files = [bag] if bag.is_file() else sorted(bag.glob('*.mcap'))
    for path in files:
        with open(path, 'rb') as stream:
            for _, channel, message in make_reader(stream, validate_crcs=True).iter_messages(
                    log_time_order=True):
                out.append((channel.topic, message.log_time, bytes(message.data)))
    return out


def mcap_ros2_messages(bag: Path) -> list[tuple[str, int, object]]:
    """(topic, log_time, decoded) through mcap-ros2-support, file by file."""
    files = [bag] if bag.is_file() else sorted(
        bag.glob('*.mcap'), key=lambda p: int(p.stem.rsplit('_', 1)[1]))
    out = []
    for path in files:
        with open(path, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages(
                    log_time_order=True):
                out.append((channel.topic, message.log_time, decoded))
    return out


def same(decoded, msg) -> bool:
    """A decoded message (rosbags or mcap_ros2) equals the rclpy message it came from."""
    for name in msg.get_fields_and_field_types():
        a, b = getattr(decoded, name), getattr(msg, name)
        if hasattr(b, 'get_fields_and_field_types'):
            if not same(a, b):
                return False
        elif isinstance(b, str | int | float | bool):
            if a != b:
                return False
        else:
            a, b = list(a), list(b)
            if len(a) != len(b):
                return False
            for x, y in zip(a, b, strict=True):
                if hasattr(y, 'get_fields_and_field_types'):
                    if not same(x, y):
                        return False
                elif x != y:
                    return False
    return True
