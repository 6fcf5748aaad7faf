"""
``omp-bag-repair BAG``: make a bag whose recorder was killed whole again.

Reads the MCAP file up to the damage and writes a complete one (summary, footer, the
``rosbag2`` metadata record) with metadata.yaml, keeping the damaged file beside it as
``<name>.damaged`` (omp_bag.repair). A bag that is not damaged is left as it is.
"""

from __future__ import annotations

import argparse
import sys

from omp_bag.errors import BagError
from omp_bag.repair import repair

EXIT_USAGE = 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='omp-bag-repair', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', metavar='BAG', help='bag folder or its .mcap file')
    args = parser.parse_args(argv)
    try:
        damaged, kept = repair(args.bag)
    except BagError as err:
        print(f'omp-bag-repair: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    print(
        f'repaired: {kept} messages kept'
        if damaged
        else f'not damaged ({kept} messages): nothing to do'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
