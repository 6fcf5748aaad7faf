"""
Core benchmarks: controller step time and the offline simulator's real-time factor.

    .venv/bin/python bench/bench_core.py [--laps N] [--docs]

Prints a table (--docs: also into docs/benchmarks.md). Targets (2-core machine): controller
step <= 20 us (median over at
least 100 000 calls); one lap of the paper's circle (148.4 s, 1 ms plant, 1 ms control) at
least 200x faster than real time. Then the paper's camera lap (omp-sim --mode components):
a period's cost and each component's share of it (bench/bench_loop.py's split). Timings are
never asserted in tests.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
import platform
import statistics
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench_loop import split as camera_loop_split  # noqa: E402
from omp_cli.api.command import count, Parser  # noqa: E402
from omp_control import laws  # noqa: E402
from omp_control.config import config_from_parameters, load_config  # noqa: E402
from omp_control.controller import BacksteppingController  # noqa: E402
from omp_control.dynamics import Plant  # noqa: E402
from omp_sim.ideal import simulate  # noqa: E402
from table import print_table, what_table, write_results  # noqa: E402

BATCH = 1000
SLOW = {'mpc': '<= 5 ms', 'mppi': '<= 20 ms'}  # the predictive laws' targets a step


def per_call_us(fn, batches: int) -> float:
    """Median over ``batches`` batches of BATCH calls of the time per call [us]."""
    times = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(BATCH):
            fn()
        times.append((time.perf_counter() - t0) / BATCH * 1e6)
    return statistics.median(times)


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--laps', type=count, default=5, help='laps to time for the real-time factor (median)')
    parser.add_argument('--calls', type=count, default=200_000,
                        help='controller calls (>= 100 000)')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()

    cfg = load_config(REPO / 'config' / 'paper_circle.yaml')
    ctl = BacksteppingController(cfg.platform, cfg.K1, cfg.K2)
    x1, x2 = (0.35, -0.03, 1.761), (0.001, 0.002, 0.01)
    x_r, x_r_dot, x_r_ddot = (0.3, 0.0, 1.5708), (0.0, 0.0127, 0.0423), (-5.4e-4, 0.0, 0.0)
    step_us = per_call_us(
        lambda: ctl.compute(x1, x2, x_r, x_r_dot, x_r_ddot), max(100, args.calls // BATCH))
    plant = Plant(cfg.platform, x1 + x2, cfg.dt)
    u = (0.1, -1.4, 0.0)
    plant_us = per_call_us(lambda: plant.advance(u, 1), 100)

    rows = [('controller step (eq 10-20)', f'{step_us:.2f} us', '<= 20 us'),
            ('plant RK4 step (1 ms)', f'{plant_us:.2f} us', '')]
    for name in laws.BUILT_IN:  # every law, one period's step, beside backstepping's
        # the law's own parameters at their defaults, as a configuration naming it has them
        law_params = config_from_parameters({**cfg.params, 'controller.law': name}).params
        law = laws.make_law(cfg.platform, law_params)
        batches = 10 if name in SLOW else 100
        calls = 1 if name in SLOW else BATCH
        times = []
        for _ in range(batches):
            t0 = time.perf_counter()
            for _ in range(calls):
                law.compute(x1, x2, x_r, x_r_dot, x_r_ddot)
            times.append((time.perf_counter() - t0) / calls * 1e6)
        us = statistics.median(times)
        target = SLOW.get(name, '<= 20 us')
        rows.append((f'  law {name}, a step', f'{us:.1f} us = {us / step_us:.1f}x', target))
    for period, target in ((1e-3, '>= 200x'), (75e-3, '')):
        run_cfg = dataclasses.replace(cfg, period=period)
        walls = []
        for _ in range(args.laps):
            t0 = time.perf_counter()
            simulate(run_cfg)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        rows.append(
            (
                f'one lap, {period * 1e3:g} ms control, 1 ms plant',
                f'{wall:.3f} s = {cfg.duration / wall:.0f}x', target)
        )

    rows += camera_loop_split()  # the paper's camera lap: a period's cost by component
    print_table('omp_backstepping core benchmark -- '
                f'Python {platform.python_version()}, {platform.machine()}', rows)
    if args.docs:
        write_results('benchmarks.md', 'bench/bench_core.py', what_table(rows))


if __name__ == '__main__':
    main()
