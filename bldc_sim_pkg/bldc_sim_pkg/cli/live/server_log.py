"""What the WebSocket server says, on stderr, throttled per kind (throttle.py).

The foxglove SDK logs through Python's logging (its records are named `foxglove.*`): a record
per invalid client message and per failed send to a client that went away, each naming the
client. Its warnings and errors go through a Throttle, one kind per report with the client's
address masked (`Invalid message from CLIENT`), so a flood gives a line per kind per second
with a count; its information and debugging records are not asked for at all.
"""

from __future__ import annotations

import logging
import re
import sys

from .throttle import Throttle

PERIOD_S = 1.0
# A client's address in the SDK's text: 127.0.0.1:39246, [::1]:39246.
ADDRESS = re.compile(r'\[[0-9A-Fa-f:.]*\]:\d+|\b\d{1,3}(?:\.\d{1,3}){3}:\d+')
KIND_CHARS = 80


def kind_of(name: str, text: str) -> str:
    """A record's kind: its logger and its text up to the first ': ' once the client's address
    is masked."""
    return f'{name}: {ADDRESS.sub("CLIENT", text).split(": ", 1)[0][:KIND_CHARS]}'


class ServerLog(logging.Handler):
    """The SDK's records through a Throttle: `bldc_live: server: <text>` on stderr."""

    def __init__(self, prog: str, period_s: float = PERIOD_S) -> None:
        super().__init__(logging.WARNING)
        self.throttle = Throttle(self._say, period_s)
        self.prefix = f'{prog}: server: '

    def _say(self, text: str) -> None:
        sys.stderr.write(f'{self.prefix}{text}\n')
        sys.stderr.flush()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
        except Exception:                  # a record that cannot format itself
            text = str(record.msg)
        self.throttle.report(kind_of(record.name, text), text)


def install(prog: str) -> ServerLog:
    """Route every Python log record (the SDK's among them) through a ServerLog, warnings and
    errors only; before the server starts, so none escapes unthrottled."""
    handler = ServerLog(prog)
    root = logging.getLogger()
    for old in list(root.handlers):
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(logging.WARNING)
    return handler
