"""Child processes that never outlive the command that started them: the one place where the
terminal commands start, watch and stop processes (bldc_launch, bldc_demo, bldc_map's local
workers, and the tests' harness).

- `start()` runs a child in a session of its own, so that a Ctrl-C at the terminal reaches only
  the parent, which then stops its children in its own order (a recorder last); and with
  PR_SET_PDEATHSIG, so that the kernel signals the child when the parent dies, however it
  dies (SIGKILL included). A pool's worker, which the pool starts, ties itself at its start
  (`tie_worker`, the pool's initializer).
- `stop()` and `stop_together()` stop children by their PIDs: SIGINT, then SIGTERM, then
  SIGKILL, each after a grace; then SIGKILL to whatever else is left in each child's process
  group.
- `StopSignals` turns SIGINT, SIGTERM and SIGHUP into an event while children run.
- `descendants()`, `alive()`: what is still running under a process, read from /proc.

Standard library only (no ROS): the test harness uses it too.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from types import FrameType
from typing import Any

PR_SET_PDEATHSIG = 1
PR_SET_CHILD_SUBREAPER = 36
POLL_S = 0.02              # s between looks at a child that is being stopped
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

# Resolved once, here: a child between fork and exec should not have to load a library.
_prctl: Any = (ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith('linux')
               else None)


def _set_parent_death_signal(sig: int) -> bool:
    """PR_SET_PDEATHSIG for this process; False where the system has no such thing."""
    if _prctl is None:
        return False
    return _prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0


def die_with_parent(sig: int = signal.SIGKILL, parent: int | None = None) -> None:
    """Have the kernel send `sig` to this process when its parent dies. `parent`: the pid the
    parent had (the pool's); if it is gone already (the race before this call), `sig` now."""
    _set_parent_death_signal(sig)
    if parent is not None and os.getppid() != parent:
        os.kill(os.getpid(), sig)


def tie_worker(parent: int) -> None:
    """A pool worker's initializer (initargs: the parent's pid): it dies with the parent,
    and leaves a Ctrl-C at the terminal to the parent, which stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):     # not the parent's handlers (a fork's)
        signal.signal(sig, signal.SIG_DFL)
    die_with_parent(signal.SIGKILL, parent)


def _tie_to(parent: int, sig: int) -> Callable[[], None]:
    """The preexec_fn of a child: die_with_parent, run between fork and exec."""
    def preexec() -> None:
        die_with_parent(sig, parent)
    return preexec


def start(argv: list[str], *, death_signal: int = signal.SIGTERM, **popen: Any
          ) -> subprocess.Popen:
    """`argv` as a child in a session of its own that gets `death_signal` when this process
    dies (SIGTERM by default, so that a node or a recorder still ends cleanly). Popen's
    keywords otherwise. Start children from the main thread: the kernel ties them to the
    thread that started them."""
    return subprocess.Popen(argv, start_new_session=True,
                            preexec_fn=_tie_to(os.getpid(), death_signal), **popen)


def exited(pid: int) -> bool:
    """Whether child `pid` has exited, without reaping it (its pid stays reserved, so its
    process group can still be signalled safely)."""
    try:
        return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None
    except ChildProcessError:
        return True


def stop_together(children: list[subprocess.Popen], grace: float) -> list[int]:
    """Stop `children` at once, by their PIDs: SIGINT to each still running, then SIGTERM and
    SIGKILL to those still running `grace` seconds after the signal before; then SIGKILL to
    whatever else is left in each one's process group. Their exit codes (negative: the signal
    that ended it)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        running = [c for c in children if c.returncode is None and not exited(c.pid)]
        if not running:
            break
        for child in running:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child.pid, sig)
        deadline = time.monotonic() + grace
        while any(not exited(c.pid) for c in running) and time.monotonic() < deadline:
            time.sleep(POLL_S)
    for child in children:
        if child.returncode is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(child.pid, signal.SIGKILL)     # the leader is not reaped yet
    return [child.wait() for child in children]


def stop(child: subprocess.Popen, grace: float) -> int:
    """Stop one child as `stop_together` does; its exit code."""
    return stop_together([child], grace)[0]


class StopSignals:
    """While in the with-block, SIGINT, SIGTERM and SIGHUP set `event` (and `received`, the
    first one) instead of ending the process; the handlers before are restored at the end.
    Only the main thread may enter it."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.received: int | None = None
        self._before: dict[int, Any] = {}

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self.received is None:
            self.received = signum
        self.event.set()

    def __enter__(self) -> StopSignals:
        self._before = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._before.items():
            signal.signal(s, handler)


class StopRequest(KeyboardInterrupt):
    """SIGTERM or SIGHUP raised where SIGINT raises KeyboardInterrupt (`raise_on_stop`), so one
    `except KeyboardInterrupt` stops a command's work whichever came; `signum` says which."""

    def __init__(self, signum: int, during: str = '') -> None:
        super().__init__(signum)
        self.signum, self.during = signum, during


def stop_signal_of(exc: KeyboardInterrupt) -> int:
    return exc.signum if isinstance(exc, StopRequest) else signal.SIGINT


@contextlib.contextmanager
def raise_on_stop() -> Iterator[None]:
    """While in the with-block, SIGTERM and SIGHUP raise StopRequest (SIGINT raises
    KeyboardInterrupt as ever); the handlers before are restored at the end."""
    def on_signal(signum: int, frame: FrameType | None) -> None:
        raise StopRequest(signum)
    before = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


def exit_code_of(signum: int) -> int:
    """The shell's exit code for a process ended by `signum` (130 for SIGINT)."""
    return 128 + signum


# -- what is running, from /proc ------------------------------------------------------------
def _stat(pid: int) -> tuple[int, str] | None:
    """(parent pid, state letter) of `pid`, or None if it is gone."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), fields[0]


def alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie, dead but not yet reaped, does not)."""
    stat = _stat(pid)
    return stat is not None and stat[1] not in ('Z', 'X')


def descendants(pid: int) -> set[int]:
    """Every living process under `pid` (children, their children, ...), from /proc."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            stat = _stat(int(entry))
            if stat is not None and stat[1] not in ('Z', 'X'):
                children.setdefault(stat[0], []).append(int(entry))
    found: set[int] = set()
    todo = [pid]
    while todo:
        for child in children.get(todo.pop(), ()):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def wait_gone(pids: Iterable[int], timeout: float) -> set[int]:
    """Wait up to `timeout` s until none of `pids` runs; those still running."""
    left = {pid for pid in pids if alive(pid)}
    deadline = time.monotonic() + timeout
    while left and time.monotonic() < deadline:
        time.sleep(0.05)
        left = {pid for pid in left if alive(pid)}
    return left


def command_line(pid: int) -> str:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode(errors='replace').strip()
    except OSError:
        return '?'


def become_subreaper() -> bool:
    """Make orphans of this process's descendants its children rather than init's (Linux
    PR_SET_CHILD_SUBREAPER), so that `descendants()` still sees them; whether it could."""
    return _prctl is not None and _prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0


def reap(pids: Iterable[int]) -> None:
    """Collect the exit status of those of `pids` that are dead children of this process (an
    orphan handed to a subreaper is nobody else's to reap)."""
    for pid in pids:
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)
