"""
What is in a bag: per topic its type, message count, first and last log time and mean rate.

And its gaps: spans of log time in which no message at all was recorded for longer than
GAP_FACTOR times the typical interval (the median of the median intervals of the topics of at
least STEADY messages; a graph bag's: the control period): a link that went down, a recorder
that stalled.

Only the messages that can be trusted are counted; ``problems`` says what is damaged, what was
lost with it and how the counts fall short of what the bag says it holds (omp_bag.reader).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import statistics

from omp_bag.reader import BagReader


GAP_FACTOR = 2.0  # [1] a gap: no message for longer than this many steady intervals
STEADY = 10  # [1] a topic of at least this many messages sets the steady interval


@dataclass
class TopicStats:
    type_name: str  # pkg/msg/Type
    count: int = 0
    first: int | None = None
    last: int | None = None
    times: list[int] = field(default_factory=list, repr=False)  # [ns] its log times

    def interval(self) -> int | None:
        """Return the median interval [ns] between its messages (None below STEADY of them)."""
        if self.count < STEADY:
            return None
        times = sorted(self.times)
        return round(statistics.median(b - a for a, b in zip(times, times[1:])))

    def rate(self) -> float:
        """Mean rate [Hz] over the topic's own span (0 for fewer than two messages)."""
        if self.count < 2 or self.last == self.first:
            return 0.0
        return (self.count - 1) / ((self.last - self.first) * 1e-9)


@dataclass
class BagInfo:
    files: list[Path]
    topics: dict[str, TopicStats] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)  # a line each; empty for a whole bag
    unread_bytes: int = 0

    @property
    def damaged(self) -> bool:
        return bool(self.problems)

    @property
    def count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def start(self) -> int:
        return min((t.first for t in self.topics.values() if t.first is not None), default=0)

    @property
    def end(self) -> int:
        return max((t.last for t in self.topics.values() if t.last is not None), default=0)

    @property
    def steady_interval(self) -> int | None:
        """Return the typical interval [ns]: the median of the topics' (None: no steady one)."""
        intervals = [i for i in (t.interval() for t in self.topics.values()) if i is not None]
        return round(statistics.median(intervals)) if intervals else None

    def gaps(self) -> list[tuple[int, int]]:
        """Return (from, to) [ns of log time] of each span longer than GAP_FACTOR intervals."""
        interval = self.steady_interval
        if not interval:
            return []
        times = sorted(t for stats in self.topics.values() for t in stats.times)
        return [(a, b) for a, b in zip(times, times[1:]) if b - a > GAP_FACTOR * interval]


def bag_info(path) -> BagInfo:
    reader = BagReader(path)
    info = BagInfo(reader.files)
    for topic, (type_name, _) in reader.channels().items():
        info.topics[topic] = TopicStats(type_name)
    for m in reader.messages():
        stats = info.topics[m.topic]
        stats.count += 1
        stats.first = m.log_time if stats.first is None else stats.first
        stats.last = m.log_time
        stats.times.append(m.log_time)
    info.problems, info.unread_bytes = reader.problems(), reader.unread_bytes
    return info
