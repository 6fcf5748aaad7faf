"""
``omp-replay BAG``: republish a recorded bag with its types, QoS and timing.

    omp-replay BAG [--rate R] [--start S] [--duration D] [--topics T ...] [--loop] [--clock]
                   [--subscribers N] [--delay S]
    omp-replay BAG --through NODE [--config FILE ...] [--set NAME:=VALUE ...]

Every message goes out once, in log-time order, with its recorded bytes, on a publisher of
its recorded type and QoS (``offered_qos_profiles``, as rosbag2 plays), at its recorded time
scaled by 1/R from the start of the replay (``--rate 0``: as fast as possible). ``--start``
and ``--duration`` [s, from the bag's start] cut a window; ``--topics`` picks topics;
``--clock`` publishes /clock from the recorded times (and not the recorded /clock), so that
nodes with use_sim_time run against the bag. ``--subscribers N`` waits, before playing, until
every topic it publishes (/clock included) has matched N subscribers, so that none misses the
first messages while it discovers the publishers (for at most a minute: then it publishes
nothing, and says which topic lacked them, exit status 1); ``--delay`` waits a fixed time
after that. Of a damaged bag only the messages that can be trusted are replayed (a chunk
failing its CRC is left out whole), and the command says what is damaged and what was lost,
a warning line each. Ctrl-C stops it cleanly: an interrupted replay says how much it
published, exit status 130 (with ``--loop``, which only Ctrl-C ends, 0).
Bad input (a missing path, a file that is not MCAP, a topic not in the bag, a rate so slow
that its waits overflow): one error line, exit status 2.

``--through NODE`` re-runs a node against the bag's recorded inputs instead (see
omp_ros.through): with the run folder's params.yaml (or --config files) and --set changes,
it prints how the node's outputs differ from the recorded ones.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import tempfile

from omp_bag.errors import BagError
from omp_bag.reader import BagReader
from omp_cli.api.command import (
    command, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, finite, non_negative, Parser, warn_of)
from omp_control.config import config_from_parameters, ParametersLoader, read_parameters
from omp_control.errors import ConfigError
from omp_ros import topics
from omp_ros.replay import replay, select, SubscribersMissing
from omp_ros.through import format_diffs, run_through
import yaml


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-replay', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', metavar='BAG', help='bag folder or .mcap file')
    parser.add_argument('--rate', type=replay_rate, default=1.0,
                        help=f'time scale (0: as fast as possible; else at least {MIN_RATE:g})')
    parser.add_argument('--start', type=non_negative, default=0.0, metavar='S',
                        help='skip the first S seconds')
    parser.add_argument('--duration', type=finite, metavar='D', help='replay D seconds')
    parser.add_argument('--topics', nargs='+', metavar='T', help='only these topics')
    parser.add_argument('--loop', action='store_true', help='replay again and again until Ctrl-C')
    parser.add_argument(
        '--clock', action='store_true', help='publish /clock from the recorded time')
    parser.add_argument(
        '--subscribers', type=int, default=0, metavar='N',
        help='wait until every topic played has matched N subscribers before playing')
    parser.add_argument(
        '--delay', type=non_negative, default=0.5, metavar='S',
        help='wall seconds to wait before playing, for subscribers to discover the publishers')
    parser.add_argument(
        '--through', metavar='NODE',
        help='re-run NODE (line_detector, compass, backstepping_master, wheel_servo) on the bag')
    parser.add_argument(
        '--config', action='append', metavar='FILE', help="--through: the run's parameters files")
    parser.add_argument('--set', action='append', default=[], metavar='NAME:=VALUE',
                        help='--through: change a parameter of the re-run node')
    return parser


MIN_RATE = 1e-3  # [1] the slowest replay: a second of the bag in 1000 s (waits stay finite)


def replay_rate(text: str) -> float:
    """Return --rate: 0 (as fast as possible) or a time scale of at least MIN_RATE."""
    value = non_negative(text)
    if 0 < value < MIN_RATE:
        raise argparse.ArgumentTypeError(
            f'must be 0 (as fast as possible) or at least {MIN_RATE:g}, got {text!r}')
    return value


def main(argv: list[str] | None = None) -> int:
    options = parser()
    args = options.parse_args(argv)
    if args.through:
        return command('omp-replay', lambda: _through(args))
    if args.config or args.set:
        options.error('--config and --set go with --through')
    if args.duration is not None and args.duration <= 0:
        options.error(f'argument --duration: must be > 0, got {args.duration:g}')
    if args.subscribers < 0:
        options.error(f'argument --subscribers: must be >= 0, got {args.subscribers}')
    return command('omp-replay', lambda: _replay(args))


def _replay(args) -> int:
    reader = BagReader(args.bag)
    channels = reader.channels()
    names = args.topics or sorted(t for t in channels if not (args.clock and t == topics.CLOCK))
    for t in names:
        if t not in channels:
            raise BagError(f'topic {t} is not in the bag (it has: {", ".join(sorted(channels))})')
    recorded = list(reader.messages(names))
    messages = select(recorded, args.start, args.duration)
    if recorded and not messages:
        span = (recorded[-1].log_time - recorded[0].log_time) * 1e-9
        raise ConfigError('--start', f'{args.start:g} s is past the end: the bag spans '
                                     f'{span:.3f} s')
    warn_of('omp-replay', reader)
    try:
        stats = replay(messages, channels, names, args.rate, args.loop, args.clock, args.delay,
                       args.subscribers)
    except SubscribersMissing as err:
        print(f'omp-replay: error: --subscribers: {err}; published nothing', file=sys.stderr)
        return EXIT_FAILED
    rate = f', {stats.rate:.0f} messages/s' if stats.elapsed > 0 else ''
    if stats.interrupted and not args.loop:
        print(f'omp-replay: interrupted: published {stats.published} of {len(messages)} '
              f'messages in {stats.elapsed:.3f} s{rate}', file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f'omp-replay: published {stats.published} messages in {stats.elapsed:.3f} s{rate}',
          file=sys.stderr)
    return 0


def _through(args) -> int:
    bag = Path(args.bag)
    try:
        reader = BagReader(bag)
        warn_of('omp-replay', reader)
        files = args.config or [
            (bag.parent if bag.is_dir() else bag.parent.parent) / 'params.yaml']
        flat = read_parameters(files)
        overrides = {}
        for item in args.set:
            name, sep, value = item.partition(':=')
            if not sep:
                raise ConfigError('--set', f'expected NAME:=VALUE, got {item!r}')
            overrides[name] = yaml.load(value, Loader=ParametersLoader)
        params = config_from_parameters({**flat, **overrides}).params
        with tempfile.TemporaryDirectory(prefix='omp_through_') as work:
            diffs = run_through(reader, args.through, params, overrides, Path(work))
    except (BagError, ConfigError, ValueError) as err:
        print(f'omp-replay: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    print(format_diffs(args.through, diffs))
    return 0


if __name__ == '__main__':
    sys.exit(main())
