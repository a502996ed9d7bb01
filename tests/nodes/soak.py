"""The soak run shared by tests/benchmarks/bench_soak.py and tests/nodes/test_soak.py.

A run: the commutator (`python -m bldc_commutator_pkg.node.commutator_node`, set-point the
rated speed), a recorder (`python -m bldc_sim_pkg.cli.record -a -o DIR --use-sim-time`) and
the plant (`python -m bldc_sim_pkg.nodes.plant_node`, the default motor at its rated load,
`-p duration:=S -p telemetry_readers:=1 -p hall_readers:=2`, so it starts once the recorder
reads its stops and its telemetry), in lock-step or in real time (`-p mode:=realtime`). This
process sends a scripted mix of commands while the run goes on, each when the plant's sim
time (its /clock) passes the command's time: speed set-points on `speed_command`, load
torques on `load_torque`, and the commutator's `~/enable` (off for a while, then on again),
and samples each process's resident memory (/proc/PID/status VmRSS) every few seconds.

What a run is judged by (`Soak.misses`):
- memory: each process's RSS at the end against its RSS after warm-up (the first sample at
  10 % of the run's sim time);
- messages: the recorder's loss counts (metadata custom_data), the commutator's
  `missed_stops` and `bad_messages` on its last diagnostics, the plant's `resends` (a stop
  sent again after `resend_period` without a reply: a timeout, reported, not a loss), and
  every telemetry sample in the bag;
- the bag: `bldc_bag check DIR`;
- the figures: the run is split into segments at the commands' effective sim times, and for
  each segment the mean speed and mean torque of its second half (after settling) in the bag's
  telemetry are compared with an in-process closed loop (LockstepPlant + CommutatorSide through
  run_in_process, the commutator as its node runs it: CommutatorDrive) that applies the same
  commands at the same stops.

When a command took effect over DDS is not set by sim time (it lands when its callback runs,
between two stops), so it is read from the bag, each at the stop where it landed:
- a set-point: the commutator applies it at a stop it answers (or, after the last prediction
  it had sent, before the next one), republishes `commutator_description` with it and then
  publishes the reply: the stop answered by the first reply published after the description
  (publish times: one host clock);
- gates off and on (`~/enable`): the same, after the diagnostics the commutator publishes as it
  answers the call (the last of its diagnostics before the response came); in lock-step a
  gates-off stop is checked to be the first with an all-off reply;
- a load: the plant applies it on arrival, between stops, and says nothing, so from the
  telemetry: over each sample interval J (w1 - w0) / h = (T0 + T1) / 2 - B (w0 + w1) / 2 - TL
  gives the load TL the samples imply (within 2e-3 N*m), which steps within the interval
  holding the stop where the plant applied it: the stop it waited at nearest the step (real
  time: the step's own time; the plant applies it between two pacing steps).
The in-process run applies each command at the first stop the plant waits at from
LANDING_TOLERANCE before that stop, so where every command was found at its stop the
in-process run is the lock-step run bit for bit (each window's samples are compared by a
checksum of their bits), and where one was not (a stop or reply near it lost by the recorder),
the two differ from there by where it landed: a settled segment's means by about 1e-5 or less
(a set-point step landing 2 ms later moves them by under 1e-4).

The plant's diagnostics are remapped to their own topic, `/bldc_plant/diagnostics`: the
recorder counts loss from the publication sequence numbers, which are per publisher and
unnamed in rclpy's message info, so on /diagnostics, shared by the two nodes, it counts the
interleaving of their numbers as loss (a 6 s run: 'received 23, lost 10', each node's numbers
without a gap) and `bldc_bag check` then fails a sound bag. With one publisher per topic the
counts are exact. The commutator's diagnostics stay on /diagnostics (bag_source.last_statuses).

The plant's watchdog is WATCHDOG_S instead of 2 s: on this 2-core machine, loaded by other
work, a reply was once held back for over 2 s, which ended the run at a fault.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import time
from array import array
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from node_harness import COMMUTATOR, PLANT, PY, Listener, Output, Processes  # noqa: E402

RECORD = [PY, '-m', 'bldc_sim_pkg.cli.record']
BAG = [PY, '-m', 'bldc_sim_pkg.cli.bag']
START_SPEED = 167.55          # rad/s: the rated speed, the commutator's set-point at start-up
START_LOAD = 2.0              # N*m: the default motor's rated load, the plant's at start-up
PLANT_DIAGNOSTICS = '/bldc_plant/diagnostics'
PROCESSES = ('plant', 'commutator', 'recorder')
WARM_UP = 0.1                 # of the run's sim time: the RSS baseline is the first sample after
# N*m: 5 % of the rated torque, the least torque a segment's difference is taken relative to (an
# unloaded segment's mean torque is the friction alone, 0.015 N*m at 150 rad/s: relative to it,
# a difference would say little about the run).
TORQUE_FLOOR = 0.1
EDGE_ROW_BYTES = 5 * 8        # a Plant.hall_edges row: t, sensor, level, code, theta_e (float64)
LOSS_PROBLEM = 'lost while recording'      # in bldc_sim_pkg.bag's check problem of a lossy bag
# s of wall time: the plant's watchdog (2 s by default). A host loaded by other work was seen
# to hold a reply back for over 2 s; a dead commutator still ends the run.
WATCHDOG_S = 30.0
LOAD_SEARCH = 1.0             # s of sim time after a load is sent within which its step is sought
# s: a command is applied in process at the first stop the plant waits at from this long
# before its effective time (the same stop where the two runs are the same; where they are
# not, the stop a few ns or us away).
LANDING_TOLERANCE = 20e-6
# The script's set-points and loads, in turn (consecutive set-points differ, so each one
# changes the commutator's description; each set-point held under each load is within the
# drive's reach: the duty stays below 1).
SPEEDS = (130.0, 150.0, 110.0, 160.0, 140.0, 120.0, 155.0)
LOADS = (1.0, 2.0, 0.5, 1.5, 2.2, 1.2)


# -- the script ---------------------------------------------------------------------------
@dataclass
class Command:
    at: float                     # s of sim time: sent once the plant's /clock passes it
    kind: str                     # 'speed' [rad/s], 'load' [N*m], 'enable' (1.0 on, 0.0 off)
    value: float
    sent_sim: float = math.nan    # s: the plant's last /clock when it was sent
    sent_ns: int = 0              # time.time_ns() when it was published / the service called
    answered_ns: int = 0          # enable: when the service's response came
    answer: str = ''
    effective_ns: int | None = None   # sim ns at which it took effect in the run (the bag's)
    found_by: str = ''
    applied_ns: int | None = None     # the stop at which the in-process run applied it

    @property
    def effective(self) -> float:
        return math.nan if self.effective_ns is None else self.effective_ns / 1e9

    def label(self) -> str:
        if self.kind == 'speed':
            return f'set-point {self.value:g} rad/s'
        if self.kind == 'load':
            return f'load {self.value:g} N*m'
        return 'gates on' if self.value else 'gates off'


def make_script(seconds: float, segment: float, coast: float) -> list[Command]:
    """Commands for a run of `seconds` of sim time: a load, a set-point, another load, another
    set-point, the load off, the gates off for `coast` seconds (the rotor coasts) and on
    again, each held for `segment` seconds, over again; none later than `segment` before the
    end. A set-point is changed only under load (unloaded, a lower one would take seconds of
    coasting to reach), and the gates go off only unloaded (the load is signed: under load the
    rotor would stop and turn backwards)."""
    commands: list[Command] = []
    t, k = segment, 0
    while True:
        cycle = [('load', LOADS[(2 * k) % len(LOADS)], segment),
                 ('speed', SPEEDS[(2 * k) % len(SPEEDS)], segment),
                 ('load', LOADS[(2 * k + 1) % len(LOADS)], segment),
                 ('speed', SPEEDS[(2 * k + 1) % len(SPEEDS)], segment),
                 ('load', 0.0, segment), ('enable', 0.0, coast), ('enable', 1.0, segment)]
        for kind, value, hold in cycle:
            if t > seconds - segment + 1e-9:
                if commands and commands[-1].kind == 'enable' and not commands[-1].value:
                    commands.pop()            # never end with the gates off
                return commands
            commands.append(Command(round(t, 9), kind, value))
            t += hold
        k += 1


# -- a run ----------------------------------------------------------------------------------
def rss_kib(pid: int) -> int | None:
    """VmRSS of a process [KiB], None once it is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


@dataclass
class Sample:
    wall: float                   # s since the plant started
    sim: float                    # s: the plant's last /clock
    rss: dict[str, int | None]    # KiB by process
    load: float = math.nan        # the 1-minute load average


@dataclass
class DriveRun:
    mode: str
    seconds: float
    bag: Path
    commands: list[Command]
    samples: list[Sample] = field(default_factory=list)
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    died: list[str] = field(default_factory=list)     # ended before they were stopped
    wall: float = math.nan                             # s from the plant's start to its end
    finish_line: str = ''
    output: dict[str, str] = field(default_factory=dict)

    def rss(self) -> dict[str, tuple[int | None, int | None]]:
        """(RSS after warm-up, RSS at the end) [KiB] by process."""
        out: dict[str, tuple[int | None, int | None]] = {}
        warm = [s for s in self.samples if s.sim >= WARM_UP * self.seconds]
        for name in PROCESSES:
            values = [s.rss.get(name) for s in warm]
            known = [v for v in values if v is not None]
            out[name] = (known[0], known[-1]) if known else (None, None)
        return out


class SoakNode:
    """This process on the drive's domain: the plant's sim time from /clock, the command
    publishers and the enable client."""

    def __init__(self) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64
        from std_srvs.srv import SetBool
        self.listener = Listener('bldc_soak')
        node = self.listener.node
        self.sim_ns = 0
        self._float64, self._set_bool = Float64, SetBool
        node.create_subscription(Clock, '/clock', self._on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.speed = node.create_publisher(Float64, 'speed_command', 10)
        self.load = node.create_publisher(Float64, 'load_torque', 10)
        self.enable = node.create_client(SetBool, 'bldc_commutator/enable')

    def _on_clock(self, msg: Any) -> None:
        self.sim_ns = msg.clock.sec * 10**9 + msg.clock.nanosec

    @property
    def sim(self) -> float:
        return self.sim_ns / 1e9

    def ready(self) -> bool:
        return (self.speed.get_subscription_count() > 0
                and self.load.get_subscription_count() > 0 and self.enable.service_is_ready())

    def send(self, command: Command) -> None:
        command.sent_sim = self.sim
        command.sent_ns = time.time_ns()
        if command.kind == 'speed':
            self.speed.publish(self._float64(data=float(command.value)))
        elif command.kind == 'load':
            self.load.publish(self._float64(data=float(command.value)))
        else:
            future = self.enable.call_async(self._set_bool.Request(data=bool(command.value)))

            def answered(done: Any, command: Command = command) -> None:
                command.answered_ns = time.time_ns()
                result = done.result()
                command.answer = result.message if result is not None else 'no response'
            future.add_done_callback(answered)

    def close(self) -> None:
        self.listener.close()


def run_drive(ros: SoakNode, mode: str, seconds: float, commands: list[Command], bag: Path, *,
              sample_every: float = 2.0, log: Callable[[str], None] | None = None) -> DriveRun:
    """One run of `seconds` of sim time in `mode` (lockstep or realtime), recorded into `bag`,
    with the commands sent on the way; every child stopped by its PID at the end."""
    say = log or (lambda text: None)
    run = DriveRun(mode, seconds, bag, commands)
    ros.sim_ns = 0
    with Processes() as procs:
        children = {
            'commutator': procs.start(COMMUTATOR + ['--ros-args', '-p',
                                                    f'speed_setpoint:={START_SPEED}']),
            'recorder': procs.start(RECORD + ['-a', '-o', str(bag), '--use-sim-time'])}
        outs = {name: Output(child) for name, child in children.items()}
        for topic in ('/gates', '/commutator_description', '/diagnostics'):
            outs['recorder'].wait_for(f'subscribed to {re.escape(topic)} ', timeout=120)
        plant_args = ['--ros-args', '-p', f'duration:={seconds}', '-p', 'telemetry_readers:=1',
                      '-p', 'hall_readers:=2', '-p', f'watchdog_timeout:={WATCHDOG_S}',
                      '-r', f'/diagnostics:={PLANT_DIAGNOSTICS}']
        if mode == 'realtime':
            plant_args += ['-p', 'mode:=realtime']
        plant = children['plant'] = procs.start(PLANT + plant_args)
        outs['plant'] = Output(plant)
        outs['plant'].wait_for(f'{mode} run', timeout=180)
        start = time.monotonic()
        say(f'{mode}: {seconds:g} s sim, {len(commands)} commands')
        ros.listener.wait(ros.ready, timeout=60, what='the command topics and the service')
        pending = list(commands)
        next_sample, sampled_end, next_report = start, False, start + 60.0
        limit = start + 10.0 * seconds + 120.0
        while plant.poll() is None:
            now = time.monotonic()
            sim = ros.sim
            while pending and sim >= pending[0].at:
                ros.send(pending.pop(0))
            if now >= next_sample or (sim >= seconds and not sampled_end):
                sampled_end = sim >= seconds
                run.samples.append(Sample(now - start, sim, {
                    name: rss_kib(child.pid) for name, child in children.items()},
                    os.getloadavg()[0]))
                next_sample = now + sample_every
            for name in ('commutator', 'recorder'):
                if children[name].poll() is not None and name not in run.died:
                    run.died.append(name)
            faults = [line for line in outs['plant'].lines if '[ERROR]' in line]
            if faults:
                run.died.append(f'plant at a fault ({faults[0].split("]: ", 1)[-1]})')
                break
            if now >= next_report:
                say(f'  {mode}: {sim:.1f} s sim after {now - start:.0f} s')
                next_report = now + 60.0
            if now > limit:
                run.died.append('plant (no end within the time limit)')
                break
            time.sleep(0.002)
        run.wall = time.monotonic() - start
        ros.listener.wait(lambda: all(c.answered_ns for c in commands
                                      if c.kind == 'enable' and c.sent_ns),
                          timeout=30, what='the enable responses')
        run.exit_codes['plant'] = Processes.stop(plant)
        for name in ('commutator', 'recorder'):       # the recorder last: it sees the ends
            if children[name].poll() is not None and name not in run.died:
                run.died.append(name)
            run.exit_codes[name] = Processes.stop(children[name], grace=10.0)
    run.output = {name: out.text() for name, out in outs.items()}
    finished = [line for line in run.output['plant'].splitlines() if 'finished:' in line]
    run.finish_line = finished[-1].split('] ', 2)[-1] if finished else ''
    unsent = [c for c in commands if not c.sent_ns]
    if unsent:
        run.died.append(f'{len(unsent)} commands never sent (the run ended first)')
    return run


# -- the bag --------------------------------------------------------------------------------
class WindowMeans:
    """Means of speed and torque over windows [start, end) of sim time, fed in blocks."""

    def __init__(self, windows: list[tuple[float, float]]) -> None:
        self.starts = np.array([w[0] for w in windows])
        self.ends = np.array([w[1] for w in windows])
        n = len(windows)
        self.count = np.zeros(n)
        self.speed = np.zeros(n)
        self.torque = np.zeros(n)
        # The XOR of every sample's bits (t, speed, torque): the same for the same samples in
        # any order, so two runs' windows are told identical to the last bit by it (their sums
        # are not: the samples come in blocks of other sizes, and a sum's rounding depends on
        # its order).
        self.bits = np.zeros(n, dtype=np.uint64)

    def add(self, t: np.ndarray, speed: np.ndarray, torque: np.ndarray) -> None:
        if not len(t) or not len(self.starts):
            return
        index = np.searchsorted(self.starts, t, side='right') - 1
        inside = index >= 0
        inside[inside] &= t[inside] < self.ends[index[inside]]
        if not inside.any():
            return
        index = index[inside]
        n = len(self.starts)
        self.count += np.bincount(index, minlength=n)
        self.speed += np.bincount(index, weights=speed[inside], minlength=n)
        self.torque += np.bincount(index, weights=torque[inside], minlength=n)
        bits = (np.ascontiguousarray(t[inside]).view(np.uint64)
                ^ np.left_shift(np.ascontiguousarray(speed[inside]).view(np.uint64), 1)
                ^ np.left_shift(np.ascontiguousarray(torque[inside]).view(np.uint64), 2))
        np.bitwise_xor.at(self.bits, index, bits)

    def means(self) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(invalid='ignore', divide='ignore'):
            return self.speed / self.count, self.torque / self.count


@dataclass
class Segment:
    start: float                  # s of sim time (a command's effective time, or 0)
    end: float
    setpoint: float               # rad/s
    load: float                   # N*m
    enabled: bool
    cause: str                    # the command that began it
    bag_speed: float = math.nan   # means over the second half
    bag_torque: float = math.nan
    ref_speed: float = math.nan   # the in-process run's
    ref_torque: float = math.nan
    samples: int = 0
    bag_bits: int = 0             # WindowMeans.bits of the window's samples
    ref_bits: int = -1
    ref_samples: int = 0

    @property
    def identical(self) -> bool:
        """The window's samples the same to the last bit in the bag and in process."""
        return self.bag_bits == self.ref_bits and self.samples == self.ref_samples

    @property
    def window(self) -> tuple[float, float]:
        return (0.5 * (self.start + self.end), self.end)

    @property
    def judged(self) -> bool:
        """Settled by its second half: the gates on and a set-point held (a coasting segment
        is not settled, and its torque is nil)."""
        return self.enabled

    @property
    def speed_diff(self) -> float:
        return relative(self.bag_speed, self.ref_speed)

    @property
    def torque_diff(self) -> float:
        """Relative to the mean torque, or to TORQUE_FLOOR where that is less (unloaded, the
        mean torque is the friction's alone)."""
        return relative(self.bag_torque, self.ref_torque, TORQUE_FLOOR)


def relative(value: float, reference: float, floor: float = 0.0) -> float:
    """|value - reference| / max(|reference|, floor) (0 where they are equal)."""
    if value == reference:
        return 0.0
    scale = max(abs(reference), floor)
    return abs(value - reference) / scale if scale else math.inf


@dataclass
class BagReport:
    check_code: int
    check_text: str
    counts: dict[str, int]
    loss: dict[str, dict[str, int]] | None
    commutator: dict[str, str]              # its last diagnostics
    plant: dict[str, str]
    segments: list[Segment]
    telemetry_samples: int = 0
    problems: list[str] = field(default_factory=list)
    check_problems: list[str] = field(default_factory=list)    # bldc_sim_pkg.bag.check_bag's
    gaps: dict[str, int] = field(default_factory=dict)   # sequence numbers missing in the bag
    ref_samples: int = 0                                  # the in-process run's samples
    edge_rows: int = 0                  # the in-process plant's Hall edge rows (hall_edges)

    @property
    def structural_problems(self) -> list[str]:
        """What the check found but the loss it counts: damage, metadata against the files."""
        return [p for p in self.check_problems if LOSS_PROBLEM not in p]

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def lost(self) -> dict[str, int]:
        return {topic: r['lost'] for topic, r in (self.loss or {}).items() if r.get('lost')}


class _Stops:
    """The hall messages of a bag: publish time, stamp, seq and predicted, in publish order."""

    def __init__(self, columns: dict[str, array]) -> None:
        published = np.frombuffer(columns['published'], dtype=np.int64)
        order = np.lexsort((np.frombuffer(columns['seq'], dtype=np.int64), published))
        self.published = published[order]
        self.stamp = np.frombuffer(columns['stamp'], dtype=np.int64)[order]
        self.predicted = np.frombuffer(columns['predicted'], dtype=np.int64)[order] != 0

    def waited_after(self, ns: int) -> int | None:
        """The stamp of the first stop the plant waited at (not predicted) published after
        `ns`: a command held back is applied there (the stops predictions answered travel
        with it, so nothing of the plant's is seen between)."""
        index = int(np.searchsorted(self.published, ns, side='right'))
        later = np.flatnonzero(~self.predicted[index:])
        return int(self.stamp[index + later[0]]) if len(later) else None


class _Replies:
    """The gates replies of a bag: publish time, the stamp of the stop answered, all off."""

    def __init__(self, columns: dict[str, array]) -> None:
        published = np.frombuffer(columns['published'], dtype=np.int64)
        order = np.argsort(published, kind='stable')
        self.published = published[order]
        self.stamp = np.frombuffer(columns['stamp'], dtype=np.int64)[order]
        self.off = np.frombuffer(columns['off'], dtype=np.int64)[order] != 0

    def answered_after(self, ns: int) -> int | None:
        """The stamp of the stop that the first reply published after `ns` answers."""
        i = int(np.searchsorted(self.published, ns, side='right'))
        return int(self.stamp[i]) if i < len(self.stamp) else None

    def first_off_after(self, ns: int) -> int | None:
        i = int(np.searchsorted(self.published, ns, side='right'))
        later = np.flatnonzero(self.off[i:])
        return int(self.stamp[i + later[0]]) if len(later) else None


def _statuses(data: bytes, topic: str) -> list[Any]:
    from bldc_commutator_pkg.interface.cdr import decode
    return list(decode('diagnostic_msgs/msg/DiagnosticArray', data, topic).status)


def _text(data: bytes, topic: str) -> str:
    from bldc_commutator_pkg.interface.cdr import decode
    return decode('std_msgs/msg/String', data, topic).data


def check_bag(bag: Path) -> tuple[int, str]:
    """`bldc_bag check BAG`: its exit code and what it said."""
    done = subprocess.run(BAG + ['check', str(bag)], capture_output=True, text=True,
                          timeout=3600, check=False)
    return done.returncode, (done.stdout + done.stderr).strip()


def analyse_bag(run: DriveRun) -> BagReport:
    """The bag's check, counts and loss, the nodes' last diagnostics, each command's effective
    sim time (set on the commands) and the segments with the bag's means."""
    from bldc_commutator_pkg.interface.wire import decode_gates, decode_stop
    from bldc_sim_pkg.analysis.bag_source import last_statuses
    from bldc_sim_pkg.bag import check_bag as bag_problems
    from bldc_sim_pkg.bag import open_bag
    code, text = check_bag(run.bag)
    check_problems = bag_problems(run.bag)
    bag = open_bag(run.bag)
    info = bag.info()
    problems: list[str] = []
    hall = {key: array('q') for key in ('published', 'stamp', 'seq', 'predicted')}
    gates = {key: array('q') for key in ('published', 'stamp', 'off')}
    published: dict[str, list[tuple[int, Any]]] = {'description': [], 'diagnostics': []}
    plant_status: dict[str, str] = {}
    plant_params: dict[str, Any] = {}
    last_seq: dict[str, int] = {}
    gaps: dict[str, int] = {}
    for msg in bag.messages():
        before = last_seq.get(msg.topic)
        if before is not None and msg.sequence > before + 1:
            gaps[msg.topic] = gaps.get(msg.topic, 0) + msg.sequence - before - 1
        last_seq[msg.topic] = msg.sequence
        if msg.topic == '/hall':
            # The stop the plant waited for, after those predictions answered (sent with it).
            stop = decode_stop(msg.data)
            for seq, stamp, _, _ in stop.predicted:
                for key, value in (('published', msg.publish_time), ('stamp', stamp),
                                   ('seq', seq), ('predicted', 1)):
                    hall[key].append(value)
            hall['published'].append(msg.publish_time)
            hall['stamp'].append(stop.stamp)
            hall['seq'].append(-1 if stop.seq is None else stop.seq)
            hall['predicted'].append(0)
        elif msg.topic == '/gates':
            reply = decode_gates(msg.data)
            if reply.stamp_ns is not None:
                gates['published'].append(msg.publish_time)
                gates['stamp'].append(reply.stamp_ns)
                gates['off'].append(int(not any(reply.duties)))
        elif msg.topic == '/commutator_description':
            published['description'].append(
                (msg.publish_time, json.loads(_text(msg.data, msg.topic))))
        elif msg.topic == '/plant_description':
            plant_params = json.loads(_text(msg.data, msg.topic))['parameters']
        elif msg.topic == '/diagnostics':
            if any(s.hardware_id == 'bldc_commutator' for s in _statuses(msg.data, msg.topic)):
                published['diagnostics'].append((msg.publish_time, None))
        elif msg.topic == PLANT_DIAGNOSTICS:
            for status in _statuses(msg.data, msg.topic):
                plant_status = {**dict(status.values), 'message': status.message}
    commutator_status = last_statuses(bag, None, str(run.bag)).get('bldc_commutator', {})
    stops = _Stops(hall)
    replies = _Replies(gates)
    if not len(stops.published) or not len(replies.published):
        problems.append('no hall messages or no gates replies in the bag')
    else:
        problems += _effective_times(run.commands, stops, replies, published,
                                     check_off=run.mode == 'lockstep')
        if plant_params:
            problems += _load_steps(bag, run.commands, stops, plant_params,
                                    between_stops=run.mode == 'realtime')
        else:
            problems.append('no plant_description: the loads\' effective times are nominal')
    segments = _segments(run)
    means = WindowMeans([s.window for s in segments])
    from bldc_commutator_pkg.interface.wire import decode_telemetry
    samples = 0
    for msg in bag.messages(['/telemetry']):
        names, block = decode_telemetry(msg.data, msg.topic)
        columns = {name: j for j, name in enumerate(names)}
        means.add(block[:, columns['t']], block[:, columns['omega_m']],
                  block[:, columns['torque']])
        samples += len(block)
    speed, torque = means.means()
    for segment, w, m, n, bits in zip(segments, speed, torque, means.count, means.bits,
                                      strict=True):
        segment.bag_speed, segment.bag_torque, segment.samples = float(w), float(m), int(n)
        segment.bag_bits = int(bits)
    return BagReport(code, text, dict(info.counts), info.loss, commutator_status, plant_status,
                     segments, samples, problems, check_problems, gaps)


def _effective_times(commands: list[Command], stops: _Stops, replies: _Replies,
                     published: dict[str, list[tuple[int, Any]]], *,
                     check_off: bool = True) -> list[str]:
    """Each command's effective sim time from the bag (see the module docstring). check_off:
    a gates-off command's stop must be the first after it with an all-off reply (where the drive
    was driving before it: lock-step)."""
    problems = []
    answered_after = replies.answered_after
    changes = [(ns, doc.get('speed_setpoint')) for ns, doc in published['description'][1:]]
    said = [ns for ns, _ in published['diagnostics']]
    for command in commands:
        if not command.sent_ns:
            continue
        if command.kind == 'speed':
            while changes and changes[0][0] < command.sent_ns:
                changes.pop(0)
            if not changes or changes[0][1] != command.value:
                problems.append(f'{command.label()} at {command.at:g} s: no commutator '
                                'description with it in force')
                continue
            command.effective_ns = answered_after(changes.pop(0)[0])
            command.found_by = 'the reply after its description'
        elif command.kind == 'load':
            command.effective_ns = stops.waited_after(command.sent_ns)
            command.found_by = 'sent (the plant applies it on arrival)'
        else:
            # The diagnostics the commutator publishes as it answers the call: the last of
            # its diagnostics before the response came.
            before = [ns for ns in said if command.sent_ns <= ns <= command.answered_ns]
            if before:
                command.effective_ns = answered_after(before[-1])
                command.found_by = 'the reply after its diagnostics'
            else:
                middle = (command.sent_ns + (command.answered_ns or command.sent_ns)) // 2
                command.effective_ns = stops.waited_after(middle)
                command.found_by = 'the service call, request to response'
            if check_off and not command.value:
                off = replies.first_off_after(command.sent_ns)
                if off != command.effective_ns:
                    problems.append(f'gates off at {command.at:g} s: the first all-off reply '
                                    f'answers the stop at {off} ns, not {command.effective_ns}')
        if command.effective_ns is None:
            problems.append(f'{command.label()} at {command.at:g} s: no stop after it')
    return problems


def _load_steps(bag: Any, commands: list[Command], stops: _Stops, params: dict[str, Any], *,
                between_stops: bool = False) -> list[str]:
    """Each load command's effective time from the telemetry: over each sample interval
    J (w1 - w0) / h = (T0 + T1) / 2 - B (w0 + w1) / 2 - TL gives the load torque TL the samples
    imply; it steps from the old load to the new one within the interval holding the stop at
    which the plant applied it (the fraction of the interval after the stop is the fraction of
    the step seen there), and that stop is the one the plant waited at nearest the step.
    between_stops: real time, where the plant applies it between its pacing steps, not at a
    stop: the step's own time."""
    from bldc_commutator_pkg.interface.wire import decode_telemetry
    inertia, friction = float(params['inertia']), float(params['friction'])
    waited = stops.stamp[~stops.predicted]
    problems = []
    load = START_LOAD
    for command in commands:
        if command.kind != 'load' or not command.sent_ns:
            continue
        old, load = load, command.value
        begin = command.sent_sim - 0.002
        blocks = []
        for msg in bag.messages(['/telemetry'], start_time=max(int((begin - 0.5) * 1e9), 0)):
            names, block = decode_telemetry(msg.data, msg.topic)
            blocks.append(block)
            if block[-1, 0] > begin + LOAD_SEARCH:
                break
        if not blocks:
            problems.append(f'{command.label()} at {command.at:g} s: no telemetry after it')
            continue
        rows = np.vstack(blocks)
        columns = {name: j for j, name in enumerate(names)}
        rows = rows[(rows[:, 0] >= begin) & (rows[:, 0] <= begin + LOAD_SEARCH)]
        t, w, torque = (rows[:, columns[n]] for n in ('t', 'omega_m', 'torque'))
        implied = (0.5 * (torque[1:] + torque[:-1]) - 0.5 * friction * (w[1:] + w[:-1])
                   - inertia * np.diff(w) / np.diff(t))
        base = float(np.median(implied[:40]))        # the 2 ms after it was sent: the old load
        step = command.value - old
        moved = (implied - base) / step if step else np.zeros_like(implied)
        beyond = np.flatnonzero(moved > 0.5)
        if not step or not len(beyond) or beyond[0] == 0:
            problems.append(f'{command.label()} at {command.at:g} s: no step of the load in the '
                            'telemetry; its effective time is the nominal one')
            continue
        k = int(beyond[0])
        h = t[k + 1] - t[k]
        change = t[k + 1] - h * (min(max(moved[k], 0.0), 1.0)
                                 + min(max(moved[k - 1], 0.0), 1.0))
        if between_stops:
            command.effective_ns = round(change * 1e9)
            command.found_by = 'the step of the load in the telemetry'
            continue
        i = int(np.searchsorted(waited, round(change * 1e9)))
        near = [j for j in (i - 1, i) if 0 <= j < len(waited)]
        j = min(near, key=lambda j: abs(waited[j] - change * 1e9))
        if abs(waited[j] / 1e9 - change) > 5e-6:
            problems.append(f'{command.label()} at {command.at:g} s: the load stepped at '
                            f'{change:.7f} s, {1e6 * abs(waited[j] / 1e9 - change):.1f} us from '
                            'any stop the plant waited at')
        command.effective_ns = int(waited[j])
        command.found_by = 'the step of the load in the telemetry'
    return problems


def _segments(run: DriveRun) -> list[Segment]:
    """The run split at the commands' effective times, each with the state it ran in."""
    setpoint, load, enabled = START_SPEED, START_LOAD, True
    segments = [Segment(0.0, run.seconds, setpoint, load, enabled, 'start')]
    for command in run.commands:
        t = command.effective
        if not math.isfinite(t) or not segments[-1].start < t < run.seconds:
            continue
        if command.kind == 'speed':
            setpoint = command.value
        elif command.kind == 'load':
            load = command.value
        else:
            enabled = bool(command.value)
        segments[-1].end = t
        segments.append(Segment(t, run.seconds, setpoint, load, enabled, command.label()))
    return segments


# -- the in-process run ---------------------------------------------------------------------
def in_process(commands: Iterable[Command], seconds: float,
               segments: list[Segment]) -> tuple[int, int]:
    """The closed loop in this process with each command applied at the first stop the plant
    waits at from LANDING_TOLERANCE before its effective sim time; the segments' reference
    means set; the number of samples and of Hall edge rows the plant kept."""
    from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS, CommutatorDrive
    from bldc_sim_pkg.cosim import LockstepPlant, run_in_process
    from bldc_sim_pkg.plant import SAMPLE_COLUMNS, Plant, PlantOptions, load_params
    values = {name: spec.default for name, spec in COMMUTATOR_PARAMETER_SPECS.items()}
    values['speed_setpoint'] = START_SPEED
    drive = CommutatorDrive(values)
    plant = Plant(load_params(), PlantOptions(hall_count=6))
    lockstep = LockstepPlant(plant)
    pending = sorted((c for c in commands if c.effective_ns is not None),
                     key=lambda c: c.effective_ns or 0)
    means = WindowMeans([s.window for s in segments])
    t_col, w_col, m_col = (SAMPLE_COLUMNS.index(n) for n in ('t', 'omega_m', 'torque'))
    drained = {'next': 0.0, 'samples': 0, 'edges': 0}

    def drain() -> None:
        rows = plant.drain_samples()
        drained['samples'] += len(rows)
        means.add(rows[:, t_col], rows[:, w_col], rows[:, m_col])
        # The plant keeps a row for every Hall edge (Plant.hall_edges) until told to clear
        # them; counted, then cleared.
        drained['edges'] += len(plant.hall_edges(clear=True)['t'])

    tolerance = round(LANDING_TOLERANCE * 1e9)

    def on_stop(stop: Any) -> None:
        while (pending and not stop.predicted
               and stop.stamp >= (pending[0].effective_ns or 0) - tolerance):
            command = pending.pop(0)
            command.applied_ns = stop.stamp
            if command.kind == 'speed':
                refused = drive.command_speed(command.value)
                if refused:
                    raise RuntimeError(refused)
            elif command.kind == 'load':
                plant.set_load_torque(command.value)
            else:
                drive.enable(bool(command.value))
        if plant.t >= drained['next']:
            drain()
            drained['next'] = plant.t + 0.05

    run_in_process(lockstep, drive.side, seconds, on_stop=on_stop)
    drain()
    speed, torque = means.means()
    for segment, w, m, n, bits in zip(segments, speed, torque, means.count, means.bits,
                                      strict=True):
        segment.ref_speed, segment.ref_torque = float(w), float(m)
        segment.ref_samples, segment.ref_bits = int(n), int(bits)
    return int(drained['samples']), int(drained['edges'])


# -- a soak: the runs, their figures and goals ------------------------------------------------
@dataclass
class Soak:
    run: DriveRun
    bag: BagReport
    judged_mode: bool             # lock-step: nothing may be lost, the figures must agree
    timing: dict[str, float] = field(default_factory=dict)   # wall s of each part

    def rss_growth(self) -> dict[str, float]:
        return {name: (end - warm) / warm if warm and end else math.nan
                for name, (warm, end) in self.run.rss().items()}

    def misses(self, *, rss_limit: float, figure_limit: float) -> list[str]:
        """The goals this run missed (empty: none)."""
        run, bag, missed = self.run, self.bag, []
        tag = run.mode
        if run.died:
            missed.append(f'{tag}: ended early: {", ".join(run.died)}')
        for name, code in run.exit_codes.items():
            if code != 0:
                missed.append(f'{tag}: {name} exit code {code}')
        for name, growth in self.rss_growth().items():
            if not growth <= rss_limit:
                missed.append(f'{tag}: {name} RSS grew {100 * growth:.1f} % (goal: within '
                              f'{100 * rss_limit:g} %)')
        if bag.check_code != 0:
            missed.append(f'{tag}: bldc_bag check failed: {bag.check_text}')
        missed += [f'{tag}: {p}' for p in bag.problems]
        if not self.judged_mode:
            return missed
        if bag.loss is None:
            missed.append(f'{tag}: the bag has no loss counts')
        if bag.telemetry_samples != bag.ref_samples:
            missed.append(f'{tag}: {bag.telemetry_samples} telemetry samples in the bag, '
                          f'{bag.ref_samples} in the in-process run')
        for topic, n in bag.lost.items():
            missed.append(f'{tag}: {n} messages lost on {topic}')
        for key in ('missed_stops', 'bad_messages'):
            if bag.commutator.get(key) != '0':
                missed.append(f'{tag}: commutator {key} {bag.commutator.get(key)}')
        for segment in bag.segments:
            if not segment.judged:
                continue
            worst = max(segment.speed_diff, segment.torque_diff)
            if not worst <= figure_limit:
                missed.append(f'{tag}: segment {segment.start:.3f}-{segment.end:.3f} s '
                              f'({segment.cause}) differs from the in-process run by '
                              f'{worst:.2e} (goal: within {figure_limit:g})')
        return missed


def soak(ros: SoakNode, mode: str, seconds: float, bag: Path, *, segment: float, coast: float,
         sample_every: float, log: Callable[[str], None] | None = None) -> Soak:
    """A run with its script, its bag analysed and the in-process run of the same commands."""
    commands = make_script(seconds, segment, coast)
    t0 = time.monotonic()
    run = run_drive(ros, mode, seconds, commands, bag, sample_every=sample_every, log=log)
    t1 = time.monotonic()
    report = analyse_bag(run)
    t2 = time.monotonic()
    report.ref_samples, report.edge_rows = in_process(run.commands, seconds, report.segments)
    timing = {'run': t1 - t0, 'bag': t2 - t1, 'in-process': time.monotonic() - t2}
    return Soak(run, report, mode == 'lockstep', timing)


# -- the table --------------------------------------------------------------------------------
def _mib(kib: int | None) -> str:
    return '-' if kib is None else f'{kib / 1024:.1f}'


def table(result: Soak) -> str:
    run, bag = result.run, result.bag
    lines = [f'== {run.mode}: {run.seconds:g} s sim in {run.wall:.1f} s wall; '
             f'{run.finish_line or "no finish line"}']
    if result.timing:
        lines.append('   wall time: ' + ', '.join(f'{k} {v:.1f} s'
                                                 for k, v in result.timing.items()))
    if run.died:
        lines.append(f'   ended early: {", ".join(run.died)}')
    lines.append('   exit codes: ' + ', '.join(f'{k} {v}' for k, v in run.exit_codes.items()))
    lines += ['', f'   {"process":<11} {"RSS after warm-up [MiB]":>24} '
              f'{"RSS at the end [MiB]":>21} {"growth":>8}']
    growth = result.rss_growth()
    warm_at = next((s for s in run.samples if s.sim >= WARM_UP * run.seconds), None)
    for name, (warm, end) in run.rss().items():
        lines.append(f'   {name:<11} {_mib(warm):>24} {_mib(end):>21} '
                     f'{100 * growth[name]:>7.1f}%')
    if warm_at is not None and run.samples:
        lines.append(f'   (warm-up sample at {warm_at.sim:.1f} s sim, the last at '
                     f'{run.samples[-1].sim:.1f} s sim; {len(run.samples)} samples)')
    if bag.edge_rows:
        lines.append(f'   the plant\'s Plant.hall_edges rows in process: {bag.edge_rows}, '
                     f'{bag.edge_rows * EDGE_ROW_BYTES / 2**20:.1f} MiB if kept (the plant '
                     'node clears them with each telemetry batch)')
    lost = bag.lost
    lines += ['', f'   messages recorded: {bag.messages} on {len(bag.counts)} topics; lost: '
              + (', '.join(f'{t} {n}' for t, n in lost.items()) if lost else
                 'none' if bag.loss is not None else 'unknown (no loss counts)')]
    c, p = bag.commutator, bag.plant
    lines.append(f'   commutator: missed_stops {c.get("missed_stops", "?")}, bad_messages '
                 f'{c.get("bad_messages", "?")}, recovered_stops {c.get("recovered_stops", "?")}'
                 f', repeated_answers {c.get("repeated_answers", "?")}, updates '
                 f'{c.get("updates", "?")}')
    extra = ''
    if run.mode == 'realtime':
        extra = (f', Hall edge to gates median {p.get("latency_median [us]", "?")} us, p99 '
                 f'{p.get("latency_p99 [us]", "?")} us, late_answers {p.get("late_answers", "?")}')
    lines.append(f'   plant: stops {p.get("stops", "?")}, resends {p.get("resends", "?")}, '
                 f'bad_gates {p.get("bad_gates", "?")}, state {p.get("state", "?")}{extra}')
    lines.append(f'   telemetry: {bag.telemetry_samples} samples in the bag, {bag.ref_samples} '
                 'in process; sequence numbers missing in the bag: '
                 + (', '.join(f'{t} {n}' for t, n in sorted(bag.gaps.items())) or 'none'))
    lines.append(f'   bldc_bag check: {"passed" if bag.check_code == 0 else "FAILED"} '
                 f'({bag.check_text.splitlines()[-1] if bag.check_text else ""})')
    for problem in bag.problems:
        lines.append(f'   problem: {problem}')
    lines += ['', '   commands [s of sim time]: scheduled, sent (the last /clock), effective '
              '(from the bag), applied in process (+ us after)',
              f'   {"at":>9} {"sent":>9} {"effective":>12} {"in process":>12}']
    for command in run.commands:
        applied = ('-' if command.applied_ns is None or command.effective_ns is None else
                   f'+{(command.applied_ns - command.effective_ns) / 1e3:.0f}')
        lines.append(f'   {command.at:9.3f} {command.sent_sim:9.4f} {command.effective:12.6f} '
                     f'{applied:>12}  {command.label():<26} ({command.found_by})')
    judged = [s for s in bag.segments if s.judged]
    lines += ['', '   segments (means over the second half): bag vs in-process, relative '
              'difference' + ('' if result.judged_mode else ' (real time: late gates, not '
                              'judged)'),
              f'   {"from [s]":>10} {"to [s]":>10} {"cause":<22} {"speed [rad/s]":>13} '
              f'{"in-process":>12} {"diff":>8} {"torque [N*m]":>12} {"in-process":>11} '
              f'{"diff":>8}']
    for s in bag.segments:
        note = (' identical' if s.identical else '') + \
            ('' if s.judged else ' coasting: not settled, not judged')
        lines.append(f'   {s.start:10.4f} {s.end:10.4f} {s.cause:<22} {s.bag_speed:13.6f} '
                     f'{s.ref_speed:12.6f} {s.speed_diff:8.1e} {s.bag_torque:12.6f} '
                     f'{s.ref_torque:11.6f} {s.torque_diff:8.1e}{note}')
    if judged:
        worst_w = max(s.speed_diff for s in judged)
        worst_t = max(s.torque_diff for s in judged)
        same = sum(1 for s in judged if s.identical)
        lines.append(f'   settled segments: {len(judged)}, worst relative difference: speed '
                     f'{worst_w:.2e}, torque {worst_t:.2e}; identical to the last bit: {same}')
    return '\n'.join(lines)


def load_text() -> str:
    return ' '.join(f'{v:.2f}' for v in os.getloadavg()) + f' ({os.cpu_count()} CPUs)'


def run_load_text(run: DriveRun) -> str:
    """The 1-minute load average over a run's samples: least, mean, most."""
    loads = [s.load for s in run.samples if math.isfinite(s.load)]
    if not loads:
        return 'unknown'
    return (f'least {min(loads):.2f}, mean {sum(loads) / len(loads):.2f}, most {max(loads):.2f}'
            f' ({os.cpu_count()} CPUs)')
