"""The comparison plots, as PNG files (matplotlib, no screen needed)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 (the backend must be chosen first)
import numpy as np  # noqa: E402

from .compare import Analysis  # noqa: E402
from .metrics import in_window  # noqa: E402

ORDERS = (6, 12, 18, 24)


def torque_against_angle(analyses: list[Analysis], path: Path) -> None:
    """The torque of the last whole electrical period of each window, over theta_e."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for a in analyses:
        if a.figures is None:
            continue
        w = in_window(a.run.columns, a.window)
        theta = np.degrees(w['theta_e'])
        last = theta >= theta[-1] - 360.0 if theta[-1] > theta[0] else theta <= theta[-1] + 360
        ax.plot(np.mod(theta[last], 360.0), w['torque'][last], '.', ms=2, label=a.run.label)
    ax.set(xlabel='electrical angle [deg]', ylabel='torque [N m]', xlim=(0, 360),
           title='Electromagnetic torque over one electrical period')
    ax.set_xticks(range(0, 361, 30))
    ax.grid(alpha=0.3)
    ax.legend(markerscale=5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def currents_across_a_commutation(analyses: list[Analysis], path: Path) -> None:
    """Phase currents from 20 deg before to 80 deg after a Hall edge of phase A's rising
    flat top (the 6-state CB -> AB instant at 30 deg), one panel per run."""
    shown = [a for a in analyses if a.figures is not None]
    fig, axes = plt.subplots(len(shown), 1, figsize=(8, 2.8 * max(len(shown), 1)),
                             squeeze=False, sharex=True)
    for ax, a in zip(axes[:, 0], shown, strict=True):
        w = in_window(a.run.columns, a.window)
        theta = np.degrees(w['theta_e'])
        # the last 30 + 360 k crossing inside the window, at least 100 deg from its end
        marks = np.floor((theta - 30.0) / 360.0)
        cross = np.nonzero(np.diff(marks) != 0)[0]
        if cross.size < 2:
            continue
        k = cross[-2]
        near = np.abs(theta - theta[k]) <= 100.0
        rel = theta[near] - theta[k]
        sel = (rel >= -20.0) & (rel <= 80.0)
        for name in ('ia', 'ib', 'ic'):
            ax.plot(rel[sel], w[name][near][sel], label=name)
        ax.axvline(0.0, color='k', lw=0.8, ls='--')
        ax.set(ylabel='current [A]', title=a.run.label)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', ncol=3)
    axes[-1, 0].set_xlabel('electrical degrees after the 30-degree Hall edge (CB -> AB)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def spectrum(analyses: list[Analysis], path: Path) -> None:
    """Torque amplitude at electrical orders 6 (the 6-state commutation), 12, 18, 24."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    shown = [a for a in analyses if a.figures is not None]
    width = 0.8 / max(len(shown), 1)
    for i, a in enumerate(shown):
        assert a.figures is not None
        values = [a.figures.harmonics.get(o, math.nan) for o in ORDERS]
        ax.bar(np.arange(len(ORDERS)) + i * width, values, width, label=a.run.label)
    ax.set_xticks(np.arange(len(ORDERS)) + width * (len(shown) - 1) / 2)
    ax.set_xticklabels([f'{o} (x f_e)' for o in ORDERS])
    ax.set(ylabel='torque amplitude [N m]', title='Torque spectrum at multiples of the '
           'commutation frequency')
    ax.grid(alpha=0.3, axis='y')
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_all(analyses: list[Analysis], folder: Path) -> dict[str, Path]:
    """The three comparison plots (none when no run has figures to plot)."""
    if not any(a.figures is not None for a in analyses):
        return {}
    images = {'torque against electrical angle': folder / 'torque_vs_angle.png',
              'phase currents across one commutation': folder / 'commutation_currents.png',
              'torque spectrum': folder / 'spectrum.png'}
    torque_against_angle(analyses, images['torque against electrical angle'])
    currents_across_a_commutation(analyses, images['phase currents across one commutation'])
    spectrum(analyses, images['torque spectrum'])
    return images


def ripple_map(found: list, speeds: list[float], loads: list[float], boundary_speed: float,
               path: Path, control: str = 'voltage control') -> None:
    """The p-p ripple change of 6-Hall against 3-Hall over speed x load; cells where a mode
    could not do what was asked are crossed out and say why (S: duty saturated, V: speed not
    reached, T: never settled, X: stopped)."""
    from matplotlib.colors import TwoSlopeNorm

    change = np.full((len(loads), len(speeds)), np.nan)
    for c in found:
        change[loads.index(c.load), speeds.index(c.speed)] = c.change_percent
    # Colours saturate at +-100 %: near zero load the 3-Hall ripple is tiny and the ratio huge
    # (the cell's number still says it).
    cmap = plt.get_cmap('RdBu_r').copy()
    cmap.set_bad('0.85')
    fig, ax = plt.subplots(figsize=(9, 5))
    mesh = ax.pcolormesh(np.arange(len(speeds) + 1), np.arange(len(loads) + 1),
                         np.ma.masked_invalid(np.clip(change, -100.0, 100.0)), cmap=cmap,
                         norm=TwoSlopeNorm(0.0, -100.0, 100.0))
    for c in found:
        x, y = speeds.index(c.speed) + 0.5, loads.index(c.load) + 0.5
        if c.valid:
            ax.text(x, y, f'{c.change_percent:+.0f}', ha='center', va='center', fontsize=8)
        else:
            problem = c.problem
            code = ''.join(sorted({'S' if 'saturated' in problem else '',
                                   'V' if 'speed not reached' in problem else '',
                                   'T' if 'settled' in problem else '',
                                   'X' if 'stopped' in problem else ''}))
            ax.text(x, y, 'x ' + code, ha='center', va='center', fontsize=8, color='0.3')
    boundary = np.interp(boundary_speed, speeds, np.arange(len(speeds)) + 0.5)
    if speeds[0] <= boundary_speed <= speeds[-1]:
        ax.axvline(boundary, color='k', ls='--', lw=1)
        ax.text(boundary, len(loads) + 0.05, ' Ud = 4E', va='bottom', fontsize=9)
    ax.set_xticks(np.arange(len(speeds)) + 0.5)
    ax.set_xticklabels([f'{s:.0f}' for s in speeds])
    ax.set_yticks(np.arange(len(loads)) + 0.5)
    ax.set_yticklabels([f'{tl:.2f}' for tl in loads])
    ax.set(xlabel='speed set-point [rad/s]', ylabel='load torque [N m]')
    ax.set_title(f'p-p torque ripple, 6-Hall vs 3-Hall [%] (blue: 6 Halls help), {control}',
                 pad=18)
    fig.colorbar(mesh, ax=ax, extend='both', label='change of the per-period p-p ripple [%] '
                 '(grey: not compared)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
