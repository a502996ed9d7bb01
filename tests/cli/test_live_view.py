"""bldc_live, the Foxglove live view: real processes on an isolated ROS domain, every child
stopped by its PID, and WebSocket clients that speak the Foxglove protocol as the app does.

- a composed lock-step drive and bldc_live on a free port: the client gets serverInfo and the
  advertised channels (ids, topics, `cdr` encodings, `ros2msg` schemas named pkg/msg/Type and
  holding the installed definitions), subscribes, and decodes binary message frames (opcode
  0x01, subscription id uint32 LE, log time uint64 LE, CDR) twice: with the project's codec
  built from the advertised schema alone, and with mcap-ros2-support's decoder, an independent
  one, from the same text; the two agree. The telemetry samples equal, column for column, the
  samples an rclpy subscriber of `telemetry` in this test receives, matched by their sim-time
  stamps, are the ones the decimation rule keeps, and are logged at their sim time;
  joint_states and gates are the drive's own bytes, and /diagnostics arrives with its fields;
- a namespace renames the channels; with no drive it says so;
- a viewer cannot slow the drive: every thread runs at the niceness asked for; 100,000
  invalid client messages give a few lines on stderr that count every one of them; 200
  clients that never read keep bldc_live's memory bounded, and it still stops at once;
- mistakes (bad flags, a port in use, an address it cannot bind) are one line and exit 2;
- the decimation rule, the throttle and the CPU share alone, and the layout file against what
  bldc_live serves.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from node_harness import (  # noqa: E402
    COMPOSED,
    Listener,
    Output,
    Processes,
)

from bldc_commutator_pkg.control.hall_geometry import HallLayout, code_to_sector  # noqa: E402
from bldc_commutator_pkg.interface import wire  # noqa: E402
from bldc_commutator_pkg.interface.cdr import Codec  # noqa: E402
from bldc_commutator_pkg.interface.msgdef import (  # noqa: E402
    INSTALLED,
    Definitions,
    message_definition,
)
from bldc_commutator_pkg.interface.wire import TELEMETRY_COLUMNS  # noqa: E402
from bldc_sim_pkg.cli.live.command import DEFAULT_BACKLOG, DEFAULT_MAX_RATE  # noqa: E402
from bldc_sim_pkg.cli.live.cpu_share import CpuShare  # noqa: E402
from bldc_sim_pkg.cli.live.decimation import Decimator  # noqa: E402
from bldc_sim_pkg.cli.live.throttle import MAX_CHARS, Throttle  # noqa: E402

LIVE = [sys.executable, '-m', 'bldc_sim_pkg.cli.live']
LAYOUT = Path(__file__).resolve().parents[2] / 'docs' / 'foxglove_layout.json'
# foxglove-sdk 0.30 answers foxglove.sdk.v1 (and refuses a client offering only the older
# foxglove.websocket.v1, with HTTP 400); the app offers both.
SUBPROTOCOLS = ['foxglove.websocket.v1', 'foxglove.sdk.v1']
NS = 1_000_000_000
WANTED_SAMPLES = 300
SAMPLE_TYPE = 'bldc_interfaces/msg/TelemetrySample'
TYPES = {'/telemetry': SAMPLE_TYPE, '/joint_states': 'sensor_msgs/msg/JointState',
         '/gates': wire.GATES_TYPE, '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
TOPICS = sorted(TYPES)


def start_live(procs: Processes, *args: str) -> tuple[subprocess.Popen, Output, int]:
    """bldc_live on a free port; (child, its output, the port it serves)."""
    child = procs.start(LIVE + ['--port', '0', *args])
    out = Output(child)
    line = out.wait_for(r'serving ws://127\.0\.0\.1:\d+', timeout=90)
    port = int(line.split('ws://127.0.0.1:')[1].split()[0])
    return child, out, port


def none_left(procs: Processes) -> None:
    assert all(child.poll() is not None for child in procs.children)


class Decoders:
    """A channel's two decoders, both built from its advertised schema alone: the project's
    codec, and mcap-ros2-support's (an independent ros2msg parser and CDR decoder)."""

    def __init__(self, name: str, schema: str) -> None:
        from mcap_ros2._dynamic import generate_dynamic
        self.name = name
        self.codec = Codec(name, Definitions.from_schema(name, schema))
        self.other = generate_dynamic(name, schema)[name]

    def decode(self, payload: bytes) -> Any:
        """The project's record, checked field by field against the other decoder's."""
        record = self.codec.decode(payload)
        same(record, self.other(payload), self.name)
        return record


def same(record: Any, other: Any, where: str) -> None:
    if hasattr(record, '_fields'):
        for name in record._fields:
            same(getattr(record, name), getattr(other, name), f'{where}.{name}')
    elif isinstance(record, tuple | list):
        assert len(record) == len(other), where
        for k, (a, b) in enumerate(zip(record, other, strict=True)):
            same(a, b, f'{where}[{k}]')
    elif isinstance(record, bytes):
        assert list(record) == list(other), where
    elif isinstance(record, float) and record != record:
        assert other != other, where                             # NaN both
    else:
        assert record == other, (where, record, other)


class FoxgloveClient:
    """The protocol as Foxglove speaks it: text frames for control, binary for data."""

    def __init__(self, port: int) -> None:
        from websockets.sync.client import connect
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(connect(
            f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS, open_timeout=30,
            max_size=None))
        self.server_info: dict | None = None
        self.channels: dict[str, dict] = {}
        self.by_subscription: dict[int, str] = {}
        self.frames: dict[str, list[tuple[int, bytes]]] = {}      # (log time, CDR payload)
        self.times: list[int] = []

    def pump(self, timeout: float) -> None:
        """Read what comes within `timeout` seconds (at least one frame if any is there)."""
        end = time.monotonic() + timeout
        while True:
            try:
                frame = self.ws.recv(timeout=max(end - time.monotonic(), 0.0))
            except TimeoutError:
                return
            self.take(frame)
            if time.monotonic() >= end:
                return

    def take(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            op = json.loads(frame)
            if op['op'] == 'serverInfo':
                self.server_info = op
            elif op['op'] == 'advertise':
                for channel in op['channels']:
                    self.channels[channel['topic']] = channel
            return
        if frame[0] == 0x01:                                 # message data
            sub, log_time = struct.unpack_from('<IQ', frame, 1)
            topic = self.by_subscription[sub]
            self.frames.setdefault(topic, []).append((log_time, bytes(frame[13:])))
        elif frame[0] == 0x02:                               # time
            self.times.append(struct.unpack_from('<Q', frame, 1)[0])

    def wait_for_channels(self, topics: set[str], timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while not topics <= set(self.channels) and time.monotonic() < end:
            self.pump(0.2)
        assert topics <= set(self.channels), (topics, self.channels.keys())

    def decoders(self, topic: str) -> Decoders:
        channel = self.channels[topic]
        return Decoders(channel['schemaName'], channel['schema'])

    def subscribe(self, topics: list[str]) -> None:
        subs = []
        for topic in topics:
            sub_id = 100 + len(self.by_subscription)
            self.by_subscription[sub_id] = topic
            subs.append({'id': sub_id, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def close(self) -> None:
        self._stack.close()


class SlowConsumers:
    """`count` WebSocket clients in one asyncio thread, each subscribing `topics` (every
    channel by default) and then reading one frame every `read_every` seconds (0: as fast as
    they come), or never (None): a reader that stops reading lets its socket fill, and the
    server's queue for it."""

    def __init__(self, port: int, count: int, read_every: float | None = None,
                 topics: Sequence[str] = TOPICS) -> None:
        self.port, self.count, self.read_every = port, count, read_every
        self.topics = list(topics)
        self.subscribed = self.closed = self.frames = 0
        self.errors: list[str] = []
        self.ready = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._task: asyncio.Future | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self, timeout: float = 120.0) -> SlowConsumers:
        self._thread.start()
        assert self.ready.wait(timeout), (self.subscribed, self.errors[:3])
        assert not self.errors, self.errors[:3]
        return self

    def _run(self) -> None:
        with contextlib.suppress(asyncio.CancelledError):
            self._loop.run_until_complete(self._main())

    async def _main(self) -> None:
        self._task = asyncio.current_task()
        await asyncio.gather(*(self._one() for _ in range(self.count)))

    async def _one(self) -> None:
        from websockets.asyncio.client import connect
        try:
            async with connect(f'ws://127.0.0.1:{self.port}', subprotocols=SUBPROTOCOLS,
                               max_size=None, max_queue=4, ping_interval=None,
                               open_timeout=120, close_timeout=1) as ws:
                channels: dict[str, int] = {}
                while len(channels) < len(TYPES):
                    frame = await ws.recv()
                    if isinstance(frame, str):
                        for channel in json.loads(frame).get('channels', []):
                            channels[channel['topic']] = channel['id']
                await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                    {'id': k, 'channelId': channels[topic]}
                    for k, topic in enumerate(self.topics)]}))
                self.subscribed += 1
                if self.subscribed == self.count:
                    self.ready.set()
                if self.read_every is None:
                    await asyncio.Event().wait()           # until cancelled
                while True:
                    await ws.recv()
                    self.frames += 1
                    if self.read_every:
                        await asyncio.sleep(self.read_every)
        except Exception as exc:                        # the server closed it, or never let in
            self.errors.append(f'{type(exc).__name__}: {exc}')
            self.ready.set()
        finally:
            self.closed += 1

    def close(self) -> None:
        """Every client closed (cancelled, each then closing its connection)."""
        if self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
        self._thread.join(60)


def kept_by_rule(table: np.ndarray, max_rate: float) -> set[int]:
    """The stamps [ns] the decimation keeps from a contiguous run of samples (the first row
    has no predecessor here, so it is left out): a new 1/max_rate bucket, or a Hall edge."""
    period = round(NS / max_rate)
    t_at, code_at = TELEMETRY_COLUMNS.index('t'), TELEMETRY_COLUMNS.index('hall_code')
    stamps = [round(t * NS) for t in table[:, t_at]]
    codes = table[:, code_at]
    return {stamps[i] for i in range(1, len(stamps))
            if stamps[i] // period != stamps[i - 1] // period or codes[i] != codes[i - 1]}


def stamp_ns(header: Any) -> int:
    return header.stamp.sec * NS + header.stamp.nanosec


def test_live_view_serves_the_drive_messages_as_they_are(ros):
    from sensor_msgs.msg import JointState

    from bldc_interfaces.msg import GateCommand, Telemetry
    listener = Listener('live_view_test')
    batches: list[np.ndarray] = []                  # raw, decoded here: it keeps up
    raw: dict[str, set[bytes]] = {'/gates': set(), '/joint_states': set()}

    def keep(data: bytes) -> None:
        batches.append(wire.decode_telemetry(data)[1].copy())
    with listener._lock:
        listener.node.create_subscription(Telemetry, 'telemetry', keep, 100, raw=True)
        for topic, msg_type in (('/gates', GateCommand), ('/joint_states', JointState)):
            listener.node.create_subscription(msg_type, topic,
                                              lambda data, box=raw[topic]: box.add(data),
                                              1000, raw=True)
    with Processes() as procs:
        drive = procs.start(COMPOSED + ['--ros-args', '-p', 'duration:=0.0',
                                        '-p', 'speed_setpoint:=150.0'])
        drive_out = Output(drive)
        live, live_out, port = start_live(procs)
        client = FoxgloveClient(port)
        try:
            client.wait_for_channels(set(TOPICS))
            assert client.ws.subprotocol in SUBPROTOCOLS
            assert client.server_info is not None and 'time' in client.server_info[
                'capabilities']
            for topic, msgtype in TYPES.items():
                channel = client.channels[topic]
                assert channel['encoding'] == 'cdr', channel
                assert channel['schemaEncoding'] == 'ros2msg', channel
                assert channel['schemaName'] == msgtype, channel
                assert channel['schema'] == message_definition(msgtype), topic
            # the test's subscriber first, so it holds every sample bldc_live can serve
            listener.wait(lambda: bool(batches), timeout=120, what='telemetry in the test')
            client.subscribe(TOPICS)
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not (
                    len(client.frames.get('/telemetry', [])) >= WANTED_SAMPLES
                    and all(client.frames.get(t) for t in TOPICS)):
                client.pump(0.5)
                assert drive.poll() is None, drive_out.text()
            client.pump(0.5)
        finally:
            client.close()
        assert Processes.stop(live) == 0, live_out.text()
        decoders = {topic: client.decoders(topic) for topic in TOPICS}
        samples = [(log_time, decoders['/telemetry'].decode(payload))
                   for log_time, payload in client.frames['/telemetry']]
        served_last = max(log_time for log_time, _ in samples)
        listener.wait(lambda: bool(batches) and batches[-1][-1, 0] * NS >= served_last,
                      timeout=120, what="the test's subscriber to reach what was served")
        received = list(batches)
        listener.close()
    none_left(procs)
    plant = np.vstack(received)
    assert 'stopped; sent: /telemetry' in live_out.text(), live_out.text()
    for topic in TOPICS:
        assert client.frames.get(topic), (topic, live_out.text())

    # telemetry: every sample served is the plant's sample with that stamp, column for column
    assert len(samples) >= WANTED_SAMPLES
    t_at = TELEMETRY_COLUMNS.index('t')
    by_stamp = {round(row[t_at] * NS): row for row in plant}
    first, last = min(by_stamp), max(by_stamp)
    assert len(by_stamp) == len(plant)
    sectors = code_to_sector(HallLayout(), 6)                 # the composed drive: 6 Halls
    step = np.diff(plant[:, t_at])
    gaps = bool((step > 1.5 * np.median(step)).any())    # batches the test's reader lost
    matched = 0
    for log_time, sample in samples:
        ns = stamp_ns(sample.header)
        assert log_time == ns == round(sample.t * NS)       # logged at its sim time
        assert sample.header.frame_id == 'telemetry'
        row = by_stamp.get(ns)
        if row is None:
            assert not first < ns <= last or gaps, ns   # a sample the plant never sent
            continue                              # outside what the test's subscriber holds
        for i, name in enumerate(TELEMETRY_COLUMNS):
            assert getattr(sample, name) == row[i], (name, ns, getattr(sample, name), row[i])
        assert sample.sector == sectors.get(sample.hall_code, -1)
        matched += 1
    assert matched >= WANTED_SAMPLES // 2, (matched, len(samples), first, last)

    # decimated by the rule: a new 1 ms bucket of sim time, or a Hall edge (where bldc_live
    # lost a batch, best effort, the first sample of the next one starts afresh)
    kept = kept_by_rule(plant, DEFAULT_MAX_RATE)
    batch_starts = {round(batch[0, t_at] * NS) for batch in received}
    served = {log_time for log_time, _ in samples if log_time in by_stamp} - {first}
    assert served <= kept | batch_starts, sorted(served - kept - batch_starts)[:5]
    since = min(served)
    assert len(served) < 0.25 * sum(1 for ns in by_stamp if ns >= since)

    # joint_states and gates: the drive's own bytes (those the test's reader got too: it
    # cannot keep up with every reply of a composed lock-step drive), logged at their stamps,
    # decimated
    for topic in ('/joint_states', '/gates'):
        frames = client.frames[topic]
        assert any(payload in raw[topic] for _, payload in frames), topic
        stamps = []
        for log_time, payload in frames:
            message = decoders[topic].decode(payload)
            if topic == '/gates':
                assert message.reply and all(0.0 <= d <= 1.0 for d in message.duties)
            else:
                assert list(message.name) == ['rotor'] and len(message.velocity) == 1
            assert log_time == stamp_ns(message.header)
            stamps.append(log_time)
        buckets = [ns // round(NS / DEFAULT_MAX_RATE) for ns in stamps]
        assert len(set(buckets)) == len(buckets), topic         # at most one per 1 ms
    statuses = [decoders['/diagnostics'].decode(payload).status
                for _, payload in client.frames['/diagnostics']]
    names = {s.name for status in statuses for s in status}
    assert any(n.endswith(': plant') or n.endswith(': commutator') for n in names), names
    assert all(kv.key for status in statuses for s in status for kv in s.values)
    assert client.times and max(client.times) <= last + NS      # the server's clock: sim time


def test_namespace_renames_the_channels_and_no_drive_is_said(ros):
    with Processes() as procs:
        live, out, port = start_live(procs, '--ros-args', '-r', '__ns:=/left_wheel')
        client = FoxgloveClient(port)
        try:
            client.wait_for_channels({'/left_wheel/telemetry', '/left_wheel/joint_states',
                                      '/left_wheel/gates', '/diagnostics'})
            client.subscribe(['/left_wheel/telemetry'])
            out.wait_for(r'nothing on /left_wheel/telemetry yet .*is a drive running\?',
                         timeout=60)
        finally:
            client.close()
        assert Processes.stop(live) == 0, out.text()
    none_left(procs)
    assert 'Traceback' not in out.text()


# -- a viewer cannot slow the drive ------------------------------------------------------------
def test_every_thread_runs_idle_at_the_niceness_asked_for(ros):
    with Processes() as procs:
        live, out, port = start_live(procs, '--nice', '13')
        client = FoxgloveClient(port)                    # the server's threads are running
        try:
            client.wait_for_channels(set(TOPICS))
            tasks = list(Path(f'/proc/{live.pid}/task').iterdir())
            stats = [Path(task, 'stat').read_text().rsplit(')', 1)[1].split() for task in tasks]
            nice = {int(fields[16]) for fields in stats}
            policies = {int(fields[38]) for fields in stats}
            group = Path(f'/proc/{live.pid}/autogroup')     # where the kernel groups sessions
            group_nice = int(group.read_text().split()[-1]) if group.exists() else 13
        finally:
            client.close()
        assert Processes.stop(live) == 0, out.text()
    none_left(procs)
    assert len(tasks) > 3 and nice == {13}, (len(tasks), nice)
    assert policies == {os.SCHED_IDLE}, policies
    assert group_nice == 13                  # it leads its session (Processes gives it one)


def test_a_flood_of_bad_client_messages_is_a_few_lines_that_count_them(ros):
    """100,000 invalid messages from a client (three kinds: not JSON, an unknown op, an
    unknown binary opcode), as fast as the server answers them (each one gets a status back;
    the client keeps at most WINDOW unanswered, fewer than the server's queue for it, which
    would otherwise disconnect it). Said on stderr in a few lines: every one of them counted."""
    from websockets.sync.client import connect
    flood, window = 100_000, DEFAULT_BACKLOG // 2
    bad = ('not json', json.dumps({'op': 'nonsense'}), b'\xff\x00')
    with Processes() as procs:
        live, out, port = start_live(procs)
        answered = 0
        closed: list[str] = []
        lock = threading.Condition()
        with connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS, max_size=None,
                     max_queue=None, open_timeout=30) as ws:
            def read() -> None:
                nonlocal answered
                try:
                    for frame in ws:
                        if isinstance(frame, str) and json.loads(frame)['op'] == 'status':
                            with lock:
                                answered += 1
                                lock.notify()
                except Exception as exc:
                    with lock:
                        closed.append(repr(exc))
                        lock.notify()
            reader = threading.Thread(target=read, daemon=True)
            reader.start()
            for k in range(flood):
                with lock:
                    while k - answered >= window and not closed:
                        lock.wait(1.0)
                assert not closed, (k, closed)
                ws.send(bad[k % 3])
            with lock:
                while answered < flood and not closed:
                    lock.wait(1.0)
            assert answered == flood and not closed, (answered, closed)
        assert Processes.stop(live) == 0
        text = out.text()
    none_left(procs)
    said = [line for line in text.splitlines() if 'Invalid message from' in line]
    counted = sum(int(m.group(1)) if (m := re.search(r'server: (\d+) more like it', line))
                  else 1 for line in said)
    assert counted == flood, (counted, said[:5])
    assert len(text.encode()) < 40_000, len(text.encode())       # one line a message: 9 MB
    assert all(len(line) < MAX_CHARS + 40 for line in said)


def test_clients_that_never_read_keep_its_memory_bounded(ros):
    """A composed lock-step drive (thousands of messages per second) served to 200 clients
    that never read, and to one that reads: bldc_live keeps at most --backlog messages for
    each (the SDK's default, 1024, made 200 such clients cost 238 MB); its memory stops
    growing once their queues are full, and it still stops on SIGINT."""
    clients, backlog = 200, 64
    with Processes() as procs:
        drive = procs.start(COMPOSED + ['--ros-args', '-p', 'duration:=0.0'])
        drive_out = Output(drive)
        live, live_out, port = start_live(procs, '--backlog', str(backlog))
        before = rss_kb(live.pid)
        consumers = SlowConsumers(port, clients).start()
        reader = FoxgloveClient(port)
        try:
            reader.wait_for_channels(set(TOPICS))
            reader.subscribe(TOPICS)
            sizes = []
            for wanted in (2_000, 4_000, 6_000):   # every silent client offered all of them
                while sum(map(len, reader.frames.values())) < wanted:
                    reader.pump(0.5)
                    assert drive.poll() is None, drive_out.text()
                    assert live.poll() is None, live_out.text()
                sizes.append(rss_kb(live.pid))
            peak = peak_rss_kb(live.pid)
        finally:
            reader.close()
        assert Processes.stop(live) == 0, live_out.text()     # with 200 sockets still full
        consumers.close()
    none_left(procs)
    assert consumers.subscribed == clients, consumers.errors[:3]
    # per client about 220 kB here: its queue (64 messages of 0.1-2 kB) and its connection's
    # buffers; the SDK's default queue (1024 messages) made it about 410 kB
    assert peak - before < clients * 320, (before, sizes, peak)
    assert sizes[-1] - sizes[0] < 32 * 1024, (before, sizes, peak)


def rss_kb(pid: int) -> int:
    return status_kb(pid, 'VmRSS')


def peak_rss_kb(pid: int) -> int:
    return status_kb(pid, 'VmHWM')


def status_kb(pid: int, key: str) -> int:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith(f'{key}:'):
            return int(line.split()[1])
    raise KeyError(key)


# -- mistakes ---------------------------------------------------------------------------------
@pytest.mark.parametrize('args', [
    ['--port', 'x'], ['--port', '70000'], ['--max-rate', '0'], ['--max-rate', 'nan'],
    ['--max-rate', '1e9'], ['--host', ''], ['--bogus'], ['--ros-args', '--bogus'],
    ['--backlog', '0'], ['--backlog', '1.5'], ['--max-cpu', '0'], ['--max-cpu', 'inf'],
    ['--nice', '20'], ['--nice', '-1'],
])
def test_bad_input_is_one_line_and_exit_2(args):
    with Processes() as procs:
        child = procs.start(LIVE + ['--port', '0', *args] if args[0] != '--port'
                            else LIVE + args)
        out = Output(child)
        assert child.wait(timeout=60) == 2, out.text()
    none_left(procs)
    lines = [line for line in out.text().splitlines() if not line.startswith('[ERROR]')]
    assert len(lines) == 1 and lines[0].startswith('bldc_live: error:'), out.text()


def test_a_port_in_use_is_one_line_and_exit_2():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with Processes() as procs:
            child = procs.start(LIVE + ['--port', str(port)])
            out = Output(child)
            assert child.wait(timeout=60) == 2, out.text()
    text = out.text()
    assert len(text.splitlines()) == 1 and 'in use' in text and str(port) in text, text


def test_another_address_is_warned_about():
    # 192.0.2.1 (TEST-NET-1) is no address of this machine: the warning, then the bind fails
    with Processes() as procs:
        child = procs.start(LIVE + ['--host', '192.0.2.1', '--port', '0'])
        out = Output(child)
        assert child.wait(timeout=60) == 2, out.text()
    lines = out.text().splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith('bldc_live: warning: serving on 192.0.2.1, not this machine')
    assert lines[1].startswith('bldc_live: error: cannot serve on 192.0.2.1:0')


def test_help():
    with Processes() as procs:
        child = procs.start(LIVE + ['--help'])
        out = Output(child)
        assert child.wait(timeout=60) == 0
    assert 'usage: bldc_live' in out.text() and '--max-rate HZ' in out.text()


# -- without processes ------------------------------------------------------------------------
def test_decimator_keeps_a_grid_of_sim_time_and_every_edge():
    dec = Decimator(1000.0)                          # 1 ms buckets
    stamps = np.arange(0, 10_000_000, 50_000, dtype=np.int64)   # 10 ms at 20 kHz
    codes = np.zeros(stamps.size, dtype=np.int64)
    codes[33:] = 5                                   # an edge at 1.65 ms
    first, second = dec.keep(stamps[:100], codes[:100]), dec.keep(stamps[100:], codes[100:])
    kept = stamps[np.concatenate([first, second])]
    assert sorted(kept.tolist()) == sorted({*range(0, 10_000_000, 1_000_000), 1_650_000})
    assert not dec.keep(stamps[-1:] + 10_000, codes[-1:]).any()   # same bucket and code
    dec.reset()                                      # a new run: sim time from 0 again
    assert dec.keep(stamps[:1], codes[:1]).tolist() == [True]
    assert Decimator(1e6).keep(stamps).all()         # a grid finer than the samples: all
    one = Decimator(200.0)                           # single messages: joint_states, gates
    assert [one.keep_one(ns) for ns in (0, 4_999_999, 5_000_000, 5_000_001)] == [
        True, False, True, False]


def test_throttle_says_the_first_of_a_kind_then_a_count_per_period():
    now = [0.0]
    said: list[str] = []
    throttle = Throttle(said.append, 1.0, clock=lambda: now[0])
    for k in range(1000):
        now[0] = k * 0.0025                          # 400 a second for 2.5 s
        throttle.report('bad', f'bad message {k}')
    throttle.report('other kind', 'x' * 10_000)
    throttle.flush(everything=True)
    assert said[0] == 'bad message 0'
    counts = [int(line.split()[0]) for line in said if 'more like it' in line]
    assert sum(counts) == 999 and len(counts) == 3, said        # one line a second
    assert said[-1].endswith('bad message 999')
    assert any(line.startswith('xxx') and len(line) == MAX_CHARS for line in said)
    flood = Throttle(said.append, clock=lambda: now[0])
    said.clear()
    for k in range(100):                             # kinds from the network: bounded
        flood.report(f'kind {k}', 'text')
    flood.flush(everything=True)
    assert len(said) == 18 and said[-1].startswith('83 other reports'), said


def test_cpu_share_refuses_work_past_its_share_until_the_wall_clock_catches_up():
    wall, cpu = [0.0], [0.0]
    share = CpuShare(0.25, burst_s=0.2, clock=lambda: wall[0], cpu=lambda: cpu[0])
    assert not share.over()
    cpu[0] = 0.05                                    # its whole burst at once
    assert not share.over() and share.wait_s() == 0.0
    cpu[0] = 0.15                                    # 0.1 s of CPU over it
    assert share.over() and share.wait_s() == pytest.approx(0.4)
    wall[0] = 0.4                                    # a quarter of 0.4 s earned back
    assert not share.over()
    wall[0] = 10.0                                   # idle: the credit is capped at the burst
    assert not share.over() and share.credit == pytest.approx(0.05)


def test_the_layout_shows_what_bldc_live_serves():
    layout = json.loads(LAYOUT.read_text())
    config = layout['configById']
    assert isinstance(layout['layout'], str) and layout['layout'] in config

    def panels(node) -> list[str]:
        if isinstance(node, str):
            return [node]
        return panels(node['first']) + panels(node['second'])
    tabs = config[layout['layout']]['tabs']
    shown = [p for tab in tabs for p in panels(tab['layout'])]
    assert set(shown) == set(config) - {layout['layout']}, 'every panel shown, once'
    fields = {topic: {f.name for f in INSTALLED(TYPES[topic]).fields}
              for topic in ('/telemetry', '/joint_states')}
    assert set(TELEMETRY_COLUMNS) | {'sector'} <= fields['/telemetry']
    live_panels = panels(tabs[0]['layout'])
    for panel in live_panels:
        for path in config[panel]['paths']:
            topic, field = path['value'].split('.', 1)
            assert field.split('[')[0] in fields[topic], path
    script = next(iter(layout['userNodes'].values()))['sourceCode']
    assert 'export const inputs = ["/telemetry"];' in script
    fields_line = next(line for line in script.splitlines() if line.startswith('const FIELDS'))
    used = json.loads(fields_line.split('=', 1)[1].split(' as const')[0])
    assert set(used) <= set(TELEMETRY_COLUMNS)
    for panel in set(shown) - set(live_panels):
        assert all(p['value'].startswith('/studio_script/bldc_samples.h')
                   for p in config[panel]['paths'])
