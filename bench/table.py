"""
The tables the benchmarks print, and the results blocks they write into docs/.

A results block in a docs page is

    <!-- results: bench/bench_core.py -->
    ...the table...
    measured on <machine and its load>, <UTC date>, by `<command>`
    <!-- /results -->

and ``write_results`` replaces what lies between its markers with a new table and stamp. And
the option types of a benchmark's baseline: an older checkout, or a commit.
"""

from __future__ import annotations

import argparse
import datetime
import os
from pathlib import Path
import platform
import re
import shlex
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / 'docs'


def checkout(text: str) -> Path:
    """Return the option's value as a folder holding a tree of this project (its omp-launch)."""
    path = Path(text)
    if not (path / 'omp_cli' / 'launch.py').is_file():
        raise argparse.ArgumentTypeError(
            f'{text} is no checkout of omp_backstepping (no omp_cli/launch.py in it)')
    return path


def commit(text: str) -> str:
    """Return the option's value if it names a commit of this repository."""
    found = subprocess.run(['git', '-C', str(REPO), 'rev-parse', '--verify', '--quiet',
                            f'{text}^{{commit}}'], capture_output=True)
    if found.returncode != 0:
        raise argparse.ArgumentTypeError(f'{text!r} is no commit of {REPO}')
    return text


def print_table(title: str, rows: list[tuple[str, str, str]]) -> None:
    w_what = max(len('what'), *(len(r[0]) for r in rows))
    w_meas = max(len('measured'), *(len(r[1]) for r in rows))
    print(title)
    print(f"{'what':{w_what}}  {'measured':>{w_meas}}  target")
    for what, measured, target in rows:
        print(f'{what:{w_what}}  {measured:>{w_meas}}  {target}')


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """Return a markdown table of ``header`` and ``rows`` (cells as given, '|' escaped)."""
    def line(cells):
        return '| ' + ' | '.join(str(c).replace('|', '\\|') for c in cells) + ' |'

    return '\n'.join([line(header), '|' + '---|' * len(header), *(line(r) for r in rows)])


def what_table(rows: list[tuple[str, str, str]]) -> str:
    """Return print_table's rows (what, measured, target) as a markdown table."""
    return markdown_table(['what', 'measured', 'target'], [[c.strip() for c in r] for r in rows])


def machine() -> str:
    """Return the machine a measurement ran on: cores, CPU model, its load, Python."""
    model = platform.processor() or platform.machine()
    load = os.getloadavg()[0]  # [processes] running or waiting, over the last minute
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as fh:
            model = next(
                (line.split(':', 1)[1].strip() for line in fh if line.startswith('model name')),
                model)
    except OSError:
        pass
    return (f'{os.cpu_count()} cores, {model}, load average {load:.1f}, '
            f'Python {platform.python_version()}')


def stamp(argv: list[str] | None = None) -> str:
    """Return the stamp line of a results block: the machine, the UTC date, the command."""
    argv = sys.argv if argv is None else argv
    script = Path(argv[0]).resolve()
    try:
        script = script.relative_to(REPO)
    except ValueError:
        pass
    command = shlex.join(['python', str(script), *argv[1:]])
    date = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    return f'measured on {machine()}, {date}, by `{command}`'


def block_pattern(script: str) -> re.Pattern:
    """Return the pattern of the results block of ``script`` (a path relative to the repo)."""
    return re.compile(
        rf'(<!-- results: {re.escape(script)} -->\n)(.*?)(<!-- /results -->)', re.DOTALL)


def write_results(page: str | Path, script: str, text: str,
                  argv: list[str] | None = None) -> Path:
    """
    Replace the results block of ``script`` in ``page`` with ``text`` and its stamp.

    ``page`` is a path relative to docs/ (or a path); ``script`` the measuring script's path
    relative to the repository. The page must hold exactly one block of ``script``: a page
    without it is left alone and a ValueError names both.
    """
    path = Path(page) if Path(page).is_absolute() else DOCS / page
    source = path.read_text(encoding='utf-8')
    pattern = block_pattern(script)
    found = pattern.findall(source)
    if len(found) != 1:
        raise ValueError(f'{path}: {len(found)} results blocks of {script}, not one')
    body = f'{text.rstrip()}\n\n{stamp(argv)}\n'
    path.write_text(
        pattern.sub(lambda m: m.group(1) + body + m.group(3), source), encoding='utf-8')
    print(f'wrote the results block of {script} in {path}')
    return path
