"""
The commands' usage in the documentation, generated from their parsers.

A markdown file shows a command's usage in a block between markers::

    <!-- usage: omp-sim -->
    ```
    (the text of ``omp-sim --help``)
    ```
    <!-- /usage -->

``python tools/usage.py FILE...`` rewrites every such block from the command's own parser
(``parser()`` of its module in omp_cli); ``--check`` rewrites nothing and exits 1 naming each
block that is stale. A marker naming no command, or one without its block: one error line,
exit 2, nothing written.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
import pkgutil
import re
import sys

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import omp_cli  # noqa: E402

REFRESH = 'make docs'  # the command that rewrites the blocks
OPENING = re.compile(r'<!-- usage: (\S+) -->')
BLOCK = re.compile(r'(<!-- usage: (\S+) -->\n```[^\n]*\n)(.*?)(```\n<!-- /usage -->)', re.DOTALL)


def commands() -> dict[str, argparse.ArgumentParser]:
    """Return each command's parser by the command's name (omp-sim: omp_cli.sim.parser())."""
    found = {}
    for module in pkgutil.iter_modules(omp_cli.__path__):
        if not module.ispkg:
            parser = importlib.import_module(f'omp_cli.{module.name}').parser()
            found[parser.prog] = parser
    return dict(sorted(found.items()))


def blocks() -> dict[str, str]:
    """Return each command's usage text, its full help, by the command's name."""
    return {name: parser.format_help() for name, parser in commands().items()}


def refreshed(text: str, usage: dict[str, str]) -> tuple[str, list[str]]:
    """
    Return ``text`` with every usage block rewritten, and the commands whose blocks changed.

    ValueError for a marker naming no command in ``usage`` or one without its block.
    """
    marked = OPENING.findall(text)
    found = BLOCK.findall(text)
    if len(found) != len(marked):
        raise ValueError('a <!-- usage: NAME --> marker without its fenced block and '
                         '<!-- /usage -->')
    for _, name, _, _ in found:
        if name not in usage:
            raise ValueError(f'<!-- usage: {name} -->: no such command '
                             f'(there are {", ".join(usage)})')
    stale = [name for _, name, body, _ in found if body != usage[name]]
    new = BLOCK.sub(lambda m: m.group(1) + usage[m.group(2)] + m.group(4), text)
    return new, stale


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='tools/usage.py', description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('files', nargs='+', metavar='FILE', help='markdown file')
    parser.add_argument('--check', action='store_true',
                        help='rewrite nothing; exit 1 if a block is stale')
    args = parser.parse_args(argv)
    usage = blocks()
    rewritten = {}
    stale = []
    for name in args.files:
        path = Path(name)
        try:
            text = path.read_text(encoding='utf-8')
            rewritten[path], changed = refreshed(text, usage)
        except (OSError, ValueError) as err:
            print(f'{parser.prog}: error: {name}: {err}', file=sys.stderr)
            return 2
        stale += [f'{name}: the usage of {command} is stale' for command in changed]
    if args.check:
        for line in stale:
            print(f'{parser.prog}: {line}', file=sys.stderr)
        if stale:
            print(f'{parser.prog}: refresh them with `{REFRESH}`', file=sys.stderr)
        return 1 if stale else 0
    for path, text in rewritten.items():
        if path.read_text(encoding='utf-8') != text:
            path.write_text(text, encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
