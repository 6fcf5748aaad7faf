"""
The batch engine against the serial simulator, and the memory of a large Monte-Carlo study.

    .venv/bin/python bench/bench_batch.py [--runs N] [--big N] [--docs]

Both halves of the first measurement are taken side by side in this run: N one-lap runs of
the paper's circle (148.4 s, 75 ms control, 1 ms plant) with the starts and plants of
config/draws_start.yaml, once one after the other through omp_sim.ideal.simulate (what
``omp-sim`` runs) and once through omp_studies.montecarlo (omp_sim.batch's compiled lockstep
loops, one worker process a core); it checks that both give the same rows. Then a study of
--big runs through the engine, its rows streamed, with the peak memory of the processes.
--docs: the table also into docs/robustness.md. Targets: 256 runs at least 20x faster than
serially; 10 000 runs in under 2 GB.
"""

from __future__ import annotations

import os
from pathlib import Path
import resource
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_cli.api.command import count, Parser  # noqa: E402
from omp_control.config import load_config, write_parameters  # noqa: E402
from omp_sim.ideal import simulate  # noqa: E402
from omp_studies import montecarlo as mc  # noqa: E402
from table import what_table, write_results  # noqa: E402
import yaml  # noqa: E402


def _close(a: dict, b: dict) -> bool:
    """Return whether two rows agree: the same flags, numbers within 1e-9."""
    return a.keys() == b.keys() and all(
        x == y if not isinstance(x, float) or not isinstance(y, float) else abs(x - y) <= 1e-9
        for x, y in zip(a.values(), b.values()))


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=count, default=256, help='runs measured side by side')
    parser.add_argument('--big', type=count, default=10000, help='runs of the memory study')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    draws = mc.Draws.from_mapping(yaml.safe_load(
        (REPO / 'config' / 'draws_start.yaml').read_text(encoding='utf-8')))
    with tempfile.TemporaryDirectory() as tmp:
        period = Path(tmp) / 'period.yaml'
        write_parameters(period, {'controller.period': 0.075})
        files = [str(REPO / 'config' / 'paper_circle.yaml'), str(period)]
        base = load_config(files)
        list(mc.montecarlo(files, draws, 2, seed=1, jobs=1))  # compiled (and cached) first
        t0 = time.perf_counter()
        serial = [mc.row_of(i, v, simulate(mc.run_config(base, v)), base.u_max)
                  for i, v in ((i, draws.run(1, i)) for i in range(args.runs))]
        t_serial = time.perf_counter() - t0
        jobs = os.cpu_count() or 1
        t0 = time.perf_counter()
        batch = list(mc.montecarlo(files, draws, args.runs, seed=1, jobs=jobs,
                                   shard=-(-args.runs // jobs)))
        t_batch = time.perf_counter() - t0
        same = len(serial) == len(batch) and all(_close(a, b) for a, b in zip(serial, batch))
        t0 = time.perf_counter()
        rows = 0
        for _ in mc.montecarlo(files, draws, args.big, seed=2, jobs=jobs):
            rows += 1
        t_big = time.perf_counter() - t0
    peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024  # [MB]
    rows = [(f'{args.runs} laps, serial (omp_sim.ideal)', f'{t_serial:.2f} s', ''),
            (f'{args.runs} laps, batch engine, {jobs} workers', f'{t_batch:.2f} s', ''),
            ('  speed-up', f'{t_serial / t_batch:.1f}x', '>= 20x'),
            ('  rows equal to the serial runs', str(same), ''),
            (f'{args.big} laps, rows streamed', f'{t_big:.1f} s', ''),
            ('  peak memory of one process', f'{peak:.0f} MB', '< 2048 MB')]
    print(f'omp_backstepping batch benchmark -- {jobs} cores')
    print(f"{'what':<52} {'measured':>22}  target")
    for what, measured, target in rows:
        print(f'{what:<52} {measured:>22}  {target}'.rstrip())
    if args.docs:
        write_results('robustness.md', 'bench/bench_batch.py', what_table(rows))


if __name__ == '__main__':
    main()
