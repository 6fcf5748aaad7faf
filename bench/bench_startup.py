"""
Start-up benchmark: the demo's run, 1 s in lockstep, command to prompt, against an older tree.

    tools/isolated .venv/bin/python bench/bench_startup.py --baseline DIR [--duration S]
        [--repeat N]

DIR is a checkout of an older commit (``git worktree add --detach /tmp/startup-88344cd
88344cd``). Each round runs, one after the other, the baseline's omp-launch, this tree's and
this tree's --composed, each ``--config config/paper_circle.yaml --config
config/paper_experiment.yaml --mode lockstep --duration S --no-record`` from its own tree:
the demo's run (``make demo``: the paper's experiment, 75 ms control periods), cut to S
seconds. The paper's circle alone is its 1 ms control period: 1 s of it is 1000 lockstep
periods, a test of the graph's throughput, not of its start. Each run is timed from the
command to its exit (wall) and by the CPU its processes used (user + system of the children:
on a machine shared with other work the wall time follows the load, the CPU much less).
Prints the medians over the rounds and their ratios to the baseline's (target: 0.3x); for
this tree's forms, where the seconds go, from ``--timeline`` (its events are seconds since
the command started): the launcher's own start (separate processes: and its fork server's
imports of the nodes, until the first is forked), the nodes' start until every one is matched
to the graph, the master's activation and the plant's ~/start, the run, the end until the
stop begins, the stop, and the last exit to the prompt (medians, each of the whole); and the
CPU seconds to start and import each node's module (what each console script pays, and the
fork server once for all).
"""

from __future__ import annotations

import os
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'bench'))
sys.path.insert(0, str(REPO))  # this tree's option types

from omp_cli.api.command import count, Parser, positive  # noqa: E402
from table import checkout, print_table  # noqa: E402

NODE_MODULES = ('plant_sim', 'line_detector', 'compass', 'wheel_servo', 'backstepping_master',
                'bag_recorder')
#: the demo's configuration (the Makefile's demo target)
DEMO = ('--config', 'config/paper_circle.yaml', '--config', 'config/paper_experiment.yaml',
        '--mode', 'lockstep')
#: the phases of a run, from its timeline (phases()), in order
PHASES = ('command -> spawned (the launcher starts; the fork server imports)',
          'spawned -> ready (every node matched)',
          'ready -> plant started (activation, ~/start)', 'running (plant started -> end)',
          'end -> stop (the last period, the deactivation)', 'stop -> exit (the last node)',
          'exit -> prompt (the launcher ends)')


def children_cpu() -> float:
    """Return the CPU seconds (user + system) this process's waited-for children used."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(tree: Path, argv: list[str]) -> tuple[float, float, int, str]:
    """Run ``argv`` from ``tree``, first on the path: (wall s, CPU s, status, its output)."""
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    cpu0, wall0 = children_cpu(), time.monotonic()
    proc = subprocess.run(argv, cwd=tree, env=env, stdout=subprocess.PIPE, text=True)
    return time.monotonic() - wall0, children_cpu() - cpu0, proc.returncode, proc.stdout


def timeline_of(printed: str) -> dict[str, dict[str, float]]:
    """Return omp-launch --timeline's table as node -> {event: wall s} (the events it had)."""
    header, *rows = printed[:printed.index('graph run:')].strip().splitlines()
    events = header.split()
    return {name: {e: float(v) for e, v in zip(events, values) if v != '-'}
            for name, *values in (row.split() for row in rows)}


def phases(timeline: dict[str, dict[str, float]], wall: float) -> list[float]:
    """Return the seconds of each of PHASES in a run of ``wall`` s with this timeline."""
    graph = timeline['graph']
    nodes = [events for name, events in timeline.items() if name != 'graph']
    spawned = min(e['spawn'] for e in nodes)
    ready = max(e['ready'] for e in nodes)
    stop = min(e['stop'] for e in nodes)
    exited = max(e['exit'] for e in nodes)
    marks = [0.0, spawned, ready, graph['plant_started'], graph['end_reached'], stop, exited,
             wall]
    return [b - a for a, b in zip(marks, marks[1:])]


def import_cpu(tree: Path, module: str, repeat: int) -> float:
    """Return the least CPU seconds over ``repeat`` runs to start Python and import ``module``."""
    code = f'import time, {module}; print(time.process_time())'
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    return min(float(subprocess.run([sys.executable, '-c', code], cwd=tree, env=env, check=True,
                                    capture_output=True, text=True).stdout)
               for _ in range(repeat))


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--baseline', type=checkout, required=True, help='the older checkout')
    parser.add_argument('--duration', type=positive, default=1.0,
                        help='lockstep run [s of sim time]')
    parser.add_argument('--repeat', type=count, default=3, help='rounds')
    args = parser.parse_args()
    launch = [sys.executable, '-m', 'omp_cli.launch', *DEMO, '--duration', f'{args.duration:g}',
              '--no-record']
    # the baseline may predate --timeline: only this tree's forms print it
    forms = {'baseline': (args.baseline, launch),
             'separate processes': (REPO, [*launch, '--timeline']),
             'composed': (REPO, [*launch, '--timeline', '--composed'])}
    measured: dict[str, list[tuple[float, float, int, str]]] = {name: [] for name in forms}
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
        runs = [phases(timeline_of(out), w) for w, _, code, out in measured[name]
                if name != 'baseline' and code == 0]
        for i, phase in enumerate(PHASES if runs else ()):
            seconds = statistics.median(run[i] for run in runs)
            rows.append((f'  {phase}', f'{seconds:.2f} s = {seconds / wall[name]:.0%}', ''))
    for module in NODE_MODULES:
        before = import_cpu(args.baseline, f'omp_nodes.{module}', args.repeat)
        now = import_cpu(REPO, f'omp_nodes.{module}', args.repeat)
        rows.append((f'start Python and import omp_nodes.{module} (CPU)',
                     f'{now:.3f} s = {now / before:.2f}x of {before:.3f} s', ''))
    print_table(f'omp_backstepping start-up benchmark -- {os.cpu_count()} cores, '
                f'{args.repeat} rounds, against {args.baseline}', rows)


if __name__ == '__main__':
    main()
