"""
Stop benchmark: how long omp-launch takes to stop its graph, against an older tree.

    tools/isolated .venv/bin/python bench/bench_stop.py --baseline DIR [--repeat N] [--docs]

DIR is a checkout of an older commit (``git worktree add --detach /tmp/stop-88344cd 88344cd``).
Each round runs, one after the other, the baseline's omp-launch and this tree's (separate
processes, then --composed), each from its own tree:

- a 1 s lockstep run (``--config config/paper_circle.yaml --config
  config/paper_experiment.yaml --no-record``): command to prompt, and from the run's line
  (printed once the graph has stopped) to the prompt; this tree's with --timeline too, whose
  rows give the stop's phases (end reached to the first stop, to the plant's exit, to the last
  node's exit);
- a realtime run whose wheel_servo_2 is killed (SIGKILL) a second after the run began: from
  its death to the launcher's exit (and whether the launcher named it); this tree's with
  --timeline too, whose rows (on the launcher's clock: its start read from /proc) give the
  death's phases (the kill to the process gone, to the launcher noticing, to the first stop,
  plant_sim's stop, the others', the last exit to the launcher out).

Prints the medians over the rounds and their ratios to the baseline's (targets: the launcher
out within 1 s of the death; the composed stop well under 1 s); with --docs, writes the table
into docs/benchmarks.md.
"""

from __future__ import annotations

import os
from pathlib import Path
import select
import signal
import statistics
import subprocess
import sys
import threading
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'bench'))
sys.path.insert(0, str(REPO))  # this tree's option types

from omp_cli.api.command import count, Parser  # noqa: E402
from table import checkout, print_table, what_table, write_results  # noqa: E402

CONFIGS = ['--config', 'config/paper_circle.yaml', '--config', 'config/paper_experiment.yaml']
VICTIM = 'wheel_servo_2'
KILL_AFTER = 1.0  # [s] wall: the kill this long after the run's progress first shows
DEATH_RUN = 30.0  # [s] of sim time: the realtime run the kill ends


def launch(tree: Path, args: list[str]) -> subprocess.Popen:
    """Start ``tree``'s omp-launch with ``args``, from ``tree``, its output piped."""
    env = {**os.environ, 'PYTHONPATH': str(tree), 'PYTHONUNBUFFERED': '1'}
    return subprocess.Popen([sys.executable, '-m', 'omp_cli.launch', *CONFIGS, *args], cwd=tree,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def lines_timed(stream, into: list[tuple[float, str]], seen: threading.Event | None = None):
    """Read ``stream`` line by line into ``into`` as (monotonic s, line); set ``seen`` at one."""
    for line in stream:
        into.append((time.monotonic(), line.rstrip('\n')))
        if seen is not None:
            seen.set()


def timeline_rows(lines: list[str]) -> dict[str, dict[str, float]]:
    """Return the --timeline table of omp-launch's output: node -> {event: s}."""
    header = next((i for i, line in enumerate(lines) if line.split()[:2] == ['spawn', 'ready']),
                  None)
    if header is None:
        return {}
    events = lines[header].split()
    rows = {}
    for line in lines[header + 1:]:
        cells = line.split()
        if len(cells) != len(events) + 1:
            break
        rows[cells[0]] = {e: float(v) for e, v in zip(events, cells[1:]) if v != '-'}
    return rows


def lockstep_run(tree: Path, extra: list[str]) -> dict[str, float]:
    """Run a 1 s lockstep run: its wall times [s] (command to prompt, run's line to prompt...)."""
    out: list[tuple[float, str]] = []
    start = time.monotonic()
    proc = launch(tree, ['--duration', '1', '--mode', 'lockstep', '--no-record', *extra])
    reader = threading.Thread(target=lines_timed, args=(proc.stdout, out))
    reader.start()
    proc.stderr.read()
    code = proc.wait()
    end = time.monotonic()
    reader.join()
    said = [t for t, line in out if line.startswith('graph run:')]
    times = {'prompt': end - start, 'failed': float(code != 0)}
    if said:
        times['after'] = end - said[0]
    rows = timeline_rows([line for _, line in out])
    if rows:
        stops = [r['stop'] for r in rows.values() if 'stop' in r]
        exits = [r['exit'] for r in rows.values() if 'exit' in r]
        times['to stop'] = min(stops) - rows['graph']['end_reached']
        plant = rows.get('plant_sim', {})
        if 'exit' in plant and 'stop' in plant and '--composed' not in extra:
            times['plant'] = plant['exit'] - plant['stop']
        times['stop'] = max(exits) - min(stops)
    return times


def child_pid(parent: int, name: str) -> int | None:
    """Return the pid of ``parent``'s child process running node ``name``, if any."""
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and f'__node:={name}'.encode() in argv:
            return int(entry.name)
    return None


def started_at(pid: int) -> float:
    """Return when process ``pid`` started [s], on time.monotonic()'s clock (from /proc)."""
    ticks = int(Path(f'/proc/{pid}/stat').read_text().rpartition(')')[2].split()[19])
    age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf('SC_CLK_TCK')  # [s]
    return time.monotonic() - age


def death_run(tree: Path, extra: list[str]) -> dict[str, float]:
    """Kill VICTIM a second into a realtime run: death to the launcher's exit [s] (phases)."""
    err: list[tuple[float, str]] = []
    out: list[tuple[float, str]] = []
    progress = threading.Event()
    proc = launch(tree, ['--duration', f'{DEATH_RUN:g}', '--mode', 'realtime', '--no-record',
                         *extra])
    zero = started_at(proc.pid)
    readers = [threading.Thread(target=lines_timed, args=(proc.stderr, err, progress)),
               threading.Thread(target=lines_timed, args=(proc.stdout, out))]
    for reader in readers:
        reader.start()
    killed = gone = None
    if progress.wait(120.0):
        time.sleep(KILL_AFTER)
        pid = child_pid(proc.pid, VICTIM)
        if pid is not None:
            exited = os.pidfd_open(pid)
            os.kill(pid, signal.SIGKILL)
            killed = time.monotonic()
            select.select([exited], [], [])
            gone = time.monotonic()
            os.close(exited)
    proc.wait()
    end = time.monotonic()
    for reader in readers:
        reader.join()
    if killed is None:
        proc.kill()
        return {'failed': 1.0}
    named = any(f'error: {VICTIM}' in line for _, line in err)
    times = {'death to exit': end - killed, 'failed': float(not named), 'gone': gone - killed}
    rows = timeline_rows([line for _, line in out])
    if VICTIM in rows and 'died' in rows[VICTIM]:
        died = rows[VICTIM]['died']
        others = [r for name, r in rows.items() if name not in (VICTIM, 'graph')]
        first = min(r['stop'] for r in others if 'stop' in r)
        plant = rows.get('plant_sim', {})
        last = max(r['exit'] for r in others if 'exit' in r)
        times.update({'noticed': died - (gone - zero), 'to stop': first - died,
                      'plant': plant['exit'] - plant['stop'],
                      'rest': last - plant['exit'], 'out': (end - zero) - last})
    return times


def median(runs: list[dict[str, float]], key: str) -> float | None:
    """Return the median of ``key`` over the runs that measured it (None: none did)."""
    values = [r[key] for r in runs if key in r]
    return statistics.median(values) if values else None


def main() -> None:
    """Run the rounds and print the table."""
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--baseline', type=checkout, required=True, help='the older checkout')
    parser.add_argument('--repeat', type=count, default=3, help='rounds')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    forms = {'baseline': (args.baseline, []), 'separate processes': (REPO, ['--timeline']),
             'composed': (REPO, ['--timeline', '--composed'])}
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in forms}
    deaths: dict[str, list[dict[str, float]]] = {'baseline': [], 'this tree': []}
    for _ in range(args.repeat):
        for name, (tree, extra) in forms.items():
            runs[name].append(lockstep_run(tree, extra))
        deaths['baseline'].append(death_run(args.baseline, []))
        deaths['this tree'].append(death_run(REPO, ['--timeline']))
    rows = []
    labels = {'prompt': 'command to prompt', 'after': "the run's line to the prompt",
              'to stop': 'end reached to the first stop', 'plant': "plant_sim's stop to exit",
              'stop': "the first stop to the last node's exit"}
    for key, label in labels.items():
        base = median(runs['baseline'], key)
        for name in forms:
            value = median(runs[name], key)
            if value is None:
                continue
            failed = sum(r['failed'] for r in runs[name])
            ratio = f' = {value / base:.2f}x' if base and name != 'baseline' else ''
            rows.append((f'1 s lockstep, {name}: {label}'
                         + (f' ({failed:g} runs failed)' if failed else ''),
                         f'{value:.2f} s{ratio}', '< 1 s' if key == 'stop' else ''))
    base = median(deaths['baseline'], 'death to exit')
    for name, measured in deaths.items():
        value = median(measured, 'death to exit')
        failed = sum(r['failed'] for r in measured)
        note = f' ({failed:g} runs without the node named)' if failed else ''
        shown = 'none' if value is None else f'{value:.2f} s' + (
            f' = {value / base:.2f}x' if base and name != 'baseline' else '')
        rows.append((f'{VICTIM} killed, {name}: its death to the launcher out{note}', shown,
                     '<= 1 s'))
    phases = {'gone': 'the kill to the process gone (the kernel)',
              'noticed': 'gone to the launcher noticing', 'to stop': 'noticing to the first stop',
              'plant': "plant_sim's stop to exit", 'rest': "plant_sim's exit to the last exit",
              'out': 'the last exit to the launcher out'}
    for key, label in phases.items():
        value = median(deaths['this tree'], key)
        if value is not None:
            rows.append((f'{VICTIM} killed, this tree: {label}', f'{value:.3f} s', ''))
    print_table(f'omp_backstepping stop benchmark -- {os.cpu_count()} cores, {args.repeat} '
                f'rounds, against {args.baseline}', rows)
    if args.docs:
        write_results('benchmarks.md', 'bench/bench_stop.py',
                      f'Medians of {args.repeat} rounds, against {args.baseline.name}:\n\n'
                      + what_table(rows))


if __name__ == '__main__':
    main()
