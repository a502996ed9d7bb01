"""Which messages of a stream the live view keeps: what a screen shows, chosen by sim time.

The first message of every 1/max_rate of sim time (by its integer-ns stamp) and, given a code per
sample (the Hall code), every sample where the code changes. The choice depends on the stamps
alone, never on when a message arrives.
"""

from __future__ import annotations

import numpy as np

NS = 1_000_000_000


class Decimator:
    """The kept messages of one stream; reset() when its sim time starts again (a new run)."""

    def __init__(self, max_rate: float) -> None:
        self.period_ns = max(1, round(NS / max_rate))
        self.reset()

    def reset(self) -> None:
        self.bucket: int | None = None
        self.code: int | None = None

    def keep(self, stamps_ns: np.ndarray, codes: np.ndarray | None = None) -> np.ndarray:
        """A mask over the samples (stamps increasing) of one batch."""
        if stamps_ns.size == 0:
            return np.zeros(0, dtype=bool)
        buckets = stamps_ns // self.period_ns
        before = np.empty_like(buckets)
        before[0] = buckets[0] - 1 if self.bucket is None else self.bucket
        before[1:] = buckets[:-1]
        mask = buckets != before
        self.bucket = int(buckets[-1])
        if codes is not None:
            previous = np.empty_like(codes)
            previous[0] = codes[0] if self.code is None else self.code
            previous[1:] = codes[:-1]
            mask |= codes != previous
            self.code = int(codes[-1])
        return mask

    def keep_one(self, stamp_ns: int) -> bool:
        """Whether to keep a single message stamped `stamp_ns` (a new bucket of sim time)."""
        bucket = stamp_ns // self.period_ns
        if bucket == self.bucket:
            return False
        self.bucket = bucket
        return True
