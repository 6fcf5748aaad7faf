"""
The lockstep lap of the node graph against 88344cd's, measured in the same run.

    tools/isolated .venv/bin/python bench/bench_lap_graph.py [--lap S] [--rounds N]
        [--baseline COMMIT]

One lockstep lap with the camera, recording (as omp-launch runs it): the graph of a process a
node at ``--baseline`` (a git worktree of it, made for the run and removed after), the graph of
a process a node of this tree, and this tree's graph composed in one process, interleaved
round by round so that a busy machine weighs on each alike. Each lap runs in a process of its
own with its tree's modules. Prints each form's real-time factor and CPU a period summed over
its processes, and the launcher's beside (it shares the cores; medians over the rounds; the
CPU holds better than the wall time on a machine others load) and the ratios: the graph of
processes now over the baseline's (target 1.5x) and the composed graph over the graph of
processes (target 3x).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this tree's option types

from omp_cli.api.command import count, Parser, positive  # noqa: E402
from table import commit  # noqa: E402

BASELINE = '88344cd'
LAP = """
import json, os, resource, sys, tempfile, time
from pathlib import Path
tree, lap, composed = Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == 'composed'
sys.path.insert(0, str(tree))
from omp_control.config import config_from_parameters, read_parameters
from omp_ros.supervisor import GraphRun
files = [tree / 'config' / 'paper_circle.yaml', tree / 'config' / 'paper_experiment.yaml']
overrides = {'simulation.duration': lap, 'run.mode': 'lockstep'}
cfg = config_from_parameters({**read_parameters(files), **overrides})


def cpu(run):
    total = 0
    for proc in run.processes.values():
        with open(f'/proc/{proc.proc.pid}/stat') as fh:
            fields = fh.read().rsplit(')', 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime [ticks]
    return total / os.sysconf('SC_CLK_TCK')


def own():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


with tempfile.TemporaryDirectory(prefix='bench_lap_graph_') as tmp:
    options = {'composed': True} if composed else {}
    run = GraphRun(cfg, files, overrides, bag_folder=Path(tmp) / 'bag', **options)
    try:
        run.start()
        cpu0, own0, t0 = cpu(run), own(), time.monotonic()
        run.run_to_end(1800.0)
        wall, used = time.monotonic() - t0, (cpu(run) - cpu0) / cfg.periods
        launcher = (own() - own0) / cfg.periods
    finally:
        codes = run.shutdown()
assert all(c == 0 for c in codes.values()), codes
print(json.dumps([wall, used, launcher]))
"""


def lap_wall(tree: Path, lap: float, form: str) -> tuple[float, float, float]:
    """
    Return one lockstep lap of ``tree``'s graph (form: apart, composed): wall, CPU, launcher [s].

    The CPU is a period's, summed over the graph's processes (from /proc, user and system);
    the launcher's is a period's of the process that ran the lap (GraphRun).
    """
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    out = subprocess.run([sys.executable, '-c', LAP, str(tree), str(lap), form], env=env,
                         cwd=tree, check=True, capture_output=True, text=True).stdout
    return json.loads(out.splitlines()[-1])


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lap', type=positive, default=148.4, help='lockstep run [s of sim time]')
    parser.add_argument('--rounds', type=count, default=3, help='laps of each form')
    parser.add_argument('--baseline', type=commit, default=BASELINE,
                        help='the commit to compare with')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_lap_graph_') as tmp:
        base = Path(tmp) / 'baseline'
        subprocess.run(['git', '-C', str(REPO), 'worktree', 'add', '--detach', str(base),
                        args.baseline], check=True, capture_output=True)
        try:
            forms = {f'the graph of a process a node at {args.baseline}': (base, 'apart'),
                     'the graph of a process a node': (REPO, 'apart'),
                     'the graph composed in one process': (REPO, 'composed')}
            walls = {name: [] for name in forms}
            for _ in range(args.rounds):
                for name, (tree, form) in forms.items():
                    walls[name].append(lap_wall(tree, args.lap, form))
        finally:
            subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force', str(base)],
                           check=True, capture_output=True)
    print(f'lockstep lap ({args.lap:g} s), camera, recording; {os.cpu_count()} cores; '
          f'median of {args.rounds} interleaved rounds')
    factor = {name: args.lap / statistics.median(w for w, _, _ in laps)
              for name, laps in walls.items()}
    cpu = {name: statistics.median(c for _, c, _ in laps) for name, laps in walls.items()}
    for name, laps in walls.items():
        each = ', '.join(f'{w:.1f}' for w, _, _ in laps)
        launcher = statistics.median(own for _, _, own in laps)
        print(f'  {name}: {factor[name]:.2f}x real time (walls {each} s), '
              f'CPU {cpu[name] * 1e3:.2f} ms a period (all processes; the launcher '
              f'{launcher * 1e3:.2f} ms beside)')
    then, apart, together = factor.values()
    cpu_then, cpu_apart, cpu_together = cpu.values()
    print(f'  the graph of processes now / at {args.baseline}: {apart / then:.2f}x (target 1.5x); '
          f'CPU a period {cpu_then / cpu_apart:.2f}x less')
    print(f'  composed / the graph of processes: {together / apart:.2f}x (target 3x); '
          f'CPU a period {cpu_apart / cpu_together:.2f}x less')


if __name__ == '__main__':
    main()
