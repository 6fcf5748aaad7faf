"""
``omp-bag-info BAG``: what is in a bag, like ``ros2 bag info``, with each topic's mean rate.

BAG is the bag folder or one .mcap file. Only messages that can be trusted are counted; a
damaged bag (a chunk failing its CRC, a record that cannot be read, a file cut short, files
missing or unlisted) gets a line per damage with what was lost, and how the counts fall short
of metadata.yaml. Each gap (no message for longer than two of the topics' typical interval:
a link down, a recorder stalled) gets a line with its log times. A path that does not
exist or a file that is not MCAP: one error line, exit status 2.
"""

from __future__ import annotations

import sys

from omp_bag.info import bag_info, BagInfo, GAP_FACTOR
from omp_cli.api.command import command, Parser


def format_info(info: BagInfo) -> str:
    size = sum(f.stat().st_size for f in info.files)
    lines = [
        f'Files:             {", ".join(f.name for f in info.files)}',
        f'Bag size:          {size / 2**20:.1f} MiB',
        'Storage id:        mcap',
        f'Duration:          {(info.end - info.start) * 1e-9:.9f}s',
        f'Start:             {info.start * 1e-9:.9f}',
        f'End:               {info.end * 1e-9:.9f}',
        f'Messages:          {info.count}',
        'Topic information:',
    ]
    width = max((len(n) for n in info.topics), default=0)
    for name in sorted(info.topics):
        t = info.topics[name]
        lines.append(
            f'  Topic: {name:<{width}} | Type: {t.type_name} | Count: {t.count} | '
            f'Rate: {t.rate():.2f} Hz | '
            'Serialization Format: cdr'
        )
    gaps = info.gaps()
    if gaps:
        lines.append(f'Gaps:              {len(gaps)}, no message for longer than '
                     f"{GAP_FACTOR:g} x {info.steady_interval * 1e-6:.0f} ms (the topics' "
                     'typical interval)')
        lines += [f'  from {a * 1e-9:.3f} to {b * 1e-9:.3f} ({(b - a) * 1e-9:.3f} s)'
                  for a, b in gaps]
    if info.damaged:
        lines.append(f'Damaged:           {info.unread_bytes} bytes could not be read; '
                     'omp-bag-repair makes the bag whole')
        lines += [f'  {problem}' for problem in info.problems]
    return '\n'.join(lines)


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-bag-info', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)

    def show() -> int:
        print(format_info(bag_info(args.bag)), flush=True)
        return 0

    return command('omp-bag-info', show)


if __name__ == '__main__':
    sys.exit(main())
