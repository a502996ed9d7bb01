"""The inner current loop: a PI from current error to PWM duty, with anti-windup and a duty limit.

It runs at every current-loop tick (CurrentLoopParams.current_rate_hz, synchronous with the
PWM carrier). Reference and feedback are magnitudes in amperes in the commanded torque
direction (the sign of the command picks the table, as in voltage mode), so the output is a
duty in [0, duty_max].

Gain design (design_current_gains): in two-phase conduction the line between the two
conducting terminals is R_line = 2R, L_line = 2(L - M), driven by G * duty - 2E, G being the
line voltage per unit duty (Ud for h_pwm_l_on and h_on_l_pwm; 2 Ud for both_pwm, whose line
voltage is (2 duty - 1) Ud). A PI with kp = wc L_line / G and ki = wc R_line / G puts its zero
on the plant's pole, so the loop (continuous time) is first order with bandwidth wc: a step of
the reference gives i(t) = I (1 - exp(-wc t)) with no overshoot.
"""

from __future__ import annotations

import math

__all__ = ['CurrentLoop', 'design_current_gains']

SCHEME_LINE_GAIN = {'h_pwm_l_on': 1.0, 'h_on_l_pwm': 1.0, 'both_pwm': 2.0}


def design_current_gains(*, resistance: float, inductance: float, bus_voltage: float,
                         bandwidth_hz: float, pwm_scheme: str = 'h_pwm_l_on'
                         ) -> tuple[float, float]:
    """(current_kp [1/A], current_ki [1/(A*s)]) for a first-order loop of bandwidth_hz on a
    motor of phase resistance [ohm], inductance L - M [H] and bus voltage [V]."""
    for name, value in (('resistance', resistance), ('inductance', inductance),
                        ('bus_voltage', bus_voltage), ('bandwidth_hz', bandwidth_hz)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be a positive number, got {value!r}')
    if pwm_scheme not in SCHEME_LINE_GAIN:
        raise ValueError(f'pwm_scheme must be one of {tuple(SCHEME_LINE_GAIN)}, '
                         f'got {pwm_scheme!r}')
    omega_c = 2.0 * math.pi * bandwidth_hz
    gain = SCHEME_LINE_GAIN[pwm_scheme] * bus_voltage
    return omega_c * 2.0 * inductance / gain, omega_c * 2.0 * resistance / gain


class CurrentLoop:
    """PI on current error -> duty in [0, duty_max], integrating at the tick interval.

    Anti-windup by clamping: the integrator integrates only while the output is inside its
    limits or the error drives it back inside, and is itself held within [0, duty_max].
    `saturated` is True after a step whose unclamped output reached duty_max (the full bus).
    """

    # What its updates change, and what they never do (control/snapshot.py).
    RUNNING = ('integral', 'duty', 'saturated', '_t')
    RUNNING_CONTAINERS: tuple[str, ...] = ()
    SETTINGS = ('kp', 'ki', 'duty_max')

    def __init__(self, kp: float, ki: float, duty_max: float) -> None:
        self.kp = kp
        self.ki = ki
        self.duty_max = duty_max
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.duty = 0.0
        self.saturated = False
        self._t: float | None = None

    def state(self) -> tuple[float, float, bool, bool, float]:
        """(integral, duty, saturated, has_last_tick, last_tick): what restore needs."""
        return (self.integral, self.duty, self.saturated, self._t is not None,
                self._t if self._t is not None else 0.0)

    def restore(self, integral: float, duty: float, saturated: bool, has_last_tick: bool,
                last_tick: float) -> None:
        """Back to a state(); StateError if it is not one this loop makes."""
        from .state_checks import finite, require
        for name, value in (('loop_integral', integral), ('loop_duty', duty)):
            require(finite(value) and 0.0 <= value <= self.duty_max,
                    f'current_regulation.{name}', f'in [0, {self.duty_max:g}]', value)
        require(finite(last_tick), 'current_regulation.loop_last_tick', 'finite', last_tick)
        self.integral, self.duty, self.saturated = float(integral), float(duty), bool(saturated)
        self._t = float(last_tick) if has_last_tick else None

    def step(self, t: float, reference: float, feedback: float) -> float:
        """One tick at time t [s]: reference and feedback [A]; returns the duty."""
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        error = reference - feedback
        proportional = self.kp * error
        increment = self.ki * error * dt
        high = self.duty_max
        integral = self.integral
        unsaturated = proportional + integral + increment
        if 0.0 < unsaturated < high or (unsaturated >= high) == (error < 0.0):
            integral = _clamped(integral + increment, high)
            self.integral = integral
        output = proportional + integral
        self.saturated = output >= high
        duty = self.duty = _clamped(output, high)
        return duty


def _clamped(value: float, high: float) -> float:
    """min(max(value, 0.0), high), without the two builtin calls (20 kHz in Python)."""
    value = 0.0 if value < 0.0 else value
    return high if high < value else value
