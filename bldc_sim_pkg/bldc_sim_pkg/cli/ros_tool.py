"""What the terminal tools share (bldc_topic, bldc_param, bldc_service, bldc_node): a hidden
node of their own on the user's ROS domain, bounded waits on the ROS graph, and the `main` that
turns a user's mistake into one line and exit code 2.

- The tool's node is named `_<prog>_<pid>`: hidden (a leading underscore, as ros2cli's), so
  `bldc_node list` leaves it out, and unique, so two tools never share a name. It offers no
  parameter services and no /rosout. Discovery stays on this host unless the environment
  chooses otherwise (keep_discovery_local), as in every entry point.
- Every wait is bounded: a name the graph does not show within `--wait` seconds (5 by default)
  is a user's mistake (a wrong name, another domain) reported in one line, exit code 2, with
  what the graph does hold. A node that is there but does not answer within `--timeout` is
  `NoAnswerError`: one line, exit code 1.
- `settled` returns a view of the graph once discovery has settled: once what is asked for has
  shown up and the view then stayed unchanged for `--settle` seconds (0.5), never after
  `--wait` seconds. Discovery comes in two halves that can arrive a second or more apart on
  a loaded machine (the nodes of a process, then their endpoints, or the other way round), so
  `graph_complete` also asks that every node seen has endpoints and every endpoint seen has
  its node.
- Names resolve as ros2's do: relative names in the tool's namespace (`--ros-args -r
  __ns:=/left_wheel`), remappings applied.
- SIGINT and SIGTERM end a tool as Ctrl-C does, whatever SIGINT was at its start (a background
  job of a script starts with it ignored): rclpy's own handlers are not installed (they would
  shut ROS down under the tool, whose next wait raised ExternalShutdownException); the node
  is destroyed, ROS shut down, exit code 0 (`stopping`). A --params-file in the ROS arguments
  is read by the one loader before rcl reads it (`command_line.check_params_files`).
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

from bldc_commutator_pkg.command_line import check_params_files
from bldc_commutator_pkg.yaml_input import InputError

from ..argtypes import UsageError, nonnegative_float, positive_float, split_ros_args, user_error
from .stopping import INTERRUPTED, interrupted_by_stop_signals, quiet_stdout

# Topics every node has, the tool's own included: seeing only these means discovery has not
# found another node yet.
OWN_TOPICS = frozenset({'/rosout', '/parameter_events'})
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'   # an endpoint whose node discovery has not named yet
DEFAULT_WAIT = 5.0       # s: longest wait for a name to show up on the graph
DEFAULT_SETTLE = 0.5     # s: the graph unchanged this long counts as discovered
DEFAULT_TIMEOUT = 10.0   # s: longest wait for a service's answer
SPIN_S = 0.05            # longest single wait between looks at the graph

T = TypeVar('T')
# (nodes: (name, publishers, subscriptions, servers, clients) each, topics: (name, types,
# endpoint node names) each), as RosTool.graph() sees it.
Graph = tuple[tuple[Any, ...], tuple[Any, ...]]


class NoAnswerError(Exception):
    """A node or service that is there did not answer in time, or refused: one line, exit
    code 1 (not the user's mistake)."""


def add_wait(parser: argparse.ArgumentParser, what: str, default: float = DEFAULT_WAIT) -> None:
    parser.add_argument('--wait', type=nonnegative_float, default=default, metavar='S',
                        help=f'longest time to find {what} [s] (default {default:g})')


def add_settle(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--settle', type=nonnegative_float, default=DEFAULT_SETTLE, metavar='S',
                        help='print once the graph stayed unchanged this long [s] (default '
                             f'{DEFAULT_SETTLE:g})')


def add_timeout(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument('--timeout', type=positive_float, default=DEFAULT_TIMEOUT, metavar='S',
                        help=f'longest wait for {what} [s] (default {DEFAULT_TIMEOUT:g})')


def is_hidden(name: str) -> bool:
    """A hidden topic, service or node name (a part starting with '_'), as ros2 hides them."""
    return any(part.startswith('_') for part in name.split('/'))


def close_matches(name: str, known: Sequence[str]) -> str:
    """' (did you mean a, b?)' for names like `name` among `known`, else ''."""
    near = difflib.get_close_matches(name, list(known), n=3, cutoff=0.75)
    return f' (did you mean {", ".join(near)}?)' if near else ''


def listing(names: Sequence[str], limit: int = 8) -> str:
    """'a, b, c' (the first `limit`, then how many more); 'none' if empty."""
    names = sorted(names)
    if not names:
        return 'none'
    more = f', ... ({len(names) - limit} more)' if len(names) > limit else ''
    return ', '.join(names[:limit]) + more


class stderr_held:  # noqa: N801 (a context manager, named as contextlib's are)
    """What C code writes on stderr (file descriptor 2) while the block runs, held back and
    written out at its end unless `drop()` was called."""

    def __enter__(self) -> stderr_held:
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        self._keep = True
        return self

    def drop(self) -> None:
        self._keep = False

    def __exit__(self, *exc: object) -> None:
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        text = self._file.read()
        self._file.close()
        if self._keep and text:
            sys.stderr.buffer.write(text)
            sys.stderr.flush()


class RosTool:
    """The tool's node and its waits on the graph."""

    def __init__(self, prog: str, ros_args: Sequence[str]) -> None:
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        from bldc_commutator_pkg.node.discovery import keep_discovery_local
        self.rclpy = rclpy
        self.prog = prog
        try:
            check_params_files(ros_args)       # rcl would wait on a FIFO for ever
        except InputError as exc:
            raise UsageError(str(exc)) from None
        keep_discovery_local(prog)
        with stderr_held() as held:   # rcl logs a malformed --ros-args before it raises
            try:
                # No rclpy signal handlers: they would shut ROS down under the tool
                # (ExternalShutdownException); SIGINT and SIGTERM are the tool's (stopping).
                rclpy.init(args=[prog, *ros_args],
                           signal_handler_options=SignalHandlerOptions.NO)
            except Exception as exc:
                held.drop()
                raise UsageError(f'bad --ros-args: {str(exc).splitlines()[0]}') from None
        self.node = Node(f'_{prog}_{os.getpid()}', start_parameter_services=False,
                         enable_rosout=False)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    # -- spinning and waiting ----------------------------------------------------------------
    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while self.rclpy.ok():
            left = end - time.monotonic()
            if left <= 0:
                break
            self.rclpy.spin_once(self.node, timeout_sec=min(SPIN_S, left))

    def wait_for(self, look: Callable[[], T | None], wait: float,
                 missing: Callable[[], str]) -> T:
        """The first truthy `look()`, spinning between looks; UsageError(missing()) after
        `wait` seconds."""
        end = time.monotonic() + wait
        while True:
            found = look()
            if found:
                return found
            if time.monotonic() >= end or not self.rclpy.ok():
                raise UsageError(missing())
            self.spin_for(min(SPIN_S * 2, max(end - time.monotonic(), 0.0)))

    def settled(self, view: Callable[[], T], ready: Callable[[T], bool], wait: float,
                settle: float) -> T:
        """`view()` once `ready` held and the view then stayed unchanged for `settle` s; the
        latest view after `wait` s at the most."""
        end = time.monotonic() + wait
        current = view()
        changed = time.monotonic()
        while time.monotonic() < end and self.rclpy.ok():
            if ready(current) and time.monotonic() - changed >= settle:
                break
            self.spin_for(min(SPIN_S, max(end - time.monotonic(), 0.0)))
            now = view()
            if now != current:
                current, changed = now, time.monotonic()
        return current

    def result_of(self, future: Any, timeout: float, what: str) -> Any:
        """A future's result, spinning until it is done; NoAnswerError after `timeout` s."""
        end = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() >= end or not self.rclpy.ok():
                raise NoAnswerError(f'no answer from {what} within {timeout:g} s')
            self.rclpy.spin_once(self.node, timeout_sec=min(SPIN_S, end - time.monotonic()))
        if future.exception() is not None:
            raise NoAnswerError(f'{what} failed: {future.exception()}')
        return future.result()

    # -- the graph ---------------------------------------------------------------------------
    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def services(self) -> dict[str, list[str]]:
        return dict(self.node.get_service_names_and_types())

    def node_names(self) -> list[str]:
        """Every node's fully qualified name (a name twice if two nodes have it)."""
        return [ns.rstrip('/') + '/' + name
                for name, ns in self.node.get_node_names_and_namespaces()]

    def own_name(self) -> str:
        return self.node.get_fully_qualified_name()

    def graph(self) -> Graph:
        """What discovery knows now: each node with its publishers, subscriptions, service
        servers and clients (topic and service names with their types), and each topic with
        the nodes of its endpoints."""
        from rclpy.node import NodeNameNonExistentError
        g = self.node
        nodes = []
        for name, ns in sorted(g.get_node_names_and_namespaces(), key=lambda p: (p[1], p[0])):
            try:
                ends = tuple(tuple(sorted((n, tuple(t)) for n, t in get(name, ns)))
                             for get in (g.get_publisher_names_and_types_by_node,
                                         g.get_subscriber_names_and_types_by_node,
                                         g.get_service_names_and_types_by_node,
                                         g.get_client_names_and_types_by_node))
            except NodeNameNonExistentError:      # gone since the list was read
                continue
            nodes.append((ns.rstrip('/') + '/' + name, *ends))
        topics = tuple(
            (topic, tuple(types),
             tuple(sorted(i.node_name for i in (*g.get_publishers_info_by_topic(topic),
                                                *g.get_subscriptions_info_by_topic(topic)))))
            for topic, types in sorted(g.get_topic_names_and_types()))
        return tuple(nodes), topics

    def graph_complete(self, graph: Graph) -> bool:
        """Another node is seen, every node seen has endpoints and every endpoint seen has
        its node: what a settled discovery shows."""
        nodes, topics = graph
        others = [n for n in nodes if n[0] != self.own_name()]
        return (bool(others) and all(n[1] or n[2] for n in others)
                and all(UNKNOWN_NODE not in owners for _, _, owners in topics))

    def settled_graph(self, wait: float, settle: float,
                      ready: Callable[[Graph], bool] = lambda g: True) -> Graph:
        """The graph once complete, `ready` and unchanged for `settle` s (at most `wait` s)."""
        return self.settled(self.graph, lambda g: self.graph_complete(g) and ready(g), wait,
                            settle)

    def resolve_topic(self, name: str) -> str:
        try:
            return self.node.resolve_topic_name(name)
        except Exception as exc:
            raise UsageError(f'{name!r} is not a topic name: {str(exc).splitlines()[0]}'
                             ) from None

    def resolve_service(self, name: str) -> str:
        try:
            return self.node.resolve_service_name(name)
        except Exception as exc:
            raise UsageError(f'{name!r} is not a service name: {str(exc).splitlines()[0]}'
                             ) from None

    def resolve_node(self, name: str) -> str:
        """A node name made absolute in the tool's namespace."""
        if not name or name.endswith('/') or '//' in name:
            raise UsageError(f'{name!r} is not a node name')
        if name.startswith('/'):
            return name
        return self.node.get_namespace().rstrip('/') + '/' + name

    def find_topic(self, topic: str, wait: float) -> tuple[str, list[str]]:
        """(the resolved name, its types) once the graph shows the topic."""
        name = self.resolve_topic(topic)

        def missing() -> str:
            known = list(self.topics())
            return f'no topic {name} within {wait:g} s{close_matches(name, known)}'
        types = self.wait_for(lambda: self.topics().get(name), wait, missing)
        return name, types

    def find_service(self, service: str, wait: float) -> tuple[str, list[str]]:
        """(the resolved name, its types) once the graph shows the service."""
        name = self.resolve_service(service)

        def missing() -> str:
            known = [s for s in self.services() if not is_hidden(s)]
            return (f'no service {name} within {wait:g} s'
                    f'{close_matches(name, known) or " (services: " + listing(known) + ")"}')
        types = self.wait_for(lambda: self.services().get(name), wait, missing)
        return name, types

    def find_node(self, node: str, wait: float) -> str:
        """The node's fully qualified name once the graph shows it."""
        name = self.resolve_node(node)

        def missing() -> str:
            known = [n for n in self.node_names() if not is_hidden(n)]
            return (f'no node {name} within {wait:g} s'
                    f'{close_matches(name, known) or " (nodes: " + listing(known) + ")"}')
        return self.wait_for(lambda: name if name in self.node_names() else None, wait,
                             missing)


def run(prog: str, parse_args: Callable[[list[str]], argparse.Namespace],
        commands: Mapping[str, Callable[[RosTool, argparse.Namespace], int]],
        argv: Sequence[str] | None,
        prepare: Callable[[argparse.Namespace], None] | None = None) -> int:
    """A tool's main: parse (exit code 2 on a bad flag), `prepare` (checks that need no ROS,
    e.g. a message's values, so a mistake is refused before anything starts), then the
    command; a UsageError is one line and exit code 2, NoAnswerError one line and exit code 1,
    SIGINT or SIGTERM the end as from Ctrl-C (exit code 0, `stopping`)."""
    ours, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    args = parse_args(ours)
    tool = None
    try:
        with interrupted_by_stop_signals():
            try:
                if prepare is not None:
                    prepare(args)
                tool = RosTool(prog, ros_args)
                return commands[args.command](tool, args)
            finally:
                if tool is not None:
                    tool.close()
    except UsageError as exc:
        return user_error(prog, exc)
    except NoAnswerError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return INTERRUPTED
    except BrokenPipeError:
        quiet_stdout()
        return 0
