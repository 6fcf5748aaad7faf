"""
``omp-plot RUN --out DIR``: the paper's figures (Figs 9-17) from a recorded bag or a CSV.

RUN is a run folder of omp-sim or omp-launch, a bag folder (or its .mcap file) or a
trajectory.csv. The run's parameters come from ``--config`` files or, by default, the
``params.yaml`` that omp-sim and omp-launch write into the run folder. The figures are drawn
from the data: the errors from the recorded ground truth (a bag) or the CSV's columns, with the
paper's experimental bands drawn in; where the record has a gap (a bag's missing split file)
the lines break instead of joining its two ends. With ``--lowpass`` the series of Figs 13-17
are also drawn filtered as the paper's were (omp_sim.lowpass), to set a robot's own run beside
the paper the same way. DIR must be empty or new (``--overwrite``
writes into a folder holding anything already); bad input prints one line and exits with
status 2, writing nothing.
"""

from __future__ import annotations

from pathlib import Path
import sys

import numpy as np
from omp_cli.api.command import checked_folder, command, Parser
from omp_cli.api.recorded_run import add_lowpass, checked_lowpass, load_run, resolve
from omp_control.config import load_config

GAP = 3.0  # [steps] samples further apart than this many of the record's usual step: a gap


def with_gaps(cols: dict, velocity: np.ndarray) -> tuple[dict, np.ndarray]:
    """
    Return the columns and velocity with a NaN row in each gap of the record, breaking lines.

    A gap (a bag's missing split file) is where two samples are further apart than GAP times
    the median step; its row's time is one step after the gap opens.
    """
    t = cols['t']
    step = np.diff(t)
    if step.size == 0:
        return cols, velocity
    usual = float(np.median(step))
    at = np.flatnonzero(step > GAP * usual) + 1
    if at.size == 0:
        return cols, velocity
    gapped = {name: np.insert(np.asarray(v, dtype=float), at, np.nan) for name, v in cols.items()}
    gapped['t'] = np.insert(t, at, t[at - 1] + usual)
    return gapped, np.insert(velocity, at, np.nan, axis=0)


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-plot', description=__doc__.split('\n\n')[0])
    parser.add_argument('run', metavar='RUN', help='run folder, bag folder, .mcap file or CSV')
    parser.add_argument('--out', required=True, metavar='DIR', help='folder for the PNG figures')
    parser.add_argument('--overwrite', action='store_true',
                        help='write into DIR even if it holds anything already')
    parser.add_argument(
        '--config', action='append', metavar='FILE',
        help='parameters file(s) of the run (default: params.yaml of the run folder)')
    add_lowpass(parser, 'Figs 13-17')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-plot', lambda: plot(args))


def plot(args) -> int:
    from omp_cli.api.figures import write_figures  # matplotlib, the extra [studies]: only here
    data, run_folder = resolve(Path(args.run))
    # the figures of a run may go into its own folder (RUN/figures), not into another's
    out = checked_folder('--out', Path(args.out), may_hold=args.overwrite, of_run=run_folder)
    cfg = load_config(args.config or [run_folder / 'params.yaml'])
    result = load_run(data, cfg)
    cutoff = checked_lowpass(args.lowpass, result)
    out.mkdir(parents=True, exist_ok=True)
    cols, velocity = with_gaps(result.columns, result.velocity())
    for written in write_figures(cols, velocity, out, cfg.path, cutoff):
        print(written)
    return 0


if __name__ == '__main__':
    sys.exit(main())
