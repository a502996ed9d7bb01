"""Speed loop: set-point rate limit, PI with anti-windup, duty limits, or open-loop duty.

The output is a signed duty: its sign picks the table direction, its size the PWM duty. In the
current-regulated modes the same loop, with its own gains and limit (cascade), outputs a signed
current reference [A] for the inner current loop instead.
"""

from __future__ import annotations

import math

from .params import SpeedLoopParams


class SpeedLoop:
    """params: the voltage-mode loop. kp, ki and limit, when given, replace params.kp, params.ki
    and params.duty_max (the cascade loop: A per rad/s, A per rad, the current limit [A])."""

    def __init__(self, params: SpeedLoopParams, *, kp: float | None = None,
                 ki: float | None = None, limit: float | None = None) -> None:
        self.params = params
        self.kp = params.kp if kp is None else kp
        self.ki = params.ki if ki is None else ki
        self.limit = params.duty_max if limit is None else limit
        self.reset()

    def reset(self) -> None:
        self.target = 0.0            # rad/s, the set-point asked for
        self.reference = 0.0         # rad/s, the rate-limited set-point the PI follows
        self.integral = 0.0          # duty
        self.open_loop_duty: float | None = None   # signed duty, or None in speed mode
        self.duty = 0.0              # last output, signed
        self._t: float | None = None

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

    def step(self, t: float, omega_m: float) -> float:
        """One control tick at time t with measured speed omega_m [rad/s]; signed duty."""
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        if self.open_loop_duty is not None:
            self.duty = self.open_loop_duty
            return self.duty
        p = self.params
        max_change = p.setpoint_rate_limit * dt
        reference = self.reference = self.reference + min(
            max(self.target - self.reference, -max_change), max_change)
        low, high = self._limits()
        error = reference - omega_m
        proportional = self.kp * error
        increment = self.ki * error * dt
        unsaturated = proportional + self.integral + increment
        # Anti-windup by clamping: integrate only while the output is inside its limits or the
        # error drives it back inside.
        if low < unsaturated < high or (unsaturated >= high) == (error < 0.0):
            self.integral = min(max(self.integral + increment, low), high)
        self.duty = min(max(proportional + self.integral, low), high)
        return self.duty

    def _limits(self) -> tuple[float, float]:
        d = self.limit
        if self.params.reverse_braking:
            return -d, d
        # Without braking the output stays on the set-point's side of zero (it may coast).
        return (0.0, d) if self.reference >= 0.0 else (-d, 0.0)
