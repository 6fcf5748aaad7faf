"""
``omp-tune``: every control law tuned the same way, its gains written as a parameters file.

    omp-tune --config config/paper_circle.yaml --config config/paper_experiment.yaml
             [--laws a,b,...] [--budget N] [--duration S] [--jobs N] --out FILE.yaml

Each law's TUNABLE gains are tuned by omp_studies.tuning (Nelder-Mead on their logarithms, the
same budget of closed-loop runs for each, on the paper's circle with the camera and compass
at 75 ms, against the arena's score over error and voltage). FILE.yaml, given after the
configuration, runs every law with its tuned gains; its opening comments say how it was made
and the score each law had with the table's gains and reached. Bad options print one line and
exit with status 2 before anything runs (a --duration out of simulation.duration's range or
too long to hold in memory, --jobs below 1, a law named twice, an existing FILE.yaml without
--overwrite, one through a file or inside a run's folder); FILE.yaml appears only once it is
complete. A progress bar on stderr counts the laws tuned. A law none of whose runs scored
(none converged within --duration) has no gains to write: one line names it, nothing is
written, exit status 1.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys

from omp_cli.api.command import (
    add_jobs, add_out_file, checked_file, checked_parameter, command, EXIT_FAILED,
    EXIT_INTERRUPTED, Parser)
from omp_cli.api.progress import ProgressBar
from omp_control.config import check_size, load_config, write_parameters
from omp_control.errors import ConfigError
from omp_control.laws import available
from omp_studies.arena import FAILED, pick
from omp_studies.tuning import BUDGET, DURATION, SCENARIO, tune_all


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-tune', description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', required=True, action='append', metavar='FILE',
                        help='ROS 2 parameters file; repeat to override (later wins)')
    parser.add_argument('--laws', metavar='A,B', help='laws to tune (default: every one)')
    parser.add_argument('--budget', type=int, default=BUDGET, metavar='N',
                        help=f'closed-loop runs a law (default {BUDGET})')
    parser.add_argument('--duration', type=float, default=DURATION, metavar='S',
                        help=f'simulated time of a run [s] (default {DURATION:g})')
    add_jobs(parser)
    add_out_file(parser, 'parameters file', 'FILE.yaml')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-tune', lambda: run_tune(args))


def run_tune(args) -> int:
    out = checked_file('--out', Path(args.out), args.overwrite)
    if args.budget < 2:
        raise ConfigError('--budget', f'must be at least 2 runs, got {args.budget}')
    if args.jobs < 1:
        raise ConfigError('--jobs', f'must be at least 1, got {args.jobs}')
    checked_parameter('--duration', 'simulation.duration', args.duration)
    period = load_config(args.config).period
    try:
        check_size(args.duration, period)
    except ConfigError as err:
        raise ConfigError('--duration', err.message) from None
    laws = pick(args.laws, available(), '--laws')
    try:
        results = tune_all(args.config, laws, args.budget, args.duration, args.jobs,
                           ProgressBar('omp-tune', delay=0.0))
    except KeyboardInterrupt:
        print('omp-tune: interrupted, nothing written', file=sys.stderr)
        return EXIT_INTERRUPTED
    unscored = [r.law for r in results if r.cost >= FAILED]
    if unscored:  # J = FAILED is no score: no gains to write
        print(f'omp-tune: error: no run of {", ".join(unscored)} scored (none converged in '
              f'{args.duration:g} s, or every one failed): nothing written', file=sys.stderr)
        return EXIT_FAILED
    lines = [
        'Tuned gains of the control laws: omp-tune, one procedure for every law '
        '(omp_studies.tuning):',
        f"Nelder-Mead on the gains' logarithms, {args.budget} closed-loop runs a law, on the",
        f"'{SCENARIO}' scenario ({args.duration:g} s) of " + ', '.join(
            Path(c).name for c in args.config) + ',',
        "against the arena's score J [s] (omp_studies.arena.score). Give this file after those.",
        '',
        f"{'law':<16} {'J, table':>10} {'J, tuned':>10} {'runs':>5}"]
    gains = {}
    for r in results:
        lines.append(f'{r.law:<16} {r.default_cost:>10.2f} {r.cost:>10.2f} {r.evaluations:>5}')
        print(f'{r.law:<16} J {r.default_cost:10.2f} -> {r.cost:10.2f} s '
              f'({r.evaluations} runs)')
        gains.update(r.gains)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f'.{out.name}.partial')
    try:
        write_parameters(partial, gains, '\n'.join(lines))
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
