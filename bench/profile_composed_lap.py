"""
Where the composed graph's lockstep lap spends its time: a cProfile of its one process.

    tools/isolated .venv/bin/python bench/profile_composed_lap.py [--lap S] [--top N]
        [--save FILE]

One lockstep lap with the camera, recording (as ``omp-launch --composed`` runs it), of
config/paper_circle.yaml and config/paper_experiment.yaml; the composed process
(omp_nodes.composed) runs under cProfile from its start to its exit (its stop's exit
handlers write the profile). Prints the top N functions by own time, then by cumulative
time of the process's main thread's CPU (every callback runs there; the middleware's own
threads are not counted; on a machine others load, the wall time would count their work too),
and the profile's CPU a period beside the lap's periods; ``--save`` keeps the pstats file.
"""

from __future__ import annotations

import cProfile
import os
from pathlib import Path
import pstats
import runpy
import sys
import tempfile

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_cli.api.command import count, Parser, positive  # noqa: E402

CONFIGS = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']
PROFILE_ENV = 'OMP_PROFILE_OUT'  # the composed process writes its profile there


def profiled_composed() -> None:
    """Run omp_nodes.composed (the arguments after ``--child``) under cProfile."""
    import atexit
    import time
    profile = cProfile.Profile(time.thread_time)  # [s] of CPU: the wall time waits on others
    atexit.register(lambda: (profile.disable(), profile.dump_stats(os.environ[PROFILE_ENV])))
    sys.argv = [sys.argv[0], *sys.argv[sys.argv.index('-m') + 2:]]
    profile.enable()
    runpy.run_module('omp_nodes.composed', run_name='__main__')


def lap(seconds: float, out: Path, tmp: Path) -> int:
    """Run a composed lockstep lap of ``seconds`` of sim time, its process profiled to ``out``."""
    from omp_control.config import config_from_parameters, read_parameters
    from omp_ros.supervisor import GraphRun
    wrapper = tmp / 'python'  # what the launcher starts the composed process with
    wrapper.write_text(f'#!/bin/sh\nexec {sys.executable} {Path(__file__).resolve()} '
                       '--child "$@"\n')
    wrapper.chmod(0o755)
    overrides = {'simulation.duration': seconds, 'run.mode': 'lockstep'}
    cfg = config_from_parameters({**read_parameters(CONFIGS), **overrides})
    os.environ[PROFILE_ENV] = str(out)
    executable, sys.executable = sys.executable, str(wrapper)
    try:
        run = GraphRun(cfg, CONFIGS, overrides, bag_folder=tmp / 'bag', composed=True)
        try:
            run.start()
        finally:
            sys.executable = executable
        try:
            run.run_to_end(1800.0)
        finally:
            codes = run.shutdown()
    finally:
        sys.executable = executable
    assert all(c == 0 for c in codes.values()), codes
    return cfg.periods


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lap', type=positive, default=148.4, help='lockstep run [s of sim time]')
    parser.add_argument('--top', type=count, default=30, help='functions to print in each list')
    parser.add_argument('--save', type=Path, help='keep the pstats file here')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='profile_composed_') as tmp:
        out = args.save or Path(tmp) / 'composed.pstats'
        periods = lap(args.lap, out, Path(tmp))
        stats = pstats.Stats(str(out), stream=sys.stdout)
    stats.strip_dirs()
    for order in ('tottime', 'cumulative'):
        print(f'--- the top {args.top} by {order} time')
        stats.sort_stats(order).print_stats(args.top)
    print(f'{periods} periods; profiled CPU {stats.total_tt / periods * 1e3:.2f} ms a period '
          '(cProfile slows the Python calls it counts)')


if __name__ == '__main__':
    if sys.argv[1:2] == ['--child']:
        profiled_composed()
    else:
        main()
