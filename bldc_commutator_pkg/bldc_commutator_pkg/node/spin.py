"""How every node of the project starts, spins and stops: one `main` helper.

- `--ros-args` go to rclpy; a malformed one, or a parameter value its spec refuses, is one
  line on stderr and exit code 2, never a traceback;
- SIGINT and SIGTERM end the spin; then each node's `finish()` runs (its last diagnostics,
  reliable publishers flushed), so what a node says at the end reaches a recorder;
- no executor: the spin serves every subscription, service and timer of the process's nodes
  itself (`Turns`), each turn in the order that lets a safety stop win: services (`~/enable`,
  the parameter services) first, then timers, then the topics, each subscription at most a
  budget of messages (the lock-step topics, `DriveNode.takes`, DRAIN_LIMIT, as they arrive;
  any other, a command, TAKE_BUDGET, its queue's depth). A flood on a topic is then dropped
  by DDS beyond the subscription's depth, never queued in front of a service:
  rclpy's executors queue a callback per message (the EventsExecutor) or turn once per ready
  entity, and behind a 10 kHz flood on cmd_vel a base's services went unanswered for tens of
  seconds;
- `DriveNode.work(budget)` lets a node run a burst of its own (the composed lock-step loop, a
  base's wheels) between the turns, for at most WORK_BURST_S;
- an exception in a callback (a message, a timer, a service) is logged in one line and counted
  (`callback_errors` in the node's diagnostics): one bad message never ends a node;
- rclpy's internals this takes (its wait set, the entities' take calls) are reached through
  rcl_access.py alone; where they are not there (or BLDC_SPIN=executor), the same nodes spin
  on rclpy's public SingleThreadedExecutor instead, without the safety order.
"""

from __future__ import annotations

import math
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.service import Service
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from ..command_line import node_arguments
from ..interface.specs import ParameterError
from ..interface.wire import ERROR, WARN
from . import rcl_access
from .discovery import keep_discovery_local

DRAIN_LIMIT = 1000       # messages taken from a lock-step subscription per turn
TAKE_BUDGET = 10         # messages taken from any other subscription per turn: the depth of
                         # the command topics' queues, so none is lost at ordinary rates
SERVICE_BUDGET = 10      # requests served per service per turn
CONTROL_PERIOD_S = 0.01  # where lock-step topics are taken: the longest anything else waits
                         # (each look costs a wait, about 70 us: an idle commutator's CPU)
WORK_BURST_S = 0.002     # wall s of a node's own work between turns: composed lock-step runs
                         # at about 10x real time, so a request waits 20 ms of sim time at most
MAX_WAIT_S = 0.05        # longest wait, so that SIGINT and SIGTERM end the spin promptly

Handler = Callable[[bytes], None]
_NUMBER = re.compile(r'[-+]?\d[\d.e+-]*')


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
        self._warned: dict[str, float] = {}      # kind of warning -> when last said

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

    def warn_throttled(self, text: str, period: float = 1.0) -> None:
        """`text` as a warning, at most once per `period` s for each kind of message (its text
        without its numbers): a flood cannot flood the log, and one kind never hides another
        (rclpy's throttle is one per call site)."""
        kind = _NUMBER.sub('#', text)
        now = time.monotonic()
        if now - self._warned.get(kind, -math.inf) >= period:
            self._warned[kind] = now
            self.get_logger().warning(text)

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

    def work(self, budget: float) -> float | None:
        """A burst of the node's own work, for at most `budget` wall seconds: None if there is
        none, else the seconds until the next burst is due (0: at once)."""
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


class Taker:
    """Waits on one reused wait set for raw subscriptions and hands each message over:
    handler(data), or handler(data, info) with `with_info` (the message info: source
    timestamp, publication sequence number)."""

    def __init__(self, taken: Sequence[tuple[Subscription, Callable[..., None]]], context: Any,
                 *, with_info: bool = False,
                 on_error: Callable[[Exception], None] | None = None) -> None:
        rcl_access.require_internals('this node')
        self.taken = list(taken)
        self.with_info = with_info
        self.on_error = on_error
        self.wait_set = (rcl_access.new_wait_set(context, len(self.taken))
                         if self.taken else None)

    def take(self, timeout: float) -> int:
        """Wait up to `timeout` s, then take every message of every ready subscription (each
        drained until empty, up to DRAIN_LIMIT); the number taken."""
        wait_set = self.wait_set
        if wait_set is None:
            time.sleep(max(timeout, 0.0))          # rcl refuses to wait on an empty set
            return 0
        subs = [sub for sub, _ in self.taken]
        rcl_access.wait(wait_set, timeout, subs)
        taken = 0
        for (sub, handler), ready in zip(self.taken,
                                         rcl_access.ready_subscriptions(wait_set, subs),
                                         strict=True):
            if ready:
                taken += take_ready(sub, handler, DRAIN_LIMIT, self.with_info, self.on_error)
        return taken


def take_ready(sub: Subscription, handler: Callable[..., None], limit: int, with_info: bool,
               on_error: Callable[[Exception], None] | None) -> int:
    """Up to `limit` messages of `sub` handed to `handler` (with their info if `with_info`);
    the number taken. A handler's exception goes to `on_error` (raised without one)."""
    take = rcl_access.message_taker(sub)
    taken = 0
    for _ in range(limit):
        got = take()
        if got is None:
            break
        try:
            if with_info:
                handler(*got)
            else:
                handler(got[0])
        except Exception as exc:
            if on_error is None:
                raise
            on_error(exc)
        taken += 1
    return taken


class Turns:
    """Serves the nodes of a process, each turn in the order that lets a safety stop win:
    services, timers, the lock-step topics, then the other topics, each with its budget.

    What is ready is found by trying to take it (a microsecond or two each), not from the wait
    set (about 70 us a wait here, whatever it holds); the wait set is only what a turn waits
    on. Where there are lock-step topics it holds only them, so that a round trip pays for no
    more, and everything else is served every CONTROL_PERIOD_S; elsewhere it holds every
    entity, so that a request, a due timer or a message ends the wait at once."""

    def __init__(self, nodes: Sequence[DriveNode]) -> None:
        self.nodes = list(nodes)
        self.context = nodes[0].context
        self.wait_set: Any = None
        self._sizes = (-1, -1, -1)
        self._next_control = 0.0
        self._key: tuple = ()
        self._cached: tuple[list, list, list, list] = ([], [], [], [])

    def _entities(self) -> tuple[list, list, list, list]:
        """(lock-step takes, the other subscriptions, services, timers), each with what
        serves it and its node; made again when a node's entities change."""
        held = [(node, *rcl_access.entities(node)) for node in self.nodes]
        key = tuple((*map(id, subs), 0, *map(id, srvs), 0, *map(id, tmrs), len(n.takes))
                    for n, subs, srvs, tmrs in held)
        if key == self._key:
            return self._cached
        lockstep, others, services, timers = [], [], [], []
        for node, subs, srvs, tmrs in held:
            takes = {id(sub): handler for sub, handler in node.takes}
            for sub in subs:
                if id(sub) in takes:
                    lockstep.append((sub, takes[id(sub)], DRAIN_LIMIT, False, node))
                else:
                    others.append((sub, sub.callback, TAKE_BUDGET,
                                   rcl_access.takes_message_info(sub), node))
            services += [(srv, node) for srv in srvs]
            timers += [(timer, node) for timer in tmrs]
        self._key = key
        self._cached = lockstep, others, services, timers
        return self._cached

    def turn(self, timeout: float) -> None:
        """Wait up to `timeout` s for anything to be ready, then serve what is."""
        lockstep, others, services, timers = self._entities()
        clock = time.monotonic
        if lockstep:
            timeout = min(timeout, self._next_control - clock())
            self._wait(lockstep, [], [], timeout)
        else:
            self._wait(others, services, timers, timeout)
        control = not lockstep or clock() >= self._next_control
        if control:
            for srv, node in services:
                _serve(srv, node)
            for timer, node in timers:
                _call(timer, node)
        for sub, handler, limit, with_info, node in (*lockstep, *(others if control else ())):
            take_ready(sub, handler, limit, with_info, node.failed)
        if control and lockstep:
            self._next_control = clock() + CONTROL_PERIOD_S

    def _wait(self, subs: list, services: list, timers: list, timeout: float) -> None:
        if timeout <= 0.0:
            return
        sizes = (len(subs), len(services), len(timers))
        if not any(sizes):
            time.sleep(timeout)                 # rcl refuses to wait on an empty set
            return
        if sizes != self._sizes:
            self.wait_set = rcl_access.new_wait_set(self.context, sizes[0], timers=sizes[2],
                                                    services=sizes[1])
            self._sizes = sizes
        rcl_access.wait(self.wait_set, timeout, (sub for sub, *_ in subs),
                        (srv for srv, _ in services),
                        (timer for timer, _ in timers if not timer.is_canceled()))


def _serve(srv: Service, node: DriveNode) -> None:
    """Up to SERVICE_BUDGET requests answered; a callback that raised is said and counted,
    and its request answered all the same (with the response's defaults). (No `with
    srv.handle`: the spin's one thread destroys nothing while it serves.)"""
    srv_type: Any = srv.srv_type
    for _ in range(SERVICE_BUDGET):
        request, header = rcl_access.take_request(srv)
        if header is None:
            return
        try:
            response = srv.callback(request, srv_type.Response())
        except Exception as exc:
            node.failed(exc)
            response = srv_type.Response()
        srv.send_response(response, header)


def _call(timer: Timer, node: DriveNode) -> None:
    """The timer's callback, if it is due (a cancelled one never is)."""
    try:
        if not rcl_access.timer_ready_then_call(timer):
            return
        timer.callback()
    except Exception as exc:
        node.failed(exc)


def spin(nodes: Sequence[DriveNode], stopped: threading.Event) -> None:
    """Spin until every node that can finish has (`done`), or until `stopped`: with Turns,
    or on rclpy's public executor where rclpy's internals are not there (rcl_access)."""
    if not rcl_access.INTERNALS:
        spin_with_executor(nodes, stopped)
        return
    turns = Turns(nodes)
    while _going(nodes, stopped):
        turns.turn(_work(nodes))


def spin_with_executor(nodes: Sequence[DriveNode], stopped: threading.Event) -> None:
    """The same loop on rclpy's SingleThreadedExecutor: every callback served, in its order
    (one ready entity a turn, so a flood can delay a service); a callback that raises is said
    and counted against the first node, and the spin goes on."""
    executor = SingleThreadedExecutor(context=nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    try:
        while _going(nodes, stopped):
            try:
                executor.spin_once(timeout_sec=_work(nodes))
            except Exception as exc:
                nodes[0].failed(exc)
    finally:
        executor.shutdown(timeout_sec=0)


def _going(nodes: Sequence[DriveNode], stopped: threading.Event) -> bool:
    finishers = [n for n in nodes if n.can_finish]
    return (not stopped.is_set() and rclpy.ok()
            and not (finishers and all(n.done for n in finishers)))


def _work(nodes: Sequence[DriveNode]) -> float:
    """A burst of each node's own work; the seconds until one is due again (at most
    MAX_WAIT_S)."""
    due = MAX_WAIT_S
    for node in nodes:
        try:
            wait = node.work(WORK_BURST_S)
        except Exception as exc:
            node.failed(exc)
            wait = None
        if wait is not None:
            due = min(due, wait)
    return max(due, 0.0)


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
        spin(nodes, stopped)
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
