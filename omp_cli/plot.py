"""
``omp-plot RUN --out DIR``: the paper's figures (Figs 9-17) from a recorded bag or a CSV.

RUN is a bag folder (or its .mcap file) or a trajectory.csv of omp-sim or omp-launch. The
run's parameters come from ``--config`` files or, by default, the ``params.yaml`` that
omp-sim and omp-launch write into the run folder. The figures are drawn from the data: the
errors from the recorded ground truth (a bag) or the CSV's columns, with the paper's
experimental bands drawn in.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from omp_bag.errors import BagError
from omp_cli.figures import write_figures
from omp_control.config import load_config, SimConfig
from omp_control.errors import ConfigError
from omp_ros.recorded import trajectory_from_bag
from omp_sim.trajectory import Trajectory

EXIT_USAGE = 2


def run_folder_of(path: Path) -> Path:
    """Return the run folder holding a CSV, a bag folder or a bag's .mcap file."""
    path = path.resolve()
    if path.suffix == '.csv':
        return path.parent
    if path.suffix == '.mcap':
        path = path.parent
    return path.parent


def load_run(path: Path, cfg: SimConfig) -> Trajectory:
    """Return a Trajectory from a trajectory.csv or a bag."""
    if path.suffix == '.csv':
        return Trajectory.read_csv(path, cfg.plant_platform)
    try:
        return trajectory_from_bag(path, cfg)
    except (BagError, ValueError) as err:
        raise ConfigError('RUN', str(err)) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='omp-plot', description=__doc__.split('\n\n')[0])
    parser.add_argument('run', metavar='RUN', help='bag folder, .mcap file or trajectory.csv')
    parser.add_argument('--out', required=True, metavar='DIR', help='folder for the PNG figures')
    parser.add_argument(
        '--config', action='append', metavar='FILE',
        help='parameters file(s) of the run (default: params.yaml of the run folder)')
    args = parser.parse_args(argv)
    path = Path(args.run)
    try:
        if not path.exists():
            raise ConfigError('RUN', f'{path} does not exist')
        files = args.config or [run_folder_of(path) / 'params.yaml']
        cfg = load_config(files)
        result = load_run(path, cfg)
    except ConfigError as err:
        print(f'omp-plot: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for written in write_figures(result.columns, result.velocity(), out):
        print(written)
    return 0


if __name__ == '__main__':
    sys.exit(main())
