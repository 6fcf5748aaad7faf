"""
PNG figures of a Monte-Carlo study (omp-montecarlo): histograms and a region of attraction.

HISTOGRAMS: the convergence time and the largest errors after convergence over the runs that
converged; REGION: for a grid over start.e_x and start.e_y, the share of the runs from each
start that converged (over the grid's other names and the draws).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

try:
    import matplotlib
except ModuleNotFoundError:  # the extra [studies]
    from omp_control.registry import MissingExtra
    raise MissingExtra('figures', 'they need matplotlib') from None

matplotlib.use('Agg')  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HISTOGRAMS, REGION = 'histograms', 'region'
#: (row key, label, scale)
PANELS = (('convergence_time_s', 'convergence time [s]', 1.0),
          ('max_x_m', 'max |e_x| after convergence [mm]', 1e3),
          ('max_y_m', 'max |e_y| after convergence [mm]', 1e3),
          ('max_theta_rad', 'max |e_theta| after convergence [deg]', 180.0 / math.pi))


def write_montecarlo_figures(rows: Sequence[dict], draws, out_dir: str | Path) -> list[str]:
    """Write HISTOGRAMS (and REGION for a grid over e_x and e_y) into ``out_dir``."""
    out, written = Path(out_dir), []
    ok = [r for r in rows if r['converged']]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    for ax, (key, label, scale) in zip(axes, PANELS):
        values = [r[key] * scale for r in ok if r[key] is not None]
        if values:
            ax.hist(values, bins=min(40, max(5, len(values) // 5)), color='tab:blue')
        ax.set_xlabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel('runs', fontsize=8)
    fig.suptitle(f'{len(ok)} of {len(rows)} runs converged', fontsize=9)
    fig.tight_layout()
    fig.savefig(out / f'{HISTOGRAMS}.png', dpi=110)
    plt.close(fig)
    written.append(f'{HISTOGRAMS}.png')
    if {'start.e_x', 'start.e_y'} <= set(draws.grid):
        xs, ys = draws.grid['start.e_x'], draws.grid['start.e_y']
        share = np.full((len(ys), len(xs)), np.nan)
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                here = [r['converged'] for r in rows
                        if r['start.e_x'] == x and r['start.e_y'] == y]
                if here:
                    share[j, i] = np.mean(here)
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        image = ax.imshow(share, origin='lower', cmap='RdYlGn', vmin=0.0, vmax=1.0,
                          extent=(xs[0] * 1e3, xs[-1] * 1e3, ys[0] * 1e3, ys[-1] * 1e3),
                          aspect='auto', interpolation='nearest')
        ax.set_xlabel('start e_x [mm]')
        ax.set_ylabel('start e_y [mm]')
        ax.set_title('share of the runs that converged (region of attraction)', fontsize=9)
        fig.colorbar(image, ax=ax)
        fig.tight_layout()
        fig.savefig(out / f'{REGION}.png', dpi=110)
        plt.close(fig)
        written.append(f'{REGION}.png')
    return written
