"""How every node of the project starts, spins and stops: one `main` helper.

- `--ros-args` go to rclpy; a malformed one, or a parameter value its spec refuses, is one
  line on stderr and exit code 2, never a traceback;
- SIGINT and SIGTERM end the spin; then each node's `finish()` runs (its last diagnostics,
  reliable publishers flushed), so what a node says at the end reaches a recorder;
- the lock-step topics (`DriveNode.takes`) are taken from one reused wait set as they arrive,
  not by an executor turn per message; timers, services and the other topics turn the
  executor at least every POLL_S, or as often as the fastest timer asks;
- `DriveNode.work()` lets a node run a burst of its own (the composed lock-step loop) between
  the executor's turns;
- an exception in a callback (a message, a timer, a service) is logged in one line and counted
  (`callback_errors` in the node's diagnostics): one bad message never ends a node.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy._rclpy_pybind11 import WaitSet
from rclpy.duration import Duration
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from ..command_line import node_arguments
from ..interface.specs import ParameterError
from ..interface.wire import ERROR, WARN
from .discovery import keep_discovery_local

POLL_S = 0.01            # longest wait before the executor's timers and services get a turn
TAKING_POLL_S = 0.02     # the same where the lock-step topics are taken (an executor turn
                         # costs about 0.3 ms there, the time of a round trip)
EXECUTOR_TURNS = 4       # executor events served per turn
DRAIN_LIMIT = 1000       # messages taken from one subscription before looking at the others

Handler = Callable[[bytes], None]


class DriveNode(Node):
    """A node of the drive. A node that `can_finish` ends the process's spin once it is
    `done` (and every other such node is); `takes` are the subscriptions (raw) served from the
    wait set; `exit_code` is the process's."""

    can_finish = False
    done = False
    exit_code = 0

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.takes: list[tuple[Subscription, Handler]] = []
        self.callback_errors = 0
        self._owned: list[tuple[Any, str]] = []       # (publisher, what another one would be)
        self._others_said: dict[str, int] = {}

    def own(self, publisher: Any, other: str) -> Any:
        """A topic this node alone should publish (`other`: what a second publisher would be,
        for the warning); `publisher` back."""
        self._owned.append((publisher, other))
        return publisher

    def other_publishers(self) -> list[str]:
        """What else publishes on the topics this node owns (a second commutator on gates, a
        second plant on hall: another drive on the domain, whose messages would mix with
        ours), each said once in the log when it appears."""
        found = []
        for pub, other in self._owned:
            topic = pub.topic_name
            extra = self.count_publishers(topic) - 1
            if extra > 0:
                found.append(f'{topic} has {extra} other publisher(s): {other}')
                if extra > self._others_said.get(topic, 0):
                    domain = self.context.get_domain_id()
                    self.get_logger().warning(f'{found[-1]}; its messages mix with this '
                                              "node's (a leftover run, or another drive on "
                                              f'ROS_DOMAIN_ID {domain}?)')
            self._others_said[topic] = max(extra, 0)
        return found

    def failed(self, exc: Exception) -> None:
        """A callback raised: said in one line and counted; the node goes on."""
        self.callback_errors += 1
        self.get_logger().error(f'{type(exc).__name__} in a callback, the node goes on: {exc}',
                                throttle_duration_sec=1.0)

    def log(self, level: str, text: str) -> None:
        """`text` logged at `level` (OK, WARN or ERROR)."""
        log = self.get_logger()       # one call site per severity, as rclpy's logger asks
        if level == ERROR:
            log.error(text)
        elif level == WARN:
            log.warning(text)
        else:
            log.info(text)

    def take_directly(self, msg_type: Any, topic: str, handler: Handler, qos: Any
                      ) -> Subscription:
        """A raw subscription whose messages go to `handler` as soon as they arrive."""
        sub = self.create_subscription(msg_type, topic, handler, qos, raw=True)
        self.takes.append((sub, handler))
        return sub

    def work(self) -> float | None:
        """A burst of the node's own work: None if there is none, else the seconds until the
        next burst is due (0: at once)."""
        return None

    def finish(self) -> None:
        """At the end of the spin, before the node is destroyed."""


# s in all that a node's finish() waits for its reliable readers to acknowledge what it sent
# last, shared by its publishers: above Fast DDS's 3 s heartbeat period (a message a reader
# missed is sent again only after a heartbeat; 2 s a publisher lost a run's last 10 stops to
# a recorder on a loaded machine), below bldc_launch's 5 s grace before SIGTERM.
FINISH_ACK_S = 4.0


def wait_until_acked(publishers: Sequence[Any], timeout: float = FINISH_ACK_S) -> bool:
    """Wait until the reliable readers of every publisher acknowledged all it sent, `timeout`
    s in all; whether they did."""
    end = time.monotonic() + timeout
    acked = True
    for pub in publishers:
        left = max(0.0, end - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and acked
    return acked


def make_executor(nodes: Sequence[DriveNode] = ()) -> Executor:
    """The executor of a process: rclpy's EventsExecutor (about 10x faster than the
    single-threaded one here), but where the lock-step topics are taken from a wait set the
    single-threaded one, turned rarely. The EventsExecutor queues an event for every message
    of every subscription, taken or not, and serves one per turn: behind a stream of
    lock-step messages its timers and services would wait for ever."""
    if any(node.takes for node in nodes):
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


class Taker:
    """Waits on one reused wait set for raw subscriptions and hands each message over:
    handler(data), or handler(data, info) with `with_info` (the message info: source
    timestamp, publication sequence number)."""

    def __init__(self, taken: Sequence[tuple[Subscription, Callable[..., None]]], context: Any,
                 *, with_info: bool = False,
                 on_error: Callable[[Exception], None] | None = None) -> None:
        self.taken = list(taken)
        self.with_info = with_info
        self.on_error = on_error
        self.wait_set = (WaitSet(len(self.taken), 0, 0, 0, 0, 0, context.handle)
                         if self.taken else None)

    def take(self, timeout: float) -> int:
        """Wait up to `timeout` s, then take every message of every ready subscription (each
        drained until empty, up to DRAIN_LIMIT); the number taken."""
        wait_set = self.wait_set
        if wait_set is None:
            time.sleep(max(timeout, 0.0))          # rcl refuses to wait on an empty set
            return 0
        wait_set.clear_entities()
        for sub, _ in self.taken:
            wait_set.add_subscription(sub.handle)
        wait_set.wait(int(max(timeout, 0.0) * 1e9))
        ready = wait_set.get_ready_entities('subscription')
        taken = 0
        for sub, handler in self.taken:
            if sub.handle.pointer not in ready:
                continue
            take, cls = sub.handle.take_message, sub.msg_type
            for _ in range(DRAIN_LIMIT):
                got = take(cls, True)
                if got is None:
                    break
                try:
                    if self.with_info:
                        handler(*got)
                    else:
                        handler(got[0])
                except Exception as exc:
                    if self.on_error is None:
                        raise
                    self.on_error(exc)
                taken += 1
        return taken


def poll_period(nodes: Sequence[DriveNode]) -> float:
    """How often the executor must turn: POLL_S (TAKING_POLL_S where the lock-step topics
    are taken), or the period of the fastest timer."""
    periods = [timer.timer_period_ns / 1e9 for node in nodes for timer in node.timers
               if not timer.is_canceled()]
    return min([TAKING_POLL_S if any(n.takes for n in nodes) else POLL_S, *periods])


def spin(executor: Executor, nodes: Sequence[DriveNode], stopped: threading.Event) -> None:
    """Spin until every node that can finish has (`done`), or until `stopped`."""
    taker = Taker([pair for node in nodes for pair in node.takes], nodes[0].context,
                  on_error=nodes[0].failed)
    finishers = [n for n in nodes if n.can_finish]
    clock = time.monotonic
    poll = poll_period(nodes)
    next_turn = clock()
    while not stopped.is_set() and rclpy.ok() and not (finishers
                                                       and all(n.done for n in finishers)):
        due = math.inf                  # seconds until a node's own work is due again
        for node in nodes:
            try:
                wait = node.work()
            except Exception as exc:
                node.failed(exc)
                wait = None
            if wait is not None:
                due = min(due, wait)
        busy = due <= 0.0
        if taker.wait_set is not None:
            taker.take(0.0 if busy else max(min(next_turn - clock(), due), 0.0))
        elif due < next_turn - clock():
            time.sleep(max(due, 0.0))   # paced work due before the executor's turn: on time
            continue
        elif not busy:
            _turn(executor, nodes, min(poll, due))
        if busy or clock() >= next_turn or taker.wait_set is None:
            for _ in range(1 if taker.wait_set is not None or busy else EXECUTOR_TURNS):
                _turn(executor, nodes, 0.0)
            poll = poll_period(nodes)
            next_turn = clock() + poll


def _turn(executor: Executor, nodes: Sequence[DriveNode], timeout: float) -> None:
    """One executor turn; a callback's exception is the first node's to report."""
    try:
        executor.spin_once(timeout_sec=timeout)
    except Exception as exc:
        nodes[0].failed(exc)


def main(prog: str, build: Callable[[], Sequence[DriveNode]], args: list[str] | None = None
         ) -> int:
    """Run the nodes `build` makes until they are done or the process is told to stop; the
    process's exit code (the highest of the nodes'). `--help` prints the docstring of the
    module that defines `build` (the node's) and exits 0 before ROS starts."""
    args = node_arguments(prog, sys.argv if args is None else args,
                          getattr(sys.modules.get(build.__module__), '__doc__', None))
    keep_discovery_local(prog)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:       # a malformed --ros-args
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    stopped = threading.Event()
    previous = {s: signal.signal(s, lambda signum, frame: stopped.set())
                for s in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[DriveNode] = []
    try:
        nodes = list(build())
        executor = make_executor(nodes)
        for node in nodes:
            executor.add_node(node)
        spin(executor, nodes, stopped)
        for node in nodes:
            node.finish()
    except ParameterError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return max((node.exit_code for node in nodes), default=0)
