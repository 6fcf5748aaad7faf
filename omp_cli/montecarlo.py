"""
``omp-montecarlo``: many closed loops with drawn starts and plants, and their statistics.

    omp-montecarlo --config config/paper_circle.yaml --draws config/draws_start.yaml
                   --runs N --seed S --out DIR [--jobs N] [--shard N] [--cluster local|ADDRESS]

Each run is the paper's simulation (the law on the true state) from the configuration with
the draws of the draws file (omp_studies.montecarlo says what may be drawn and how; a grid maps
a region of attraction). DIR gets ``runs.csv`` (a row a run, written as shards finish, so
that memory stays bounded), ``summary.json`` (success rate, percentiles of the convergence
time and the errors after it, how it was run) and the figures ``histograms.png`` and, for a
grid over start.e_x and start.e_y, ``region.png`` (the share of runs that converged from
each start). With ``--cluster`` the shards run on Dask's distributed scheduler (``local``: a
LocalCluster on this machine; or a scheduler's address, ``tcp://host:8786``, whose workers
have this package installed). The numbers do not depend on --jobs, --shard or --cluster. Bad
options or draws print one line and exit with status 2 before anything runs; DIR appears
only once it is complete.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
import sys
import time

from omp_cli.api.command import add_cluster, add_folder, add_jobs, checked_folder, command, Parser
from omp_cli.api.montecarlo_figures import write_montecarlo_figures
from omp_cli.api.progress import ProgressBar
from omp_cli.api.run_folder import staged
from omp_control.config import read_yaml
from omp_control.errors import ConfigError
from omp_studies.montecarlo import Draws, montecarlo, ROW_FIELDS, SHARD, statistics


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
    parser.add_argument('--shard', type=int, default=SHARD, metavar='N',
                        help=f'runs a worker takes at once (default {SHARD})')
    add_cluster(parser)
    add_folder(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-montecarlo', lambda: run_montecarlo(args))


def read_draws(path: str) -> Draws:
    """Return the draws of a draws file (ConfigError naming what is wrong)."""
    return Draws.from_mapping(read_yaml(path, '--draws'))


def run_montecarlo(args) -> int:
    out = checked_folder('--out', Path(args.out), may_hold=args.overwrite)
    draws = read_draws(args.draws)
    runs = args.runs if args.runs is not None else draws.grid_size
    if runs < 1:
        raise ConfigError('--runs', f'must be at least 1 (or a grid in the draws), got {runs}')
    for option in ('jobs', 'shard'):
        if getattr(args, option) < 1:
            raise ConfigError(f'--{option}', f'must be at least 1, got {getattr(args, option)}')
    start = time.monotonic()
    with staged(out, replace=args.overwrite) as tmp:
        rows = []
        try:
            with open(tmp / 'runs.csv', 'w', newline='', encoding='utf-8') as f:
                writer = csv.DictWriter(f, ROW_FIELDS)
                writer.writeheader()
                for row in montecarlo(args.config, draws, runs, args.seed, args.jobs,
                                      args.shard, ProgressBar('omp-montecarlo'),
                                      args.cluster):
                    writer.writerow(row)
                    rows.append({k: row[k] for k in ROW_FIELDS})
        except KeyboardInterrupt:
            print('omp-montecarlo: interrupted, nothing written', file=sys.stderr)
            raise SystemExit(130) from None
        summary = {'runs': runs, 'seed': args.seed, 'config': [str(c) for c in args.config],
                   'draws': {'draws': draws.distributions, 'grid': draws.grid},
                   'jobs': args.jobs, 'shard': args.shard, 'cluster': args.cluster,
                   'wall_s': time.monotonic() - start, **statistics(rows)}
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
        if not args.no_figures:
            write_montecarlo_figures(rows, draws, tmp)
    rate = summary['success_rate']
    print(f'{runs} runs in {summary["wall_s"]:.1f} s: {summary["converged"]} converged '
          f'({rate:.1%}); wrote {out}/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
