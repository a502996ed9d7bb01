"""What the live view costs the drive, in two parts, each as ratios within one session.

realtime: a viewer cannot slow the drive. A real-time composed drive (the node `bldc_launch
--composed --mode realtime` starts, 6 Halls at the rated point) for --seconds, alone, with
bldc_live beside it serving one client that reads every channel as fast as it comes, and
serving 200 slow WebSocket consumers (reading one frame a second each: their queues and
sockets stay full) subscribed to every channel but /gates (what the shipped layout shows, and
more) or to every channel (a reader of /gates makes a composed drive publish its every reply,
which it does only while something reads them), interleaved, --repeats runs each. Per run: the
drive's pacing lag (median, p99, max, stops over 1 ms late) and CPU, bldc_live's CPU (percent
of one core) and peak memory, the clients' CPU, the load average. The goal: the median p99
with the slow consumers within 1.2x of the median p99 alone. The clients run in a process of
their own at the lowest priority bldc_live's own threads have (SCHED_IDLE, niceness 19),
standing in for viewers on other machines.

lockstep: the real-time factor of a lock-step two-process run (plant_node and commutator_node
over DDS, 6 Halls, the rated point) alone, with bldc_live beside it and no client, and with
bldc_live serving one client subscribed to every channel that decodes every frame, interleaved,
best of --repeats per case.

    .venv/bin/python tests/benchmarks/bench_live_view.py [--part realtime|lockstep|both]
        [--seconds S] [--repeats N] [--consumers N] [--max-rate HZ] [--live-args ARGS]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import statistics
import struct
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from node_harness import COMMUTATOR, COMPOSED, PLANT, Output, Processes  # noqa: E402

LIVE = [sys.executable, '-m', 'bldc_sim_pkg.cli.live']
FINISH = re.compile(r'finished: ([\d.]+) s sim in ([\d.]+) s wall \(RTF ([\d.]+)\), (\d+) stops')
LAG = re.compile(r'lag median (\d+) us, p99 (\d+) us, max (\d+) us, (\d+) stops over 1 ms')
TOPICS = ('/telemetry', '/joint_states', '/gates', '/diagnostics')
LOCKSTEP_CASES = ('alone', 'bldc_live, no client', 'bldc_live + a client on every channel')
GOAL = 1.2
# The shipped layout shows /telemetry and /joint_states; a client that also reads /gates makes
# a composed drive publish every reply (it does only while something reads them).
NO_GATES = ('/telemetry', '/joint_states', '/diagnostics')


@dataclass(frozen=True)
class Case:
    name: str
    clients: int = 0                   # -1: --consumers of them
    read_every: float = 1.0            # s between two frames a client reads; 0: all
    topics: tuple[str, ...] = TOPICS


REALTIME_CASES = (
    Case('alone'),
    Case('bldc_live + one client', 1, 0.0),
    Case('bldc_live + slow consumers, all but /gates', -1, topics=NO_GATES),
    Case('bldc_live + slow consumers, every channel', -1),
)


def cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def peak_rss_mb(pid: int) -> float:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmHWM:'):
            return int(line.split()[1]) / 1024
    return 0.0


def load() -> str:
    return ' '.join(f'{v:.2f}' for v in os.getloadavg())


def start_live(procs: Processes, *args: str) -> tuple[Any, Output, int]:
    live = procs.start(LIVE + ['--port', '0', *args])
    out = Output(live)
    line = out.wait_for(r'serving ws://127\.0\.0\.1:\d+', timeout=120)
    return live, out, int(line.split('ws://127.0.0.1:')[1].split()[0])


# -- real time: pacing beside 200 slow consumers --------------------------------------------------
def consumers_process(port: int, count: int, read_every: float, topics: list[str]) -> int:
    """The clients' process (--port): SlowConsumers until SIGINT or SIGTERM."""
    from test_live_view import SlowConsumers

    from bldc_sim_pkg.cli.live.cpu_share import lower_priority
    lower_priority(19)                      # its session's group too: it leads its session
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    consumers = SlowConsumers(port, count, read_every, topics).start()
    print(f'subscribed {consumers.subscribed}', flush=True)
    stop.wait()
    consumers.close()
    print(f'read {consumers.frames} frames; {len(consumers.errors)} closed by the server',
          flush=True)
    return 0


def realtime_run(case: Case, seconds: float, consumers: int, live_args: list[str]
                 ) -> dict[str, Any]:
    with Processes() as procs:
        live = watchers = None
        if case.clients:
            live, live_out, port = start_live(procs, *live_args)
            count = consumers if case.clients < 0 else case.clients
            watchers = procs.start([sys.executable, __file__, '--consumers', str(count),
                                    '--port', str(port), '--read-every', str(case.read_every),
                                    '--topics', ','.join(case.topics)])
            Output(watchers).wait_for(r'^subscribed', timeout=300)
            for topic in case.topics:
                live_out.wait_for(f'{topic}: a client subscribed', timeout=60)
        at_start = load()
        before = {p.pid: cpu_s(p.pid) for p in (live, watchers) if p is not None}
        drive = procs.start(COMPOSED + ['--ros-args', '-p', 'mode:=realtime',
                                        '-p', f'duration:={seconds}',
                                        '-p', 'speed_setpoint:=167.55'])
        out = Output(drive)
        started = time.monotonic()
        drive_cpu = 0.0
        while drive.poll() is None:                  # its CPU time until it exits
            with contextlib.suppress(OSError):
                drive_cpu = cpu_s(drive.pid)
            time.sleep(0.2)
        if drive.returncode != 0:
            raise RuntimeError(out.text())
        wall = time.monotonic() - started
        used = {pid: cpu_s(pid) - cpu for pid, cpu in before.items()}
        found = LAG.search(out.wait_for('lag median'))
        assert found is not None
        median, p99, worst, late = (int(v) for v in found.groups())
        result = {'median': median, 'p99': p99, 'max': worst, 'late': late,
                  'drive_cpu': 100 * drive_cpu / wall, 'load_start': at_start,
                  'load_end': load()}
        if live is not None and watchers is not None:
            result.update(live_cpu=100 * used[live.pid] / wall,
                          consumers_cpu=100 * used[watchers.pid] / wall,
                          live_rss=peak_rss_mb(live.pid))
    return result


def realtime(args: argparse.Namespace) -> None:
    runs: dict[str, list[dict[str, Any]]] = {case.name: [] for case in REALTIME_CASES}
    for repeat in range(args.repeats):
        for case in REALTIME_CASES:
            r = realtime_run(case, args.seconds, args.consumers, live_args(args))
            runs[case.name].append(r)
            extra = (f'; bldc_live {r["live_cpu"]:.0f} % of a core, peak {r["live_rss"]:.0f} '
                     f'MB; clients {r["consumers_cpu"]:.0f} %' if 'live_cpu' in r else '')
            print(f'run {repeat + 1}, {case.name}: lag median {r["median"]} us, p99 '
                  f'{r["p99"]} us, max {r["max"]} us, {r["late"]} stops over 1 ms late; the '
                  f'drive {r["drive_cpu"]:.0f} % of a core{extra} (load {r["load_start"]} -> '
                  f'{r["load_end"]})', flush=True)
    print(f'real time, composed, {args.seconds:g} s per run, {args.repeats} runs each, '
          f'{args.consumers} slow consumers, bldc_live {" ".join(live_args(args))}; medians:')
    alone = statistics.median(r['p99'] for r in runs['alone'])
    for name, rs in runs.items():
        p99 = statistics.median(r['p99'] for r in rs)
        viewer = (f'; bldc_live {statistics.median(r["live_cpu"] for r in rs):.0f} % of a '
                  f'core, peak {max(r["live_rss"] for r in rs):.0f} MB; the clients '
                  f'{statistics.median(r["consumers_cpu"] for r in rs):.0f} %'
                  if name != 'alone' else '')
        print(f'  {name}: p99 {p99:.0f} us ({p99 / alone:.2f} of alone; goal at most {GOAL}), '
              f'stops over 1 ms late {statistics.median(r["late"] for r in rs):.0f}, the drive '
              f'{statistics.median(r["drive_cpu"] for r in rs):.0f} % of a core{viewer}; p99 '
              f'of the runs: {", ".join(str(r["p99"]) for r in rs)}')


# -- lock-step: the real-time factor ------------------------------------------------------------
class Client(threading.Thread):
    """A Foxglove WebSocket client subscribed to every channel, decoding every frame with the
    codec of its channel's advertised schema, as the app would."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.frames: dict[str, int] = {}
        self.subscribed = threading.Event()
        self.stop = threading.Event()
        self.error: Exception | None = None

    def run(self) -> None:
        from websockets.sync.client import connect

        from bldc_commutator_pkg.interface.cdr import Codec
        from bldc_commutator_pkg.interface.msgdef import Definitions
        try:
            with connect(f'ws://127.0.0.1:{self.port}', max_size=None,
                         subprotocols=['foxglove.websocket.v1', 'foxglove.sdk.v1']) as ws:
                channels: dict[str, dict] = {}
                while len(channels) < len(TOPICS):
                    op = json.loads(ws.recv(timeout=30))
                    channels.update({c['topic']: c for c in op.get('channels', [])})
                names = dict(enumerate(TOPICS))
                codecs = {i: Codec(channels[t]['schemaName'], Definitions.from_schema(
                    channels[t]['schemaName'], channels[t]['schema'])) for i, t in names.items()}
                ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                    {'id': i, 'channelId': channels[t]['id']} for i, t in names.items()]}))
                self.subscribed.set()
                while not self.stop.is_set():
                    try:
                        frame = ws.recv(timeout=0.1)
                    except TimeoutError:
                        continue
                    if isinstance(frame, bytes) and frame[0] == 0x01:
                        sub = struct.unpack_from('<I', frame, 1)[0]
                        codecs[sub].decode(frame[13:])
                        self.frames[names[sub]] = self.frames.get(names[sub], 0) + 1
        except Exception as exc:                   # reported by the run
            self.error = exc
            self.subscribed.set()


def lockstep_run(case: str, seconds: float, live_args: list[str]) -> dict[str, float]:
    plant_args = ['--ros-args', '-p', f'duration:={seconds}', '-p', 'hall_count:=6']
    client = None
    with Processes() as procs:
        if case != 'alone':
            live, live_out, port = start_live(procs, *live_args)
            if case == LOCKSTEP_CASES[2]:
                client = Client(port)
                client.start()
                client.subscribed.wait(60)
                if client.error is not None:
                    raise RuntimeError(f'the client failed: {client.error}')
                for topic in TOPICS:
                    live_out.wait_for(f'{topic}: a client subscribed', timeout=60)
                plant_args += ['-p', 'telemetry_readers:=1']    # bldc_live reads from the start
        procs.start(COMMUTATOR + ['--ros-args', '-p', 'hall_count:=6',
                                  '-p', 'speed_setpoint:=167.55'])
        plant = procs.start(PLANT + plant_args)
        out = Output(plant)
        if plant.wait(timeout=600) != 0:
            raise RuntimeError(out.text())
        found = FINISH.search(out.wait_for('finished'))
        assert found is not None
        sim, wall, rtf, stops = (float(v) for v in found.groups())
        frames = 0.0
        if client is not None:
            time.sleep(0.5)
            client.stop.set()
            client.join(5)
            frames = sum(client.frames.values())
    return {'rtf': rtf, 'sim': sim, 'wall': wall, 'stops': stops,
            'frames_per_sim_s': frames / sim if sim else 0.0}


def lockstep(args: argparse.Namespace) -> None:
    runs: dict[str, list[dict[str, float]]] = {case: [] for case in LOCKSTEP_CASES}
    for repeat in range(args.repeats):
        for case in LOCKSTEP_CASES:
            result = lockstep_run(case, args.seconds, live_args(args))
            runs[case].append(result)
            extra = (f', {result["frames_per_sim_s"]:.0f} frames to the client per sim second'
                     if result['frames_per_sim_s'] else '')
            print(f'run {repeat + 1}, {case}: RTF {result["rtf"]:.3f}{extra}', flush=True)
    best = {case: max(r['rtf'] for r in results) for case, results in runs.items()}
    print(f'lock-step, two processes, 6 Halls, {args.seconds:g} s sim per run, best of '
          f'{args.repeats}:')
    for case in LOCKSTEP_CASES:
        each = ', '.join(f'{r["rtf"]:.2f}' for r in runs[case])
        print(f'  {case}: RTF {best[case]:.3f} (runs: {each}); '
              f'{best[case] / best["alone"]:.3f} of the run alone')


def live_args(args: argparse.Namespace) -> list[str]:
    return ['--max-rate', str(args.max_rate), *args.live_args.split()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--part', choices=('realtime', 'lockstep', 'both'), default='both')
    ap.add_argument('--seconds', type=float, default=None,
                    help='sim time per run (default: realtime 10, lockstep 3)')
    ap.add_argument('--repeats', type=int, default=None,
                    help='runs per case (default 5)')
    ap.add_argument('--consumers', type=int, default=200, help='slow consumers (realtime)')
    ap.add_argument('--max-rate', type=float, default=1000.0,
                    help="bldc_live's --max-rate (default 1000, its default)")
    ap.add_argument('--live-args', default='', metavar='ARGS',
                    help="bldc_live's other arguments, e.g. '--max-cpu 10'")
    ap.add_argument('--port', type=int, help=argparse.SUPPRESS)   # the consumers' process
    ap.add_argument('--read-every', type=float, default=1.0, help=argparse.SUPPRESS)
    ap.add_argument('--topics', default=','.join(TOPICS), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.port is not None:
        return consumers_process(args.port, args.consumers, args.read_every,
                                 args.topics.split(','))
    os.environ.setdefault('PYTHONUNBUFFERED', '1')
    # SIGTERM unwinds as Ctrl-C does, so every child is stopped by its PID on the way out
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    from ros_isolation import use_isolated_ros_domain
    use_isolated_ros_domain()
    print(f'{os.cpu_count()} CPUs; load average at the start: {load()}', flush=True)
    for part, seconds, repeats in (('realtime', 10.0, 5), ('lockstep', 3.0, 5)):
        if args.part in (part, 'both'):
            run_args = argparse.Namespace(**{**vars(args), 'seconds': args.seconds or seconds,
                                             'repeats': args.repeats or repeats})
            (realtime if part == 'realtime' else lockstep)(run_args)
    print(f'load average at the end: {load()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
