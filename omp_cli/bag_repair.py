"""
``omp-bag-repair BAG``: make a damaged bag whole again, keeping what it was beside it.

Each damaged .mcap file is rewritten with every message that can be trusted into a complete
file, the damaged one kept as ``<name>.damaged``; a bag folder gets a new metadata.yaml, the
old one kept as ``metadata.yaml.damaged``; a loose .mcap file gets no metadata.yaml
(omp_bag.repair). It prints what was wrong and what was kept. A bag with nothing wrong is
left as it is.
"""

from __future__ import annotations

import sys

from omp_bag.repair import repair
from omp_cli.api.command import command, Parser


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-bag-repair', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', metavar='BAG', help='bag folder or its .mcap file')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)

    def fix() -> int:
        done = repair(args.bag)
        if not done.problems:
            print(f'not damaged ({done.kept} messages): nothing to do')
            return 0
        for problem in done.problems:
            print(f'found: {problem}')
        saved = f'; the old kept as {", ".join(done.saved)}' if done.saved else ''
        print(f'repaired: {done.kept} messages kept; wrote {", ".join(done.written)}{saved}')
        return 0

    return command('omp-bag-repair', fix)


if __name__ == '__main__':
    sys.exit(main())
