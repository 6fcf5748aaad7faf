"""
PNG figures of a run like the paper's Figs 9-17, from trajectory columns.

Works on the column dictionary of a Trajectory or of a trajectory.csv read back, so the same
figures can be drawn for any run that has those columns (see omp_sim.trajectory.CSV_COLUMNS).
A camera run (with the master's along-track estimate ``s_est``) also gets ALONG_TRACK: the
estimate's error against the arc length of the path's point nearest the platform, on its
branch.

Figs 13-17 put a run beside the paper's experimental bands as the paper plots them: with a
``lowpass`` cut-off, the series the experiment plots (the measured errors, the speeds) raw and
filtered as the paper's were (omp_sim.lowpass); the start's transient in a panel of its own,
the rest from LATE_FROM on an axis that the steady band fills.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Collection

try:
    from matplotlib.figure import Figure  # no pyplot: files only, no display
except ModuleNotFoundError:  # the extra [studies]
    from omp_control.registry import MissingExtra
    raise MissingExtra('figures', 'they need matplotlib') from None

import numpy as np  # noqa: E402
from omp_control.paths import closest_along, ReferencePath  # noqa: E402
from omp_sim.lowpass import lowpass as zero_phase  # noqa: E402
from omp_sim.metrics import LATE_FROM, PAPER, STEADY_WINDOW  # noqa: E402

FIGURES = (
    'path', 'posture_error', 'backstepping_error', 'wheel_speeds', 'tracking_errors_bands',
    'linear_velocity', 'angular_velocity')
ALONG_TRACK = 'along_track'


BAND_MARGIN = 0.6  # [1] the steady panel shows this share of a band beyond either edge
DPI = 110  # [1/in] the PNGs' resolution
PNG_LEVEL = 1  # [1] zlib's compression level of the PNGs (of 0-9): the fastest that compresses
#: The figures' fixed margins [in] (no layout pass measures the labels): room for tick labels
#: of up to seven characters, an axis label, a title (a suptitle over the panels' titles)
LEFT, RIGHT, BOTTOM, TOP, SUPTITLED = 0.9, 0.15, 0.58, 0.37, 0.6  # [in]
#: [1] the height of the axes' titles (of the axes): fixed, where matplotlib puts a title over
#: axes with no tick labels above them (finding that out measures every tick label first, a
#: fifth of the drawing); an offset text of the y axis ('1e-3') is not looked for under it
TITLE_Y = 1.0
#: Figs 13-17 in panels, the start's and the steady part's: their rows and height [in]
SPLIT = {'tracking_errors_bands': (3, 7.0), 'linear_velocity': (1, 4.0),
         'angular_velocity': (1, 4.0)}
#: the figures made ahead (make_ahead), each by its name and _subplots' arguments
_AHEAD: dict[str, tuple] = {}


def write_figures(
    cols: dict[str, np.ndarray], velocity: np.ndarray, out_dir: str | Path,
    path: ReferencePath | None = None, lowpass: float | None = None,
    only: Collection[str] | None = None
) -> list[Path]:
    """
    Write the seven figures (FIGURES) into ``out_dir``; velocity is q_C' (N, 3).

    With the run's ``path``, a camera run's ALONG_TRACK too; with ``lowpass`` [Hz], Figs 13-17
    also filtered at that cut-off; with ``only`` (names), of those only these. Returns the
    paths, each file whole (written, then renamed).
    """
    out_dir = Path(out_dir)
    smooth = _smoother(cols['t'], lowpass)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    draw = {
        'path': lambda: _path(cols),  # Fig 9
        'posture_error': lambda: _posture_error(cols),  # Fig 10
        'backstepping_error': lambda: _backstepping_error(cols),  # Fig 11
        'wheel_speeds': lambda: _wheel_speeds(cols),  # Fig 12
        'tracking_errors_bands': lambda: _tracking_errors_bands(cols, smooth),  # Figs 13-15
        'linear_velocity': lambda: _velocity(  # Fig 16
            'linear_velocity', cols['t'], speed, smooth(speed), 'v_C [m/s]',
            'linear_velocity_band_m_s',
            PAPER['steady_linear_velocity_m_s'], 'Linear velocity of the platform'),
        'angular_velocity': lambda: _velocity(  # Fig 17
            'angular_velocity', cols['t'], velocity[:, 2], smooth(velocity[:, 2]), 'w_C [rad/s]',
            'angular_velocity_band_rad_s', PAPER['steady_angular_velocity_rad_s'],
            'Angular velocity of the platform'),
    }
    s_est = cols.get('s_est')
    if path is not None and s_est is not None and np.isfinite(s_est).any():
        draw[ALONG_TRACK] = lambda: _along_track(cols, path)
    return [_save(fig(), out_dir, name) for name, fig in draw.items()
            if only is None or name in only]


def _save(fig, out_dir: Path, name: str) -> Path:
    """Write ``fig`` as ``out_dir``/``name``.png, whole or not at all; return the file's path."""
    path = out_dir / f'{name}.png'
    part = out_dir / f'.{name}.png.part'
    try:
        fig.savefig(part, dpi=DPI, format='png', pil_kwargs={'compress_level': PNG_LEVEL})
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)
    return path


def _subplots(size: tuple[float, float], rows: int = 1, columns: int = 1, top: float = TOP,
              left: float = LEFT, **grid):
    """
    Return a figure of ``size`` [in] and its axes (as Figure.subplots), at the fixed margins.

    ``top`` and ``left`` [in] (default TOP, LEFT), the rest RIGHT and BOTTOM; ``grid`` goes to
    the grid (hspace, wspace, width_ratios) but ``sharex`` and ``squeeze`` to Figure.subplots.
    """
    width, height = size
    fig = Figure(figsize=size, dpi=DPI)
    options = {key: grid.pop(key) for key in ('sharex', 'squeeze') if key in grid}
    axes = fig.subplots(rows, columns, gridspec_kw={
        'left': left / width, 'right': 1 - RIGHT / width, 'bottom': BOTTOM / height,
        'top': 1 - top / height, **grid}, **options)
    return fig, axes


def _path(cols):
    """Fig 9: the platform's path over the reference (each path it took, from when)."""
    fig, ax = _figure('path', cols['t'])
    index = cols.get('path_index')
    if index is None:
        ax.plot(cols['x_r'], cols['y_r'], 'k--', lw=1, label='reference')
    else:  # the configured path, then each one from /plan (blended in from its time)
        for k, style in zip(np.unique(index), itertools.cycle(['k--', 'C1--', 'C2--', 'C3--'])):
            rows = index == k
            since = cols['t'][rows][0]
            ax.plot(cols['x_r'][rows], cols['y_r'][rows], style, lw=1, zorder=3,
                    label='reference' if k == 0 else f'path {k:g} from /plan, {since:.2f} s on')
    ax.plot(cols['x'], cols['y'], 'C0', lw=1.2, label='platform')
    ax.plot(cols['x'][0], cols['y'][0], 'C0o', ms=4, label='start')
    ax.set(xlabel='x [m]', ylabel='y [m]', aspect='equal')
    ax.set_title('Path following', y=TITLE_Y)
    ax.legend(loc='best', fontsize=8)
    return fig


def _posture_error(cols):
    """Fig 10: the posture tracking error e_p, a panel a component."""
    fig, axes = _figure('posture_error', cols['t'])
    for ax, (name, scale, label) in zip(
        axes,
        [
            ('e_x', 1e3, 'e_x [mm]'), ('e_y', 1e3, 'e_y [mm]'),
            ('e_theta', 180 / np.pi, 'e_theta [deg]')],
    ):
        ax.plot(cols['t'], cols[name] * scale, lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title('Posture tracking error e_p', y=TITLE_Y)
    axes[-1].set_xlabel('t [s]')
    return fig


def _backstepping_error(cols):
    """Fig 11: the backstepping error e_b."""
    fig, ax = _figure('backstepping_error', cols['t'])
    for name, label in [('e_b1', 'e_b1 [m/s]'), ('e_b2', 'e_b2 [m/s]'), ('e_b3', 'e_b3 [rad/s]')]:
        ax.plot(cols['t'], cols[name], lw=1, label=label)
    ax.set(xlabel='t [s]', ylabel='e_b [m/s, rad/s]')
    ax.set_title('Backstepping error e_b', y=TITLE_Y)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _wheel_speeds(cols):
    """Fig 12: the angular velocities of the three wheels."""
    fig, ax = _figure('wheel_speeds', cols['t'])
    for name in ('w1', 'w2', 'w3'):
        ax.plot(cols['t'], cols[name], lw=1, label=name)
    ax.set(xlabel='t [s]', ylabel='wheel speed [rad/s]')
    ax.set_title('Angular velocities of the wheels', y=TITLE_Y)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _smoother(t: np.ndarray, cutoff: float | None):
    """Return the filter of a series sampled at ``t`` at ``cutoff`` [Hz] (None: no filter)."""
    if cutoff is None or len(t) < 2:
        return lambda values: None
    period = float(np.median(np.diff(t)))  # [s]
    return lambda values: zero_phase(values, period, cutoff)


def _layout(name: str, t: np.ndarray) -> tuple[tuple, dict]:
    """
    Return the arguments of ``_subplots`` for figure ``name`` of a run sampled at ``t`` [s].

    Figs 13-17 (SPLIT: their rows and height [in]) have their axes (rows, 2): the start's
    transient, then the steady part from LATE_FROM on (none for a run that ends before it:
    axes (rows, 1)).
    """
    if name in SPLIT:
        rows, height = SPLIT[name]
        steady = bool(t.size and t[-1] > LATE_FROM)
        grid = {'width_ratios': [1, 3], 'wspace': 0.2} if steady else {}
        return ((9, height), rows, 2 if steady else 1), {
            'top': SUPTITLED, 'squeeze': False, 'hspace': 0.35, **grid}
    if name == 'path':
        return ((5.5, 5.5),), {'top': 0.22, 'left': 0.8}
    if name == 'posture_error':
        return ((7, 6), 3, 1), {'sharex': True, 'hspace': 0.13}
    return ((7, 4),), {}


def _figure(name: str, t: np.ndarray):
    """Return figure ``name``'s figure and axes (``_layout``): one made ahead, else a new one."""
    args, options = _layout(name, t)
    made = _AHEAD.pop(repr((name, args, options)), None)
    return made if made is not None else _subplots(*args, **options)


def make_ahead(names: Collection[str], duration: float, until=lambda: False) -> None:
    """
    Make the empty figures (``_figure``'s) of ``names`` for a run of ``duration`` [s] ahead.

    Each as its drawing would make it, which then takes it: a figures' worker makes them while
    the run runs (a fifth of the drawing). One at a time, until ``until()`` is true (the run
    is done: its drawing comes first).
    """
    t = np.array([duration])  # [s] the last sample's time, for _layout: about
    for name in names:
        if until():
            return
        args, options = _layout(name, t)
        _AHEAD[repr((name, args, options))] = _subplots(*args, **options)


def _draw(axes, t: np.ndarray, series: list, band: tuple[float, float], reference=None) -> None:
    """
    Draw ``series`` ((values, style) each) on a row of Figs 13-17 with the paper's band.

    The transient panel scales to the data; the steady one fills BAND_MARGIN of the band
    beyond either edge, widened to what the last series (the filtered one, or the raw) spans.
    """
    late = t >= LATE_FROM
    panels = [~late, late] if len(axes) == 2 else [np.ones(t.shape, dtype=bool)]
    for ax, rows in zip(axes, panels):
        for values, style in series:
            ax.plot(t[rows], values[rows], **style)
        if reference is not None:
            ax.axhline(reference, color='k', ls=':', lw=1, label="paper's simulation")
        for edge in band:
            ax.axhline(edge, color='C3', ls='--', lw=1)
        ax.grid(alpha=0.3)
    ax = axes[-1]
    ax.plot([], [], color='C3', ls='--', label="paper's experimental band")
    if len(axes) == 2:
        lo, hi = band
        margin = BAND_MARGIN * (hi - lo)
        shown = series[-1][0][late]
        shown = shown[np.isfinite(shown)]
        low, high = lo - margin, hi + margin
        if shown.size:
            low, high = min(low, shown.min()), max(high, shown.max())
        ax.set_ylim(low - 0.02 * (high - low), high + 0.02 * (high - low))
        axes[0].set_title(f'from the start to {LATE_FROM:g} s', fontsize=8, y=TITLE_Y)
        ax.set_title(f'from {LATE_FROM:g} s, on the steady band', fontsize=8, y=TITLE_Y)


def _tracking_errors_bands(cols, smooth):
    """Figs 13-15: the errors (measured: raw and filtered) beside the paper's bands."""
    band = PAPER['error_band']
    t = cols['t']
    fig, axes = _figure('tracking_errors_bands', t)
    for row, (name, scale, label, b) in zip(
        axes,
        [
            ('e_x', 1e3, 'e_x [mm]', band['x_m'] * 1e3),
            ('e_y', 1e3, 'e_y [mm]', band['y_m'] * 1e3),
            ('e_theta', 180 / np.pi, 'e_theta [deg]', np.degrees(band['theta_rad']))],
    ):
        series = [(cols[name] * scale, {'lw': 1, 'label': 'ours (true)'})]
        measured = cols.get(f'{name}_meas')
        if measured is not None:
            series.append((measured * scale, {'lw': 0.7, 'alpha': 0.5,
                                              'label': 'measured (camera, compass)'}))
            filtered = smooth(measured)
            if filtered is not None:
                series.append((filtered * scale, {'lw': 1.4, 'color': 'C2',
                                                  'label': 'measured, low-pass filtered'}))
        _draw(row, t, series, (-b, b))
        row[0].set_ylabel(label)
    axes[0, -1].legend(fontsize=7, loc='upper right')
    fig.suptitle("Tracking errors and the paper's experimental bands (Figs 13-15)", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    return fig


def _velocity(name: str, t, values, filtered, unit: str, key: str, paper_value: float,
              title: str):
    """Figs 16-17: a velocity of the platform (raw, filtered), the paper's value and band."""
    fig, axes = _figure(name, t)
    series = [(values, {'lw': 0.8 if filtered is not None else 1,
                        'alpha': 0.5 if filtered is not None else 1.0, 'label': 'ours'})]
    if filtered is not None:
        series.append((filtered, {'lw': 1.4, 'color': 'C2', 'label': 'ours, low-pass filtered'}))
    _draw(axes[0], t, series, PAPER[key], paper_value)
    axes[0, 0].set_ylabel(unit)
    for ax in axes[0]:
        ax.set_xlabel('t [s]')
    axes[0, -1].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def _along_track(cols, path: ReferencePath):
    """ALONG_TRACK: the master's along-track estimate s_est less the arc length on its branch."""
    truth = closest_along(path, cols['x'], cols['y'], cols['theta'])
    err = cols['s_est'] - truth
    if path.closed:
        err = np.mod(err + path.length / 2, path.length) - path.length / 2
    fig, ax = _figure(ALONG_TRACK, cols['t'])
    ax.plot(cols['t'], err * 1e3, lw=1)
    ax.axvline(STEADY_WINDOW, color='k', ls=':', lw=1, label='summary from here')
    ax.set(xlabel='t [s]', ylabel='s_est - s [mm]')
    ax.set_title("The master's along-track estimate against the truth", y=TITLE_Y)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig
