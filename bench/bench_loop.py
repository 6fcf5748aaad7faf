"""
The paper's camera lap against an earlier commit's, and the loop's cost split by component.

    .venv/bin/python bench/bench_loop.py [--commit 88344cd] [--runs 3] [--no-lap]

1. The lap, omp-sim --mode components on config/paper_circle.yaml and
   config/paper_experiment.yaml (148.4 s simulated, the camera and the compass at 75 ms, the
   summary and the figures), run by this tree and by ``--commit``'s (a git worktree of it in
   a temporary folder, removed after), interleaved, ``--runs`` times each after one run each
   to warm the caches (numba's, the files'): the median wall and CPU time [s] of each, and
   this tree's speed-up (the earlier's time over this one's). Target: 4x. Then the lap
   split (bench/lap_phases.py): start-up (Python, the imports, the configuration, up to the
   loop), the loop, the summary (summary_of), the run folder (write_run: the figures, the
   CSV, summary.json) and the rest (the summary printed, the exit), each tree's median wall
   and CPU time and the earlier's over this one's. A busy machine stretches the wall times
   (the CPU times less); the CPU of the figures' workers counts in the run folder's.
2. This tree's loop, period by period, as omp-sim runs it (the noise drawn ahead): the
   seconds each component took (the plant, the camera's rendering, the line detector, the
   master, the rest: the servos and the compass; omp_sim.components.TIMED), as shares of the
   whole loop.
3. The loop's hot paths against their plain forms, interleaved in one run (the median of
   batches): the plant's period (omp_control.dynamics.rk4_hold_wheels, 75 steps of 1 ms)
   against rk4_hold's single steps with model.wheel_rates between, and a new point of the
   path on floats (ReferencePath.sample_at) against its array form (sample); the master asks
   for five points a period, two of them new; and the calibrated floor's plant period
   (omp_sim.floor.RoughPlant, config/paper_floor.yaml) against its equations written out
   plainly (test/reference_plant.py).
4. The run folder of this tree's lap (write_run: the figures, the CSV, summary.json) with the
   figures drawn by one worker process and by omp-sim's two shares (FIGURE_SHARES: the
   worker forks a process for the second), interleaved (the median of ``--runs``), the
   worker given IMPORT_WAIT to import matplotlib and make the empty figures first as the
   lap's loop gives it: the wall time [s] and the CPU time [s] of the process and its
   workers (their imports too), and one share's over two's.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'test'))

from omp_cli.api.command import count, Parser  # noqa: E402
from omp_cli.api.run_folder import (  # noqa: E402
    FIGURE_SHARES, FigureWorker, summary_of, write_run)
from omp_control.config import load_config  # noqa: E402
from omp_control.dynamics import Plant, rk4_hold_wheels  # noqa: E402
from omp_sim.components import simulate_components, TIMED  # noqa: E402
from omp_sim.floor import make_plant  # noqa: E402
from reference_plant import plain_hold_wheels, plain_rough_advance  # noqa: E402
from table import print_table  # noqa: E402

CONFIGS = ['config/paper_circle.yaml', 'config/paper_experiment.yaml']
FLOOR_CONFIGS = [*CONFIGS, 'config/camera_features.yaml', 'config/paper_floor.yaml']
TARGET = 4.0  # [1] the speed-up asked of the lap
IMPORT_WAIT = 2.0  # [s] a figures' worker's time before the run folder: the lap's loop, about
PHASES = {  # the lap's phases: from which of lap_phases.py's marks to which
    'start-up and imports': ('spawn', 'loop_start'), 'loop': ('loop_start', 'loop_end'),
    'summary': ('summary_start', 'summary_end'),
    'run folder (figures, CSV, JSON)': ('folder_start', 'folder_end'),
    'the rest (printing, exit)': ('folder_end', 'exit')}


def lap(tree: Path, out: Path) -> tuple[float, float, dict[str, tuple[float, float]]]:
    """Run the lap with ``tree``'s code into ``out``: its wall and CPU time [s], each phase's."""
    marks = out.with_name(f'{out.name}.json')
    argv = [sys.executable, str(REPO / 'bench' / 'lap_phases.py'), str(marks),
            *(a for c in CONFIGS for a in ('--config', c)), '--mode', 'components',
            '--out', str(out)]
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    spawn, t0 = time.time(), time.perf_counter()
    subprocess.run(argv, cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=1800)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    at = {**json.loads(marks.read_text(encoding='utf-8')), 'spawn': (spawn, 0.0),
          'exit': (spawn + wall, cpu)}
    phases = {name: tuple(b - a for a, b in zip(at[start], at[end]))
              for name, (start, end) in PHASES.items()}
    return wall, cpu, phases


def compare(commit: str, runs: int, tmp: Path) -> list[tuple[str, str, str]]:
    """Time the lap of this tree and of ``commit``'s worktree, interleaved; the table's rows."""
    base = tmp / f'base-{commit}'
    subprocess.run(['git', '-C', str(REPO), 'worktree', 'add', '--detach', '--quiet', str(base),
                    commit], check=True, timeout=300)
    trees = {'this tree': REPO, commit: base}
    times = {name: [] for name in trees}
    try:
        for i in range(runs + 1):  # the first of each warms the caches
            for name, tree in trees.items():
                measured = lap(tree, tmp / f'{name.replace(" ", "_")}-{i}')
                if i:
                    times[name].append(measured)
    finally:
        subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force', str(base)],
                       check=True, timeout=300)
    rows = []
    median = {name: [statistics.median(t[j] for t in times[name]) for j in (0, 1)]
              for name in trees}
    for name in trees:
        wall, cpu = median[name]
        rows.append((f'the lap, {name}', f'{wall:.2f} s wall, {cpu:.2f} s CPU', ''))
    (wall, cpu), (wall0, cpu0) = median['this tree'], median[commit]
    rows.append((f'speed-up over {commit}', f'{wall0 / wall:.2f}x wall, {cpu0 / cpu:.2f}x CPU',
                 f'>= {TARGET:g}x'))
    for phase in PHASES:
        (ours, ours_cpu), (theirs, theirs_cpu) = (
            [statistics.median(t[2][phase][j] for t in times[name]) for j in (0, 1)]
            for name in trees)
        rows.append((f'  {phase}',
                     f'{ours:.3f} s wall, {ours_cpu:.3f} s CPU; {commit}: {theirs:.3f} s, '
                     f'{theirs_cpu:.3f} s = {theirs / ours:.2f}x wall, '
                     f'{theirs_cpu / max(ours_cpu, 1e-3):.2f}x CPU',
                     '<= 0.3 s' if phase.startswith('run folder') else ''))
    return rows


def split() -> list[tuple[str, str, str]]:
    """Run this tree's loop with its components timed; the table's rows."""
    cfg = load_config([REPO / c for c in CONFIGS])
    timings = dict.fromkeys(TIMED, 0.0)
    t0 = time.perf_counter()
    simulate_components(cfg, timings=timings, ahead=True)  # as omp-sim runs it
    whole = time.perf_counter() - t0
    loop = sum(timings.values())
    rows = [('the camera loop (and its true errors)', f'{whole:.2f} s', ''),
            ('  the camera loop, a period', f'{loop / cfg.periods * 1e3:.3f} ms', '')]
    rows += [(f'  the {part} share of a period', f'{timings[part] / loop:.2f}', '')
             for part in TIMED]
    return rows


def cpu_seconds() -> float:
    """Return the CPU time [s] so far of this process and its ended children."""
    usages = (resource.getrusage(resource.RUSAGE_SELF),
              resource.getrusage(resource.RUSAGE_CHILDREN))
    return sum(u.ru_utime + u.ru_stime for u in usages)


def run_folder(runs: int, tmp: Path) -> list[tuple[str, str, str]]:
    """Time the lap's run folder, its figures in one share and in two; the table's rows."""
    cfg = load_config([REPO / c for c in CONFIGS])
    result = simulate_components(cfg)
    summary = summary_of(result, cfg)
    ways = {'one share': (None,), 'two shares (FIGURE_SHARES)': FIGURE_SHARES}
    times = {name: [] for name in ways}
    for i in range(runs):
        for name, shares in ways.items():
            cpu = cpu_seconds()
            worker = FigureWorker(shares, cfg.duration)  # as omp-sim's
            time.sleep(IMPORT_WAIT)
            t0 = time.perf_counter()
            write_run(tmp / f'folder-{len(shares)}-{i}', result, summary, cfg.params,
                      worker=worker)
            times[name].append((time.perf_counter() - t0, cpu_seconds() - cpu))
    median = {name: [statistics.median(t[j] for t in times[name]) for j in (0, 1)]
              for name in ways}
    rows = [(f'  {name}', f'{wall:.3f} s wall, {cpu:.3f} s CPU', '')
            for name, (wall, cpu) in median.items()]
    (one, one_cpu), (two, two_cpu) = median.values()
    rows.append(('one share over two', f'{one / two:.2f}x wall, {one_cpu / two_cpu:.2f}x CPU',
                 ''))
    return rows


def interleaved_us(fns: dict, calls: int, batches: int = 31) -> dict:
    """Return the median time per call [us] of each of ``fns``, their batches interleaved."""
    times = {name: [] for name in fns}
    for _ in range(batches):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            times[name].append((time.perf_counter() - t0) / calls * 1e6)
    return {name: statistics.median(t) for name, t in times.items()}


def hot_paths() -> list[tuple[str, str, str]]:
    """Time the loop's hot paths against their plain forms; the table's rows."""
    cfg = load_config([REPO / c for c in CONFIGS])
    plant = Plant(cfg.plant_platform, (0.31, 0.01, 1.6, -0.002, 0.0127, 0.042), cfg.dt)
    args = (plant.x, *plant._drive((0.4, -1.1, 0.7)), plant._a, plant._c, cfg.dt,
            cfg.substeps, plant.wheels, (0.1, 0.2, 0.3))
    period = interleaved_us({'fused': lambda: rk4_hold_wheels(*args),
                             'plain': lambda: plain_hold_wheels(*args)}, 20)
    path, s = cfg.path, [0.0]

    def new_point():
        s[0] += 1e-4  # [m] never the same arc length twice
        return path.sample_at(s[0])

    point = interleaved_us({'floats': new_point, 'array': lambda: path.sample(s[0])}, 200)
    floor = load_config([REPO / c for c in FLOOR_CONFIGS])
    rough = {name: make_plant(floor) for name in ('bound', 'plain')}
    u = (0.4, -1.1, 0.7)  # [V]
    rough_period = interleaved_us({
        'bound': lambda: rough['bound'].advance(u, floor.substeps),
        'plain': lambda: plain_rough_advance(rough['plain'], u, floor.substeps)}, 2, 15)
    ratio = period['plain'] / period['fused']
    return [(f"the plant's period ({cfg.substeps} steps): plain / fused",
             f'{period["plain"]:.1f} / {period["fused"]:.1f} us = {ratio:.2f}x', ''),
            (f"the floor plant's period ({floor.substeps} steps, config/paper_floor.yaml): "
             'plain / bound',
             f'{rough_period["plain"]:.0f} / {rough_period["bound"]:.0f} us = '
             f'{rough_period["plain"] / rough_period["bound"]:.2f}x', ''),
            ('a new path point: sample (arrays) / sample_at (floats)',
             f'{point["array"]:.2f} / {point["floats"]:.2f} us = '
             f'{point["array"] / point["floats"]:.2f}x', '')]


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--commit', default='88344cd', help='the commit to compare with')
    parser.add_argument('--runs', type=count, default=3, help='timed runs of each tree')
    parser.add_argument('--no-lap', action='store_true',
                        help='leave out 1. (the laps): print 2., 3. and 4.')
    args = parser.parse_args()
    if not args.no_lap:
        with tempfile.TemporaryDirectory(prefix='bench_loop-') as tmp:
            rows = compare(args.commit, args.runs, Path(tmp))
        print_table(f'the camera lap against {args.commit}', rows)
        print()
    print_table('the loop per period, shares of the whole', split())
    print()
    print_table('hot paths against their plain forms (same run)', hot_paths())
    print()
    with tempfile.TemporaryDirectory(prefix='bench_loop-') as tmp:
        rows = run_folder(args.runs, Path(tmp))
    print_table("the lap's run folder, its figures in one share and in two", rows)


if __name__ == '__main__':
    main()
