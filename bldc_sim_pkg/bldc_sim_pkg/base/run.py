"""BaseRun: a differential-drive base on two simulated wheel drives, without ROS.

Each wheel is a drive of its own: a Plant of the motor (with the base's reflected inertia and
rolling resistance added, base/load.py) in a LockstepPlant, answered by a commutator's
CommutatorSide (a CommutatorDrive's, given to the run: in base_node each wheel's
CommutatorNode(local=True)). The run advances both with `run_in_process` one chunk of sim
time at a time; between chunks it

- turns the cmd_vel in force into each wheel's speed set-point through the drive's own
  command API (`CommutatorDrive.command_speed`, so its range and control mode apply), after
  the base's velocity and acceleration limits (kinematics.CommandLimiter);
- stops the base (to zero at its deceleration limits) when no cmd_vel came for
  `cmd_vel_timeout` of sim time, and when either wheel's gates are off (~/enable false, or a
  Hall fault), saying why; a stopped base takes cmd_vel again once both wheels' gates are
  on, from the next cmd_vel;
- sets each wheel's load torque from the other wheel's acceleration over the last chunk
  (the cross-inertia term) and gravity at the heading;
- integrates the odometry from the simulated wheel angles (one exact arc per chunk);
- hands its outputs (joint_states, odom, status, log lines) to an `Outputs` when they fall
  due in sim time.

`work()` runs chunks for a wall-time budget, paced to the wall clock x `rate` as composed real
time is (rate 0: as fast as it runs); `run_until(t)` runs to a sim time. A plant error (the
over-speed guard, say) turns both bridges off and ends the run at a fault.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Protocol

import numpy as np

from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS, CommutatorDrive
from bldc_commutator_pkg.interface.wire import ERROR, OK, WARN

from ..cosim.lockstep_plant import LockstepPlant, run_in_process
from ..cosim.realtime import LatencyStats
from ..plant import SAMPLE_COLUMNS, Plant, PlantError, PlantOptions, PlantParams, load_params
from .kinematics import CommandLimiter, Odometry, wheel_speeds
from .load import reflect, wheel_plant_params
from .params import BaseParams, RunOptions

WHEELS = ('left_wheel', 'right_wheel')
OVERRUN_S = 1e-3          # paced: a chunk this far behind the wall clock is late
EPS_S = 1e-12             # s: output times on the chunk grid
TORQUE_COLUMN = SAMPLE_COLUMNS.index('torque')
SampleSink = Callable[[int, np.ndarray], None]     # (wheel index, the chunk's sample rows)


# What a wheel drive of the base changes from the commutator's defaults: without
# reverse_braking the voltage-mode speed loop's output stays on the set-point's side of zero,
# so the drive cannot slow the robot down and it coasts (from 0.5 m/s it ran 0.3 m past its
# stop: docs/base.md); with it the loop brakes by plugging (no current limit).
WHEEL_DRIVE_DEFAULTS: dict[str, Any] = {'reverse_braking': True}


def default_drive(**values: Any) -> CommutatorDrive:
    """A wheel's commutator drive with every parameter at its default, WHEEL_DRIVE_DEFAULTS
    and `values` applied, handing over only the stops it is asked (local: no predictions), as
    CommutatorNode(local=True)."""
    chosen = {name: spec.default for name, spec in COMMUTATOR_PARAMETER_SPECS.items()}
    for name, value in {**WHEEL_DRIVE_DEFAULTS, **values}.items():
        if name not in COMMUTATOR_PARAMETER_SPECS:
            raise ValueError(f'unknown commutator parameter {name!r}')
        chosen[name] = COMMUTATOR_PARAMETER_SPECS[name].check(value, 'default_drive')
    return CommutatorDrive(chosen, local=True)


class BaseRunState(StrEnum):
    """Where a base run is: its diagnostics print the value."""

    IDLE = 'idle'             # waiting for cmd_vel (or holding after a timeout)
    RUNNING = 'running'       # following cmd_vel
    STOPPED = 'stopped'       # a wheel's gates are off: commands refused until both are on
    FAULT = 'fault'           # a wheel's drive failed: the run ends with exit code 1
    FINISHED = 'finished'     # the duration is over



@dataclass(frozen=True)
class WheelState:
    """One wheel now, as joint_states carries it (wheel side of the gear)."""

    position: float          # rad, the wheel's angle since the start
    velocity: float          # rad/s
    effort: float            # N*m: G x the motor's electromagnetic torque (an ideal gear)


@dataclass(frozen=True)
class BaseState:
    """The base now: the odometry and both wheels."""

    t: float                 # s, sim time
    x: float                 # m, odom frame
    y: float
    yaw: float               # rad, within (-pi, pi]
    v: float                 # m/s, over the last odom period (from the wheel angles)
    w: float                 # rad/s, likewise
    wheels: tuple[WheelState, WheelState]


class Outputs(Protocol):
    """Where a run's outputs go (base_node's publishers; a recorder in the demo and tests)."""

    def joint_states(self, state: BaseState) -> None: ...

    def odom(self, state: BaseState) -> None: ...

    def status(self) -> None: ...

    def log(self, level: str, text: str) -> None: ...


class NoOutputs:
    """Outputs that go nowhere."""

    def joint_states(self, state: BaseState) -> None:
        pass

    def odom(self, state: BaseState) -> None:
        pass

    def status(self) -> None:
        pass

    def log(self, level: str, text: str) -> None:
        pass


class Wheel:
    """One wheel drive: the plant in its lock-step driver and the commutator's drive."""

    def __init__(self, name: str, drive: CommutatorDrive, params: PlantParams,
                 pwm: str) -> None:
        self.name = name
        self.drive = drive
        self.plant = Plant(params, PlantOptions(hall_count=drive.params.inputs, pwm=pwm))
        self.lockstep = LockstepPlant(self.plant)
        m = self.plant.measurement()
        self.theta = m.theta_m        # rad, motor, at the end of the last chunk
        self.omega = m.omega_m        # rad/s, motor
        self.torque = m.torque        # N*m, motor, electromagnetic
        self.accel = 0.0              # rad/s^2, motor, mean over the last chunk
        self.load_torque = params.load_torque
        self.setpoint: float | None = None     # rad/s, motor: the last speed commanded
        self.refused = ''             # the last refusal of a command (said once)
        self.pp_low = math.inf        # motor torque extremes since the last report [N*m]
        self.pp_high = -math.inf

    def gates_off(self) -> str:
        """Why the gates are off ('' while they are on)."""
        if not self.drive.enabled:
            return '~/enable false'
        fault = self.drive.commutator.tracker.fault
        return f'Hall fault: {fault}' if fault is not None else ''

    def torque_range(self) -> float:
        """max - min of the motor torque samples since the last call [N*m] (nan: none)."""
        span = self.pp_high - self.pp_low if self.pp_high >= self.pp_low else math.nan
        self.pp_low, self.pp_high = math.inf, -math.inf
        return span


class BaseRun:
    """The base's run (see the module docstring). left, right: the wheels' commutator drives
    (their `side` answers the stops, their command API takes the set-points); motor: the
    wheels' motor (default: the packaged default motor); sample_sink: called with each
    chunk's 20 kHz sample rows of each wheel (they are drained every chunk)."""

    def __init__(self, left: CommutatorDrive, right: CommutatorDrive,
                 base: BaseParams | None = None, *, motor: PlantParams | None = None,
                 options: RunOptions | None = None, pwm: str = 'averaged',
                 outputs: Outputs | None = None, sample_sink: SampleSink | None = None) -> None:
        self.base = base = base or BaseParams()
        self.opts = options or RunOptions()
        self.motor = motor = motor or load_params()
        self.out: Outputs = outputs or NoOutputs()
        self.sample_sink = sample_sink
        self.load = reflect(base)
        self.wheel_params = wheel_plant_params(motor, base)
        self.wheels = (Wheel(WHEELS[0], left, self.wheel_params, pwm),
                       Wheel(WHEELS[1], right, self.wheel_params, pwm))
        self.gear = base.gear_ratio
        self.limiter = CommandLimiter(base, motor.rated_speed / base.gear_ratio)
        self.odometry = Odometry()
        self.chunks = 0
        self.t = 0.0
        self.state = BaseRunState.IDLE
        self.reason = 'waiting for cmd_vel'
        self.command_v = self.command_w = 0.0     # the cmd_vel in force
        self.command_at: float | None = None      # sim time it came
        self.commands = 0             # cmd_vel taken
        self.refused_commands = 0
        self.stale_commands = 0       # stamped cmd_vel older than cmd_vel_timeout
        self.timeouts = 0
        self.stops = 0                # stops for gates off
        self.torque_mode = any(w.drive.mode == 'torque' for w in self.wheels)
        self._next_joint = 0.0
        self._next_odom = 0.0
        self._odom_at = (0.0, 0.0, 0.0)       # (t, travelled, heading) at the last odom
        self.twist = (0.0, 0.0)
        self.pacing = LatencyStats()
        self.overruns = 0
        self.wall0: float | None = None
        self.wall_end: float | None = None
        self.plant_s = 0.0
        if self.torque_mode:
            self.reason = ('control_mode torque: the base does not command the wheels '
                           '(cmd_vel refused); command each wheel\'s torque_command')

    # -- commands -----------------------------------------------------------------------------
    def command(self, v: float, w: float, stamp: float | None = None) -> str | None:
        """A cmd_vel (linear.x [m/s], angular.z [rad/s]) from now on; None if taken (values
        beyond the limits are taken and limited), else why it was refused. stamp: a stamped
        command's time [s of sim time], as diff_drive_controller takes a TwistStamped: one
        older than cmd_vel_timeout is refused, a zero stamp counts as now, and the timeout
        runs from the stamp (from now for one in the future)."""
        if not (isinstance(v, (int, float)) and isinstance(w, (int, float))
                and math.isfinite(v) and math.isfinite(w)):
            self.refused_commands += 1
            return f'cmd_vel ({v!r}, {w!r}) refused: linear.x and angular.z must be finite'
        if self.state is BaseRunState.STOPPED or not self.running or self.torque_mode:
            self.refused_commands += 1
            return f'cmd_vel refused: {self.reason}'
        at = self.t if not stamp else min(float(stamp), self.t)
        if self.t - at > self.base.cmd_vel_timeout + EPS_S:
            self.stale_commands += 1
            return (f'cmd_vel stamped {at:.3f} s ignored: older than cmd_vel_timeout '
                    f'({self.base.cmd_vel_timeout:g} s) at t = {self.t:.3f} s')
        self.command_v, self.command_w = float(v), float(w)
        self.command_at = at
        self.commands += 1
        if self.state is not BaseRunState.RUNNING:
            self.state, self.reason = BaseRunState.RUNNING, 'following cmd_vel'
        return None

    def _supervise(self) -> tuple[float, float]:
        """The stops (gates off, the cmd_vel timeout); the twist to move toward."""
        off = [(wheel.name, why) for wheel in self.wheels if (why := wheel.gates_off())]
        if off:
            reason = '; '.join(f'{name} gates off ({why})' for name, why in off) + \
                ': base stopped'
            if self.state is not BaseRunState.STOPPED or reason != self.reason:
                if self.state is not BaseRunState.STOPPED:
                    self.stops += 1
                self.state, self.reason = BaseRunState.STOPPED, reason
                self.command_at = None
                self.out.log(WARN, f't = {self.t:.3f} s: {reason}; cmd_vel refused until both '
                                   'wheels\' gates are on')
                self.out.status()
            return 0.0, 0.0
        if self.state is BaseRunState.STOPPED:
            self.state = BaseRunState.IDLE
            self.reason = "both wheels' gates on: waiting for cmd_vel"
            self.out.log(OK, f't = {self.t:.3f} s: {self.reason}')
            self.out.status()
        if (self.state is BaseRunState.RUNNING and self.command_at is not None
                and self.t - self.command_at > self.base.cmd_vel_timeout + EPS_S):
            self.timeouts += 1
            self.state = BaseRunState.IDLE
            self.reason = (f'cmd_vel timeout: none for {self.base.cmd_vel_timeout:g} s: '
                           'stopped')
            self.out.log(WARN, f't = {self.t:.3f} s: {self.reason}')
            self.out.status()
        if self.state is BaseRunState.RUNNING:
            return self.command_v, self.command_w
        return 0.0, 0.0

    def _command_wheels(self, v: float, w: float) -> None:
        if self.torque_mode:
            return
        for wheel, speed in zip(self.wheels, wheel_speeds(self.base, v, w), strict=True):
            setpoint = self.gear * speed
            if setpoint == wheel.setpoint:
                continue
            refused = wheel.drive.command_speed(setpoint)
            if refused is None:
                wheel.setpoint, wheel.refused = setpoint, ''
            elif refused != wheel.refused:
                wheel.refused = refused
                self.out.log(WARN, f'{wheel.name}: {refused}')

    # -- the loop -----------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self.state not in (BaseRunState.FAULT, BaseRunState.FINISHED)

    @property
    def t_end(self) -> float:
        return self.opts.duration if self.opts.duration > 0.0 else math.inf

    def step(self) -> None:
        """One chunk: commands and loads set, both wheels advanced, odometry and outputs."""
        if not self.running:
            return
        if self.chunks == 0:
            self._emit()                      # the state at t = 0
        chunk = self.opts.chunk
        v, w = self.limiter.step(*self._supervise(), chunk)
        self._command_wheels(v, w)
        left, right = self.wheels
        heading = self.odometry.heading
        t_next = (self.chunks + 1) * chunk
        t0 = time.perf_counter()
        try:
            for wheel, other in ((left, right), (right, left)):
                wheel.load_torque = self.load.motor_load_torque(other.accel, heading)
                wheel.plant.set_load_torque(wheel.load_torque)
            for wheel in self.wheels:
                run_in_process(wheel.lockstep, wheel.drive.side, t_next)
        except (PlantError, ValueError) as exc:
            self.plant_s += time.perf_counter() - t0
            self._fault(wheel.name, exc)
            return
        self.plant_s += time.perf_counter() - t0
        self.chunks += 1
        self.t = t_next
        turned = []
        for index, wheel in enumerate(self.wheels):
            m = wheel.lockstep.measurement
            turned.append((m.theta_m - wheel.theta) / self.gear)
            wheel.accel = (m.omega_m - wheel.omega) / chunk
            wheel.theta, wheel.omega, wheel.torque = m.theta_m, m.omega_m, m.torque
            rows = wheel.plant.drain_samples()
            if len(rows):
                torque = rows[:, TORQUE_COLUMN]
                wheel.pp_low = min(wheel.pp_low, float(torque.min()))
                wheel.pp_high = max(wheel.pp_high, float(torque.max()))
                if self.sample_sink is not None:
                    self.sample_sink(index, rows)
            for level, text in wheel.drive.news():
                self.out.log(level, f'{wheel.name}: {text}')
        self.odometry.step(self.base, turned[0], turned[1])
        self._emit()
        if self.t >= self.t_end - EPS_S:
            self._finish()

    def _emit(self) -> None:
        """joint_states and odom where due (on the chunk grid of sim time)."""
        t = self.t
        if t >= self._next_odom - EPS_S:
            t_last, s_last, h_last = self._odom_at
            odo = self.odometry
            if t > t_last:
                self.twist = ((odo.travelled - s_last) / (t - t_last),
                              (odo.heading - h_last) / (t - t_last))
            self._odom_at = (t, odo.travelled, odo.heading)
            self.out.odom(self.state_now())
            self._next_odom += 1.0 / self.opts.publish_rate
        if t >= self._next_joint - EPS_S:
            self.out.joint_states(self.state_now())
            self._next_joint += 1.0 / self.opts.joint_states_rate

    def state_now(self) -> BaseState:
        odo, gear = self.odometry, self.gear
        wheels = tuple(WheelState(w.theta / gear, w.omega / gear, gear * w.torque)
                       for w in self.wheels)
        return BaseState(self.t, odo.x, odo.y, odo.yaw, self.twist[0], self.twist[1],
                         (wheels[0], wheels[1]))

    def run_until(self, t_end: float) -> None:
        """Chunks until sim time t_end (rounded up to the chunk grid), a fault or the end."""
        if self.wall0 is None:
            self.wall0 = time.perf_counter()
        while self.running and self.t < t_end - EPS_S:
            self.step()

    def work(self, budget: float = 0.02) -> float | None:
        """Chunks for up to `budget` wall seconds; None once the run is over, else the wall
        seconds until the next chunk is due (0: at once). Paced (rate > 0), sim time keeps to
        the wall clock x rate, sleeping while ahead; the lag behind it is measured at every
        chunk (`pacing`, and `overruns` over OVERRUN_S)."""
        if not self.running:
            return None
        now = time.perf_counter()
        if self.wall0 is None:
            self.wall0 = now
        end = now + budget
        rate = self.opts.rate
        while self.running:
            now = time.perf_counter()
            if rate > 0.0:
                ahead = self.t - (now - self.wall0) * rate     # sim s ahead of the clock
                if ahead > 0.0:
                    return ahead / rate
                lag = -ahead / rate
                self.pacing.add(lag)
                if lag > OVERRUN_S:
                    self.overruns += 1
            if now >= end:
                return 0.0
            self.step()
        return None

    def set_rate(self, rate: float) -> None:
        """Go on from where sim time is at the new rate (0: unpaced)."""
        if self.wall0 is not None and rate > 0.0:
            self.wall0 = time.perf_counter() - self.t / rate
        self.opts = dataclasses.replace(self.opts, rate=rate)

    def _fault(self, name: str, exc: Exception) -> None:
        for wheel in self.wheels:
            wheel.lockstep.bridge_off()
        self.state = BaseRunState.FAULT
        self.reason = f'{name}: {exc}: both bridges off'
        self.wall_end = time.perf_counter()
        self.out.log(ERROR, self.reason)
        self.out.status()

    def _finish(self) -> None:
        self.state, self.reason = BaseRunState.FINISHED, f'finished at {self.t:g} s'
        self.wall_end = time.perf_counter()
        wall = self.wall_seconds()
        odo = self.odometry
        self.out.log(OK, f'finished: {self.t:g} s sim in {wall:.3f} s wall (RTF '
                         f'{self.t / wall if wall else math.nan:.3g}); odom x {odo.x:.4f} m, '
                         f'y {odo.y:.4f} m, yaw {odo.yaw:.4f} rad')
        self.out.status()

    # -- what it says -------------------------------------------------------------------------
    def wall_seconds(self) -> float:
        if self.wall0 is None:
            return 0.0
        return (self.wall_end or time.perf_counter()) - self.wall0

    def diagnostics(self) -> tuple[str, str, dict[str, str]]:
        """(level, message, key-value pairs) of the base now. The wheels' torque p-p is over
        the samples since the last call."""
        level = {BaseRunState.FAULT: ERROR, BaseRunState.STOPPED: WARN}.get(self.state, OK)
        odo = self.odometry
        wall = self.wall_seconds()
        pairs = {
            'state': self.state, 'sim_time [s]': f'{self.t:.6f}',
            'wall_time [s]': f'{wall:.3f}',
            'rtf': f'{self.t / wall:.4g}' if wall else 'nan',
            'x [m]': f'{odo.x:.6g}', 'y [m]': f'{odo.y:.6g}', 'yaw [rad]': f'{odo.yaw:.6g}',
            'path [m]': f'{odo.path:.6g}',
            'cmd_vel linear.x [m/s]': f'{self.command_v:.6g}',
            'cmd_vel angular.z [rad/s]': f'{self.command_w:.6g}',
            'commanded v [m/s]': f'{self.limiter.v:.6g}',
            'commanded w [rad/s]': f'{self.limiter.w:.6g}',
            'cmd_vel_received': str(self.commands), 'cmd_vel_refused': str(self.refused_commands),
            'cmd_vel_stale': str(self.stale_commands),
            'timeouts': str(self.timeouts), 'gate_stops': str(self.stops),
            'chunks': str(self.chunks), 'chunk [s]': f'{self.opts.chunk:g}',
        }
        for wheel in self.wheels:
            n = wheel.name
            pairs.update({
                f'{n} speed [rad/s]': f'{wheel.omega / self.gear:.6g}',
                f'{n} motor speed [rad/s]': f'{wheel.omega:.6g}',
                f'{n} motor set-point [rad/s]': ('none' if wheel.setpoint is None
                                                 else f'{wheel.setpoint:.6g}'),
                f'{n} motor torque [N*m]': f'{wheel.torque:.6g}',
                f'{n} motor torque p-p [N*m]': f'{wheel.torque_range():.4g}',
                f'{n} motor load torque [N*m]': f'{wheel.load_torque:.6g}',
                f'{n} gates': wheel.gates_off() or 'on',
            })
        if self.opts.rate > 0.0:
            lag = self.pacing.summary()
            pairs.update({'pacing_lag_median [us]': f'{1e6 * lag["median"]:.4g}',
                          'pacing_lag_p99 [us]': f'{1e6 * lag["p99"]:.4g}',
                          'pacing_lag_max [us]': f'{1e6 * lag["max"]:.4g}',
                          'overruns': str(self.overruns)})
        return level, self.reason, pairs
