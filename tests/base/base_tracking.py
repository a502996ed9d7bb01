"""How well the base follows cmd_vel: a motion held after another, the mean twist over a window.

In process (BaseRun, the default robot and drives, 6 Halls unless told): the entry motion for
ENTRY s, then the motion asked for, cmd_vel every 0.1 s as a stack sends it; after SETTLE s
of it, the odometry's mean v and w over WINDOW s (the arc length and the heading change over
the window, divided by its length) and the largest and smallest odom twist in it. The goal
(docs/base.md, "Tracking"): v and w each within 1 % of the command; where the command is 0
(straight, or turning in place), within 1 % of what the other component gives the wheels, i.e.
|w| <= 1 % of 2 |v| / W and |v| <= 1 % of |w| W / 2. At rest, the base holds its position.
(A uniquely named module rather than a conftest.py, so it cannot clash with other test dirs.)
"""

from __future__ import annotations

from dataclasses import dataclass

from bldc_sim_pkg.base import BaseParams, BaseRun, RunOptions, default_drive

ENTRY = 3.0           # s of the entry motion
SETTLE = 3.0          # s of the motion asked for before the window
WINDOW = 8.0          # s: longer than the slow swing the old loop had on arcs (8 s)
PERIOD = 0.1          # s between cmd_vel
TOLERANCE = 0.01


@dataclass(frozen=True)
class Tracked:
    v: float                      # m/s, asked
    w: float                      # rad/s, asked
    entry: tuple[float, float]    # the motion before
    v_mean: float                 # m/s, over the window
    w_mean: float                 # rad/s
    v_range: tuple[float, float]  # the odom twist's smallest and largest in the window
    w_range: tuple[float, float]
    drift: float                  # m: where v = w = 0, the distance moved in the window

    @property
    def v_error(self) -> float:
        """The error of v against its tolerance's scale (1 % = 0.01)."""
        scale = abs(self.v) or abs(self.w) * BaseParams().wheel_separation / 2
        return (self.v_mean - self.v) / scale if scale else 0.0

    @property
    def w_error(self) -> float:
        scale = abs(self.w) or 2 * abs(self.v) / BaseParams().wheel_separation
        return (self.w_mean - self.w) / scale if scale else 0.0

    @property
    def meets_goal(self) -> bool:
        if self.v == 0.0 and self.w == 0.0:
            return self.drift < 1e-3
        return abs(self.v_error) <= TOLERANCE and abs(self.w_error) <= TOLERANCE


class Twists:
    """The odom twists a run gives (BaseRun's Outputs)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float]] = []

    def odom(self, state) -> None:
        self.rows.append((state.t, state.v, state.w))

    def joint_states(self, state) -> None:
        pass

    def status(self) -> None:
        pass

    def log(self, level: str, text: str) -> None:
        pass


def hold(run: BaseRun, v: float, w: float, until: float) -> None:
    while run.running and run.t < until - 1e-9:
        run.command(v, w)
        run.run_until(min(until, run.t + PERIOD))


def track(v: float, w: float, entry: tuple[float, float] = (0.0, 0.0), *,
          hall_count: int = 6, window: float = WINDOW) -> Tracked:
    twists = Twists()
    run = BaseRun(default_drive(hall_count=hall_count), default_drive(hall_count=hall_count),
                  BaseParams(), options=RunOptions(rate=0.0), outputs=twists)
    hold(run, *entry, ENTRY)
    hold(run, v, w, ENTRY + SETTLE)
    odo = run.odometry
    s0, h0, x0, y0, t0 = odo.travelled, odo.heading, odo.x, odo.y, run.t
    hold(run, v, w, t0 + window)
    span = run.t - t0
    inside = [row for row in twists.rows if row[0] > t0 + 1e-9]
    vs, ws = [r[1] for r in inside], [r[2] for r in inside]
    return Tracked(v, w, entry, (odo.travelled - s0) / span, (odo.heading - h0) / span,
                   (min(vs), max(vs)), (min(ws), max(ws)),
                   ((odo.x - x0) ** 2 + (odo.y - y0) ** 2) ** 0.5)
