"""A drive under a flood of commands, probed as an operator would: start the drive's processes,
flood its command topics (flood.py, a process of its own), then ask for a parameter and send
`enable false` to every commutator, timing each answer, and watch the gates go off.

Used by tests/nodes/test_flood.py and tests/benchmarks/bench_flood.py.
(A uniquely named module rather than a conftest.py, so it cannot clash with other test dirs.)
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from node_harness import COMMUTATOR, COMPOSED, PLANT, Listener, Output, Processes

FLOOD = [sys.executable, str(Path(__file__).resolve().parent / 'flood.py')]
BASE = [sys.executable, '-m', 'bldc_sim_pkg.nodes.base_node']
LONG_RUN = ['-p', 'duration:=1000.0']
ANSWER_S = 10.0         # s of wall time a call may take before it counts as unanswered
FLOOD_LEAD_S = 2.0      # s of flood before the first call: long enough to fill every queue
OFF_HOLD_S = 0.5        # s the output must stay off after going off, at
SIM_PER_WALL_MIN = 0.2  # sim s per wall s at least (a real-time drive on a loaded machine)


@dataclass(frozen=True)
class Target:
    """A drive to flood: its processes, its command topics (flood.py's TOPIC:TYPE:FIELD=VALUE),
    its commutators' enable services and what they drive (gates, or a wheel's torque), and a
    parameter to get."""
    name: str
    commands: tuple[list[str], ...]
    floods: tuple[str, ...]
    enables: tuple[str, ...]
    outputs: tuple[tuple[str, str, int | None], ...]    # gates(...), wheel_torque(...)
    parameter: tuple[str, str]          # (node, name)


def gates(topic: str) -> tuple[str, str, int | None]:
    """A commutator's gates: off when every duty is zero."""
    return topic, 'bldc_interfaces/msg/GateCommand', None


def wheel_torque(index: int) -> tuple[str, str, int | None]:
    """A base's wheel `index`, in joint_states: off when its effort (the motor's
    electromagnetic torque) is zero."""
    return 'joint_states', 'sensor_msgs/msg/JointState', index


SPEED = 'std_msgs/msg/Float64:data=150.0'
LOAD = 'std_msgs/msg/Float64:data=0.2'
TARGETS = {t.name: t for t in (
    Target('base_node', ([*BASE, '--ros-args', *LONG_RUN, '-p', 'joint_states_rate:=1000.0'],),
           ('cmd_vel:geometry_msgs/msg/TwistStamped:twist.angular.z=2.0',),
           ('left_wheel/bldc_commutator/enable', 'right_wheel/bldc_commutator/enable'),
           (wheel_torque(0), wheel_torque(1)), ('bldc_base', 'rate')),
    Target('commutator_node and plant_node', (
        [*COMMUTATOR, '--ros-args', '-p', 'vesc_topics:=true'],
        [*PLANT, '--ros-args', *LONG_RUN, '-p', 'load_torque:=0.2']),
        (f'speed_command:{SPEED}', 'torque_command:std_msgs/msg/Float64:data=0.5',
         'duty_command:std_msgs/msg/Float64:data=0.3',
         'commands/motor/speed:std_msgs/msg/Float64:data=5000.0',
         'commands/motor/duty_cycle:std_msgs/msg/Float64:data=0.3', f'load_torque:{LOAD}'),
        ('bldc_commutator/enable',), (gates('gates'),), ('bldc_plant', 'load_torque')),
    Target('composed', ([*COMPOSED, '--ros-args', *LONG_RUN, '-p', 'mode:=realtime',
                         '-p', 'load_torque:=0.2'],),
           (f'speed_command:{SPEED}', f'load_torque:{LOAD}'),
           ('bldc_commutator/enable',), (gates('gates'),), ('bldc_commutator', 'kp')),
    Target('composed lock-step', ([*COMPOSED, '--ros-args', *LONG_RUN, '-p', 'load_torque:=0.2'],),
           (f'speed_command:{SPEED}', f'load_torque:{LOAD}'),
           ('bldc_commutator/enable',), (gates('gates'),), ('bldc_commutator', 'kp')),
)}


class DriveWatch:
    """One drive's output, gates or a wheel's torque: every (sim stamp, on) with the wall time
    the drive published it (the message's source timestamp), so that the sim time at a wall
    instant is known however far this reader falls behind the drive."""

    def __init__(self, node, what: tuple[str, str, int | None]):
        import importlib
        topic, type_name, self.index = what
        module, name = type_name.split('/msg/')
        cls = getattr(importlib.import_module(f'{module}.msg'), name)
        self.topic = topic if self.index is None else f'{topic}[{self.index}]'
        self.lock = threading.Lock()
        self.count = 0
        self.on_seen = False
        self.samples: list[tuple[int, int, bool]] = []     # (published, wall ns; sim ns; on)
        self.mark_ns: int | None = None                    # sim time at the mark
        self._mark_wall_ns: int | None = None
        self.subscription = node.create_subscription(cls, topic, self._on, 100)

    def _on(self, msg, info) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.index is None:
            on = any(d > 0.0 for d in msg.duties)
        elif self.index < len(msg.effort):
            on = msg.effort[self.index] != 0.0
        else:
            return                      # another node's joint_states
        with self.lock:
            self.count += 1
            self.on_seen = self.on_seen or on
            self.samples.append((info['source_timestamp'], stamp, on))

    def mark(self) -> None:
        """Now (wall): the sim time then is that of the last message published before."""
        self._mark_wall_ns = time.time_ns()

    def off_for_good_ns(self, hold_ns: int) -> int | None:
        """The sim time from which it stayed off after the mark (for at least hold_ns of sim
        time up to the latest), None if it did not."""
        with self.lock:
            samples = list(self.samples)
        if self._mark_wall_ns is None:
            return None
        before = [stamp for wall, stamp, _ in samples if wall <= self._mark_wall_ns]
        if not before:
            return None
        self.mark_ns = max(before)
        after = sorted((stamp, on) for _, stamp, on in samples if stamp > self.mark_ns)
        last_on = max((t for t, on in after if on), default=None)
        off = [t for t, on in after if not on and (last_on is None or t > last_on)]
        if not off or after[-1][0] - off[0] < hold_ns:
            return None
        return off[0]


@dataclass
class Probe:
    target: str
    flood_hz: dict[str, float] = field(default_factory=dict)     # topic -> achieved rate
    parameter_s: float = math.inf      # wall s until the parameter get was answered
    enable_s: dict[str, float] = field(default_factory=dict)     # service -> wall s
    enable_ok: dict[str, bool] = field(default_factory=dict)
    off_after_ms: dict[str, float] = field(default_factory=dict)  # gates -> sim ms, mark to off
    exit_codes: list[int] = field(default_factory=list)          # the drive's, on SIGINT
    logs: list[str] = field(default_factory=list)                # the drive's output, each

    @property
    def slowest_answer_s(self) -> float:
        return max([self.parameter_s, *self.enable_s.values()])

    @property
    def flood_total_hz(self) -> float:
        return sum(self.flood_hz.values())

    def line(self) -> str:
        rates = ', '.join(f'{t} {hz:.0f} Hz' for t, hz in self.flood_hz.items())
        enables = ', '.join(f'{s} {1e3 * t:.0f} ms' for s, t in self.enable_s.items())
        offs = ', '.join(f'{g} {ms:.1f} ms' for g, ms in self.off_after_ms.items())
        return (f'{self.target}: flood {rates}; parameter get {1e3 * self.parameter_s:.0f} ms; '
                f'enable false {enables}; gates off after (sim) {offs}')


def _timed_call(call_async, request, timeout: float = ANSWER_S):
    """(wall s until call_async(request) was answered, the response); inf, None if never."""
    start = time.perf_counter()
    future = call_async(request)
    deadline = start + timeout
    while not future.done() and time.perf_counter() < deadline:
        time.sleep(0.001)
    if not future.done():
        return math.inf, None
    return time.perf_counter() - start, future.result()


def probe(listener, target: Target, *, rate: float = 10_000.0, lead: float = FLOOD_LEAD_S
          ) -> Probe:
    """Start the target, send its commands at `rate` per topic (10 Hz: an ordinary stream,
    10 kHz: a flood), then time a parameter get and an `enable false` to each commutator (all
    sent at once) and watch what each drives go off. The calls are made from a node of their
    own, so that the thousands of gates a second `listener` reads never delay their answers."""
    caller = Listener('flood_caller')
    try:
        return _probe(listener, caller, target, rate, lead)
    finally:
        caller.close()


def _probe(listener, caller, target: Target, rate: float, lead: float) -> Probe:
    from rcl_interfaces.srv import GetParameters
    from std_srvs.srv import SetBool
    node = listener.node
    result = Probe(target.name)
    watches = [DriveWatch(node, what) for what in target.outputs]
    enables = {name: caller.node.create_client(SetBool, name) for name in target.enables}
    param_node, param_name = target.parameter
    get_parameters = caller.node.create_client(GetParameters, f'{param_node}/get_parameters')
    with Processes() as procs:
        drive = [procs.start(argv) for argv in target.commands]
        logs = [Output(child) for child in drive]       # read as it comes: no pipe fills up
        for client in (*enables.values(), get_parameters):
            assert client.wait_for_service(timeout_sec=60), f'{client.srv_name}: no service'
        listener.wait(lambda: all(w.count for w in watches), timeout=60,
                      what='outputs of ' + target.name)
        # One call of each first, as a client that stays connected makes them: the first
        # answer to a new client waits for DDS to match its reader (tens of ms here).
        for client, request in ((get_parameters, GetParameters.Request(names=[param_name])),
                                *((c, SetBool.Request(data=True)) for c in enables.values())):
            took, _ = _timed_call(client.call_async, request, timeout=60)
            assert math.isfinite(took), f'{client.srv_name}: no answer before the flood'
        flooder = procs.start([*FLOOD, '--rate', str(rate), *target.floods])
        out = Output(flooder)
        out.wait_for('^flooding$', timeout=60)
        listener.wait(lambda: all(w.on_seen for w in watches), timeout=60,
                      what='the drive on, in ' + ', '.join(w.topic for w in watches))
        time.sleep(lead)
        result.parameter_s, got = _timed_call(get_parameters.call_async,
                                              GetParameters.Request(names=[param_name]))
        assert got is None or len(got.values) == 1
        for w in watches:
            w.mark()
        start = time.perf_counter()
        futures = {name: client.call_async(SetBool.Request(data=False))
                   for name, client in enables.items()}
        for name, future in futures.items():
            while not future.done() and time.perf_counter() < start + ANSWER_S:
                time.sleep(0.001)
            result.enable_s[name] = (time.perf_counter() - start if future.done()
                                     else math.inf)
            result.enable_ok[name] = bool(future.done() and future.result().success)
        hold_ns = round(OFF_HOLD_S * 1e9 * SIM_PER_WALL_MIN)
        while (any(w.off_for_good_ns(hold_ns) is None for w in watches)
               and time.perf_counter() < start + 2 * ANSWER_S):
            time.sleep(0.05)
        for w in watches:
            off = w.off_for_good_ns(hold_ns)
            result.off_after_ms[w.topic] = (math.inf if off is None or w.mark_ns is None
                                            else (off - w.mark_ns) / 1e6)
        flooder.send_signal(signal.SIGINT)
        flooder.wait(timeout=30)
        for line in out.text().splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[0] in {s.split(':')[0] for s in target.floods}:
                result.flood_hz[parts[0]] = int(parts[1]) / max(float(parts[2]), 1e-9)
        # The last started first, as a launcher stops them: a plant left waiting for a
        # commutator that a loaded machine takes seconds to shut down would end at its watchdog.
        result.exit_codes = [procs.stop(child) for child in reversed(drive)][::-1]
        result.logs = [log.text() for log in logs]
    for w in watches:
        node.destroy_subscription(w.subscription)
    return result
