"""Analyse runs and compare them: the figures, the % changes against the first run, the
closed-form check of 3-Hall commutations, and the table and report that show them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import closed_forms
from .metrics import Figures, figures
from .runs import Run, RunError, check_comparable
from .window import Window, explicit_window, steady_window

PAPER_CHANGE_PERCENT = -17.0      # the seed: 0.6 -> 0.5 N*m p-p at 2 N*m


@dataclass(frozen=True)
class Analysis:
    run: Run
    window: Window
    figures: Figures | None                        # None: the run never settled
    commutations: list[closed_forms.Commutation] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return self.figures is not None and not self.warnings


def analyse(run: Run, *, t_start: float | None = None, t_end: float | None = None,
            speed_tolerance: float = 0.01) -> Analysis:
    """The figures of one run over its steady-state window (or the window given)."""
    c = run.columns
    if t_start is not None:
        window = explicit_window(c['t'], c['theta_e'], t_start, t_end)
    else:
        window = steady_window(c['t'], c['omega_m'], c['theta_e'])
    if not window.settled:
        return Analysis(run, window, None, warnings=[f'never reached steady state: '
                                                     f'{window.reason}'])
    f = figures(c, run.motor, window, carrier_hz=run.carrier_hz)
    warnings = []
    if run.speed_setpoint is not None:
        band = max(speed_tolerance * abs(run.speed_setpoint), 1.0)
        if abs(f.mean_speed - run.speed_setpoint) > band:
            warnings.append(f'speed not reached: {f.mean_speed:.1f} rad/s against the '
                            f'set-point {run.speed_setpoint:.1f}')
    found = []
    if run.hall_count == 3:
        found = [x for x in closed_forms.commutations(c, run.motor)
                 if window.t_start <= x.t <= window.t_end]
    return Analysis(run, window, f, found, warnings)


def percent(new: float, old: float) -> float:
    return math.nan if old == 0.0 or not math.isfinite(old) else 100.0 * (new / old - 1.0)


ROWS = (  # the comparison table as data: (label, Figures.table_row key, unit, format)
    ('mean torque', 'mean_torque', 'N*m', '{:.3f}'),
    ('p-p ripple, per-period median', 'ripple_pp_median', 'N*m', '{:.3f}'),
    ('p-p ripple, worst period', 'ripple_pp_worst', 'N*m', '{:.3f}'),
    ('p-p ripple / mean torque', 'ripple_pp_percent', '%', '{:.1f}'),
    ('p-p ripple, carrier removed', 'ripple_pp_no_pwm', 'N*m', '{:.3f}'),
    ('RMS ripple', 'ripple_rms', 'N*m', '{:.3f}'),
    ('commutation dip, mean', 'dip_mean', 'N*m', '{:.3f}'),
    ('commutation dip, std', 'dip_std', 'N*m', '{:.3f}'),
    ('mean speed', 'mean_speed', 'rad/s', '{:.2f}'),
    ('input power', 'power_in', 'W', '{:.1f}'),
    ('copper loss', 'power_copper', 'W', '{:.1f}'),
    ('mechanical power', 'power_mech', 'W', '{:.1f}'),
    ('efficiency', 'efficiency', '%', '{:.1%}'),
)
CHANGED = ('ripple_pp_median', 'ripple_rms', 'power_copper', 'power_in')


def comparison_rows(analyses: list[Analysis]) -> list[list[str]]:
    """The comparison table as text cells: a header, then one row per figure."""
    header = ['figure', 'unit'] + [a.run.label for a in analyses]
    if len(analyses) >= 2:
        header += [f'{a.run.label} vs {analyses[0].run.label}' for a in analyses[1:]]
    rows = [header]
    for label, key, unit, fmt in ROWS:
        values = [a.figures.table_row().get(key, math.nan) if a.figures else math.nan
                  for a in analyses]
        cells = [label, '' if unit == '%' and key == 'efficiency' else unit]
        cells += ['n/a' if not math.isfinite(v) else fmt.format(v) for v in values]
        for v in values[1:]:
            change = percent(v, values[0]) if key in CHANGED else math.nan
            cells.append(f'{change:+.1f} %' if math.isfinite(change) else '')
        rows.append(cells)
    return rows


def text_table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ['  '.join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in rows]
    lines.insert(1, '-' * len(lines[0]))
    return '\n'.join(lines)


def markdown_table(rows: list[list[str]]) -> str:
    lines = ['| ' + ' | '.join(rows[0]) + ' |', '|' + ' --- |' * len(rows[0])]
    lines += ['| ' + ' | '.join(r) + ' |' for r in rows[1:]]
    return '\n'.join(lines)


def closed_form_table(analysis: Analysis) -> str:
    """Mean measured dip and commutation time of 3-Hall commutations against eq. 9 x I,
    eq. 7 and the exact solution, per kind of commutation (incoming phase on the high or the
    low side: with PWM on the high switches the two see different voltages)."""
    rows = ['| incoming side | commutations | I [A] | U [V] | dip measured [N m] | '
            'eq. 9 x I [N m] | exact [N m] | t_c measured [us] | eq. 7 [us] | exact [us] |',
            '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for side in ('+', '-'):
        group = [c for c in analysis.commutations if c.incoming.endswith(side)]
        if not group:
            continue

        def mean(name: str, scale: float = 1.0, group=group) -> float:
            return scale * float(np.mean([getattr(c, name) for c in group]))
        rows.append(f'| {"high" if side == "+" else "low"} | {len(group)} | '
                    f'{mean("current"):.2f} | {mean("line_voltage"):.2f} | {mean("dip"):.3f} | '
                    f'{mean("eq9"):.3f} | {mean("exact_dip"):.3f} | {mean("time", 1e6):.0f} | '
                    f'{mean("eq7", 1e6):.0f} | {mean("exact_time", 1e6):.0f} |')
    return '\n'.join(rows)


def compare(runs: list[Run], *, same_motor: bool = True, **window) -> list[Analysis]:
    """Analyse each run in the same way. same_motor refuses runs of different motors (their
    differences would not be the mode's); False compares them all the same, for a caller that
    says so (motor_differences names the parameters)."""
    if same_motor:
        check_comparable(runs)
    elif len(runs) < 2:
        raise RunError(f'a comparison needs two or more runs, got {len(runs)}')
    return [analyse(run, **window) for run in runs]


SAME_POINT = 0.02          # relative: runs further apart in speed or load are other points


def point_differences(analyses: list[Analysis]) -> list[str]:
    """One line per difference of operating point between each run and the first: mean speed
    or mean torque (the load) more than 2 % apart. Comparing other points can be the aim, so
    this says it, it does not refuse."""
    first, lines = analyses[0], list[str]()
    if first.figures is None:
        return lines
    for a in analyses[1:]:
        if a.figures is None:
            continue
        for what, key, unit in (('mean speed', 'mean_speed', 'rad/s'),
                                ('mean torque (the load)', 'mean_torque', 'N*m')):
            old, new = getattr(first.figures, key), getattr(a.figures, key)
            if abs(new - old) > SAME_POINT * max(abs(old), abs(new), 1e-12):
                lines.append(f'{a.run.label} and {first.run.label} are not the same operating '
                             f'point: {what} {new:.4g} vs {old:.4g} {unit} '
                             f'({percent(new, old):+.1f} %)')
    return lines


def compared(analyses: list[Analysis]) -> bool:
    """Whether the first two runs did what was asked, so that a change between them is
    computed (headline)."""
    return len(analyses) >= 2 and all(a.valid for a in analyses[:2])


def headline(analyses: list[Analysis]) -> str:
    """One line: the p-p change of the second run against the first, next to the paper's."""
    if not compared(analyses):
        bad = [a.run.label for a in analyses[:2] if not a.valid]
        return (f'no comparison: {" and ".join(bad)} did not do what was asked (the warnings '
                f'say why)')
    old, new = (a.figures for a in analyses[:2])
    assert old is not None and new is not None
    change = percent(new.ripple_pp_median, old.ripple_pp_median)
    return (f'p-p ripple {analyses[1].run.label} vs {analyses[0].run.label}: {change:+.1f} % '
            f'(the paper: {PAPER_CHANGE_PERCENT:+.0f} %, 0.6 -> 0.5 N*m at 2 N*m)')
