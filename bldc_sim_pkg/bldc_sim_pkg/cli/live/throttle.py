"""Reports that repeat, said at most once per kind per period with a count of the others.

A WebSocket client or a publisher can send bad messages as fast as a socket carries them, and
the server reports each one (the foxglove SDK logs a line per invalid client message, and per
failed send to a client that went away): said one line each, 100,000 of them wrote 32 MB to
stderr. Here the first of a kind is said at once; the rest in the same period are counted and
said in one line when it ends. The number of kinds in a period and the length of a line are
bounded too, since the text comes from the network.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

MAX_KINDS = 16          # distinct kinds per period; the rest are counted as one, 'other'
MAX_CHARS = 300         # of a line's text taken from a report (it may hold a client's bytes)
OTHER = 'other'


@dataclass
class _Kind:
    since: float        # the start of its period
    repeats: int = 0
    last: str = ''


class Throttle:
    """Says reports through `say` (one line each): the first of a kind at once, the others of
    the same period as a count when it ends. Thread-safe: the server's threads report too."""

    def __init__(self, say: Callable[[str], None], period_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.say, self.period_s, self.clock = say, period_s, clock
        self._kinds: dict[str, _Kind] = {}
        self._lock = threading.Lock()
        self.reports = 0

    def report(self, kind: str, text: str) -> None:
        text = text[:2 * MAX_CHARS]
        now = self.clock()
        with self._lock:
            self.reports += 1
            self._flush(now, everything=False)
            if kind not in self._kinds and len(self._kinds) >= MAX_KINDS:
                kind = OTHER
            found = self._kinds.get(kind)
            if found is not None:
                found.repeats += 1
                found.last = text
                return
            self._kinds[kind] = _Kind(now)
        self.say(clip(text))

    def flush(self, *, everything: bool = False) -> None:
        """Say the counts of the periods that ended (of every period, with `everything`)."""
        with self._lock:
            self._flush(self.clock(), everything=everything)

    def _flush(self, now: float, *, everything: bool) -> None:
        for kind, found in list(self._kinds.items()):
            if now < found.since + self.period_s and not everything:
                continue
            if not found.repeats:
                del self._kinds[kind]
                continue
            more = 'other reports' if kind == OTHER else 'more like it'
            self.say(clip(f'{found.repeats} {more} in the last {now - found.since:.2g} s; '
                          f'the last: {found.last}'))
            if everything:
                del self._kinds[kind]
            else:                           # still coming: the next count a period from now
                self._kinds[kind] = _Kind(now)


def clip(text: str) -> str:
    """One line of at most MAX_CHARS."""
    line = ' '.join(text.split())
    return line if len(line) <= MAX_CHARS else line[:MAX_CHARS - 3] + '...'
