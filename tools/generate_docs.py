#!/usr/bin/env python3
"""
Write the generated pages of docs/ (``make docs``), or with ``--check`` say which are stale.

    tools/generate_docs.py [--check]

Each page is a function's text (GENERATED below); ``--check`` writes nothing and exits with
status 1 naming each page that differs from what it would write, and the command that
writes them.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from omp_control.parameters_doc import reference_markdown

REPO = Path(__file__).resolve().parents[1]
#: (page, the function that returns its text)
GENERATED = [
    (REPO / 'docs' / 'parameters.md', reference_markdown),
]


def stale() -> list[Path]:
    """Return the pages whose text is not what they would be written with."""
    return [page for page, text in GENERATED
            if not page.is_file() or page.read_text(encoding='utf-8') != text()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='generate_docs.py', description=__doc__.split('\n\n')[1])
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 if a page is stale')
    args = parser.parse_args(argv)
    if args.check:
        pages = stale()
        for page in pages:
            print(f'{page.relative_to(REPO)} is stale: run make docs', file=sys.stderr)
        return 1 if pages else 0
    for page, text in GENERATED:
        content = text()
        if page.is_file() and page.read_text(encoding='utf-8') == content:
            print(f'{page.relative_to(REPO)}: up to date')
            continue
        page.parent.mkdir(parents=True, exist_ok=True)
        page.write_text(content, encoding='utf-8')
        print(f'wrote {page.relative_to(REPO)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
