"""Plant and commutator in one process, Hall-driven: the analysis's closed loop.

The lock-step loop of the nodes (cosim.lockstep_plant: the plant stops at every Hall edge and
at the commutator's wake time, which is its next control tick, dead-time release, synthesised
edge or recovery deadline, or a fault the harness injects), with the commutator called
directly and times unrounded, so the commutator sees each edge at its exact time. In the
current and torque modes every update carries the measured phase currents, which the current
loop reads at its ticks (the wake times, so the plant stops there).

With `quantise_time` every time that crosses between the two is passed through it (e.g. to
integer nanoseconds, as DDS carries them), and the loop always makes progress: a wake time
that does not quantise to after the present advances the plant to the next instant the
quantised clock can show.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from bldc_commutator_pkg import Commutator
from bldc_commutator_pkg.interface.conventions import hall_bit
from bldc_commutator_pkg.interface.lockstep import (
    EXACT_CLOCK,
    CommutatorSide,
    PlantStop,
    QuantisedClock,
)
from bldc_commutator_pkg.interface.wire import Reply

from ..plant import Measurement, Plant, PlantOptions
from .lockstep_plant import LockstepPlant, run_in_process


@dataclass
class HallHarness:
    """The wires from the plant's sensors to the commutator's inputs, with faults to inject.

    wiring[i] is the plant sensor that input i (0 = HA) reads; None is straight through.
    From stuck_at on, input stuck_sensor stays at stuck_level, or where it was if None.
    """

    sensors: int
    wiring: tuple[int, ...] | None = None
    stuck_sensor: int | None = None
    stuck_at: float = math.inf
    stuck_level: int | None = None
    _frozen: int | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        if self.wiring is not None and sorted(self.wiring) != list(range(self.sensors)):
            raise ValueError(f'wiring must be a permutation of 0..{self.sensors - 1}, '
                             f'got {self.wiring!r}')
        if self.stuck_sensor is not None and not 0 <= self.stuck_sensor < self.sensors:
            raise ValueError(f'stuck_sensor must be in 0..{self.sensors - 1}, '
                             f'got {self.stuck_sensor!r}')

    def _bit(self, sensor: int) -> int:
        return hall_bit(sensor, self.sensors)

    def apply(self, t: float, code: int) -> int:
        if self.wiring is not None:
            code = sum(self._bit(i) for i, s in enumerate(self.wiring) if code & self._bit(s))
        if self.stuck_sensor is not None and t >= self.stuck_at:
            bit = self._bit(self.stuck_sensor)
            if self._frozen is None:
                self._frozen = (self.stuck_level if self.stuck_level is not None
                                else int(bool(code & bit)))
            code = (code | bit) if self._frozen else (code & ~bit)
        return code

    def next_event(self, t: float) -> float:
        return self.stuck_at if self._frozen is None and self.stuck_at > t else math.inf

    @property
    def passes_through(self) -> bool:
        """Straight wires and nothing to inject: the commutator reads the plant's code."""
        return self.wiring is None and self.stuck_sensor is None and self.stuck_at == math.inf


@dataclass
class Trace:
    """One row per commutator update: what the controller saw and did against the truth."""

    t: list[float] = field(default_factory=list)
    omega_m: list[float] = field(default_factory=list)          # true, rad/s
    omega_estimate: list[float] = field(default_factory=list)   # rad/s
    duty: list[float] = field(default_factory=list)             # signed
    duties: list[Sequence[float]] = field(default_factory=list)  # Q1..Q6 as commanded

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(getattr(self, name)) for name in
                ('t', 'omega_m', 'omega_estimate', 'duty', 'duties')}


class ClosedLoop:
    """The real plant and a Commutator in one process, in lock-step at every Hall edge.

    plant_params: the motor (bldc_sim_pkg.plant.load_params()); commutator: the controller,
    already commanded (set_speed / set_duty); pwm, carrier_hz, sample_rate_hz: the plant's
    bridge model and output sampling; harness: the wires between plant sensors and commutator
    inputs (swaps and stuck sensors to inject); trace: record every update (Trace).
    quantise_time: a monotone map applied to every time that crosses between plant and
    commutator (the update time handed to the commutator, the wake time handed to the plant),
    e.g. rounding to integer nanoseconds; None passes times unchanged.

    Wake-time contract: after each update the plant runs to the commutator's wake time (or
    the next Hall edge, or a harness event, or t_end, whichever comes first) and the
    commutator is called there. A wake time that is not after the present (a rounded clock)
    never stalls the loop: the plant then steps to the next instant the clock can show.
    """

    def __init__(self, plant_params, commutator: Commutator, *, pwm: str = 'averaged',
                 carrier_hz: float = 20e3, sample_rate_hz: float = 20e3,
                 harness: HallHarness | None = None, trace: bool = False,
                 quantise_time: Callable[[float], float] | None = None) -> None:
        sensors = commutator.params.inputs
        self.harness = harness if harness is not None else HallHarness(sensors)
        if self.harness.sensors != sensors:
            raise ValueError(f'harness has {self.harness.sensors} sensors, the commutator '
                             f'reads {sensors}')
        self.plant = Plant(plant_params, PlantOptions(
            hall_count=sensors, pwm=pwm, carrier_hz=carrier_hz, sample_rate_hz=sample_rate_hz))
        self.trace = Trace() if trace else None
        clock = EXACT_CLOCK if quantise_time is None else QuantisedClock(quantise_time)
        self.lockstep = LockstepPlant(self.plant, delegation=False, clock=clock)
        self.side = CommutatorSide(commutator, clock=clock)
        self._seen_code: int | None = None      # the code the commutator was last handed
        self._run(self.plant.t)                 # the first update, at the present

    @property
    def commutator(self) -> Commutator:
        return self.side.commutator

    @property
    def updates(self) -> int:
        return self.side.updates

    def _traced(self, stop: PlantStop, reply: Reply) -> None:
        tr = self.trace
        assert tr is not None
        t = self.lockstep.clock.seconds(stop.stamp)
        tr.t.append(t)
        tr.omega_m.append(self.lockstep.measurement.omega_m)
        tr.omega_estimate.append(self.commutator.estimator.omega_m(t))
        tr.duty.append(self.commutator.loop.duty)
        tr.duties.append(reply.duties)

    def _seen(self, t: float, code: int) -> int:
        self._seen_code = self.harness.apply(t, code)
        return self._seen_code

    def _run(self, t_end: float, stop_here: bool = False) -> None:
        plain = self.trace is None and self.harness.passes_through
        run_in_process(self.lockstep, self.side, t_end, stop_here=stop_here,
                       harness=None if plain else _Seen(self),
                       on_reply=None if self.trace is None else self._traced)
        if plain:
            self._seen_code = self.lockstep.measurement.hall_code

    def run_until(self, t_end: float) -> Measurement:
        """Run the loop to t_end [s]; returns the last measurement.

        A harness swapped in since the last run that changes what the commutator reads now
        is an input edge now: the commutator sees it before the plant moves on.
        """
        m = self.plant.measurement()
        self._run(t_end, stop_here=self.harness.apply(m.t, m.hall_code) != self._seen_code)
        return self.lockstep.measurement


class _Seen:
    """The harness as the driver calls it, keeping what the commutator was handed."""

    def __init__(self, loop: ClosedLoop) -> None:
        self.loop = loop

    def apply(self, t: float, code: int) -> int:
        return self.loop._seen(t, code)

    def next_event(self, t: float) -> float:
        return self.loop.harness.next_event(t)


def torque_figures(samples: dict[str, np.ndarray], t_from: float) -> dict[str, float]:
    """Mean torque and peak-to-peak ripple [N*m] of the samples at t >= t_from."""
    keep = samples['t'] >= t_from
    if not np.any(keep):
        raise ValueError(f'no samples at or after t_from={t_from!r} s')
    torque = samples['torque'][keep]
    return {'mean': float(torque.mean()), 'ripple_pp': float(torque.max() - torque.min()),
            'omega_mean': float(samples['omega_m'][keep].mean())}
