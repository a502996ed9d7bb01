"""Speed loop: set-point rate limit, PI with anti-windup, duty limits, or open-loop duty.

In voltage mode the integral takes the rotor angle from the Hall edges (the position error)
and its gain is scheduled below gain_schedule_speed (docs/commutator.md, "Speed loop").

The output is a signed duty: its sign picks the table direction, its size the PWM duty. In the
current-regulated modes the same loop, with its own gains and limit (cascade), outputs a signed
current reference [A] for the inner current loop instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .params import SpeedLoopParams
from .state_checks import finite, require

__all__ = ['GAIN_SCHEDULE_FLOOR', 'SpeedLoop', 'SpeedLoopState', 'design_speed_gains',
           'schedule_factor', 'speed_estimate_delay']

# The integral gain's least factor (gain_schedule_speed), at the lowest set-points and at a
# zero one: enough to take up a held load promptly (at 0.05 a rated load at a zero set-point
# rolled the rotor back more than a revolution before the integral held it).
GAIN_SCHEDULE_FLOOR = 0.25


@dataclass(frozen=True)
class SpeedLoopState:
    """What SpeedLoop.restore needs to go on as the loop it came from (the gains and limits
    come from the parameters)."""

    target: float                # rad/s
    reference: float             # rad/s
    integral: float              # duty, or A in the cascade
    open_loop: bool
    open_loop_duty: float
    output: float                # the last output, signed
    has_last_tick: bool
    last_tick: float             # s
    has_last_angle: bool
    last_angle: float            # rad mechanical, unwrapped: the rotor angle at the last tick


def speed_estimate_delay(omega_m: float, pole_pairs: int, hall_count: int) -> float:
    """The Hall speed estimate's delay [s] at omega_m [rad/s mechanical]: the average over one
    electrical revolution lags by half of it, pi / (p w), and the estimate, new at each edge
    only, by half an edge interval more, pi / (2 hall_count p w)."""
    if not (math.isfinite(omega_m) and omega_m > 0.0):
        raise ValueError(f'omega_m must be a positive speed in rad/s, got {omega_m!r}')
    return math.pi / (pole_pairs * omega_m) * (1.0 + 1.0 / (2.0 * hall_count))


def design_speed_gains(*, inertia: float, ke: float, pole_pairs: int, min_speed: float,
                       hall_count: int = 3, delay_ratio: float = 3.0,
                       zero_ratio: float = 4.0) -> tuple[float, float]:
    """(speed_kp_current [A/(rad/s)], speed_ki_current [A/rad]) for the cascade speed loop.

    With an ideal inner current loop the speed plant is 2 ke / (J s + B) (B << J wc: dropped).
    The crossover wc = 1 / (delay_ratio tau) sits well below the speed estimate's delay
    bandwidth 1 / tau at the lowest speed claimed (min_speed; hall_count 3 is the worst case),
    kp = J wc / (2 ke) puts |L(j wc)| = 1, and the PI zero at wc / zero_ratio, ki = kp wc /
    zero_ratio, leaves a phase margin of atan(zero_ratio) - wc tau (57 deg by default)."""
    for name, value in (('inertia', inertia), ('ke', ke), ('min_speed', min_speed),
                        ('delay_ratio', delay_ratio), ('zero_ratio', zero_ratio)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be a positive number, got {value!r}')
    tau = speed_estimate_delay(min_speed, pole_pairs, hall_count)
    omega_c = 1.0 / (delay_ratio * tau)
    kp = inertia * omega_c / (2.0 * ke)
    return kp, kp * omega_c / zero_ratio


def schedule_factor(reference: float, schedule_speed: float) -> float:
    """The integral gain's factor at the ramped set-point `reference` [rad/s]: |reference| /
    schedule_speed below schedule_speed, at least GAIN_SCHEDULE_FLOOR; 1 above it, and
    always with schedule_speed 0 (no schedule)."""
    if schedule_speed <= 0.0:
        return 1.0
    return min(1.0, max(abs(reference) / schedule_speed, GAIN_SCHEDULE_FLOOR))


class SpeedLoop:
    """params: the voltage-mode loop. kp, ki, limit, rate_limit and schedule_speed, when
    given, replace params.kp, params.ki, params.duty_max, params.setpoint_rate_limit and
    params.gain_schedule_speed (the cascade loop: A per rad/s, A per rad, the current limit
    [A], its set-point ramp [rad/s^2], no schedule)."""

    # What its updates change, and what they never do (control/snapshot.py).
    RUNNING = ('target', 'reference', 'integral', 'open_loop_duty', 'duty', '_t', '_angle')
    RUNNING_CONTAINERS: tuple[str, ...] = ()
    SETTINGS = ('params', 'rate_limit', 'kp', 'ki', 'limit', 'schedule_speed')

    def __init__(self, params: SpeedLoopParams, *, kp: float | None = None,
                 ki: float | None = None, limit: float | None = None,
                 rate_limit: float | None = None,
                 schedule_speed: float | None = None) -> None:
        self.params = params
        self.rate_limit = params.setpoint_rate_limit if rate_limit is None else rate_limit
        self.kp = params.kp if kp is None else kp
        self.ki = params.ki if ki is None else ki
        self.limit = params.duty_max if limit is None else limit
        self.schedule_speed = (params.gain_schedule_speed if schedule_speed is None
                               else schedule_speed)
        self.reset()

    def reset(self) -> None:
        self.target = 0.0            # rad/s, the set-point asked for
        self.reference = 0.0         # rad/s, the rate-limited set-point the PI follows
        self.integral = 0.0          # duty
        self.open_loop_duty: float | None = None   # signed duty, or None in speed mode
        self.duty = 0.0              # last output, signed
        self._t: float | None = None
        self._angle: float | None = None     # rad mechanical, the rotor angle at the last tick

    def state(self) -> SpeedLoopState:
        return SpeedLoopState(self.target, self.reference, self.integral,
                              self.open_loop_duty is not None, self.open_loop_duty or 0.0,
                              self.duty, self._t is not None,
                              self._t if self._t is not None else 0.0,
                              self._angle is not None,
                              self._angle if self._angle is not None else 0.0)

    def restore(self, state: Any) -> None:
        """Back to a state() (or any object with its fields); StateError if it is not one
        this loop makes: finite values, the integral and output within the loop's limit."""
        for name in ('target', 'reference', 'integral', 'open_loop_duty', 'output',
                     'last_tick'):
            require(finite(getattr(state, name)), f'speed_loop.{name}', 'finite',
                    getattr(state, name))
        for name in ('integral', 'output'):
            require(abs(getattr(state, name)) <= self.limit, f'speed_loop.{name}',
                    f'within +-{self.limit:g}', getattr(state, name))
        require(not state.open_loop or abs(state.open_loop_duty) <= self.params.duty_max,
                'speed_loop.open_loop_duty', f'within +-{self.params.duty_max:g}',
                state.open_loop_duty)
        self.target, self.reference = float(state.target), float(state.reference)
        self.integral, self.duty = float(state.integral), float(state.output)
        self.open_loop_duty = float(state.open_loop_duty) if state.open_loop else None
        self._t = float(state.last_tick) if state.has_last_tick else None
        self._angle = float(state.last_angle) if state.has_last_angle else None

    def set_speed(self, omega_ref: float) -> None:
        """Speed mode with set-point omega_ref [rad/s mechanical]; the sign is the direction."""
        if not math.isfinite(omega_ref):
            raise ValueError(f'speed set-point must be finite (rad/s), got {omega_ref!r}')
        self.target = float(omega_ref)
        self.open_loop_duty = None

    def set_duty(self, duty: float) -> None:
        """Open-loop mode: a fixed signed duty in [-duty_max, duty_max]."""
        if not (math.isfinite(duty) and abs(duty) <= self.params.duty_max):
            raise ValueError(f'open-loop duty must be in [-{self.params.duty_max}, '
                             f'{self.params.duty_max}] (duty_max), got {duty!r}')
        self.open_loop_duty = float(duty)

    def preload(self, value: float) -> None:
        """Set the integral to value (its unit: duty, or A in the cascade), within the output
        limits (without reverse_braking: on the set-point's side of zero)."""
        low, high = self._limits()
        self.integral = min(max(float(value), low), high)

    def step(self, t: float, omega_m: float, angle_m: float | None = None) -> float:
        """One control tick at time t with measured speed omega_m [rad/s]; signed duty.
        angle_m: the rotor angle [rad mechanical, unwrapped] where it is known (the last Hall
        edge's boundary moved on between edges); the integral then takes the angle the
        reference travelled less the angle the rotor did since the last tick, so it holds
        the position error, and omega_m only the proportional term. None: unknown (before
        the first edge, after a fault), and the integral takes omega_m dt instead, as it does
        at a zero reference."""
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        last_angle, self._angle = self._angle, angle_m
        if self.open_loop_duty is not None:
            self.duty = self.open_loop_duty
            return self.duty
        max_change = self.rate_limit * dt
        reference = self.reference = self.reference + min(
            max(self.target - self.reference, -max_change), max_change)
        low, high = self._limits()
        error = reference - omega_m
        proportional = self.kp * error
        # At a zero reference there is no speed to hold exactly, and the angle's quantum (a
        # sector) would be the integral's step: the rotor would rock across a boundary. The
        # estimate, zero while the rotor stands, lets the integral rest there instead.
        travelled = (angle_m - last_angle if angle_m is not None and last_angle is not None
                     and reference != 0.0 else omega_m * dt)
        ki = self.ki * schedule_factor(reference, self.schedule_speed)
        increment = ki * (reference * dt - travelled)
        unsaturated = proportional + self.integral + increment
        # Anti-windup by clamping: integrate only while the output is inside its limits or the
        # increment drives it back inside; an increment that would carry the output past a
        # limit takes it to the limit and no further (the output saturates, as it must where
        # the drive cannot do what is asked).
        if low < unsaturated < high or (unsaturated >= high) == (increment < 0.0):
            self.integral = min(max(self.integral + increment, low), high)
        elif unsaturated >= high:
            self.integral = min(max(self.integral, high - proportional), high)
        else:
            self.integral = max(min(self.integral, low - proportional), low)
        self.duty = min(max(proportional + self.integral, low), high)
        return self.duty

    def _limits(self) -> tuple[float, float]:
        d = self.limit
        if self.params.reverse_braking:
            return -d, d
        # Without braking the output stays on the set-point's side of zero (it may coast):
        # the ramped set-point's, or before the first tick (no ramp yet) the target's.
        side = self.reference if self._t is not None else self.target
        return (0.0, d) if side >= 0.0 else (-d, 0.0)
