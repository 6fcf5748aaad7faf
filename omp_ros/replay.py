"""
Republishing a bag's messages with their recorded types, QoS and timing (``omp-replay``).

``Replayer`` publishes every message once, in log-time order, with its recorded bytes, on a
publisher of its recorded type and QoS (``offered_qos_profiles``, as rosbag2 plays), at its
recorded time scaled by 1/rate from the start of the replay (rate 0: as fast as possible),
and /clock from the recorded times if asked, so that nodes with use_sim_time run against the
bag. ``replay`` does it as a program does: rclpy up, Ctrl-C stopping it cleanly. Before it
plays it can wait until every topic it publishes has matched a number of subscribers (a
subscriber that has not discovered the publisher yet misses the first messages, however long
a fixed delay is on a busy machine), for at most SUBSCRIBERS_WAIT; a replay that never got
them publishes nothing and says which topic lacked them.
"""

from __future__ import annotations

from dataclasses import dataclass
import time

from omp_bag.reader import BagMessage
from omp_ros import topics
from omp_ros.msgs import message_class, to_stamp
from omp_ros.runner import interruptible
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

LAST_MESSAGES_WAIT = 5.0  # [s] wall: at most this long for the subscribers to have all
MATCH_POLL = 0.01  # [s] wall: how often the matched subscribers are counted before playing
SUBSCRIBERS_WAIT = 60.0  # [s] wall: at most this long for every topic to match its subscribers
# [messages] a publisher's history: a subscriber that falls behind loses nothing (the depth is
# the publisher's own, not a QoS its subscribers must match)
REPLAY_DEPTH = 1000


def qos_of(offered: list[dict]) -> QoSProfile:
    """
    Return a publisher QoS for the recorded offers.

    The first offer's policies, with a depth of at least 10 for keep_last.
    """
    if not offered:
        return QoSProfile(depth=10)
    o = offered[0]
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL
        if o.get('history') == 'keep_all'
        else HistoryPolicy.KEEP_LAST,
        depth=max(10, int(o.get('depth') or 0)),
        reliability=ReliabilityPolicy.BEST_EFFORT
        if o.get('reliability') == 'best_effort'
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if o.get('durability') == 'transient_local'
        else DurabilityPolicy.VOLATILE,
    )


def replay_qos(offered: list[dict]) -> QoSProfile:
    """
    Return the QoS a replayed topic is published with: the recorded one (``qos_of``).

    Volatile ones get a history of REPLAY_DEPTH, so that a subscriber slower than the replay
    loses nothing (a latched topic keeps its depth: that is what a late subscriber gets).
    """
    qos = qos_of(offered)
    if qos.durability == DurabilityPolicy.VOLATILE and qos.history == HistoryPolicy.KEEP_LAST:
        qos.depth = max(qos.depth, REPLAY_DEPTH)
    return qos


def select(messages: list[BagMessage], start: float, duration: float | None) -> list[BagMessage]:
    """Return the messages in [t0 + start, t0 + start + duration], t0 the first log time."""
    if not messages:
        return []
    t0 = messages[0].log_time + round(start * 1e9)
    t1 = None if duration is None else t0 + round(duration * 1e9)
    return [m for m in messages if m.log_time >= t0 and (t1 is None or m.log_time <= t1)]


class Replayer(Node):
    """A node that publishes recorded messages on publishers of their recorded type and QoS."""

    def __init__(self, channels: dict, topic_names: list[str], clock: bool):
        super().__init__('omp_replay')
        self.pubs = {
            t: self.create_publisher(message_class(channels[t][0]), t, replay_qos(channels[t][1]))
            for t in topic_names
        }
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, 10) if clock else None
        self.published = 0

    def wait_for_subscribers(self, count: int, limit: float = SUBSCRIBERS_WAIT) -> None:
        """
        Return once every publisher (/clock's included) has matched ``count`` subscribers.

        Raise SubscribersMissing if one has not after ``limit`` [s] of wall time.
        """
        pubs = [*self.pubs.values(), *([self.clock_pub] if self.clock_pub is not None else [])]
        deadline = time.monotonic() + limit
        while True:
            short = next((pub for pub in pubs if pub.get_subscription_count() < count), None)
            if short is None:
                return
            if time.monotonic() >= deadline:
                raise SubscribersMissing(
                    f'after {limit:g} s {short.topic_name} has matched '
                    f'{short.get_subscription_count()} of {count} subscribers')
            time.sleep(MATCH_POLL)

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
                self.clock_pub.publish(Clock(clock=to_stamp(m.log_time)))
                last_clock = m.log_time
            self.pubs[m.topic].publish(m.data)
            self.published += 1


class SubscribersMissing(RuntimeError):
    """A topic did not match the subscribers a replay waits for (nothing was published)."""


@dataclass(frozen=True)
class ReplayStats:
    published: int  # messages sent
    elapsed: float  # [s] wall, from the first message on
    interrupted: bool = False  # Ctrl-C (or SIGTERM) ended it before its end

    @property
    def rate(self) -> float:
        """Messages a wall second (0 if nothing was timed)."""
        return self.published / self.elapsed if self.elapsed > 0 else 0.0


def replay(messages: list[BagMessage], channels: dict, topic_names: list[str], rate: float,
           loop: bool, clock: bool, delay: float, subscribers: int = 0) -> ReplayStats:
    """
    Publish ``messages`` (again and again if ``loop``) until done or Ctrl-C.

    It waits first until every topic has matched ``subscribers`` subscribers (at most
    SUBSCRIBERS_WAIT, else SubscribersMissing), then ``delay`` [s] of wall time, for
    subscribers to discover the publishers.
    """
    started = None
    interrupted = False
    with interruptible(['--ros-args']):
        node = Replayer(channels, topic_names, clock)
        try:
            node.wait_for_subscribers(subscribers, SUBSCRIBERS_WAIT)
            time.sleep(delay)
            started = time.monotonic()
            while True:
                node.play(messages, rate)
                if not loop:
                    break
            deadline = time.monotonic() + LAST_MESSAGES_WAIT
            for pub in node.pubs.values():  # reliable ones: until every subscriber has all
                pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
        except KeyboardInterrupt:
            interrupted = True
        finally:
            elapsed = time.monotonic() - started if started is not None else 0.0
            published = node.published
            node.destroy_node()
    return ReplayStats(published, elapsed, interrupted)
