"""The floor of a lock-step round trip between two bare rclpy processes on this machine.

A "ping" (this process, the plant's side) publishes a pre-serialised bldc_interfaces/HallStop
on `hall` (the plant's, 6 Halls) and waits for the "pong" (a child process, the commutator's
side) to answer with a pre-serialised bldc_interfaces/GateCommand on `gates` (a reply with 4
predictions, as the commutator's) echoing the seq, before it sends the next one; RELIABLE,
KEEP_LAST 100, volatile on both topics, raw (bytes) subscriptions, as in the drive's lock-step
exchange. No
simulation on either side: what is left is DDS both ways plus rclpy's waiting. Two ways of
waiting, the same on both sides within a measurement:

- executor: rclpy's EventsExecutor and subscription callbacks;
- waitset: a reused wait set and a direct take, no executor turn per message.

Prints the median, p99 and max round trip and round trips per wall second for each (best of
--repeats by median), and the load average at the start. `measure()` is for other benchmarks.

    .venv/bin/python tests/benchmarks/bench_pingpong.py [--round-trips N] [--repeats R]
        [--methods executor waitset]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time

METHODS = ('executor', 'waitset')
SENTINEL_SEQ = 0x0123456789ABCDEF                      # a seq no other value collides with
SENTINEL = struct.pack('<Q', SENTINEL_SEQ)
WARM_UP = 200
MATCH_TIMEOUT_S = 30.0
RESEND_S = 1.0           # republish the same seq (a reply lost before the match settled)
ANSWER_TIMEOUT_S = 10.0
SLICE_NS = 100_000_000   # wait in slices, to notice deadlines, a stop, or a dead parent
STOP_GRACE_S = 5.0


def _ensure_environment() -> None:
    """The caller's ROS_DOMAIN_ID if set, else one reserved on this machine; localhost only."""
    if not os.environ.get('ROS_DOMAIN_ID'):
        import helper_paths  # noqa: F401  (the tests' helper folders on sys.path)
        from ros_isolation import use_isolated_ros_domain
        use_isolated_ros_domain()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def _qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=100, durability=DurabilityPolicy.VOLATILE)


def _seq_offset(raw: bytes) -> int:
    offset = raw.find(SENTINEL)
    if offset < 0 or raw.find(SENTINEL, offset + 1) >= 0:
        raise RuntimeError('the seq sentinel is not found exactly once in the serialised bytes')
    return offset


def _hall_template() -> tuple[bytearray, int]:
    """A serialised HallStop like the plant's and the offset of its seq value."""
    from bldc_commutator_pkg.interface.wire import encode_stop
    raw = bytearray(encode_stop(time.time_ns(), 0b101001, SENTINEL_SEQ, 6, (1.5, -1.0, -0.5)))
    offset = _seq_offset(raw)
    struct.pack_into('<Q', raw, offset, 0)
    return raw, offset


def _gates_template() -> tuple[bytearray, int]:
    """A serialised GateCommand like the commutator's and the offset of its seq value."""
    from bldc_commutator_pkg.interface.wire import Reply, encode_reply
    duties = (0.8, 0.0, 0.0, 0.0, 0.8, 1.0)
    reply = Reply(duties, 1_000_000, [(duties, 1_000_000 + 500_000 * k) for k in range(1, 5)])
    raw = bytearray(encode_reply(reply, SENTINEL_SEQ, time.time_ns()))
    offset = _seq_offset(raw)
    struct.pack_into('<Q', raw, offset, 0)
    return raw, offset


class _Side:
    """One end: its own context and node, a publisher, a raw subscription, a way of waiting.

    `poll(timeout_ns)` waits at most that long and hands every message that came to
    `on_message` (a callback of the executor, or the drained takes of the wait set)."""

    def __init__(self, name: str, method: str, pub_topic: str, pub_type, sub_topic: str,
                 sub_type, on_message) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        self.method = method
        self.context = Context()
        # No rclpy signal handlers: a caller's own rclpy (and its Ctrl-C) stays as it was.
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = None
        try:
            qos = _qos()
            self.pub = self.node.create_publisher(pub_type, pub_topic, qos)
            self.sub = self.node.create_subscription(sub_type, sub_topic, on_message, qos,
                                                     raw=True)
            if method == 'executor':
                from rclpy.experimental import EventsExecutor
                self.executor = EventsExecutor(context=self.context)
                self.executor.add_node(self.node)
                self.poll = self._poll_executor
            else:
                from rclpy._rclpy_pybind11 import WaitSet
                self.wait_set = WaitSet(1, 0, 0, 0, 0, 0, self.context.handle)
                self._on_message = on_message
                self.poll = self._poll_wait_set
        except BaseException:
            self.close()
            raise

    def _poll_executor(self, timeout_ns: int) -> None:
        self.executor.spin_once(timeout_sec=timeout_ns * 1e-9)

    def _poll_wait_set(self, timeout_ns: int) -> None:
        ws, handle = self.wait_set, self.sub.handle
        ws.clear_entities()
        ws.add_subscription(handle)
        ws.wait(timeout_ns)
        msg_type, raw, on_message = self.sub.msg_type, self.sub.raw, self._on_message
        while (taken := handle.take_message(msg_type, raw)) is not None:
            on_message(taken[0])

    def close(self) -> None:
        import rclpy
        if self.executor is not None:
            self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def pong(method: str) -> int:
    """The child: answer every hall message with a gates message echoing its seq, until
    SIGINT or SIGTERM, or until the parent is gone."""
    from bldc_interfaces.msg import GateCommand, HallStop
    _ensure_environment()
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    parent = os.getppid()
    _, hall_offset = _hall_template()
    gates, gates_offset = _gates_template()
    unpack_from, pack_into = struct.unpack_from, struct.pack_into

    def answer(raw: bytes) -> None:
        pack_into('<Q', gates, gates_offset, unpack_from('<Q', raw, hall_offset)[0])
        side.pub.publish(bytes(gates))

    side = _Side('bench_pong', method, 'gates', GateCommand, 'hall', HallStop, answer)
    try:
        while not stop and os.getppid() == parent:
            side.poll(SLICE_NS)
    finally:
        side.close()
    return 0


def _stop(child: subprocess.Popen) -> None:
    """SIGINT, then SIGKILL after a grace period; by the child's PID."""
    if child.poll() is None:
        try:
            child.send_signal(signal.SIGINT)
            child.wait(timeout=STOP_GRACE_S)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            child.kill()
    child.wait()


def _percentile(ordered: list[int], q: float) -> int:
    """Nearest-rank percentile of sorted values."""
    rank = max(1, -(-len(ordered) * q // 100))
    return ordered[int(rank) - 1]


def measure(method: str, round_trips: int = 5000) -> dict:
    """Time `round_trips` lock-step round trips (after a warm-up of WARM_UP) with the pong in
    a child process, both sides waiting by `method` ('executor' or 'waitset').

    Returns {'method', 'round_trips', 'median_us', 'p99_us', 'max_us', 'per_s'}; per_s is
    round trips per wall second over the timed part. Needs no rclpy.init by the caller (it
    uses a context of its own) and leaves the caller's rclpy alone."""
    if method not in METHODS:
        raise ValueError(f'method must be one of {METHODS}, not {method!r}')
    if round_trips < 1:
        raise ValueError('round_trips must be at least 1')
    from bldc_interfaces.msg import GateCommand, HallStop
    _ensure_environment()
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    hall, hall_offset = _hall_template()
    _, gates_offset = _gates_template()
    unpack_from, pack_into = struct.unpack_from, struct.pack_into
    got = [-1]

    def on_gates(raw: bytes) -> None:
        got[0] = unpack_from('<Q', raw, gates_offset)[0]

    with tempfile.TemporaryFile(mode='w+') as log:
        child = subprocess.Popen([sys.executable, __file__, '--pong', method], env=env,
                                 stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        side = None
        try:
            side = _Side('bench_ping', method, 'hall', HallStop, 'gates', GateCommand, on_gates)
            pub, node, poll = side.pub, side.node, side.poll

            def failed(what: str) -> RuntimeError:
                log.seek(0)
                output = log.read().strip()
                return RuntimeError(f'{what} ({method})' + (f'; pong: {output}' if output
                                                             else ''))

            deadline = time.monotonic() + MATCH_TIMEOUT_S
            while not (pub.get_subscription_count() > 0 and node.count_publishers('gates') > 0
                       and side.sub.get_publisher_count() > 0):
                if child.poll() is not None:
                    raise failed(f'the pong exited with code {child.returncode}')
                if time.monotonic() > deadline:
                    raise failed('the pong was not matched')
                time.sleep(0.01)

            def round_trip(seq: int) -> None:
                value = seq
                pack_into('<Q', hall, hall_offset, value)
                raw = bytes(hall)
                pub.publish(raw)
                sent = start = time.monotonic()
                while got[0] != value:
                    poll(SLICE_NS)
                    if got[0] == value:
                        break
                    now = time.monotonic()
                    if now - start > ANSWER_TIMEOUT_S:
                        raise failed(f'no answer to seq {seq} in {ANSWER_TIMEOUT_S:g} s')
                    if now - sent > RESEND_S:
                        pub.publish(raw)
                        sent = now

            for seq in range(WARM_UP):
                round_trip(seq)
            clock = time.perf_counter_ns
            times = [0] * round_trips
            t0 = clock()
            for i in range(round_trips):
                start = clock()
                round_trip(WARM_UP + i)
                times[i] = clock() - start
            wall_ns = clock() - t0
        finally:
            try:
                if side is not None:
                    side.close()
            finally:
                _stop(child)
    times.sort()
    return {'method': method, 'round_trips': round_trips,
            'median_us': statistics.median(times) / 1e3,
            'p99_us': _percentile(times, 99) / 1e3, 'max_us': times[-1] / 1e3,
            'per_s': round_trips / (wall_ns * 1e-9)}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(2, f'{self.prog}: error: {message}\n')


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be at least 1: {text}')
    return value


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--round-trips', type=_positive, default=5000,
                    help='timed round trips per measurement (default 5000)')
    ap.add_argument('--methods', nargs='+', choices=METHODS, default=list(METHODS),
                    help='ways of waiting (default both)')
    ap.add_argument('--repeats', type=_positive, default=3,
                    help='measurements per method, the lowest median kept (default 3)')
    ap.add_argument('--pong', choices=METHODS, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.pong:
        return pong(args.pong)
    methods = list(dict.fromkeys(args.methods))
    load = os.getloadavg()
    print(f'load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (1, 5, 15 min) '
          f'on {os.cpu_count()} CPUs; {args.round_trips} round trips per measurement, '
          f'best of {args.repeats} by median', flush=True)
    runs: dict[str, list[dict]] = {m: [] for m in methods}
    try:
        for _ in range(args.repeats):
            for method in methods:        # interleaved, so a change in load hits both alike
                runs[method].append(measure(method, args.round_trips))
    except KeyboardInterrupt:         # the pong is stopped by measure()'s finally
        print(f'{ap.prog}: interrupted', file=sys.stderr)
        return 130
    best = {m: min(r, key=lambda result: result['median_us']) for m, r in runs.items()}
    print(f'{"method":<10} {"median us":>10} {"p99 us":>10} {"max us":>10} '
          f'{"round trips/s":>14}  medians of the runs (us)')
    for method, r in best.items():
        each = ', '.join(f'{run["median_us"]:.0f}' for run in runs[method])
        print(f'{method:<10} {r["median_us"]:>10.1f} {r["p99_us"]:>10.1f} {r["max_us"]:>10.1f} '
              f'{r["per_s"]:>14.0f}  {each}')
    if {'executor', 'waitset'} <= best.keys():
        ratio = best['executor']['median_us'] / best['waitset']['median_us']
        print(f'executor / waitset median: {ratio:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
