"""
Start-up benchmark: a short lockstep omp-launch, command to prompt, against an older tree.

    tools/isolated .venv/bin/python bench/bench_startup.py --baseline DIR [--duration S]
        [--repeat N]

DIR is a checkout of an older commit (``git worktree add /tmp/graph-88344cd 88344cd``). Each
round runs, one after the other, the baseline's omp-launch, this tree's and this tree's
--composed, each ``--config config/paper_circle.yaml --duration S --no-record`` from its own
tree, and times it from the command to its exit (wall) and by the CPU its processes used
(user + system of the children: on a machine shared with other work the wall time follows
the load, the CPU much less). Prints the medians over the rounds and their ratios to the
baseline's (target: 0.3x), and the CPU seconds to start and import each node's module.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'bench'))

from table import print_table  # noqa: E402

NODE_MODULES = ('plant_sim', 'line_detector', 'compass', 'wheel_servo', 'backstepping_master',
                'bag_recorder')


def children_cpu() -> float:
    """Return the CPU seconds (user + system) this process's waited-for children used."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(tree: Path, argv: list[str]) -> tuple[float, float, int]:
    """Run ``argv`` with ``tree`` first on the path, from ``tree``: (wall s, CPU s, status)."""
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    cpu0, wall0 = children_cpu(), time.monotonic()
    code = subprocess.run(argv, cwd=tree, env=env, stdout=subprocess.DEVNULL).returncode
    return time.monotonic() - wall0, children_cpu() - cpu0, code


def import_cpu(tree: Path, module: str, repeat: int) -> float:
    """Return the least CPU seconds over ``repeat`` runs to start Python and import ``module``."""
    code = f'import time, {module}; print(time.process_time())'
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    return min(float(subprocess.run([sys.executable, '-c', code], cwd=tree, env=env, check=True,
                                    capture_output=True, text=True).stdout)
               for _ in range(repeat))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--baseline', type=Path, required=True, help='the older checkout')
    parser.add_argument('--duration', type=float, default=1.0, help='lockstep run [s of sim time]')
    parser.add_argument('--repeat', type=int, default=3, help='rounds')
    args = parser.parse_args()
    launch = [sys.executable, '-m', 'omp_cli.launch', '--config', 'config/paper_circle.yaml',
              '--duration', f'{args.duration:g}', '--no-record']
    forms = {'baseline': (args.baseline, launch), 'separate processes': (REPO, launch),
             'composed': (REPO, [*launch, '--composed'])}
    measured: dict[str, list[tuple[float, float, int]]] = {name: [] for name in forms}
    for _ in range(args.repeat):
        for name, (tree, argv) in forms.items():
            measured[name].append(timed(tree, argv))
    wall = {name: statistics.median(r[0] for r in runs) for name, runs in measured.items()}
    cpu = {name: statistics.median(r[1] for r in runs) for name, runs in measured.items()}
    failed = {name: sum(r[2] != 0 for r in runs) for name, runs in measured.items()}
    rows = []
    for name in forms:
        rows.append((f'omp-launch {args.duration:g} s lockstep, {name}: command to prompt'
                     + (f' ({failed[name]} of the runs failed)' if failed[name] else ''),
                     f'{wall[name]:.2f} s = {wall[name] / wall["baseline"]:.2f}x',
                     '<= 0.3x' if name != 'baseline' else ''))
        rows.append(('  the CPU of its processes', f'{cpu[name]:.2f} s = '
                     f'{cpu[name] / cpu["baseline"]:.2f}x', ''))
    for module in NODE_MODULES:
        before = import_cpu(args.baseline, f'omp_nodes.{module}', args.repeat)
        now = import_cpu(REPO, f'omp_nodes.{module}', args.repeat)
        rows.append((f'start Python and import omp_nodes.{module} (CPU)',
                     f'{now:.3f} s = {now / before:.2f}x of {before:.3f} s', ''))
    print_table(f'omp_backstepping start-up benchmark -- {os.cpu_count()} cores, '
                f'{args.repeat} rounds, against {args.baseline}', rows)


if __name__ == '__main__':
    main()
