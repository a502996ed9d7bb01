"""Speed of the bag recorder and player over real DDS (not a test: prints figures).

- recorder: a publisher in another process sends pre-serialised messages at a fixed rate for
  --seconds on one topic (reliable; KEEP_LAST 1000 publisher, the recorder's default depth);
  `bldc_bag record` writes them. A rate passes if the bag holds every message published and
  the recorder counted no sequence gap. The rate doubles until a run fails, then bisects: the
  figure is the highest passing rate (msg/s and MB/s; one run per rate, so other load on the
  machine can only lower it), for ~100 B messages (std_msgs/String) and ~6 kB batched
  telemetry (std_msgs/Float64MultiArray of 750 float64).
- player: a bag of small messages, 1 us apart, played by `bldc_bag play` (so it publishes as
  fast as it can) and recorded again; the figure is messages received over the span of their
  receive times.
Every process runs in a reserved ROS_DOMAIN_ID (tests/ros_isolation.py) and is stopped by PID.
Run: .venv/bin/python tests/benchmarks/bench_bag.py [--seconds 3] [--steps 3]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from ros_isolation import Processes, ros_env  # noqa: E402

BAG_CMD = str(Path(sys.executable).parent / 'bldc_bag')
TOPIC = '/bench/data'
VERBOSE = False
PUB_DEPTH = 1000
RECORD_ARGS: list[str] = []


def payload(kind: str) -> tuple[type, bytes]:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
    if kind == 'small':
        return String, serialize_message(String(data='x' * 90))
    msg = Float64MultiArray(data=[0.001 * k for k in range(750)])
    msg.layout.dim = [MultiArrayDimension(label='samples', size=125, stride=750),
                      MultiArrayDimension(label='t,ia,ib,ic,w,theta', size=6, stride=6)]
    return Float64MultiArray, serialize_message(msg)


def publisher_main(kind: str, rate: float, seconds: float) -> int:
    """Child process: publish `kind` messages at `rate` for `seconds`; prints the count."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    cls, data = payload(kind)
    pub = node.create_publisher(cls, TOPIC, QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=PUB_DEPTH, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print('0 0.0 unmatched', flush=True)
            return 1
        time.sleep(0.02)
    time.sleep(0.5)                         # the recorder's first wait set is in place
    total = int(rate * seconds)
    sent = 0
    t0 = time.perf_counter()
    while sent < total:
        due = min(total, int((time.perf_counter() - t0) * rate) + 1)
        while sent < due:
            pub.publish(data)
            sent += 1
        if sent < total:
            time.sleep(0.0005)
    elapsed = time.perf_counter() - t0
    time.sleep(1.0)                         # let reliable resends finish before leaving
    print(f'{sent} {elapsed:.6f} ok', flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def bag_counts(bag: Path) -> tuple[int, int | None, list[int]]:
    """(messages in the bag, messages the recorder counted lost, log times)."""
    from bldc_sim_pkg.bag import open_bag
    opened = open_bag(bag)
    info = opened.info()
    lost = None if info.loss is None else sum(v.get('lost', 0) for v in info.loss.values())
    times = [m.log_time for m in opened.messages()]
    return info.message_count, lost, times


def record_run(procs: Processes, work: Path, kind: str, rate: float,
               seconds: float) -> tuple[bool, int, float]:
    """One recording at `rate`; (lossless, messages published, achieved publish rate)."""
    out = work / f'{kind}_{int(rate)}_{time.monotonic_ns()}'
    rec = procs.start([BAG_CMD, 'record', '--topics', TOPIC, '-o', str(out), *RECORD_ARGS],
                      env=ros_env())
    pub = procs.start([sys.executable, __file__, '--publish', kind, str(rate), str(seconds),
                       str(PUB_DEPTH)],
                      env=ros_env(), stderr=subprocess.DEVNULL)
    try:
        line, _ = pub.communicate(timeout=seconds + 60)
    finally:
        Processes.stop(pub)
    time.sleep(0.5)
    Processes.stop(rec)
    sent_text, elapsed_text, status = (line.split() + ['0', '1', 'fail'])[:3]
    sent, elapsed = int(sent_text), float(elapsed_text)
    if status != 'ok':
        return False, 0, 0.0
    count, lost, _ = bag_counts(out)
    if VERBOSE:
        print(f'    sent {sent}, in the bag {count}, counted lost {lost}', flush=True)
    shutil.rmtree(out, ignore_errors=True)
    return count == sent and lost == 0, sent, sent / elapsed


def search(procs: Processes, work: Path, kind: str, start: float, seconds: float,
           steps: int) -> tuple[float, float]:
    """The highest rate with zero loss (doubling, then `steps` bisections); (rate, achieved
    publish rate at that rate)."""
    good, good_achieved, bad = 0.0, 0.0, None
    rate = start
    while bad is None:
        ok, sent, achieved = record_run(procs, work, kind, rate, seconds)
        print(f'  {kind:5s} {rate:9.0f} msg/s asked, {achieved:9.0f} sent: '
              f'{"no loss" if ok else "LOSS"}', flush=True)
        if ok and achieved < 0.9 * rate:
            print('  (the publisher cannot go faster: its rate is the limit)', flush=True)
            return achieved, achieved
        if ok:
            good, good_achieved, rate = rate, achieved, rate * 2
        else:
            bad = rate
    for _ in range(steps):
        rate = (good + bad) / 2
        ok, sent, achieved = record_run(procs, work, kind, rate, seconds)
        print(f'  {kind:5s} {rate:9.0f} msg/s asked, {achieved:9.0f} sent: '
              f'{"no loss" if ok else "LOSS"}', flush=True)
        if ok:
            good, good_achieved = rate, achieved
        else:
            bad = rate
    return good, good_achieved


def player_run(procs: Processes, work: Path, n: int) -> tuple[float, int]:
    """(msg/s received from the player, messages received of n)."""
    from bldc_sim_pkg.bag import BagWriter
    _, data = payload('small')
    source = work / 'player_source'
    with BagWriter(source) as writer:
        writer.add_topic(TOPIC, 'std_msgs/msg/String')
        for i in range(n):
            writer.write(TOPIC, data, 1_000_000_000 + 1000 * i)
    again = work / 'player_again'
    rec = procs.start([BAG_CMD, 'record', '--topics', TOPIC, '-o', str(again)], env=ros_env())
    player = procs.start([BAG_CMD, 'play', str(source), '--wait-for-subscribers',
                          '--delay', '0.5'], env=ros_env())
    try:
        player.communicate(timeout=120)
    finally:
        Processes.stop(player)
    time.sleep(1.0)
    Processes.stop(rec)
    count, _, times = bag_counts(again)
    span = (max(times) - min(times)) / 1e9 if len(times) > 1 else float('nan')
    return count / span, count


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=3.0, help='length of each run')
    ap.add_argument('--steps', type=int, default=3, help='bisection steps after doubling')
    ap.add_argument('--player-messages', type=int, default=30000)
    ap.add_argument('--verbose', action='store_true', help='counts of every run')
    ap.add_argument('--pub-depth', type=int, default=1000,
                    help='publisher KEEP_LAST depth (default 1000): a resend is only possible '
                    'while the sample is still in it')
    ap.add_argument('--publish', nargs=4, metavar=('KIND', 'RATE', 'SECONDS', 'DEPTH'),
                    help=argparse.SUPPRESS)
    opts = ap.parse_args()
    global VERBOSE, PUB_DEPTH
    if opts.publish:
        kind, rate, seconds, depth = opts.publish
        PUB_DEPTH = int(depth)
        return publisher_main(kind, float(rate), float(seconds))
    VERBOSE = opts.verbose
    PUB_DEPTH = opts.pub_depth
    work = Path(tempfile.mkdtemp(prefix='bench_bag_'))
    rows = []
    try:
        with Processes() as procs:
            for kind, start in (('small', 5000.0), ('large', 1000.0)):
                size = len(payload(kind)[1])
                print(f'recorder, {size} B messages:', flush=True)
                rate, achieved = search(procs, work, kind, start, opts.seconds, opts.steps)
                rows.append((f'recorder, {size} B messages, no loss', rate,
                             rate * size / 1e6))
            prate, got = player_run(procs, work, opts.player_messages)
            size = len(payload('small')[1])
            rows.append((f'player, {size} B messages ({got} of {opts.player_messages} '
                         'received)', prate, prate * size / 1e6))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print()
    print(f'publisher depth {PUB_DEPTH}, {opts.seconds:g} s per run')
    print('| what | msg/s | MB/s |')
    print('|---|---|---|')
    for what, rate, mbs in rows:
        print(f'| {what} | {rate:.0f} | {mbs:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
