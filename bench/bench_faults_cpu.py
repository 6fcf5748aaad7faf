"""
A busy CPU: the realtime graph with every core kept busy, with and without SCHED_FIFO.

    tools/isolated .venv/bin/python bench/bench_faults_cpu.py [--duration S] [--docs]

Two processes spin (one a core on the 2-core machine) while the realtime graph runs at rate
1, once with the default scheduling, once with omp-launch's --realtime-priority (SCHED_FIFO
10 for the master and the servos), once with it and --cpus 0. Each run measures the p99 of
|master period - 75 ms| (from the send times DDS reports with each command, as
bench_graph.py does), beside the p99 of a bare sleep of 75 ms in a process of its own under
the same scheduling as the master, in the same run; the p99 from a camera frame's sending to
the sending of its command; and the periods the master and the servos counted without a
command in time. The master's period follows the plant's, paced to the wall clock by a
simulator that is itself short of CPU: the latency and the counts say what the master did.
Prints a table (--docs: also into docs/faults.md).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_cli.api.command import Parser, positive  # noqa: E402
from omp_control.config import config_from_parameters, read_parameters  # noqa: E402
from omp_ros import qos, topics  # noqa: E402
from omp_ros.msgs import stamp_ns  # noqa: E402
from omp_ros.supervisor import GraphRun, schedule  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from table import markdown_table, write_results  # noqa: E402

FILES = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']
BUSY = 'while True: pass'
PRIORITY = 10  # SCHED_FIFO priority of the master and the servos (and the bare sleep)
#: a bare sleep of the period, for the duration: prints the p99 of |period - T| [ms]
SLEEP = """
import sys, time
import numpy as np
T, n = float(sys.argv[1]), int(sys.argv[2])
times = []
for _ in range(n):
    time.sleep(T)
    times.append(time.monotonic())
print(np.percentile(np.abs(np.diff(times) - T), 99) * 1e3)
"""


def run(duration: float, priority: int | None, cpus: frozenset[int] | None) -> dict:
    overrides = {'simulation.duration': duration, 'run.mode': 'realtime', 'run.rate': 1.0}
    cfg = config_from_parameters({**read_parameters(FILES), **overrides})
    graph = GraphRun(cfg, FILES, overrides, priority=priority, cpus=cpus)
    sent, frames = {}, {}  # stamp -> send time [s] of its command, of its camera frame
    graph.node.create_subscription(
        JointState, topics.COMMANDS,
        lambda m, info: sent.setdefault(stamp_ns(m.header.stamp), info['source_timestamp'] * 1e-9),
        qos.RELIABLE)
    graph.node.create_subscription(
        Image, topics.IMAGE,
        lambda m, info: frames.setdefault(stamp_ns(m.header.stamp),
                                          info['source_timestamp'] * 1e-9), qos.SENSOR)
    busy = [subprocess.Popen([sys.executable, '-c', BUSY]) for _ in range(os.cpu_count() or 2)]
    try:
        graph.start()
        sleep = subprocess.Popen(
            [sys.executable, '-c', SLEEP, str(cfg.period), str(round(duration / cfg.period))],
            stdout=subprocess.PIPE, text=True)
        schedule(sleep.pid, priority, cpus)
        graph.run_to_end(600.0)
        bare = float(sleep.communicate(timeout=60)[0])
    finally:
        codes = graph.shutdown()
        for p in busy:
            p.kill()
            p.wait()
    assert all(c == 0 for c in codes.values()), codes
    times = np.array([sent[s] for s in sorted(sent)])
    jitter = np.abs(np.diff(times) - cfg.period) * 1e3
    latency = np.array([sent[s] - frames[s] for s in sorted(sent) if s in frames]) * 1e3
    return {'master_p99_ms': float(np.percentile(jitter, 99)), 'sleep_p99_ms': bare,
            'latency_p99_ms': float(np.percentile(latency, 99)), 'periods': graph.periods}


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=positive, default=20.0, help='each run [s]')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    rows = []
    for name, priority, cpus in (('default scheduling', None, None),
                                 (f'--realtime-priority {PRIORITY}', PRIORITY, None),
                                 (f'--realtime-priority {PRIORITY} --cpus 0', PRIORITY,
                                  frozenset({0}))):
        got = run(args.duration, priority, cpus)
        print(name, json.dumps(got), flush=True)
        counts = got['periods']
        missed = ', '.join(f"{n.replace('backstepping_', '').replace('wheel_', '')} "
                           f"{c['missed']}/{c['periods']} ({c['late']} late)"
                           for n, c in sorted(counts.items()))
        rows.append([name, f"{got['master_p99_ms']:.2f} ms", f"{got['sleep_p99_ms']:.2f} ms",
                     f"{got['latency_p99_ms']:.2f} ms", missed])
    table = markdown_table(['both cores busy, realtime rate 1', '|master period - 75 ms| p99',
                            'bare sleep p99', 'camera frame to command p99',
                            'periods without a command in time'], rows)
    print(table)
    if args.docs:
        write_results('faults.md', 'bench/bench_faults_cpu.py', table)


if __name__ == '__main__':
    main()
