"""How a terminal command ends on SIGINT (Ctrl-C) and SIGTERM: as from Ctrl-C, cleanly.

Left to Python and rclpy, it does not: Python raises KeyboardInterrupt on SIGINT only if
SIGINT was not ignored when it started, and a background job of a non-interactive shell (`tool
&` in a script) starts with SIGINT ignored (POSIX); SIGTERM ends a process at once, without its
clean-up; and rclpy's own handlers (rclpy.init installs them) shut ROS down under a running
tool, whose next wait raises ExternalShutdownException: a traceback and exit code 1.

`interrupted_by_stop_signals()` (a context manager; `interruptible` wraps a main in it) makes
both signals raise KeyboardInterrupt wherever the command is, whatever SIGINT was at start
(the ROS tools init rclpy with SignalHandlerOptions.NO, so rclpy installs none of its own).
The command cleans up as after Ctrl-C and exits INTERRUPTED (0); a second signal during the
clean-up ends the process at once, in case the clean-up hangs.

Exit code 0, as before for Ctrl-C: stopping a tool that runs until stopped (`bldc_topic echo`,
`hz`, `pub -r`) is its normal end. ros2cli's `ros2` exits with the signal's number instead (2
after Ctrl-C, its `rc = signal.SIGINT`; 15 after an external shutdown, ros2cli pull request
854), not 130 or 143; here 2 is a mistake on the command line.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any, ParamSpec

INTERRUPTED = 0
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
P = ParamSpec('P')


def _exit_now(signum: int, frame: Any) -> None:
    """A second stop signal: out at once (the output so far flushed)."""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(INTERRUPTED)


def _interrupt(signum: int, frame: Any) -> None:
    for stop in STOP_SIGNALS:
        signal.signal(stop, _exit_now)
    raise KeyboardInterrupt


@contextlib.contextmanager
def interrupted_by_stop_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the block (the main thread's), the
    handlers before it restored after it."""
    if threading.current_thread() is not threading.main_thread():
        yield                                    # only the main thread takes signals
        return
    previous = {stop: signal.getsignal(stop) for stop in STOP_SIGNALS}
    for stop in STOP_SIGNALS:
        signal.signal(stop, _interrupt)
    try:
        yield
    finally:
        for stop, handler in previous.items():
            signal.signal(stop, handler)


def quiet_stdout() -> None:
    """After a BrokenPipeError on stdout (`bldc_topic echo x | head`): stdout to /dev/null, so
    the interpreter's last flush does not complain on stderr."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def interruptible(main: Callable[P, int]) -> Callable[P, int]:
    """`main` ended by SIGINT or SIGTERM as by Ctrl-C: exit code INTERRUPTED, no traceback."""

    @functools.wraps(main)
    def run(*args: P.args, **kwargs: P.kwargs) -> int:
        try:
            with interrupted_by_stop_signals():
                return main(*args, **kwargs)
        except KeyboardInterrupt:
            return INTERRUPTED
        except BrokenPipeError:
            quiet_stdout()
            return 0
    return run
