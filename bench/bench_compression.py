"""
Bag compression: size, the recorder's CPU, the graph's speed and replay, side by side.

    tools/isolated .venv/bin/python bench/bench_compression.py [--duration S] [--docs]

One lap of the lockstep camera graph (the paper's experiment) recorded with each of the
bag's chunk compressions (none, lz4, zstd) in turn, in one run: the bag's size, the
recorder's CPU time per control period (from its own account at shutdown), the graph's
real-time factor, and omp-replay's unpaced throughput from each bag (messages per second).
The ratios are against no compression, measured in the same run. --docs: the table also
into docs/bags.md.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
import re
import subprocess
import sys
import tempfile

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_bag.writer import COMPRESSION  # noqa: E402
from omp_cli.api.command import Parser, positive  # noqa: E402
from omp_cli.launch import main as launch_main  # noqa: E402
from omp_ros.processes import executable, node_env, reserve_domain_id  # noqa: E402
from table import print_table, what_table, write_results  # noqa: E402

CONFIG = ['--config', str(REPO / 'config' / 'paper_circle.yaml'),
          '--config', str(REPO / 'config' / 'paper_experiment.yaml')]
PERIOD = 0.075  # [s] the experiment's


def one(compression: str, duration: float, work: Path) -> dict:
    """Record one run with ``compression``; its figures."""
    out = io.StringIO()
    run = work / compression
    with contextlib.redirect_stdout(out):
        code = launch_main([*CONFIG, '--duration', str(duration), '--compression', compression,
                            '--record', str(run)])
    assert code == 0, out.getvalue()
    rtf = float(re.search(r'real-time factor ([0-9.]+)', out.getvalue()).group(1))
    log = (run / 'logs' / 'bag_recorder.log').read_text()
    cpu = float(re.search(r'CPU ([0-9.]+) s', log).group(1))
    size = sum(f.stat().st_size for f in (run / 'bag').glob('*.mcap'))
    domain, lock = reserve_domain_id()
    replay = subprocess.run(
        [executable('omp-replay'), str(run / 'bag'), '--rate', '0', '--delay', '0'],
        env=node_env(domain), capture_output=True, text=True, timeout=900).stderr
    lock.close()
    rate = float(re.search(r'([0-9]+) messages/s', replay).group(1))
    return {'size': size, 'cpu': cpu / (duration / PERIOD), 'rtf': rtf, 'replay': rate}


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=positive, default=148.4, help='sim time [s] (a lap)')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix='omp_bench_compression_'))
    got = {c: one(c, args.duration, work) for c in COMPRESSION}
    base = got['none']
    rows = []
    for c, g in got.items():
        rows += [
            (f'{c}: bag size', f"{g['size'] / 2**20:.1f} MiB ({g['size'] / base['size']:.2f}x)",
             'smaller than none'),
            (f'{c}: recorder CPU a period',
             f"{g['cpu'] * 1e3:.3f} ms ({g['cpu'] / base['cpu']:.2f}x)", ''),
            (f'{c}: lockstep real-time factor', f"{g['rtf']:.1f} ({g['rtf'] / base['rtf']:.2f}x)",
             ''),
            (f'{c}: replay, no pacing',
             f"{g['replay']:.0f} messages/s ({g['replay'] / base['replay']:.2f}x)", ''),
        ]
    print_table(f'omp_backstepping bag compression ({args.duration:g} s of sim time)', rows)
    if args.docs:
        write_results('bags.md', 'bench/bench_compression.py', what_table(rows))


if __name__ == '__main__':
    main()
