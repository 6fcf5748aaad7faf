"""
Robustness table.

Every case of omp_studies.robustness run through the lockstep node graph with the camera and
compass as the error source (the paper's experiment).

    tools/isolated .venv/bin/python bench/bench_robustness.py [--duration S]
        [--offline [--jobs N] [--cluster local|ADDRESS]] [--docs]

Prints, per case, the largest and RMS path-following errors over t >= 10 s and the largest
command of the master (from the bag). --offline runs the graph's components instead (the
same numbers to 1e-9, in a fraction of the time), the cases spread over the engine of
omp-montecarlo and omp-compare (omp_studies.engine: --jobs local workers, or a Dask cluster),
the same numbers whatever the workers. --docs: the table also into docs/robustness.md.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_cli.api.command import count, Parser, past  # noqa: E402
from omp_control.config import config_from_parameters, read_parameters  # noqa: E402
from omp_ros.recorded import trajectory_from_bag  # noqa: E402
from omp_ros.supervisor import GraphRun  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.metrics import LATE_FROM  # noqa: E402
from omp_studies.engine import run_map  # noqa: E402
from omp_studies.robustness import BOUND, case_metrics, CASES  # noqa: E402
from table import markdown_table, write_results  # noqa: E402

FILES = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']


def graph_result(cfg, overrides: dict, work: Path):
    run = GraphRun(cfg, FILES, overrides, bag_folder=work / 'bag')
    try:
        run.start()
        run.run_to_end(60.0 + 3 * cfg.duration)
    finally:
        codes = run.shutdown()
    if any(codes.values()):
        raise RuntimeError(f'graph exited with {codes}')
    return trajectory_from_bag(work / 'bag', cfg)


def graph_metrics(overrides: dict):
    """Return the case metrics of the lockstep graph run with ``overrides``."""
    cfg = config_from_parameters({**read_parameters(FILES), **overrides})
    with tempfile.TemporaryDirectory(prefix='omp_robustness_') as work:
        return case_metrics(graph_result(cfg, overrides, Path(work)))


def offline_metrics(overrides: dict):
    """Return the case metrics of the components run with ``overrides`` (in a worker)."""
    cfg = config_from_parameters({**read_parameters(FILES), **overrides})
    return case_metrics(simulate_components(cfg))


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=past(LATE_FROM, 'the errors are taken'), default=60.0,
                        help=f'each run [s of sim time], more than {LATE_FROM:g}')
    parser.add_argument(
        '--offline', action='store_true', help='the components in workers, not the graph')
    parser.add_argument('--jobs', type=count, default=2, help='--offline: local workers')
    parser.add_argument('--cluster', help='--offline: a Dask scheduler (local: a LocalCluster)')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    where = 'offline components' if args.offline else 'lockstep graph'
    print(f'robustness, {where}, camera + compass, {args.duration:g} s a case; '
          f'errors over t >= {LATE_FROM:g} s '
          f'(band {BOUND["x_m"] * 1e3:g} mm / {math.degrees(BOUND["theta_rad"]):g} deg)')
    print(f'{"case":44} {"max e_x":>8} {"max e_y":>8} {"max e_th":>8} {"rms e_x":>8} '
          f'{"rms e_y":>8} {"rms e_th":>8} {"max cmd":>8}  in band')
    print(f'{"":44} {"[mm]":>8} {"[mm]":>8} {"[deg]":>8} {"[mm]":>8} {"[mm]":>8} {"[deg]":>8} '
          f'{"[V]":>8}')
    every = [{'simulation.duration': args.duration, 'run.mode': 'lockstep', **case.overrides}
             for case in CASES]
    if args.offline:
        metrics = run_map(offline_metrics, every, args.jobs, args.cluster)
    else:
        metrics = (graph_metrics(overrides) for overrides in every)
    t0 = time.monotonic()
    table = []
    for case, m in zip(CASES, metrics):
        row = [case.name, *(f'{v:.3f}' for e in (m.max_error, m.rms_error) for v in (
            e['x_m'] * 1e3, e['y_m'] * 1e3, math.degrees(e['theta_rad']))),
            f'{m.max_command:.2f}', 'yes' if m.within() else 'NO']
        table.append(row)
        print(f'{row[0]:44} ' + ' '.join(f'{c:>8}' for c in row[1:8])
              + f'  {row[8]}   ({time.monotonic() - t0:.1f} s)', flush=True)
        t0 = time.monotonic()
    if args.docs:
        write_results('robustness.md', 'bench/bench_robustness.py', markdown_table(
            ['case', 'max e_x [mm]', 'max e_y [mm]', 'max e_theta [deg]', 'RMS e_x [mm]',
             'RMS e_y [mm]', 'RMS e_theta [deg]', 'max command [V]', 'in the band'], table))


if __name__ == '__main__':
    main()
