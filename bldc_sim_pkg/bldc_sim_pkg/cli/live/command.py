"""bldc_live: a live view of a running drive in Foxglove, over the Foxglove WebSocket protocol.

    bldc_live [--host HOST] [--port PORT] [--max-rate HZ] [--backlog N] [--max-cpu PERCENT]
              [--nice N] [--ros-args ...]

A small rclpy process beside a running drive (any mode: two processes, composed, real time)
that serves the drive's ROS 2 messages to Foxglove as foxglove_bridge would, CDR-encoded with
their ros2msg schemas (Open connection > Foxglove WebSocket > ws://127.0.0.1:8765):

  telemetry     bldc_interfaces/TelemetrySample: one message per kept plant sample, every
                column of the Telemetry batches (t, ia, ib, ic, va, vb, vc, vn, torque,
                omega_m, theta_e, hall_code) and the commutation sector of the Hall code
  joint_states  sensor_msgs/JointState: the rotor's position, velocity and torque
  gates         bldc_interfaces/GateCommand: the commutator's replies
  /diagnostics  diagnostic_msgs/DiagnosticArray: every node's status

Every message is logged at its sim time and the server's clock is the drive's sim time.
What is served is decimated to what a screen shows: telemetry keeps the first sample of every
1/HZ of sim time (--max-rate, default 1000: 1 in 20 of the 20 kHz samples) plus every sample
where the Hall code changes; joint_states and gates keep at most HZ messages per sim second
the same way; /diagnostics is served whole.

A viewer cannot slow the drive: bldc_live runs below the drive's priority (--nice) and at most
at --max-cpu percent of one core, over which it drops messages; the server keeps at most
--backlog messages per client and drops a slow client's oldest; a drive's topic is subscribed
(best effort) only while a client subscribes its channel; repeated errors of clients are said
once per kind per second with a count.

It binds 127.0.0.1 (this machine only) unless --host says otherwise, which it warns about:
the server has no authentication. ROS arguments go last: `--ros-args -r __ns:=/left_wheel`
serves the drive in that namespace. SIGINT or SIGTERM stops it. The layout
docs/foxglove_layout.json shows these channels; docs/live-view.md says more.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from ...argtypes import (
    OneLineParser,
    UsageError,
    at_most,
    positive_float,
    positive_int,
    split_ros_args,
    user_error,
)
from . import server_log
from .cpu_share import CpuShare, lower_priority

PROG = 'bldc_live'
DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765
DEFAULT_MAX_RATE = 1000.0    # samples per sim second: 1 in 20 of the 20 kHz samples
MAX_RATE = 1e6               # beyond it every sample is kept anyway (20 kHz by default)
DEFAULT_BACKLOG = 256        # messages per client: 20-80 ms of what one client is sent
MAX_BACKLOG = 65536
DEFAULT_MAX_CPU = 30.0       # percent of one core
DEFAULT_NICE = 10            # the drive runs at 0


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


def niceness(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a whole number: {text!r}') from None
    if not 0 <= value <= 19:
        raise argparse.ArgumentTypeError(f'must be in 0..19, got {text!r}')
    return value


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
    ap.add_argument('--backlog', type=at_most(positive_int, MAX_BACKLOG),
                    default=DEFAULT_BACKLOG, metavar='N',
                    help='messages kept per client that has not read them; a slow client '
                         f'loses its oldest (default {DEFAULT_BACKLOG})')
    ap.add_argument('--max-cpu', type=at_most(positive_float, 100.0 * (os.cpu_count() or 1)),
                    default=DEFAULT_MAX_CPU, metavar='PERCENT',
                    help='at most this much CPU, in percent of one core, over which messages '
                         f'are dropped (default {DEFAULT_MAX_CPU:g})')
    ap.add_argument('--nice', type=niceness, default=DEFAULT_NICE, metavar='N',
                    help='run at this niceness at least, 0..19, so the drive (at 0) runs '
                         f'first (default {DEFAULT_NICE})')
    return ap.parse_args(list(argv))


def is_loopback(host: str) -> bool:
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def main(argv: Sequence[str] | None = None) -> int:
    ours, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    args = parse_args(ours)                           # exits 2 on a bad flag
    lower_priority(args.nice)                         # first: every thread inherits it
    # rclpy's extension only now, after lower_priority: the threads it starts inherit it.
    from bldc_commutator_pkg.node.rcl_access import internals_missing
    missing = internals_missing(PROG)
    if missing is not None:
        print(f'{PROG}: error: {missing}', file=sys.stderr)
        return 1
    log = server_log.install(PROG)                    # before the server can say anything
    # the SDK (a 50 MB extension) and rclpy load once the arguments are known to be good
    from .server import Demand, start_server
    if not is_loopback(args.host):
        print(f'{PROG}: warning: serving on {args.host}, not this machine only: anyone who '
              f'reaches port {args.port} there reads the drive (no authentication)',
              file=sys.stderr, flush=True)
    demand = Demand()
    try:
        server, context = start_server(PROG, args.host, args.port, args.backlog, demand)
    except UsageError as exc:
        return user_error(PROG, exc)
    stopped = threading.Event()
    previous = {s: signal.signal(s, lambda signum, frame: stopped.set())
                for s in (signal.SIGINT, signal.SIGTERM)}

    def started(live: Any) -> None:
        host = f'[{args.host}]' if ':' in args.host else args.host
        print(f'{PROG}: serving ws://{host}:{server.port} (Foxglove: Open connection > '
              f'Foxglove WebSocket) on ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID", "0")}: '
              + ', '.join(f.topic for f in live.feeds.values())
              + f'; per channel the first message of every {1e3 / args.max_rate:g} ms of sim '
              'time (telemetry: also every Hall edge)', flush=True)
    try:
        from .subscriptions import serve
        result = serve(PROG, ros_args, server, context, demand, args.max_rate,
                       CpuShare(args.max_cpu / 100.0), log.throttle, stopped, started)
    finally:
        server.stop()
        log.throttle.flush(everything=True)
        for s, handler in previous.items():
            signal.signal(s, handler)
    return user_error(PROG, result) if isinstance(result, str) else result
