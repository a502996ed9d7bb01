"""The low-speed figures of the speed loop: the closed loop against the same plant open loop.

A point: the default motor, voltage mode, the speed loop's defaults, a constant load, from
standstill; the rotor speed (the plant's 20 kHz samples) over WINDOW after SETTLE: its mean
against the set-point and its peak-to-peak. The open-loop run (set_duty at the closed loop's
mean duty over the same window, from standstill likewise) gives the ripple the commutation
itself causes at that point, which no speed loop on Hall edges can be asked to remove.
(A uniquely named module rather than a conftest.py, so it cannot clash with other test dirs.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_sim_pkg.cosim.closed_loop import ClosedLoop
from bldc_sim_pkg.plant import load_params

SETTLE = 3.0            # s from standstill before the window
WINDOW = 2.0            # s
# The goal (docs/commutator.md, "Speed loop"): the mean within 1 % of the set-point, the p-p
# at most 1.5 x the open loop's at the same mean duty plus 2 % of the set-point.
MEAN_TOLERANCE = 0.01
RIPPLE_FACTOR, RIPPLE_ALLOWANCE = 1.5, 0.02


@dataclass(frozen=True)
class LowSpeedPoint:
    hall_count: int
    setpoint: float          # rad/s
    load: float              # N*m, constant
    mean: float              # rad/s, closed loop
    pp: float                # rad/s, closed loop
    duty: float              # the closed loop's mean duty over the window
    open_loop_mean: float    # rad/s, open loop at that duty
    open_loop_pp: float      # rad/s

    @property
    def mean_error(self) -> float:
        """(mean - set-point) / set-point."""
        return self.mean / self.setpoint - 1.0

    @property
    def ripple_limit(self) -> float:
        """The largest p-p the goal allows [rad/s]."""
        return RIPPLE_FACTOR * self.open_loop_pp + RIPPLE_ALLOWANCE * abs(self.setpoint)

    @property
    def meets_goal(self) -> bool:
        return abs(self.mean_error) <= MEAN_TOLERANCE and self.pp <= self.ripple_limit


def _window(loop: ClosedLoop, settle: float, window: float, *, duties: bool
            ) -> tuple[float, float, float]:
    """Run to settle + window; (mean speed, p-p speed, time-weighted mean duty) over the
    window. The duty is read between control ticks, where it holds."""
    loop.run_until(settle)
    loop.plant.samples(clear=True)
    period = 1.0 / loop.commutator.loop_params.control_rate_hz
    held = []
    if duties:
        k = 0
        while (t := settle + (k + 0.5) * period) < settle + window:
            loop.run_until(t)
            held.append(loop.commutator.loop.duty)
            k += 1
    loop.run_until(settle + window)
    speed = loop.plant.samples()['omega_m']
    return (float(speed.mean()), float(speed.max() - speed.min()),
            float(np.mean(held)) if held else float('nan'))


def closed_loop(hall_count: int, setpoint: float, load: float, *,
                speed_loop: SpeedLoopParams | None = None, settle: float = SETTLE,
                window: float = WINDOW, **commutator: object) -> tuple[float, float, float]:
    """(mean, p-p, mean duty) of the speed-controlled rotor at the point."""
    motor = load_params(load_torque=load)
    c = Commutator(CommutatorParams(hall_count=hall_count, pole_pairs=motor.pole_pairs,
                                    **commutator),  # type: ignore[arg-type]
                   speed_loop or SpeedLoopParams())
    c.set_speed(setpoint)
    return _window(ClosedLoop(motor, c), settle, window, duties=True)


def open_loop(hall_count: int, duty: float, load: float, *, settle: float = SETTLE,
              window: float = WINDOW) -> tuple[float, float]:
    """(mean, p-p) of the rotor at a fixed duty."""
    motor = load_params(load_torque=load)
    c = Commutator(CommutatorParams(hall_count=hall_count, pole_pairs=motor.pole_pairs),
                   SpeedLoopParams())
    c.set_duty(duty)
    mean, pp, _ = _window(ClosedLoop(motor, c), settle, window, duties=False)
    return mean, pp


def measure(hall_count: int, setpoint: float, load: float, **kwargs: object) -> LowSpeedPoint:
    mean, pp, duty = closed_loop(hall_count, setpoint, load, **kwargs)  # type: ignore[arg-type]
    ol_mean, ol_pp = open_loop(hall_count, duty, load)
    return LowSpeedPoint(hall_count, setpoint, load, mean, pp, duty, ol_mean, ol_pp)


def zero_setpoint(hall_count: int, load: float, *, reverse_braking: bool = False,
                  from_speed: float = 0.0, settle: float = SETTLE, window: float = WINDOW
                  ) -> tuple[float, float]:
    """(mean speed, p-p speed) [rad/s] of the rotor held at a zero set-point under a constant
    load: from standstill, or commanded to 0 after 0.5 s at from_speed. The mean is the angle
    travelled over the window / its length."""
    motor = load_params(load_torque=load)
    c = Commutator(CommutatorParams(hall_count=hall_count, pole_pairs=motor.pole_pairs),
                   SpeedLoopParams(reverse_braking=reverse_braking))
    c.set_speed(from_speed)
    loop = ClosedLoop(motor, c)
    if from_speed:
        loop.run_until(0.5)
        c.set_speed(0.0)
    loop.run_until(settle)
    loop.plant.samples(clear=True)
    start = loop.plant.measurement().theta_m
    loop.run_until(settle + window)
    speed = loop.plant.samples()['omega_m']
    return ((loop.plant.measurement().theta_m - start) / window,
            float(speed.max() - speed.min()))
