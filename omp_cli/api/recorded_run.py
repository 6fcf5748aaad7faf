"""
A recorded run read back for the commands that draw and report it (omp-plot, -report, -animate).

RUN is a run folder of omp-sim or omp-launch, a bag folder (or its .mcap file) or a
trajectory.csv; ``resolve`` finds its data and the folder whose params.yaml describes it,
``load_run`` reads it as a Trajectory. ``--lowpass`` is the paper's post-processing
(omp_sim.lowpass) as an option of the commands that set a run beside the paper.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from omp_bag.reader import BagReader
from omp_cli.api.command import warn_of
from omp_control.config import SimConfig
from omp_control.errors import ConfigError
from omp_ros.recorded import trajectory_from_bag
from omp_sim.lowpass import biquad, CUTOFF
from omp_sim.trajectory import Trajectory


def resolve(path: Path, field: str = 'RUN') -> tuple[Path, Path]:
    """
    Return (the data to plot, the run folder whose params.yaml describes it) for RUN.

    A run folder gives its bag, or its trajectory.csv when it has no bag; ``field`` names the
    argument in the error.
    """
    path = path.resolve()
    if not path.exists():
        raise ConfigError(field, f'{path} does not exist')
    if path.is_dir() and not any(path.glob('*.mcap')):
        for data in (path / 'bag', path / 'trajectory.csv'):
            if data.exists():
                return data, path
        raise ConfigError(field, f'{path} holds no bag, .mcap file or trajectory.csv')
    if path.suffix == '.csv':
        return path, path.parent
    BagReader(path)  # a bag folder or an MCAP file, else the error says what it is not
    return path, (path.parent if path.is_dir() else path.parent.parent)


def load_run(path: Path, cfg: SimConfig, prog: str = 'omp-plot', field: str = 'RUN') -> Trajectory:
    """Return a Trajectory from a trajectory.csv or a bag (``prog`` says what is wrong)."""
    if path.suffix == '.csv':
        return Trajectory.read_csv(path, cfg.plant_platform)
    reader = BagReader(path)
    warn_of(prog, reader)
    try:
        return trajectory_from_bag(reader, cfg)
    except ValueError as err:
        raise ConfigError(field, str(err)) from None


def cutoff_hz(text: str) -> float:
    """Return ``--lowpass``'s HZ; a word that is no number is a run given after the option."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'HZ must be a number, got {text!r}: give the run before --lowpass') from None


def add_lowpass(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--lowpass [HZ]``: ``what`` filtered as the paper's experiment was."""
    parser.add_argument(
        '--lowpass', nargs='?', type=cutoff_hz, const=CUTOFF, metavar='HZ',
        help=f"{what} also low-pass filtered as the paper's experimental figures were "
             f'(zero-phase 2nd-order Butterworth, omp_sim.lowpass), at HZ (default {CUTOFF:g})')


def checked_lowpass(cutoff: float | None, result: Trajectory) -> float | None:
    """Return ``--lowpass``'s cut-off [Hz], checked against the run's sampling and length."""
    if cutoff is None:
        return None
    if not math.isfinite(cutoff) or len(result.t) < 2:
        raise ConfigError('--lowpass', f'{cutoff:g} Hz is no cut-off for this run')
    period = float(np.median(np.diff(result.t)))  # [s]
    try:
        biquad(cutoff, period)
    except ValueError as err:
        raise ConfigError('--lowpass', str(err)) from None
    span = float(result.t[-1] - result.t[0])  # [s]
    if cutoff * span <= 1.0:  # slower than the run: the filter would keep only its ends' trend
        raise ConfigError('--lowpass', f'a cut-off of {cutoff:g} Hz is at or below 1 / the '
                                       f"run's {span:g} s: nothing of the run would pass")
    return cutoff
