"""
The control laws compared: omp-compare's standings with the tuned gains and with the table's.

    .venv/bin/python bench/bench_compare.py [--jobs N] [--docs]

Runs ``omp-compare`` (every law on every scenario of omp_studies.arena, the paper's experiment)
twice: with config/tuned_gains.yaml given last, as ``make compare`` runs it, and without it
(the parameter table's gains). Prints each run's table of the laws (omp_cli.compare.headline:
where each converged and won, its errors from 10 s, its compute time a step in the loop beside
backstepping's) and, with --docs, writes both into docs/laws.md.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path
import sys
import tempfile

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_cli.api.command import count, Parser  # noqa: E402
from omp_cli.compare import headline, main as compare_main  # noqa: E402
from table import write_results  # noqa: E402

CONFIG = [REPO / 'config' / name for name in ('paper_circle.yaml', 'paper_experiment.yaml')]
TUNED = REPO / 'config' / 'tuned_gains.yaml'


def standings(files: list[Path], jobs: int, work: Path) -> dict:
    """Return the summary.json of one omp-compare run of ``files``."""
    out = work / f'compare-{len(files)}'
    argv = [arg for f in files for arg in ('--config', str(f))]
    with contextlib.redirect_stdout(io.StringIO()):
        code = compare_main([*argv, '--jobs', str(jobs), '--no-figures', '--out', str(out)])
    if code:
        sys.exit(code)
    return json.loads((out / 'summary.json').read_text(encoding='utf-8'))


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--jobs', type=count, default=os.cpu_count() or 1, help='local workers')
    parser.add_argument('--docs', action='store_true', help='also write the tables into docs/')
    args = parser.parse_args()
    parts = []
    with tempfile.TemporaryDirectory(prefix='omp_bench_compare_') as tmp:
        for title, files in (('With the tuned gains (`make compare`):', [*CONFIG, TUNED]),
                             ("With the parameter table's gains:", CONFIG)):
            summary = standings(files, args.jobs, Path(tmp))
            table = headline(summary)
            print(title)
            print(table)
            print(f'{len(summary["laws"]) * len(summary["scenarios"])} runs in '
                  f'{summary["wall_s"]:.1f} s, {args.jobs} at once')
            print()
            parts += [title, table]
    if args.docs:
        write_results('laws.md', 'bench/bench_compare.py', '\n\n'.join(parts))


if __name__ == '__main__':
    main()
