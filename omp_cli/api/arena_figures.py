"""
PNG figures of a comparison of control laws (omp-compare), from omp_studies.arena's results.

ERRORS: the position error of every law against time, one panel a scenario, all laws on one
axis; METRICS: bar charts of each figure of merit, a bar a law (the median over the scenarios
it converged on); HEATMAP: laws against scenarios, each cell the law's score over the best in
that scenario to three decimals (1.000 the best, 1.005 half a per cent behind; a cross where
the run failed or never converged), coloured on a log scale from 1 to RATIO_TOP.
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
from matplotlib.colors import LogNorm  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from omp_studies.arena import FAILED, score  # noqa: E402

ERRORS, METRICS, HEATMAP = 'errors', 'metrics', 'heatmap'
HEATMAP_MIN = (6.0, 4.0)  # [in] the heatmap's smallest size (660 x 440 px at 110 dpi)
RATIO_TOP = 10.0  # [1] the heatmap's colours span score / best from 1 to this
#: (row key, label, scale) of the bar charts
BARS = (
    ('max_late_xy', 'largest |e_xy| from 10 s [mm]', 1e3),
    ('max_late_theta', 'largest |e_theta| from 10 s [deg]', 180.0 / math.pi),
    ('convergence_time_s', 'convergence time [s]', 1.0),
    ('iae_x', 'IAE of e_x [mm s]', 1e3),
    ('energy_v2_s', 'control energy [V^2 s]', 1.0),
    ('compute_p50_us', 'compute a step, median [us]', 1.0),
)


def _grid(count: int) -> tuple[int, int]:
    cols = min(count, 4)
    return math.ceil(count / cols), cols


def write_arena_figures(rows: Sequence[dict], series: dict, out_dir: str | Path) -> list[str]:
    """Write ERRORS, METRICS and HEATMAP as PNG into ``out_dir``; return their file names."""
    out = Path(out_dir)
    laws = list(dict.fromkeys(r['law'] for r in rows))
    scenarios = list(dict.fromkeys(r['scenario'] for r in rows))
    by = {(r['law'], r['scenario']): r for r in rows}
    colours = {law: plt.get_cmap('tab10')(i % 10) for i, law in enumerate(laws)}
    figures = (
        (ERRORS, lambda: _errors(laws, scenarios, series, colours)),
        (METRICS, lambda: _metrics(laws, scenarios, by, colours)),
        (HEATMAP, lambda: _heatmap(laws, scenarios, by)),
    )
    written = []
    for name, draw in figures:
        fig = draw()
        fig.savefig(out / f'{name}.png', dpi=110)
        plt.close(fig)
        written.append(f'{name}.png')
    return written


def _errors(laws: list, scenarios: list, series: dict, colours: dict):
    """ERRORS: |e_xy| of every law against time, a panel a scenario."""
    n_rows, n_cols = _grid(len(scenarios))
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(3.6 * n_cols, 2.6 * n_rows),
                             squeeze=False, sharey=True)
    for ax, s in zip(axes.flat, scenarios):
        for law in laws:
            if (law, s) in series:
                e = series[law, s]
                ax.semilogy(e['t'], np.maximum(e['e_xy'] * 1e3, 1e-4), lw=0.8,
                            color=colours[law], label=law)
        ax.axhline(1.0, color='k', lw=0.6, ls=':')
        ax.set_title(s, fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(scenarios):]:
        ax.axis('off')
    for ax in axes[:, 0]:
        ax.set_ylabel('|e_xy| [mm]', fontsize=8)
    for ax in axes[-1, :]:
        ax.set_xlabel('t [s]', fontsize=8)
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc='upper center',
               ncol=len(laws), fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def _metrics(laws: list, scenarios: list, by: dict, colours: dict):
    """METRICS: a bar chart of each of BARS, a bar a law (median over its converged runs)."""
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), squeeze=False)
    for ax, (key, label, scale) in zip(axes.flat, BARS):
        values, counts = [], []
        for law in laws:
            ok = [by[law, s][key] for s in scenarios
                  if (law, s) in by and by[law, s]['converged'] and by[law, s][key] is not None]
            values.append(float(np.median(ok)) * scale if ok else 0.0)
            counts.append(len(ok))
        bars = ax.bar(range(len(laws)), values, color=[colours[law] for law in laws])
        for bar, n in zip(bars, counts):
            ax.annotate(f'{n}/{len(scenarios)}', (bar.get_x() + bar.get_width() / 2,
                                                  bar.get_height()),
                        ha='center', va='bottom', fontsize=7)
        if key == 'compute_p50_us':
            ax.set_yscale('log')
        ax.set_xticks(range(len(laws)), laws, rotation=30, ha='right', fontsize=8)
        ax.set_title(label, fontsize=9)
    fig.suptitle('median over the scenarios each law converged on (n/N above the bars)',
                 fontsize=10)
    fig.tight_layout()
    return fig


def _heatmap(laws: list, scenarios: list, by: dict):
    """HEATMAP: each law's score over the scenario's best (X: failed or never converged)."""
    ratio = np.full((len(laws), len(scenarios)), np.nan)
    for j, s in enumerate(scenarios):
        scores = [score(by[law, s]) if (law, s) in by else FAILED for law in laws]
        best = min(scores)
        for i, v in enumerate(scores):
            if v < FAILED:
                ratio[i, j] = v / best
    fig, ax = plt.subplots(figsize=(max(HEATMAP_MIN[0], 2.5 + 0.9 * len(scenarios)),
                                    max(HEATMAP_MIN[1], 1.6 + 0.5 * len(laws))),
                           layout='constrained')  # every label inside the figure
    cmap = plt.get_cmap('RdYlGn_r').copy()
    cmap.set_bad('lightgrey')  # no score
    image = ax.imshow(np.ma.masked_invalid(ratio), cmap=cmap, aspect='auto',
                      norm=LogNorm(vmin=1.0, vmax=RATIO_TOP))
    for i in range(len(laws)):
        for j in range(len(scenarios)):
            r = ratio[i, j]
            text = 'X' if np.isnan(r) else f'{r:.3f}' if r < 10.0 else f'{r:.1f}'
            ax.text(j, i, text, ha='center', va='center', fontsize=9)
    ax.set_xticks(range(len(scenarios)), scenarios, rotation=40, ha='right', fontsize=8)
    ax.set_yticks(range(len(laws)), laws, fontsize=8)
    ax.set_title('score / the best score of each scenario\n(X: failed or never converged)',
                 fontsize=8)
    bar = fig.colorbar(image, ax=ax, extend='max', label='score / best (1: the best)')
    ticks = [1.0, 2.0, 5.0, RATIO_TOP]
    bar.set_ticks(ticks, labels=[f'{t:g}' for t in ticks])
    bar.minorticks_off()
    return fig
