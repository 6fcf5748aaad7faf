"""``omp-replay BAG``: republish a recorded bag with its types, QoS and timing.

    omp-replay BAG [--rate R] [--start S] [--duration D] [--topics T ...] [--loop] [--clock]
                   [--delay S]
    omp-replay BAG --through NODE [--config FILE ...] [--set NAME:=VALUE ...]

Every message goes out once, in log-time order, with its recorded bytes, on a publisher of
its recorded type and QoS (``offered_qos_profiles``, as rosbag2 plays), at its recorded time
scaled by 1/R from the start of the replay (``--rate 0``: as fast as possible). ``--start``
and ``--duration`` [s, from the bag's start] cut a window; ``--topics`` picks topics;
``--clock`` publishes /clock from the recorded times (and not the recorded /clock), so that
nodes with use_sim_time run against the bag. A bag whose recorder was killed is replayed up
to the damage, and the command says how much it could not read. Ctrl-C stops it cleanly.
Bad input (a missing path, a file that is not MCAP, a topic not in the bag): one error
line, exit status 2.

``--through NODE`` re-runs a node against the bag's recorded inputs instead (see
omp_sim.through): with the run folder's params.yaml (or --config files) and --set changes,
it prints how the node's outputs differ from the recorded ones.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

import yaml

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from omp_bag.errors import BagError
from omp_bag.reader import BagMessage, BagReader
from omp_bag.typesupport import message_class

EXIT_USAGE = 2
CLOCK = "/clock"


def qos_of(offered: list[dict]) -> QoSProfile:
    """A publisher QoS for the recorded offers (the first; depth at least 10 for keep_last)."""
    if not offered:
        return QoSProfile(depth=10)
    o = offered[0]
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if o.get("history") == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=max(10, int(o.get("depth") or 0)),
        reliability=ReliabilityPolicy.BEST_EFFORT if o.get("reliability") == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if o.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE)


def select(messages: list[BagMessage], start: float, duration: float | None) -> list[BagMessage]:
    """The messages in [t0 + start, t0 + start + duration] of the bag's first log time t0."""
    if not messages:
        return []
    t0 = messages[0].log_time + round(start * 1e9)
    t1 = None if duration is None else t0 + round(duration * 1e9)
    return [m for m in messages if m.log_time >= t0 and (t1 is None or m.log_time <= t1)]


class Replayer(Node):
    def __init__(self, channels: dict, topics: list[str], clock: bool):
        super().__init__("omp_replay")
        self.pubs = {t: self.create_publisher(message_class(channels[t][0]), t, qos_of(channels[t][1]))
                     for t in topics}
        self.clock_pub = self.create_publisher(Clock, CLOCK, 10) if clock else None
        self.published = 0

    def play(self, messages: list[BagMessage], rate: float) -> None:
        """Publish on schedule: message i at wall0 + (t_i - t_0) / rate."""
        if not messages:
            return
        wall0, t0 = time.monotonic(), messages[0].log_time
        last_clock = None
        for m in messages:
            if rate > 0:
                delay = wall0 + (m.log_time - t0) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            if self.clock_pub is not None and m.log_time != last_clock:
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = divmod(m.log_time, 1_000_000_000)
                self.clock_pub.publish(clock)
                last_clock = m.log_time
            self.pubs[m.topic].publish(m.data)
            self.published += 1


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="omp-replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", metavar="BAG", help="bag folder or .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="time scale (0: as fast as possible)")
    parser.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    parser.add_argument("--duration", type=float, metavar="D", help="replay D seconds")
    parser.add_argument("--topics", nargs="+", metavar="T", help="only these topics")
    parser.add_argument("--loop", action="store_true", help="replay again and again until Ctrl-C")
    parser.add_argument("--clock", action="store_true", help="publish /clock from the recorded time")
    parser.add_argument("--delay", type=float, default=0.5, metavar="S",
                        help="wall seconds to wait before playing, for subscribers to discover the publishers")
    parser.add_argument("--through", metavar="NODE",
                        help="re-run NODE (line_detector, compass, backstepping_master, wheel_servo) on the bag")
    parser.add_argument("--config", action="append", metavar="FILE", help="--through: the run's parameters files")
    parser.add_argument("--set", action="append", default=[], metavar="NAME:=VALUE",
                        help="--through: change a parameter of the re-run node")
    args = parser.parse_args(argv)
    if args.through:
        return _through(args)
    try:
        if args.rate < 0 or args.start < 0 or args.delay < 0 or (args.duration is not None and args.duration <= 0):
            raise BagError("--rate, --start and --delay must be >= 0 and --duration > 0")
        reader = BagReader(args.bag)
        channels = reader.channels()
        topics = args.topics or sorted(t for t in channels if not (args.clock and t == CLOCK))
        for t in topics:
            if t not in channels:
                raise BagError(f"topic {t} is not in the bag (it has: {', '.join(sorted(channels))})")
        messages = select(list(reader.messages(topics)), args.start, args.duration)
    except BagError as err:
        print(f"omp-replay: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    if reader.damaged:
        print(f"omp-replay: the bag has no summary (its recorder was killed?): replaying the {len(messages)} "
              f"messages before the damage; {reader.unread_bytes} bytes could not be read", file=sys.stderr)
    rclpy.init(args=["--ros-args"], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = Replayer(channels, topics, args.clock)
    started = None
    try:
        time.sleep(args.delay)  # let subscribers discover the publishers
        started = time.monotonic()
        while True:
            node.play(messages, args.rate)
            if not args.loop:
                break
        time.sleep(0.2)  # let the last messages go out
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        elapsed = time.monotonic() - started if started is not None else 0.0
        rate = f", {node.published / elapsed:.0f} messages/s" if elapsed > 0 else ""
        print(f"omp-replay: published {node.published} messages in {elapsed:.3f} s{rate}", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())


def _through(args) -> int:
    import tempfile

    from omp_control.config import config_from_parameters, read_parameters
    from omp_control.errors import ConfigError
    from omp_sim.through import format_diffs, run_through

    bag = Path(args.bag)
    try:
        BagReader(bag)
        files = args.config or [(bag.parent if bag.is_dir() else bag.parent.parent) / "params.yaml"]
        flat = read_parameters(files)
        overrides = {}
        for item in args.set:
            name, sep, value = item.partition(":=")
            if not sep:
                raise ConfigError("--set", f"expected NAME:=VALUE, got {item!r}")
            overrides[name] = yaml.safe_load(value)
        params = config_from_parameters({**flat, **overrides}).params
        with tempfile.TemporaryDirectory(prefix="omp_through_") as work:
            diffs = run_through(bag, args.through, params, overrides, Path(work))
    except (BagError, ConfigError, ValueError) as err:
        print(f"omp-replay: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    print(format_diffs(args.through, diffs))
    return 0
