"""The plant node's run without ROS: what a lock-step run (lockstep_run.py) and a real-time
run (realtime_run.py) share: the parameters, the run's state, starting, the periodic outputs,
gates refused, faults, the end, timing and the status report.

The node (nodes/plant_node.py) declares the parameters, moves messages between DDS and the
run, and runs its timers; it hands what the run produces to an `Outputs` (its publishers). A
composed process hands the stops to a commutator in the same process instead (`local`): no
DDS between them, and both modes run the lock-step loop (real time paces it to the wall
clock).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from enum import StrEnum
from typing import Any, Protocol

import numpy as np

from bldc_commutator_pkg.interface.lockstep import PlantStop, ProtocolError
from bldc_commutator_pkg.interface.specs import Spec, by_name
from bldc_commutator_pkg.interface.wire import (
    ERROR,
    MAX_STAMP_NS,
    OK,
    TELEMETRY_COLUMNS,
    WARN,
    GatesMessage,
    Reply,
    StopMessage,
    stop_ns,
)

from ..plant import (
    OPTION_SPECS_BY_NAME,
    SAMPLE_COLUMNS,
    Measurement,
    Plant,
    PlantOptions,
)
from .lockstep_plant import LockstepPlant
from .realtime import RealtimePlant

# The plant node's own parameters; the motor's are the plant's PARAM_SPECS, and hall_count,
# pwm and sample_rate_hz the plant's options (declared read-only: chosen at start-up).
PLANT_RUN_SPECS = by_name((
    Spec('motor_file', '-', 'motor parameter file (a flat YAML mapping such as '
         'config/default_motor.yaml); empty: the packaged default motor. Single motor '
         'parameters given as ROS parameters override it', kind=str, default='',
         read_only=True),
    Spec('mode', '-', 'lockstep: wait for each reply (deterministic); realtime: pace to the '
         'wall clock and apply gates on arrival', kind=str, default='lockstep',
         choices=('lockstep', 'realtime'), read_only=True),
    Spec('duration', 's', 'sim time to run, then stop and exit; 0: run until stopped',
         default=0.0, low=0.0, high=MAX_STAMP_NS / 1e9),
    Spec('commutation_delay', 's', 'lock-step: delay from a stop to applying its reply',
         default=0.0, low=0.0, high=0.01, read_only=True),
    Spec('watchdog_timeout', 's', 'wall time without a reply (lock-step) or a gates message '
         '(real-time, once one came) after which the bridge is turned off', default=2.0,
         low=0.01, high=3600.0),
    Spec('resend_period', 's', 'lock-step: wall time after which an unanswered stop is sent '
         'again', default=0.25, low=0.001, high=3600.0),
    Spec('rate', '-', 'real-time: sim seconds per wall second', default=1.0, low=1e-3,
         high=100.0),
    Spec('realtime_step', 's', 'real-time: wall period of the pacing timer (also the longest '
         'sim step between gate applications at rate 1)', default=2e-4, low=1e-5, high=0.1,
         read_only=True),
    Spec('telemetry_period', 's', 'sim time per telemetry message (samples batched)',
         default=0.01, low=1e-4, high=1.0),
    Spec('state_period', 's', 'sim time between /clock, joint_states and phase_currents '
         'messages (also sent at every end of run)', default=5e-3, low=1e-6, high=1.0),
    Spec('joint_name', '-', 'joint name in joint_states', kind=str, default='rotor',
         read_only=True),
    Spec('hall_readers', '-', 'start once hall has this many readers (the commutator, '
         'plus any recorder that must see every stop; with more than 1, and with '
         'telemetry_readers, they must stay there 0.5 s); lock-step also waits for a gates '
         'publisher, and composed lock-step for as many gates readers as hall readers '
         'besides the commutator. 0: start at once (real time driven by plain gates from any '
         'publisher). Above 1, hall keeps the last 1000 messages for the recorder (else 100)',
         kind=int, default=1, low=0, high=1000, read_only=True),
    Spec('telemetry_readers', '-', 'start once telemetry has this many readers (a recorder '
         'that must see every sample); then telemetry keeps the last 1000 batches for it, '
         'volatile, so a transient-local reader does not match (else 10, transient local)',
         kind=int, default=0, low=0, high=1000,
         read_only=True),
    Spec('wait_for_commutator', 's', 'wall time to wait for the commutator (hall_readers) to '
         'appear before starting; 0: wait forever', default=0.0, low=0.0),
    Spec('exit_on_fault', '-', 'end the process (exit code 1) when the run ends at a fault '
         '(over-speed, the watchdog, a refused gate command), so that a launcher sees the run '
         'end; false: idle with the bridge off until stopped. bldc_launch sets it true',
         kind=bool, default=False),
))
NODE_OPTIONS = tuple(OPTION_SPECS_BY_NAME[name] for name in ('hall_count', 'pwm',
                                                            'sample_rate_hz'))
DESCRIBED_OPTIONS = ('hall_count', 'mode', 'pwm', 'sample_rate_hz', 'commutation_delay', 'rate')
# s of wall time the counted readers must stay counted before a run that a recorder must see
# whole starts. DDS matches a reader on the writer's side before the reader's side has matched
# the writer, and a reliable volatile reader drops what comes in between: a recorder counted
# among hall_readers got none of a run's first two stops (on a loaded machine).
READER_SETTLE_S = 0.5
TELEMETRY_INDEX = [SAMPLE_COLUMNS.index(name) for name in TELEMETRY_COLUMNS]


class Outputs(Protocol):
    """Where a run's messages go (the node's publishers)."""

    def stop(self, stop: PlantStop) -> None: ...            # a stop to send

    def state(self, m: Measurement) -> None: ...            # /clock, joint_states, currents

    def telemetry(self, table: np.ndarray) -> None: ...     # a batch of samples

    def status(self) -> None: ...                           # diagnostics, now

    def log(self, level: str, text: str) -> None: ...


class RunState(StrEnum):
    """Where a plant run is (its diagnostics print the value)."""

    WAITING = 'waiting'       # for its readers (the commutator, counted recorders)
    RUNNING = 'running'
    FINISHED = 'finished'     # the duration is over
    FAULT = 'fault'           # the bridge is off for good: a watchdog, a refused reply, a trip


Local = Callable[[StopMessage], Reply | None]


def make_plant(params: Any, opts: dict[str, Any]) -> Plant:
    return Plant(params, PlantOptions(hall_count=opts['hall_count'], pwm=opts['pwm'],
                                      sample_rate_hz=opts['sample_rate_hz']))


class PlantRun:
    """One run of the plant node. opts: the node's parameters (PLANT_RUN_SPECS and
    NODE_OPTIONS)."""

    driver: LockstepPlant | RealtimePlant
    local: Local | None = None           # composed: the commutator in this process

    def __init__(self, plant: Plant, opts: dict[str, Any], outputs: Outputs) -> None:
        self.plant = plant
        self.opts = opts
        self.out = outputs
        self.state = RunState.WAITING
        self.fault = ''
        self.stops = 0
        self.refused_gates = 0
        self.last_gates_at: float | None = None
        self.awaited: PlantStop | None = None      # the last stop sent that awaits a reply
        self._told_fault = False
        self._publishers_at_fault: int | None = None
        self._trip_said = False
        self._next_state = 0.0
        self._next_telemetry = opts['telemetry_period']
        self.plant_s = self.publish_s = self.wait_s = 0.0
        self.wall0: float | None = None
        self.wall_end: float | None = None
        self._waiting_since = time.monotonic()
        self._ready_since: float | None = None   # since when the readers were all there

    @property
    def ends_process(self) -> bool:
        """Whether the process is done: the run finished, or ended at a fault and
        exit_on_fault says to end then."""
        return self.state is RunState.FINISHED or (self.state is RunState.FAULT
                                                   and bool(self.opts['exit_on_fault']))

    @property
    def t_end(self) -> float:
        return self.opts['duration'] if self.opts['duration'] > 0 else math.inf

    def description(self) -> dict[str, Any]:
        options = {name: self.opts[name] for name in DESCRIBED_OPTIONS}
        return {'parameters': self.plant.params.as_dict(),
                'options': {**options, 'carrier_hz': self.plant.options.carrier_hz}}

    # -- start ---------------------------------------------------------------------------
    def try_start(self, ready: bool) -> bool:
        """Start if the readers are there (`ready`), and where a recorder is counted
        (hall_readers above 1, or telemetry_readers) once they stayed there READER_SETTLE_S;
        a fault if the commutator did not come within wait_for_commutator. True once the run
        no longer waits."""
        if self.state is not RunState.WAITING:
            return True
        now = time.monotonic()
        if not ready:
            self._ready_since = None
            limit = self.opts['wait_for_commutator']
            if limit and now - self._waiting_since > limit:
                self.set_fault(f'no commutator within {limit:g} s')
                return True
            return False
        if self.opts['hall_readers'] > 1 or self.opts['telemetry_readers'] > 0:
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since < READER_SETTLE_S:
                return False
        self.state = RunState.RUNNING
        self.wall0 = time.perf_counter()
        self.out.log(OK, f'{self.opts["mode"]} run, {self.opts["hall_count"]} Halls, '
                     f'{"until stopped" if math.isinf(self.t_end) else f"{self.t_end:g} s sim"}')
        self._send(self.driver.stop_now())
        return True

    # -- stops ---------------------------------------------------------------------------
    def _send(self, stop: PlantStop) -> None:
        t0 = time.perf_counter()
        self._periodic(self.driver.measurement)
        self._sending()
        self.out.stop(stop)
        self.awaited = stop
        self.stops += 1
        self.publish_s += time.perf_counter() - t0

    def _sending(self) -> None:
        """Just before a stop is handed to the outputs."""

    def _periodic(self, m: Measurement) -> None:
        """/clock, joint_states, phase_currents and telemetry when their period is due (at
        every stop, and at the ticks a shadow runs); a trip of the plant's protection said
        once."""
        if m.fault and not self._trip_said:
            self._trip_said = True
            self.out.log(ERROR, f'the plant tripped its bridge off: {m.fault} (the run goes on '
                                'with every switch off until ~/clear_fault)')
            self.out.status()
        if m.t >= self._next_state:
            self.out.state(m)
            self._next_state = m.t + self.opts['state_period']
        if m.t >= self._next_telemetry:
            self.send_telemetry()

    def send_telemetry(self) -> None:
        rows = self.plant.drain_samples()
        self.plant.clear_hall_edges()           # the edges are in the samples' hall_code
        self._next_telemetry = self.plant.t + self.opts['telemetry_period']
        if len(rows):
            self.out.telemetry(rows[:, TELEMETRY_INDEX])

    def receive_gates(self, msg: GatesMessage, now: float) -> None:
        """A gates message (the run's to apply: `_apply`), ignored unless running."""
        self.last_gates_at = now
        self.commutators_seen(None)
        if self.state is RunState.RUNNING:
            self._apply(msg, now)

    def _apply(self, msg: GatesMessage, now: float) -> None:
        raise NotImplementedError

    def _guarded(self, apply: Callable[..., Any], *args: Any) -> Any:
        """apply(*args) (a reply taken); a fault with the bridge off if the reply is unsafe
        or the state it carries unusable."""
        try:
            return apply(*args)
        except ProtocolError as exc:
            self.set_fault(str(exc))
        except ValueError as exc:                 # e.g. a shoot-through command
            self.set_fault(f'gate command refused: {exc}')
        return None

    def work(self, budget: float = 0.02) -> float | None:
        """Composed: a burst of the run's own work (lockstep_run.py); None: none."""
        return None

    def pace(self) -> None:
        """Real time: advance with the wall clock (realtime_run.py)."""

    def set_rate(self, rate: float) -> None:
        self.opts['rate'] = rate

    # -- watchdog, faults and the end ------------------------------------------------------
    def check_watchdog(self) -> bool:
        """A fault if the commutator stays away too long; True if the awaited stop should be
        sent again now."""
        return False

    def commutators_seen(self, count: int | None) -> None:
        """After a fault: a commutator that appears (more gates publishers than at the fault, or
        a gates message: count None) is told, once, that this run is over."""
        if self.state is not RunState.FAULT or self._told_fault:
            return
        if count is not None and (self._publishers_at_fault is None
                                  or count <= self._publishers_at_fault):
            self._publishers_at_fault = count if self._publishers_at_fault is None else min(
                count, self._publishers_at_fault)
            return
        self._told_fault = True
        self.out.log(WARN, f'a commutator came after the run ended at a fault ({self.fault}): '
                           'the bridge stays off; start plant_node again for a new run')

    def clear_trip(self) -> str:
        """Clear a trip of the plant's protection (over-current, over-voltage); what was
        cleared."""
        fault = self.plant.fault
        self.plant.clear_fault()
        self._trip_said = False
        return f'cleared: {fault}' if fault else 'no trip to clear'

    def set_fault(self, text: str) -> None:
        self.driver.bridge_off()
        self.state, self.fault = RunState.FAULT, text
        self.wall_end = time.perf_counter()
        self.out.log(ERROR, f'{text}: bridge off')
        self.out.status()

    def finish(self) -> None:
        self.state = RunState.FINISHED
        self.wall_end = time.perf_counter()
        self.out.state(self.plant.measurement())
        self.send_telemetry()
        self.out.status()
        tm = self.timing()
        self.out.log(OK, f'finished: {self.plant.t:g} s sim in {tm["wall"]:.3f} s wall (RTF '
                     f'{tm["rtf"]:.3g}), {self.stops} stops, {self.stops - self.predicted} '
                     f'round trips; per stop: plant {tm["plant_us"]:.0f} us, publish '
                     f'{tm["publish_us"]:.0f} us, waiting for the reply {tm["wait_us"]:.0f} us'
                     + self._finish_text())

    def _finish_text(self) -> str:
        """What the finish line adds for this kind of run."""
        return ''

    @property
    def predicted(self) -> int:
        return 0

    def _side(self) -> Any:
        """The protocol's plant side, where the run has one."""
        return None

    def timing(self) -> dict[str, float]:
        wall_end = self.wall_end or time.perf_counter()
        wall = wall_end - self.wall0 if self.wall0 else math.nan
        n = max(self.stops, 1)
        return {'wall': wall, 'rtf': self.plant.t / wall if wall else math.nan,
                'round_trips_per_s': self.stops / wall if wall else math.nan,
                'plant_us': 1e6 * self.plant_s / n, 'publish_us': 1e6 * self.publish_s / n,
                'wait_us': 1e6 * self.wait_s / n}

    def diagnostics(self) -> tuple[str, str, dict[str, str]]:
        """(level, message, key-value pairs) of the run now."""
        level = ERROR if self.plant.fault else {RunState.FAULT: ERROR,
                                                RunState.WAITING: WARN}.get(self.state, OK)
        tm = self.timing()
        side = self._side()
        pairs = {'state': str(self.state), 'mode': self.opts['mode'],
                 'fault': self.fault or 'none',
                 'sim_time [s]': f'{self.plant.t:.9f}', 'wall_time [s]': f'{tm["wall"]:.6f}',
                 'stops': str(self.stops),
                 'rtf': f'{tm["rtf"]:.4g}', 'round_trips_per_s': f'{tm["round_trips_per_s"]:.4g}',
                 'plant_per_stop [us]': f'{tm["plant_us"]:.4g}',
                 'publish_per_stop [us]': f'{tm["publish_us"]:.4g}',
                 'wait_per_stop [us]': f'{tm["wait_us"]:.4g}',
                 'resends': str(side.resends if side else 0),
                 'bad_gates': str(self.refused_gates),
                 'predicted_stops': str(self.predicted),
                 'shadow_ticks': str(side.local_ticks if side else 0),
                 'shadow_states_received': str(side.states_received if side else 0),
                 'shadow_mismatches': str(side.shadow_mismatches if side else 0),
                 'bridge_on': str(self.driver.bridge_on).lower(),
                 'plant_fault': self.plant.fault or 'none'}
        pairs.update(self._diagnostic_pairs())
        message = self.fault or (f'{self.state}, bridge tripped: {self.plant.fault}'
                                 if self.plant.fault else str(self.state))
        return level, message, pairs

    def _diagnostic_pairs(self) -> dict[str, str]:
        """What the status adds for this kind of run."""
        return {}

    def stamp_ns(self) -> int:
        return stop_ns(self.plant.t)
