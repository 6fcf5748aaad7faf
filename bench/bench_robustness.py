"""
Robustness table.

Every case of omp_sim.robustness run through the lockstep node graph with the camera and compass as
the error source (the paper's experiment).

    tools/isolated .venv/bin/python bench/bench_robustness.py [--duration S] [--offline]

Prints, per case, the largest and RMS path-following errors over t >= 10 s and the largest
command of the master (from the bag). --offline runs the graph's components in one process
instead (the same numbers to 1e-9, in a fraction of the time).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_control.config import config_from_parameters, read_parameters  # noqa: E402
from omp_ros.recorded import trajectory_from_bag  # noqa: E402
from omp_ros.supervisor import GraphRun  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.robustness import BOUND, case_metrics, CASES, WINDOW_FROM  # noqa: E402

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0, help='each run [s of sim time]')
    parser.add_argument(
        '--offline', action='store_true', help='the components in one process, not the graph')
    args = parser.parse_args()
    where = 'offline components' if args.offline else 'lockstep graph'
    print(f'robustness, {where}, camera + compass, {args.duration:g} s a case; '
          f'errors over t >= {WINDOW_FROM:g} s '
          f'(band {BOUND["x_m"] * 1e3:g} mm / {math.degrees(BOUND["theta_rad"]):g} deg)')
    print(f'{"case":44} {"max e_x":>8} {"max e_y":>8} {"max e_th":>8} {"rms e_x":>8} '
          f'{"rms e_y":>8} {"rms e_th":>8} {"max cmd":>8}  in band')
    print(f'{"":44} {"[mm]":>8} {"[mm]":>8} {"[deg]":>8} {"[mm]":>8} {"[mm]":>8} {"[deg]":>8} '
          f'{"[V]":>8}')
    for case in CASES:
        overrides = {'simulation.duration': args.duration, 'run.mode': 'lockstep',
                     **case.overrides}
        cfg = config_from_parameters({**read_parameters(FILES), **overrides})
        t0 = time.monotonic()
        if args.offline:
            result = simulate_components(cfg)
        else:
            with tempfile.TemporaryDirectory(prefix='omp_robustness_') as work:
                result = graph_result(cfg, overrides, Path(work))
        m = case_metrics(result)
        cells = ' '.join(f'{e["x_m"] * 1e3:8.3f} {e["y_m"] * 1e3:8.3f} '
                         f'{math.degrees(e["theta_rad"]):8.3f}'
                         for e in (m.max_error, m.rms_error))
        print(f'{case.name:44} {cells} {m.max_command:8.2f}  {"yes" if m.within() else "NO"}   '
              f'({time.monotonic() - t0:.1f} s)', flush=True)


if __name__ == '__main__':
    main()
