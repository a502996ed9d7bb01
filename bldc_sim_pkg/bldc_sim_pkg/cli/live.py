"""bldc_live: a live view of a running drive in Foxglove, over the Foxglove WebSocket protocol.

    bldc_live [--host HOST] [--port PORT] [--max-rate HZ] [--ros-args ...]

A small rclpy process beside a running drive (any mode: two processes, composed, real time)
that serves four channels, each with a JSON schema, to Foxglove (Open connection > Foxglove
WebSocket > ws://127.0.0.1:8765):

  telemetry     one message per kept plant sample: every column of the telemetry batches
                (t, ia, ib, ic, va, vb, vc, vn, torque, omega_m, theta_e, hall_code), the
                commutation sector of the Hall code and the sample's sim time as timestamp
  joint_states  the rotor's position, velocity and torque, as sensor_msgs/JointState
  gates         the commutator's replies: the six duties Q1..Q6, seq, the stop's stamp and
                the wake time
  /diagnostics  every status with its key-value pairs, as diagnostic_msgs/DiagnosticArray

Every message is logged at its sim time (telemetry: the sample time t; the others: their
stamps) and the server's clock is the drive's sim time. Telemetry is decimated to what a screen
shows: the first sample of every 1/HZ of sim time (--max-rate, default 1000: 1 in 20 of the
20 kHz samples), plus every sample where the Hall code changes, so the Hall code and sector are
exact step traces; the kept samples are the plant's own, never averaged. joint_states and
gates keep at most HZ messages per sim second the same way; /diagnostics is passed whole.

It binds 127.0.0.1 (this machine only) unless --host says otherwise, which it warns about:
the server has no authentication. A drive's topic is subscribed (best effort: a slow viewer
never holds the drive back) only while a Foxglove client subscribes its channel. ROS arguments
go last: `--ros-args -r __ns:=/left_wheel` serves the drive in that namespace. SIGINT or
SIGTERM stops it. The layout docs/foxglove_layout.json shows these channels; docs/live-view.md
says more.
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from foxglove.websocket import ServerListener

from ..argtypes import (
    OneLineParser,
    UsageError,
    at_most,
    positive_float,
    split_ros_args,
    user_error,
)

PROG = 'bldc_live'
DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765
DEFAULT_MAX_RATE = 1000.0    # samples per sim second: 1 in 20 of the 20 kHz samples
MAX_RATE = 1e6               # beyond it every sample is kept anyway (20 kHz by default)
DEFAULT_SAMPLE_RATE = 20000.0
POLL_S = 0.05                # longest wait before the subscriptions and the clock are looked at
CLOCK_PERIOD_S = 0.05        # wall time between broadcasts of the server's (sim) clock
QUIET_NOTICE_S = 5.0         # wall time after a client subscribes before "nothing yet"
DEPTH = 100                  # best-effort reader history per topic (telemetry: 1 s of sim time)
RESET_PERIOD_S = 2.0         # wall time between two resets of the clients' session
NS = 1_000_000_000

# -- schemas ------------------------------------------------------------------------------------
TIME_SCHEMA = {'type': 'object', 'title': 'time', 'description': 'sim time',
               'properties': {'sec': {'type': 'integer', 'minimum': 0},
                              'nsec': {'type': 'integer', 'minimum': 0,
                                       'maximum': NS - 1}},
               'required': ['sec', 'nsec']}
HEADER_SCHEMA = {'type': 'object', 'properties': {'stamp': TIME_SCHEMA,
                                                  'frame_id': {'type': 'string'}}}
COLUMN_TEXT = {
    't': 'sample time, sim time [s]',
    'ia': 'phase A current [A]', 'ib': 'phase B current [A]', 'ic': 'phase C current [A]',
    'va': 'phase A terminal voltage [V]', 'vb': 'phase B terminal voltage [V]',
    'vc': 'phase C terminal voltage [V]', 'vn': 'star point voltage [V]',
    'torque': 'electromagnetic torque [N m]', 'omega_m': 'rotor speed, mechanical [rad/s]',
    'theta_e': 'rotor angle, electrical [rad]',
    'hall_code': 'Hall code (HA in the most significant bit)',
}


def telemetry_schema(columns: Sequence[str]) -> dict[str, Any]:
    props: dict[str, Any] = {'timestamp': TIME_SCHEMA}
    for name in columns:
        kind = 'integer' if name == 'hall_code' else 'number'
        props[name] = {'type': kind, 'description': COLUMN_TEXT.get(name, name)}
    props['sector'] = {'type': 'integer',
                       'description': 'commutation sector of the Hall code (nominal sensor '
                                      'layout: 0..5 with 3 Halls, 0..11 with 6); -1: a code '
                                      'of no sector'}
    return {'type': 'object', 'title': 'bldc_live/TelemetrySample',
            'description': 'one plant output sample (decimated)', 'properties': props,
            'required': ['timestamp', *columns, 'sector']}


JOINT_STATE_SCHEMA = {
    'type': 'object', 'title': 'sensor_msgs/msg/JointState',
    'description': 'the rotor joint: position [rad, mechanical], velocity [rad/s], effort = '
                   'electromagnetic torque [N m]',
    'properties': {'header': HEADER_SCHEMA,
                   **{f: {'type': 'array', 'items': {'type': 'number'}}
                      for f in ('position', 'velocity', 'effort')},
                   'name': {'type': 'array', 'items': {'type': 'string'}}},
    'required': ['header', 'name', 'position', 'velocity', 'effort'],
}
SWITCH_LABELS = ('Q1', 'Q2', 'Q3', 'Q4', 'Q5', 'Q6')
GATES_SCHEMA = {
    'type': 'object', 'title': 'bldc_live/Gates',
    'description': 'a commutator reply (or six plain duties: seq -1)',
    'properties': {
        'timestamp': TIME_SCHEMA,
        'seq': {'type': 'integer', 'description': 'the stop replied to; -1: plain duties'},
        **{q: {'type': 'number', 'minimum': 0, 'maximum': 1, 'description': f'duty of {q}'}
           for q in SWITCH_LABELS},
        'wake_ns': {'type': 'integer', 'description': 'ask again at this sim time [ns] at the '
                                                      'latest; -1: at the next Hall edge'},
        'predictions': {'type': 'integer', 'description': 'predicted replies carried'},
        'delegated': {'type': 'boolean', 'description': 'the current loop delegated to the '
                                                        "plant's shadow"},
    },
    'required': ['timestamp', 'seq', *SWITCH_LABELS],
}
DIAGNOSTICS_SCHEMA = {
    'type': 'object', 'title': 'diagnostic_msgs/msg/DiagnosticArray',
    'properties': {'header': HEADER_SCHEMA, 'status': {'type': 'array', 'items': {
        'type': 'object', 'properties': {
            'level': {'type': 'integer', 'description': '0 OK, 1 WARN, 2 ERROR, 3 STALE'},
            'name': {'type': 'string'}, 'message': {'type': 'string'},
            'hardware_id': {'type': 'string'},
            'values': {'type': 'array', 'items': {'type': 'object', 'properties': {
                'key': {'type': 'string'}, 'value': {'type': 'string'}}}}}}}},
    'required': ['header', 'status'],
}


def stamp(ns: int) -> dict[str, int]:
    return {'sec': ns // NS, 'nsec': ns % NS}


# -- decimation ---------------------------------------------------------------------------------
class Decimator:
    """Which messages of a stream to keep: the first of every `1/max_rate` of sim time (by
    integer-ns stamp) and, given a code per sample, every sample where the code changes. The
    choice depends on the stamps alone, never on when a message arrives."""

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
        return bool(self.keep(np.array([stamp_ns], dtype=np.int64))[0])


def sector_maps() -> dict[int, dict[int, int]]:
    """Hall code -> commutation sector for 3 and 6 Halls, the nominal sensor layout (the
    commutator's own map unless it runs a calibrated layout)."""
    from bldc_commutator_pkg.control.hall_geometry import HallLayout, code_to_sector
    return {n: code_to_sector(HallLayout(), n) for n in (3, 6)}


# -- arguments ----------------------------------------------------------------------------------
def port_number(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a port number: {text!r}') from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f'must be in 0..65535, got {text!r}')
    return value


def host_name(text: str) -> str:
    if not text.strip() or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f'not a host name or address: {text!r}')
    return text


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    ap = OneLineParser(prog=PROG, description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--host', type=host_name, default=DEFAULT_HOST,
                    help=f'address to bind (default {DEFAULT_HOST}: this machine only; any '
                         'other is served without authentication, with a warning)')
    ap.add_argument('--port', type=port_number, default=DEFAULT_PORT,
                    help=f'TCP port (default {DEFAULT_PORT}; 0: any free port, printed)')
    ap.add_argument('--max-rate', type=at_most(positive_float, MAX_RATE),
                    default=DEFAULT_MAX_RATE, metavar='HZ',
                    help='per channel, at most this many messages per second of sim time '
                         f'(default {DEFAULT_MAX_RATE:g}: 1 in 20 of the 20 kHz telemetry '
                         'samples; telemetry also keeps the sample at every Hall edge; '
                         '20000 or more: every sample)')
    return ap.parse_args(list(argv))


def is_loopback(host: str) -> bool:
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


# -- the Foxglove side --------------------------------------------------------------------------
class Demand(ServerListener):
    """The server's listener: which clients subscribe which channel (the SDK's thread calls
    it; the ROS loop reads it)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._clients: dict[int, set[int]] = {}

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._clients.setdefault(channel.id, set()).add(client.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._clients.get(channel.id, set()).discard(client.id)

    def count(self, channel_id: int) -> int:
        with self._lock:
            return len(self._clients.get(channel_id, ()))


def start_server(args: argparse.Namespace, demand: Demand) -> tuple[Any, Any]:
    """(server, context): the WebSocket server bound, or UsageError in one line."""
    import foxglove
    from foxglove.websocket import Capability
    context = foxglove.Context()
    try:
        server = foxglove.start_server(name=PROG, host=args.host, port=args.port,
                                       capabilities=[Capability.Time], server_listener=demand,
                                       context=context)
    except (RuntimeError, ValueError, OSError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        hint = ('; another bldc_live or Foxglove bridge? choose another --port (0: any free '
                'one)' if 'in use' in text else '')
        raise UsageError(f'cannot serve on {args.host}:{args.port}: {text}{hint}') from None
    return server, context


# -- the ROS side -------------------------------------------------------------------------------
class Feed:
    """One drive topic served on one channel: its ROS subscription exists only while a client
    subscribes the channel."""

    def __init__(self, topic: str, msg_type: Any, handle: Callable[[bytes], None],
                 channel: Any) -> None:
        self.topic, self.msg_type, self.handle, self.channel = topic, msg_type, handle, channel
        self.subscription: Any = None
        self.received = self.sent = 0
        self.samples = 0               # telemetry: the samples in the batches received
        self.subscribed_at = 0.0
        self.said_quiet = False
        self.last_ns: int | None = None


class LiveView:
    """The node and its feeds: drive topics in, channel messages out."""

    def __init__(self, node: Any, context: Any, server: Any, demand: Demand,
                 max_rate: float) -> None:
        import foxglove
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        from bldc_commutator_pkg.interface import cdr, wire
        from bldc_interfaces.msg import GateCommand, Telemetry
        self.node, self.server, self.demand = node, server, demand
        self.max_rate = max_rate
        self.wire = wire
        self.cdr = cdr
        self.sectors = sector_maps()
        self.hall_count: int | None = None
        self.sample_rate: float | None = None
        self.latest_ns: int | None = None
        self.clock_sent: int | None = None
        self.next_clock = 0.0
        self.errors = 0
        self.said_rate = False
        self.restarts = 0
        self.said_publishers = False
        self.next_reset = 0.0
        self.decimators = {name: Decimator(max_rate) for name in ('telemetry', 'joint_states',
                                                                   'gates')}
        self.qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)
        columns = wire.TELEMETRY_COLUMNS

        def channel(topic: str, schema: dict[str, Any]) -> Any:
            return foxglove.Channel(topic, schema=schema, context=context)
        names = {n: node.resolve_topic_name(n) for n in ('telemetry', 'joint_states', 'gates',
                                                         '/diagnostics', 'plant_description')}
        self.feeds = {
            'telemetry': Feed(names['telemetry'], Telemetry, self.on_telemetry,
                              channel(names['telemetry'], telemetry_schema(columns))),
            'joint_states': Feed(names['joint_states'], JointState, self.on_joint_state,
                                 channel(names['joint_states'], JOINT_STATE_SCHEMA)),
            'gates': Feed(names['gates'], GateCommand, self.on_gates,
                          channel(names['gates'], GATES_SCHEMA)),
            'diagnostics': Feed(names['/diagnostics'], DiagnosticArray, self.on_diagnostics,
                                channel(names['/diagnostics'], DIAGNOSTICS_SCHEMA)),
        }
        # The plant's description (transient local) says its Hall count and sample rate.
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.description = node.create_subscription(String, names['plant_description'],
                                                    lambda _: None, latched, raw=True)
        self.changed = True

    # the subscriptions -------------------------------------------------------------------------
    def reconcile(self) -> bool:
        """Subscribe the topics whose channels a client subscribes, drop the others; True if
        anything changed (the wait set is then rebuilt)."""
        changed, self.changed = self.changed, False
        for feed in self.feeds.values():
            clients = self.demand.count(feed.channel.id())
            if clients and feed.subscription is None:
                feed.subscription = self.node.create_subscription(
                    feed.msg_type, feed.topic, lambda _: None, self.qos, raw=True)
                feed.subscribed_at, feed.said_quiet = time.monotonic(), False
                say(f'{feed.topic}: a client subscribed; serving it')
                changed = True
            elif not clients and feed.subscription is not None:
                self.node.destroy_subscription(feed.subscription)
                feed.subscription = None
                say(f'{feed.topic}: no client subscribes; not serving it '
                    f'({feed.sent} messages sent so far)')
                changed = True
        return changed

    def taken(self) -> list[tuple[Any, Callable[[bytes], None]]]:
        pairs = [(self.description, self.on_description)]
        return pairs + [(f.subscription, self.counted(f)) for f in self.feeds.values()
                        if f.subscription is not None]

    @staticmethod
    def counted(feed: Feed) -> Callable[[bytes], None]:
        def handle(raw: bytes) -> None:
            feed.received += 1
            feed.handle(raw)
        return handle

    def failed(self, exc: Exception) -> None:
        self.errors += 1
        if self.errors == 1 or self.errors % 1000 == 0:
            say(f'refused a message ({self.errors} so far): {exc}')

    def tick(self) -> None:
        """After every wait: the server's clock, and a word where a subscribed topic is
        silent."""
        now = time.monotonic()
        if self.latest_ns is not None and self.latest_ns != self.clock_sent \
                and now >= self.next_clock:
            self.server.broadcast_time(self.latest_ns)
            self.clock_sent, self.next_clock = self.latest_ns, now + CLOCK_PERIOD_S
        for feed in self.feeds.values():
            if (feed.subscription is not None and not feed.received and not feed.said_quiet
                    and now - feed.subscribed_at >= QUIET_NOTICE_S):
                feed.said_quiet = True
                say(f'nothing on {feed.topic} yet (ROS_DOMAIN_ID '
                    f'{os.environ.get("ROS_DOMAIN_ID", "0")}): is a drive running?')

    # sim time ----------------------------------------------------------------------------------
    def seen(self, name: str, first_ns: int, last_ns: int) -> None:
        """A stream's stamps: sim time going back on it is a new run (the telemetry's resets
        the clients' session, at most every RESET_PERIOD_S)."""
        feed = self.feeds[name]
        if feed.last_ns is not None and first_ns < feed.last_ns:
            self.decimators[name].reset()
            if name == 'telemetry':
                self.new_run(feed, feed.last_ns, first_ns)
        feed.last_ns = last_ns
        if self.latest_ns is None or last_ns > self.latest_ns:
            self.latest_ns = last_ns

    def new_run(self, feed: Feed, last_ns: int, first_ns: int) -> None:
        self.restarts += 1
        publishers = self.node.count_publishers(feed.topic)
        if self.restarts == 1 or publishers > 1 and not self.said_publishers:
            why = (f'{publishers} publishers on {feed.topic}: two drives in one namespace? '
                   'the view mixes them' if publishers > 1 else 'a new run')
            self.said_publishers = publishers > 1
            say(f'sim time went back ({last_ns / NS:.3f} s -> {first_ns / NS:.3f} s): '
                f'{why}; the clients start again')
        now = time.monotonic()
        if now >= self.next_reset:
            self.server.clear_session()
            self.next_reset = now + RESET_PERIOD_S
        self.latest_ns = self.clock_sent = None

    # the handlers ------------------------------------------------------------------------------
    def on_description(self, raw: bytes) -> None:
        options = json.loads(self.cdr.decode('std_msgs/msg/String', raw).data).get('options',
                                                                                  {})
        if options.get('hall_count') in (3, 6):
            self.hall_count = int(options['hall_count'])
        if isinstance(options.get('sample_rate_hz'), int | float):
            self.sample_rate = float(options['sample_rate_hz'])

    def on_telemetry(self, raw: bytes) -> None:
        feed = self.feeds['telemetry']
        columns, table = self.wire.decode_telemetry(raw, feed.topic)
        if not table.shape[0]:
            return
        if 't' not in columns:
            raise self.wire.WireError(f'{feed.topic}: a batch without a t column')
        feed.samples += table.shape[0]
        stamps = np.rint(table[:, columns.index('t')] * NS).astype(np.int64)
        self.seen('telemetry', int(stamps[0]), int(stamps[-1]))
        code_at = columns.index('hall_code') if 'hall_code' in columns else None
        codes = None if code_at is None else table[:, code_at].astype(np.int64)
        keep = self.decimators['telemetry'].keep(stamps, codes)
        if not self.said_rate:
            self.said_rate = True
            self.say_rate(stamps)
        if not feed.channel.has_sinks():
            return
        rows = table[keep]
        values = rows.tolist()
        if not np.isfinite(rows).all():                    # JSON has no NaN or infinity
            values = [[v if math.isfinite(v) else None for v in row] for row in values]
        for row, ns in zip(values, stamps[keep].tolist(), strict=True):
            msg: dict[str, Any] = dict(zip(columns, row, strict=True))
            if code_at is not None and row[code_at] is not None:
                code = int(row[code_at])
                msg['hall_code'] = code
                msg['sector'] = self.sector(code)
            else:
                msg['sector'] = -1
            msg['timestamp'] = stamp(ns)
            feed.channel.log(msg, log_time=ns)
            feed.sent += 1

    def say_rate(self, stamps: np.ndarray) -> None:
        rate = self.sample_rate
        if rate is None and stamps.size > 1:
            rate = NS / float(np.median(np.diff(stamps)))
        rate = rate or DEFAULT_SAMPLE_RATE
        every = max(1.0, rate / self.max_rate)
        say(f'telemetry: {rate:g} samples per sim second in; kept: the first of every '
            f'{self.decimators["telemetry"].period_ns / 1e6:g} ms of sim time (1 in '
            f'{every:.3g}) and every Hall edge')

    def sector(self, code: int) -> int:
        halls = self.hall_count or (6 if code > 7 else 3)
        return self.sectors[halls].get(code, -1)

    def on_joint_state(self, raw: bytes) -> None:
        feed = self.feeds['joint_states']
        js = self.cdr.decode('sensor_msgs/msg/JointState', raw, feed.topic)
        ns = js.header.stamp.sec * NS + js.header.stamp.nanosec
        self.seen('joint_states', ns, ns)
        if not self.decimators['joint_states'].keep_one(ns) or not feed.channel.has_sinks():
            return
        feed.channel.log({'header': {'stamp': stamp(ns), 'frame_id': js.header.frame_id},
                          'name': list(js.name), 'position': finite(js.position),
                          'velocity': finite(js.velocity), 'effort': finite(js.effort)},
                         log_time=ns)
        feed.sent += 1

    def on_gates(self, raw: bytes) -> None:
        feed = self.feeds['gates']
        gates = self.wire.decode_gates(raw, feed.topic)
        if gates.stamp_ns is None:                 # six plain duties: stamped with the latest
            ns = self.latest_ns or 0
        else:
            ns = gates.stamp_ns
            self.seen('gates', ns, ns)
        if not self.decimators['gates'].keep_one(ns) or not feed.channel.has_sinks():
            return
        feed.channel.log({'timestamp': stamp(ns), 'seq': -1 if gates.seq is None else gates.seq,
                          **dict(zip(SWITCH_LABELS, gates.duties, strict=True)),
                          'wake_ns': gates.wake, 'predictions': len(gates.predictions),
                          'delegated': gates.delegation is not None}, log_time=ns)
        feed.sent += 1

    def on_diagnostics(self, raw: bytes) -> None:
        feed = self.feeds['diagnostics']
        array = self.cdr.decode('diagnostic_msgs/msg/DiagnosticArray', raw, feed.topic)
        ns = array.header.stamp.sec * NS + array.header.stamp.nanosec
        if not feed.channel.has_sinks():
            return
        feed.channel.log({'header': {'stamp': stamp(ns), 'frame_id': ''}, 'status': [
            {'level': s.level, 'name': s.name, 'message': s.message,
             'hardware_id': s.hardware_id,
             'values': [{'key': k, 'value': v} for k, v in s.values]}
            for s in array.status]}, log_time=ns)
        feed.sent += 1

    def summary(self) -> str:
        """What was served: per channel, messages sent of those received."""
        parts = []
        for name, feed in self.feeds.items():
            if name == 'telemetry':
                parts.append(f'{feed.topic} {feed.sent} samples of {feed.samples} (in '
                             f'{feed.received} batches)')
            else:
                parts.append(f'{feed.topic} {feed.sent} of {feed.received}')
        return ', '.join(parts)


def finite(values: Sequence[float]) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in values]


def say(text: str) -> None:
    print(f'{PROG}: {text}', flush=True)


def serve(args: argparse.Namespace, ros_args: list[str], server: Any, context: Any,
          demand: Demand) -> int:
    """Run the ROS side until SIGINT or SIGTERM; the exit code."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from bldc_commutator_pkg.node.discovery import keep_discovery_local
    from bldc_commutator_pkg.node.spin import Taker
    keep_discovery_local(PROG)
    try:
        rclpy.init(args=[PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:                     # a malformed --ros-args
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
        return user_error(PROG, f'bad ROS arguments ({type(exc).__name__}): {text}')
    stopped = threading.Event()
    previous = {s: signal.signal(s, lambda signum, frame: stopped.set())
                for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = rclpy.create_node(PROG, start_parameter_services=False)
        live = LiveView(node, context, server, demand, args.max_rate)
        host = f'[{args.host}]' if ':' in args.host else args.host
        say(f'serving ws://{host}:{server.port} (Foxglove: Open connection > Foxglove '
            f'WebSocket) on ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID", "0")}: '
            + ', '.join(f.topic for f in live.feeds.values())
            + f'; per channel the first message of every {1e3 / args.max_rate:g} ms of sim '
            'time (telemetry: also every Hall edge)')
        taker = Taker([], node.context)
        while not stopped.is_set() and rclpy.ok():
            if live.reconcile():
                taker = Taker(live.taken(), node.context, on_error=live.failed)
            taker.take(POLL_S)
            live.tick()
        say(f'stopped; sent: {live.summary()}')
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ours, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    args = parse_args(ours)                           # exits 2 on a bad flag
    if not is_loopback(args.host):
        print(f'{PROG}: warning: serving on {args.host}, not this machine only: anyone who '
              f'reaches port {args.port} there reads the drive (no authentication)',
              file=sys.stderr, flush=True)
    demand = Demand()
    try:
        server, context = start_server(args, demand)
    except UsageError as exc:
        return user_error(PROG, exc)
    try:
        return serve(args, ros_args, server, context, demand)
    finally:
        server.stop()


if __name__ == '__main__':
    sys.exit(main())
