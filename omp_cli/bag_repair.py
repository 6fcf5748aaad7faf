"""
``omp-bag-repair BAG``: make a bag whose recorder was killed whole again.

Reads the MCAP file up to the damage and writes a complete one (summary, footer, the
``rosbag2`` metadata record) with metadata.yaml, keeping the damaged file beside it as
``<name>.damaged`` (omp_bag.repair). A bag that is not damaged is left as it is.
"""

from __future__ import annotations

import sys

from omp_bag.repair import repair
from omp_cli.command import command, Parser


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog='omp-bag-repair', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', metavar='BAG', help='bag folder or its .mcap file')
    args = parser.parse_args(argv)

    def fix() -> int:
        damaged, kept = repair(args.bag)
        print(f'repaired: {kept} messages kept' if damaged else
              f'not damaged ({kept} messages): nothing to do')
        return 0

    return command('omp-bag-repair', fix)


if __name__ == '__main__':
    sys.exit(main())
