"""
The demo's output: ``make demo`` run once, its table written into README.md.

    python bench/demo.py [--docs]

Runs ``make demo`` with this Python (the Makefile's own command, its set-up of .venv left
out), prints what it prints and, last, the whole command's wall time against the lap's own
(omp-launch's "graph run: ... in W s of wall time once started"): what starting the graph,
stopping it and writing the run folder add (target: the whole within 1.5x of the lap). With
--docs, writes it all into README.md's results block.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import re
import subprocess
import sys
import time

from table import write_results

REPO = Path(__file__).resolve().parents[1]
LAP = re.compile(r'^graph run: .* in ([0-9.]+) s of wall time once started', re.M)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--docs', action='store_true', help='also write the output into README.md')
    args = parser.parse_args()
    wall0 = time.monotonic()
    out = subprocess.run(
        ['make', '--no-print-directory', '-s', 'demo', f'PY={sys.executable}', 'STAMP='],
        cwd=REPO, capture_output=True, text=True, timeout=1800)
    wall = time.monotonic() - wall0  # [s] the whole command, to its prompt
    print(out.stdout, end='')
    print(out.stderr, end='', file=sys.stderr)
    if out.returncode:
        sys.exit(out.returncode)
    lap = float(LAP.search(out.stdout).group(1))  # [s] wall: the lap once the graph started
    ratio = (f'make demo: {wall:.2f} s command to prompt = {wall / lap:.2f}x the lap of '
             f'{lap:.2f} s once the graph started (target: <= 1.5x)')
    print(ratio)
    if args.docs:
        write_results(REPO / 'README.md', 'bench/demo.py',
                      f'```\n{out.stdout.rstrip()}\n{ratio}\n```')


if __name__ == '__main__':
    main()
