"""
``omp-montecarlo``: many closed loops with drawn starts and plants, and their statistics.

    omp-montecarlo --config config/paper_circle.yaml --draws config/draws_start.yaml
                   --runs N --seed S --out DIR [--jobs N] [--shard N] [--cluster local|ADDRESS]

Each run is the paper's simulation (the law on the true state) from the configuration with
the draws of the draws file (omp_studies.montecarlo says what may be drawn and how; a grid maps
a region of attraction; a grid is run once, a run a point, so --runs is its size or left
out). DIR gets ``runs.csv`` (a row a run, in run order), ``summary.json`` (success rate,
percentiles of the convergence time and the errors after it, how it was run) and the figures
``histograms.png`` and, for a grid over start.e_x and start.e_y, ``region.png`` (the share of
runs that converged from each start). With ``--cluster`` the shards run on Dask's distributed
scheduler (``local``: a LocalCluster on this machine; or a scheduler's address,
``tcp://host:8786``, whose workers have this package installed). Without ``--shard`` the
runs are spread over the workers (at most omp_studies.montecarlo.SHARD runs a share). The
numbers do not depend on --jobs, --shard or --cluster. Bad options or draws print one line
and exit with status 2 before anything runs (a negative --seed, a --runs whose rows would not
fit in 4 GiB of memory, or not the grid's size); DIR appears only once it is complete. An
interrupted study (Ctrl-C) keeps what it did: DIR gets the rows of the runs done and a
summary.json of them that says ``"interrupted": true`` (no figures), one line says so, and
the exit status is 130.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
import sys
import time

from omp_cli.api.command import (
    add_cluster, add_folder, add_jobs, checked_folder, command, EXIT_INTERRUPTED, Parser)
from omp_cli.api.montecarlo_figures import write_montecarlo_figures
from omp_cli.api.progress import ProgressBar
from omp_cli.api.run_folder import staged
from omp_control.config import MAX_RUN_BYTES, ParametersLoader, read_yaml
from omp_control.errors import ConfigError
from omp_studies.montecarlo import Draws, montecarlo, ROW_FIELDS, SHARD, statistics

ROW_BYTES = 1024  # [B] a run's row held in memory (about 0.9 kB measured, a dict of floats)


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-montecarlo', description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', required=True, action='append', metavar='FILE',
                        help='ROS 2 parameters file; repeat to override (later wins)')
    parser.add_argument('--draws', required=True, metavar='FILE',
                        help='what each run draws (YAML: draws and / or grid)')
    parser.add_argument('--runs', type=int, metavar='N',
                        help="runs (default: the grid's size)")
    parser.add_argument('--seed', type=int, default=1, metavar='S', help='seed (default 1)')
    add_jobs(parser)
    parser.add_argument('--shard', type=int, metavar='N',
                        help=f'runs a worker takes at once (default: the runs spread over the '
                        f'workers, {SHARD} at most)')
    add_cluster(parser)
    add_folder(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-montecarlo', lambda: run_montecarlo(args))


def read_draws(path: str) -> Draws:
    """Return the draws of a draws file, read as parameters files are (ConfigError if bad)."""
    return Draws.from_mapping(read_yaml(path, '--draws', ParametersLoader))


def run_count(runs: int | None, draws: Draws) -> int:
    """Return the runs to make: ``runs``, or the grid's size (a grid is run once, whole)."""
    if draws.grid and runs not in (None, draws.grid_size):
        raise ConfigError('--runs', f'the grid has {draws.grid_size} points, a run each: give '
                          f'--runs {draws.grid_size} or leave it out, got {runs}')
    runs = draws.grid_size if runs is None else runs
    if runs < 1:
        raise ConfigError('--runs', f'must be at least 1 (or a grid in the draws), got {runs}')
    if runs * ROW_BYTES > MAX_RUN_BYTES:
        raise ConfigError('--runs', f'{runs} runs hold about {runs * ROW_BYTES / 2**30:.3g} GiB '
                          f'of rows in memory (at most {MAX_RUN_BYTES / 2**30:g} GiB)')
    return runs


def run_montecarlo(args) -> int:
    out = checked_folder('--out', Path(args.out), may_hold=args.overwrite)
    draws = read_draws(args.draws)
    runs = run_count(args.runs, draws)
    if args.seed < 0:  # numpy's generators take none below 0
        raise ConfigError('--seed', f'must be >= 0, got {args.seed}')
    for option in ('jobs', 'shard'):
        value = getattr(args, option)
        if value is not None and value < 1:
            raise ConfigError(f'--{option}', f'must be at least 1, got {value}')
    shard = args.shard if args.shard is not None else min(SHARD, math.ceil(runs / args.jobs))
    start = time.monotonic()
    interrupted = False
    with staged(out, replace=args.overwrite) as tmp:
        rows = []
        with open(tmp / 'runs.csv', 'w', newline='', encoding='utf-8') as f:
            writer = csv.DictWriter(f, ROW_FIELDS)
            writer.writeheader()
            try:
                for row in montecarlo(args.config, draws, runs, args.seed, args.jobs,
                                      shard, ProgressBar('omp-montecarlo'),
                                      args.cluster):
                    writer.writerow(row)
                    rows.append({k: row[k] for k in ROW_FIELDS})
            except KeyboardInterrupt:  # keep the runs done: the study so far
                interrupted = True
        summary = {'runs_asked': runs, 'interrupted': interrupted, 'seed': args.seed,
                   'config': [str(c) for c in args.config],
                   'draws': {'draws': draws.distributions, 'grid': draws.grid},
                   'jobs': args.jobs, 'shard': shard, 'cluster': args.cluster,
                   'wall_s': time.monotonic() - start, **statistics(rows)}
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
        if not (args.no_figures or interrupted):
            write_montecarlo_figures(rows, draws, tmp)
    if interrupted:
        print(f'omp-montecarlo: interrupted: wrote the {len(rows)} runs of {runs} done to '
              f'{out}/', file=sys.stderr)
        return EXIT_INTERRUPTED
    rate = summary['success_rate']
    print(f'{runs} runs in {summary["wall_s"]:.1f} s: {summary["converged"]} converged '
          f'({rate:.1%}); wrote {out}/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
