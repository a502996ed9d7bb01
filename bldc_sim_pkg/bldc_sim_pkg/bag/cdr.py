"""Decoding of the few message types the analysis reads from bags, without rclpy.

CDR as ROS 2 writes it (XCDR1, plain CDR, little or big endian per the encapsulation header):
a 4-byte encapsulation header, then the fields in order, each primitive aligned to its size
from the start of the payload; a string is a uint32 length (with its terminating NUL) and the
bytes; a sequence a uint32 count and its elements.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from .errors import BagError

_ENDIAN = {b'\x00\x00': '>', b'\x00\x01': '<'}     # CDR_BE, CDR_LE


class _Cursor:
    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < 4 or data[:2] not in _ENDIAN:
            raise BagError(f'{what}: not a CDR message (encapsulation {data[:4]!r})')
        self.data = memoryview(data)[4:]
        self.order = _ENDIAN[bytes(data[:2])]
        self.pos = 0
        self.what = what

    def _take(self, size: int, align: int) -> memoryview:
        self.pos += -self.pos % align
        end = self.pos + size
        if end > len(self.data):
            raise BagError(f'{self.what}: CDR message cut short ({len(self.data)} bytes)')
        chunk = self.data[self.pos:end]
        self.pos = end
        return chunk

    def uint32(self) -> int:
        return int(struct.unpack(self.order + 'I', self._take(4, 4))[0])

    def string(self) -> str:
        size = self.uint32()
        raw = bytes(self._take(size, 1))
        return raw[:-1].decode('utf-8') if size else ''

    def float64s(self) -> np.ndarray:
        count = self.uint32()
        raw = self._take(8 * count, 8 if count else 1)
        return np.frombuffer(raw, dtype=np.dtype(self.order + 'f8')).astype(float)


@dataclass(frozen=True)
class Dimension:
    label: str
    size: int
    stride: int


@dataclass(frozen=True)
class Float64MultiArray:
    dims: tuple[Dimension, ...]
    data_offset: int
    data: np.ndarray


def float64_multiarray(data: bytes, what: str = 'std_msgs/msg/Float64MultiArray') -> (
        Float64MultiArray):
    c = _Cursor(data, what)
    dims = tuple(Dimension(c.string(), c.uint32(), c.uint32()) for _ in range(c.uint32()))
    offset = c.uint32()
    return Float64MultiArray(dims, offset, c.float64s())


def string(data: bytes, what: str = 'std_msgs/msg/String') -> str:
    return _Cursor(data, what).string()
