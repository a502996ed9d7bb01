"""Speed x load map: both commutation modes at every point, in-process closed loops in parallel.

The control mode is a dimension of the point: 'voltage' (the speed loop sets the duty),
'current' (the cascade: the speed loop asks the current loop for a current, with `feedback`),
or 'torque' (the current loop alone, commanded the point's load torque, on a fixed-speed plant
at the point's speed: a dynamometer; there the speed is imposed, so the
load line decides nothing). In the regulated modes the point also reports the commutations
during which the current loop saturated its duty, and counts as 'duty saturated' when the PI
asked for the full duty at more than half of its ticks over the measured window.

The sweep runs cosim.closed_loop (the same plant and commutator libraries the ROS nodes
run, which the node tests check for equality). Each point is independent and its result a
plain dict, so points run on local processes or on a Dask cluster alike.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

SETTLE_S = 0.35           # start-up: the 2000 rad/s^2 set-point ramp and the loop's settling
# The cascade's soft speed loop (CurrentLoopParams.speed_kp_current) starts from standstill
# against an active load in about 2 s; the torque mode needs only the current loop's.
SETTLE_S_BY_CONTROL = {'voltage': SETTLE_S, 'current': 2.2, 'torque': 0.03}
CONTROLS = ('voltage', 'current', 'torque')
FEEDBACKS = ('dc_link', 'phase_peak', 'torque_estimate')
MEASURE_PERIODS = 16      # electrical periods measured after it
MAX_DURATION_S = 4.0


@dataclass(frozen=True)
class Point:
    speed: float          # rad/s set-point
    load: float           # N*m, constant
    hall_count: int       # 3 or 6
    control: str = 'voltage'    # voltage, current or torque (CurrentLoopParams.control_mode)
    feedback: str = ''          # the current loop's feedback; '' in voltage mode

    def __post_init__(self) -> None:
        if self.control not in CONTROLS:
            raise ValueError(f'control must be one of {CONTROLS}, got {self.control!r}')
        if self.control == 'voltage' and self.feedback:
            raise ValueError(f"feedback {self.feedback!r} needs control 'current' or 'torque'")
        if self.control != 'voltage' and self.feedback not in FEEDBACKS:
            raise ValueError(f'feedback must be one of {FEEDBACKS} in control '
                             f'{self.control!r}, got {self.feedback!r}')

    def duration(self, pole_pairs: int) -> float:
        period = 2.0 * math.pi / (pole_pairs * max(abs(self.speed), 1e-9))
        return min(SETTLE_S_BY_CONTROL[self.control] + (MEASURE_PERIODS + 4) * period,
                   MAX_DURATION_S)


def build_closed_loop(point: Point, motor_file: str | None = None, *, pwm: str = 'averaged',
                      pwm_scheme: str = 'h_pwm_l_on', trace: bool = False,
                      pretorque: bool = False) -> tuple[Any, Any]:
    """The in-process closed loop of a point and its plant parameters: in voltage and current
    mode a constant load and a speed set-point; in torque mode a fixed-speed plant at the
    point's speed and a torque command equal to its load. pretorque (current mode): the
    cascade preloaded with the load (Commutator.set_pretorque)."""
    from bldc_commutator_pkg import (
        Commutator,
        CommutatorParams,
        CurrentLoopParams,
        SpeedLoopParams,
    )

    from ..cosim.closed_loop import ClosedLoop
    from ..plant import load_params

    if point.control == 'torque':
        params = load_params(motor_file, load_mode='fixed_speed', fixed_speed=point.speed,
                             overrides_from='map point')
        current_loop = CurrentLoopParams(control_mode='torque', current_feedback=point.feedback,
                                         ke=params.ke)
    else:
        params = load_params(motor_file, load_mode='constant', load_torque=point.load,
                             overrides_from='map point')
        current_loop = (CurrentLoopParams() if point.control == 'voltage' else
                        CurrentLoopParams(control_mode='current',
                                          current_feedback=point.feedback, ke=params.ke))
    commutator = Commutator(CommutatorParams(hall_count=point.hall_count,
                                             pole_pairs=params.pole_pairs,
                                             pwm_scheme=pwm_scheme), SpeedLoopParams(),
                            current_loop=current_loop)
    if point.control == 'torque':
        commutator.set_torque(point.load)
    else:
        commutator.set_speed(point.speed)
    if pretorque and point.control == 'current':
        commutator.set_pretorque(point.load)
    return ClosedLoop(params, commutator, pwm=pwm, trace=trace), params


def run_point(point: Point, motor_file: str | None = None) -> dict[str, Any]:
    """One closed loop; its figures and whether it did what was asked (a plain dict)."""
    from ..plant import PlantError
    from .compare import analyse
    from .runs import from_samples

    # In the cascade the point's load is known and acts from standstill: preloaded, the soft
    # speed loop holds the rotor from the first tick instead of letting the load roll it back
    # by thousands of electrical degrees (docs/commutator.md, "Current-regulated drive").
    loop, params = build_closed_loop(point, motor_file, trace=point.control == 'voltage',
                                     pretorque=True)
    commutator, loop_params = loop.commutator, loop.commutator.loop_params
    result: dict[str, Any] = {**asdict(point), 'valid': False, 'problem': ''}
    duration = point.duration(params.pole_pairs)
    before = (0, 0, 0, 0)
    try:
        if point.control != 'voltage':
            # Stop at the start of the measured window for the counts (the analysis window
            # starts at or after SETTLE_S_BY_CONTROL: the run's settled part).
            loop.run_until(SETTLE_S_BY_CONTROL[point.control])
            st = commutator.status
            before = (st.saturated_commutations, st.commutations, st.saturated_ticks,
                      st.current_ticks)
        loop.run_until(duration)
    except PlantError as exc:
        result['problem'] = f'run stopped: {exc}'
        return result
    samples = loop.plant.samples()
    if point.control == 'current':
        # The analysis sees the settled part only: the start-up against the active load runs
        # the rotor backwards, where the closed forms of the commutation have no meaning.
        keep = samples['t'] >= SETTLE_S_BY_CONTROL['current']
        samples = {name: values[keep] for name, values in samples.items()}
    run = from_samples(f'{point.hall_count}-Hall', samples, params,
                       point.hall_count, speed_setpoint=point.speed)
    analysis = analyse(run)
    if analysis.figures is None:
        result['problem'] = 'not settled'
        return result
    result.update(analysis.figures.table_row())
    problems = list(analysis.warnings)
    if point.control == 'voltage':
        assert loop.trace is not None
        trace = loop.trace.arrays()
        in_window = trace['t'] >= analysis.window.t_start
        duty = np.abs(trace['duty'][in_window])
        result['duty_max'] = float(duty.max()) if duty.size else 0.0
        saturated = result['duty_max'] >= loop_params.duty_max
    else:
        # The counts over the measured window: the status before it, subtracted.
        status = commutator.status
        result['saturated_commutations'] = status.saturated_commutations - before[0]
        result['commutations'] = status.commutations - before[1]
        ticks = max(status.current_ticks - before[3], 1)
        result['saturated_tick_share'] = (status.saturated_ticks - before[2]) / ticks
        saturated = result['saturated_tick_share'] > 0.5
    if saturated:
        problems.insert(0, 'duty saturated')
    result['problem'] = '; '.join(problems)
    result['valid'] = not problems
    return result


def grid(speeds: Iterable[float], loads: Iterable[float], control: str = 'voltage',
         feedback: str = '') -> list[Point]:
    """Both Hall modes at every speed x load, in one control mode (and feedback)."""
    return [Point(float(s), float(tl), h, control, feedback) for s in speeds for tl in loads
            for h in (3, 6)]


def run_local(points: list[Point], workers: int, motor_file: str | None = None,
              progress: Callable[[int, int], None] | None = None, *,
              initializer: Callable[..., None] | None = None, initargs: tuple = ()
              ) -> list[dict[str, Any]]:
    """On local processes (workers <= 1: in this process). initializer(*initargs) runs in
    each worker as it starts. An exception here (KeyboardInterrupt too) terminates the
    workers before it goes on."""
    results: list[dict[str, Any]] = []
    if workers <= 1:
        for point in points:
            results.append(run_point(point, motor_file))
            if progress:
                progress(len(results), len(points))
        return results
    from functools import partial
    from multiprocessing import get_context
    # A Pool rather than a ProcessPoolExecutor: on an exception its with-block terminates the
    # workers, where the executor would wait for every point already running.
    with get_context('fork').Pool(max(1, min(workers, len(points))), _start_worker,
                                  (initializer, initargs)) as pool:
        for result in pool.imap_unordered(partial(run_point, motor_file=motor_file), points):
            results.append(result)
            if progress:
                progress(len(results), len(points))
        pool.close()                   # done: the workers end by themselves
        pool.join()
    return results


def _start_worker(initializer: Callable[..., None] | None, initargs: tuple) -> None:
    """In a new worker: SIGTERM ends it (the pool's terminate() sends it; a fork would keep
    the parent's handler, such as rclpy's, which does not end a process), then the caller's
    initializer."""
    import signal
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if initializer is not None:
        initializer(*initargs)


def run_dask(points: list[Point], scheduler: str, motor_file: str | None = None,
             progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """On a Dask distributed cluster (the optional extra `dask[distributed]`); the workers
    need this package installed, as a local cluster from the same environment has."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise RuntimeError('--scheduler needs Dask: pip install "dask[distributed]"') from None
    results = []
    with Client(scheduler) as client:
        futures = client.map(run_point, points, motor_file=motor_file, pure=False)
        for future in as_completed(futures):
            results.append(future.result())
            if progress:
                progress(len(results), len(points))
    return results


def stderr_progress(done: int, total: int) -> None:
    """A bar redrawn in place on a terminal; a line per tenth of the points elsewhere."""
    width = 30
    filled = int(width * done / total)
    text = f'  [{"#" * filled}{"." * (width - filled)}] {done}/{total} points'
    if sys.stderr.isatty():
        print('\r' + text, end='\n' if done == total else '', file=sys.stderr, flush=True)
    elif done == total or done * 10 // total != (done - 1) * 10 // total:
        print(text, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Cell:
    speed: float
    load: float
    three: dict[str, Any]
    six: dict[str, Any]

    @property
    def valid(self) -> bool:
        return bool(self.three['valid'] and self.six['valid'])

    @property
    def change_percent(self) -> float:
        """p-p ripple change of 6-Hall against 3-Hall, % (nan where not both valid)."""
        if not self.valid or not self.three['ripple_pp_median']:
            return math.nan
        return 100.0 * (self.six['ripple_pp_median'] / self.three['ripple_pp_median'] - 1.0)

    @property
    def problem(self) -> str:
        parts = [f'{n}-Hall: {r["problem"]}' for n, r in ((3, self.three), (6, self.six))
                 if not r['valid']]
        return '; '.join(parts)


def cells(results: list[dict[str, Any]]) -> list[Cell]:
    by_key = {(r['speed'], r['load'], r['hall_count']): r for r in results}
    keys = sorted({(r['speed'], r['load']) for r in results})
    return [Cell(s, tl, by_key[s, tl, 3], by_key[s, tl, 6]) for s, tl in keys]


def summary(found: list[Cell]) -> Iterator[str]:
    """Where 6 Halls help, where they hurt, by how much, and where the question has no answer."""
    valid = [c for c in found if c.valid]
    helps = [c for c in valid if c.change_percent < 0]
    hurts = [c for c in valid if c.change_percent >= 0]
    yield (f'{len(found)} points: {len(helps)} where 6 Halls lower the p-p ripple, '
           f'{len(hurts)} where they raise it, {len(found) - len(valid)} where a mode could '
           f'not do what was asked')
    for name, group in (('help', helps), ('hurt', hurts)):
        if group:
            best = min(group, key=lambda c: c.change_percent) if name == 'help' else max(
                group, key=lambda c: c.change_percent)
            yield (f'6 Halls {name}: speeds {min(c.speed for c in group):.0f}..'
                   f'{max(c.speed for c in group):.0f} rad/s, loads '
                   f'{min(c.load for c in group):.2f}..{max(c.load for c in group):.2f} N*m; '
                   f'{"most" if name == "help" else "worst"} {best.change_percent:+.0f} % at '
                   f'{best.speed:.0f} rad/s, {best.load:.2f} N*m (p-p '
                   f'{best.three["ripple_pp_median"]:.3f} -> {best.six["ripple_pp_median"]:.3f} '
                   f'N*m)')
    for c in found:
        if not c.valid:
            yield f'not compared at {c.speed:.0f} rad/s, {c.load:.2f} N*m: {c.problem}'
