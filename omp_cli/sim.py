"""
``omp-sim``: the offline closed-loop simulation, from a YAML configuration to a run folder.

    omp-sim [--config FILE ...] --out runs/paper [--duration S] [--period S]
            [--mode ideal|components]

(``--config`` may be repeated: later parameters files override earlier ones, as in ROS; each
parameter no file names takes its default, the paper's, so that ``omp-sim --out DIR`` alone
runs the paper's simulation.)

writes DIR/trajectory.csv, DIR/summary.json and DIR/*.png. A bad configuration or option
prints one line, ``omp-sim: error: <field>: <what is wrong>``, and exits with status 2
before anything is written; the run folder appears only once every file in it is complete.
A run in which the platform had to stop and never drove again is written whole and exits
with status 1 (``RUN FAILED`` says why).
A folder that holds anything already is refused, or with ``--overwrite`` replaced whole.
"""

from __future__ import annotations

from pathlib import Path
import sys

from omp_cli.api.command import add_folder, checked_folder, command, EXIT_FAILED, Parser
from omp_cli.api.progress import ProgressBar
from omp_cli.api.run_folder import (
    FIGURE_SHARES, FigureWorker, format_summary, summary_of, write_run)
from omp_control.config import load_config


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-sim', description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', action='append', default=[], metavar='FILE',
                        help='ROS 2 parameters file; repeat to override (later wins); '
                        "default: none, the paper's simulation (every parameter's default)")
    add_folder(parser, 'run folder to write', 'write the CSV and summary only')
    parser.add_argument(
        '--duration', type=float, metavar='S', help="simulated time [s] (default: the config's)")
    parser.add_argument(
        '--period', type=float, metavar='S', help="control period [s] (default: the config's)")
    parser.add_argument(
        '--mode',
        choices=('ideal', 'components'),
        default='ideal',
        help="ideal: controller on the true state (the paper's simulation); components: the "
        "node graph's sensors, servos and master in one process (what the lockstep graph "
        'reproduces)',
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-sim', lambda: run_sim(args))


def run_sim(args) -> int:
    out = checked_folder('--out', Path(args.out), may_hold=args.overwrite)
    cfg = load_config(args.config).with_overrides(duration=args.duration, period=args.period)
    if args.mode == 'components':  # the loop's modules: only the one that runs
        from omp_sim.components import simulate_components

        def run(cfg, progress):  # the camera's and the compass's noise drawn ahead
            return simulate_components(cfg, progress, ahead=True)
    else:
        from omp_sim.ideal import simulate as run
    worker = None
    try:
        if not args.no_figures:
            # importing matplotlib and making the empty figures while the run runs
            worker = FigureWorker(FIGURE_SHARES, cfg.duration)
        result = run(cfg, progress=ProgressBar('omp-sim'))
        summary = summary_of(result, cfg, {'config': [str(c) for c in args.config],
                                           'mode': args.mode, 'duration_s': cfg.duration,
                                           'period_s': cfg.period, 'plant_dt_s': cfg.dt})
        write_run(out, result, summary, cfg.params, figures=not args.no_figures, replace=True,
                  worker=worker)
    except KeyboardInterrupt:  # the run folder is staged: nothing of it is there yet
        print('omp-sim: interrupted, nothing written', file=sys.stderr)
        return 130
    finally:
        if worker is not None:
            worker.stop()
    print(format_summary(summary, cfg))
    print(f'wrote {out}/')
    return EXIT_FAILED if summary['failed'] else 0


if __name__ == '__main__':
    sys.exit(main())
