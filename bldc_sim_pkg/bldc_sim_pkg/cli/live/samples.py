"""Telemetry batches to the samples the live view serves: one TelemetrySample per kept sample.

The plant publishes its 20 kHz samples in Telemetry batches, one column per quantity; a
Foxglove Plot panel plots one value per message against the message's time, and a State
Transitions panel needs one value per message too, so the live view serves each kept sample
as a message of its own (bldc_interfaces/TelemetrySample): every column of the batch at that
sample, the commutation sector of its Hall code, and a header stamped with its sim time.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from bldc_commutator_pkg.interface.cdr import codec
from bldc_commutator_pkg.interface.msgdef import INSTALLED
from bldc_commutator_pkg.interface.wire import TELEMETRY_COLUMNS, TELEMETRY_TOPIC

SAMPLE_TYPE = 'bldc_interfaces/msg/TelemetrySample'
NS = 1_000_000_000
_new = tuple.__new__


def sector_maps() -> dict[int, dict[int, int]]:
    """Hall code -> commutation sector for 3 and 6 Halls, the nominal sensor layout (the
    commutator's own map unless it runs a calibrated layout)."""
    from bldc_commutator_pkg.control.hall_geometry import HallLayout, code_to_sector
    return {n: code_to_sector(HallLayout(), n) for n in (3, 6)}


class SampleEncoder:
    """Serialised TelemetrySample messages of the kept rows of a batch."""

    def __init__(self) -> None:
        definition = INSTALLED(SAMPLE_TYPE)
        columns = tuple(f.name for f in definition.fields[1:-1])
        if columns != TELEMETRY_COLUMNS:               # the two .msg files drifted apart
            raise RuntimeError(f'{SAMPLE_TYPE} carries {columns}, a Telemetry batch '
                               f'{TELEMETRY_COLUMNS}')
        self.no_sector = int(definition.constant('NO_SECTOR'))
        self.codec = codec(SAMPLE_TYPE)
        self.record = self.codec.record
        self.header = codec('std_msgs/msg/Header').record
        self.time = codec('builtin_interfaces/msg/Time').record
        self.sectors = sector_maps()
        self.hall_count: int | None = None             # from the plant's description
        self.code_at = TELEMETRY_COLUMNS.index('hall_code')

    def sector(self, code: int) -> int:
        halls = self.hall_count or (6 if code > 7 else 3)   # a 6-Hall code is always above 7
        return self.sectors[halls].get(code, self.no_sector)

    def encode(self, rows: np.ndarray, stamps_ns: np.ndarray) -> Iterator[tuple[int, bytes]]:
        """(sim time [ns], serialised sample) of each row (TELEMETRY_COLUMNS, as decoded)."""
        at = self.code_at
        for row, ns in zip(rows.tolist(), stamps_ns.tolist(), strict=True):
            code = int(row[at])
            header = _new(self.header, (_new(self.time, divmod(ns, NS)), TELEMETRY_TOPIC))
            yield ns, self.codec.encode(_new(self.record, (
                header, *row[:at], code, *row[at + 1:], self.sector(code))))
