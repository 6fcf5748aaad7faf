"""
The demo's output: ``make demo`` run once, its table written into README.md.

    python bench/demo.py [--docs]

Runs ``make demo`` with this Python (the Makefile's own command, its set-up of .venv left
out), prints what it prints and, with --docs, writes it into README.md's results block.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import subprocess
import sys

from table import write_results

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--docs', action='store_true', help='also write the output into README.md')
    args = parser.parse_args()
    out = subprocess.run(
        ['make', '--no-print-directory', '-s', 'demo', f'PY={sys.executable}', 'STAMP='],
        cwd=REPO, capture_output=True, text=True, timeout=1800)
    print(out.stdout, end='')
    print(out.stderr, end='', file=sys.stderr)
    if out.returncode:
        sys.exit(out.returncode)
    if args.docs:
        write_results(REPO / 'README.md', 'bench/demo.py', f'```\n{out.stdout.rstrip()}\n```')


if __name__ == '__main__':
    main()
