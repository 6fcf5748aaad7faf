"""
Bag benchmarks: replay throughput, replay timing against the recorded schedule, omp-plot.

    tools/isolated .venv/bin/python bench/bench_bags.py [--docs]

Records one lap of the lockstep graph (camera), then: replays it with no pacing (messages
per second); replays 20 s of it at rate 1 into a probe that notes each message's DDS send
time, and compares the send times with the recorded schedule (target: p99 of the error
<= 1 ms); times omp-plot on the one-lap bag. --docs: the table also into docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_bag.reader import BagReader  # noqa: E402
from omp_cli.launch import main as launch_main  # noqa: E402
from omp_cli.plot import main as plot_main  # noqa: E402
from omp_ros.msgs import message_class  # noqa: E402
from omp_ros.private import PrivateNode  # noqa: E402
from omp_ros.processes import executable, node_env, reserve_domain_id  # noqa: E402
from omp_ros.replay import qos_of, select  # noqa: E402
from table import print_table, what_table, write_results  # noqa: E402

CONFIG = ['--config', str(REPO / 'config' / 'paper_circle.yaml'),
          '--config', str(REPO / 'config' / 'paper_experiment.yaml')]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix='omp_bench_bags_'))
    assert launch_main([*CONFIG, '--record', str(work / 'run')]) == 0
    bag = work / 'run' / 'bag'
    reader = BagReader(bag)
    count = sum(1 for _ in reader.messages())
    size = next(bag.glob('*.mcap')).stat().st_size / 2**20  # [MiB]
    rows = [('one-lap bag', f'{count} messages, {size:.1f} MiB', '')]

    domain, lock = reserve_domain_id()
    out = subprocess.run(
        [executable('omp-replay'), str(bag), '--rate', '0', '--delay', '0'], env=node_env(domain),
        capture_output=True, text=True, timeout=600).stderr
    rate = re.search(r'([0-9]+) messages/s', out).group(1)
    rows.append(('replay, no pacing', f'{rate} messages/s', ''))

    channels = reader.channels()
    wanted = sorted(t for t in channels if t != '/clock')
    window = select(list(reader.messages(wanted)), start=10.0, duration=20.0)
    ros = PrivateNode('bench_probe', domain)
    node = ros.node
    sent = []
    for t in wanted:
        node.create_subscription(
            message_class(channels[t][0]), t,
            lambda data, info, t=t: sent.append((t, data, info['source_timestamp'])),
            qos_of(channels[t][1]), raw=True)
    argv = [executable('omp-replay'), str(bag), '--rate', '1', '--start', '10', '--duration', '20',
            '--topics', *wanted, '--delay', '2']
    proc = subprocess.Popen(argv, env=node_env(domain), stderr=subprocess.PIPE, text=True)
    ros.spin_until(lambda: proc.poll() is not None, math.inf, 0.01)
    ros.spin_until(lambda: False, 2.0, 0.01)  # what is still on its way
    schedule = {}
    for m in window:
        schedule.setdefault((m.topic, m.data), m.log_time)
    pairs = sorted((schedule[(t, d)], s) for t, d, s in sent if (t, d) in schedule)
    rec = np.array([p[0] for p in pairs], dtype=np.int64)
    got = np.array([p[1] for p in pairs], dtype=np.int64)
    error = np.abs((got - got[0]) - (rec - rec[0])) * 1e-6  # [ms]
    rows.append(
        ('replay at rate 1: messages received / sent', f'{len(pairs)} / {len(window)}', ''))
    for p, target in ((50, ''), (99, '<= 1 ms')):
        rows.append((f'replay at rate 1: |send time - schedule|, p{p}',
                     f'{np.percentile(error, p):.3f} ms', target))
    ros.close()
    lock.close()

    t0 = time.perf_counter()
    assert plot_main([str(bag), '--out', str(work / 'plots')]) == 0
    rows.append(('omp-plot on the one-lap bag', f'{time.perf_counter() - t0:.2f} s', ''))

    print_table('omp_backstepping bag benchmark', rows)
    if args.docs:
        write_results('benchmarks.md', 'bench/bench_bags.py', what_table(rows))


if __name__ == '__main__':
    main()
