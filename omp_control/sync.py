"""
Exact-time synchronisation: a period's inputs, collected until every one stamped for it is in.

The master waits for the camera line, the compass heading and the three wheel speeds stamped
for one control period; the plant waits for the three voltages stamped for its frame. Both
are the exact-time policy of message_filters: inputs are grouped by their stamp [ns], and a
group is complete once every key has arrived for it. A complete group is handed out once and
forgotten together with every older group (a period answered makes earlier ones moot);
groups older than ``max_age`` behind the newest input never complete and are dropped.
"""

from __future__ import annotations

from typing import Hashable, Iterable


class ExactTimeSync:
    """Groups inputs by stamp; ``add`` returns a stamp's inputs once all ``keys`` are in."""

    def __init__(self, keys: Iterable[Hashable], max_age: int):
        self.keys = frozenset(keys)
        self.max_age = max_age  # [ns] a group this much older than an arriving input is dropped
        self._groups: dict[int, dict] = {}  # stamp -> {key: value} received for it

    def add(self, stamp: int, key: Hashable, value) -> dict | None:
        """Take one input; the complete group of ``stamp`` (then forgotten) or None."""
        if key not in self.keys:
            raise KeyError(
                f'{key!r} is not one of the synchronised inputs {sorted(map(str, self.keys))}')
        for old in [s for s in self._groups if s < stamp - self.max_age]:
            del self._groups[old]  # periods that never completed
        group = self._groups.setdefault(stamp, {})
        group[key] = value
        if self.keys <= group.keys():
            self.discard_through(stamp)
            return group
        return None

    def group(self, stamp: int) -> dict | None:
        """Return what has arrived for ``stamp`` so far (None if nothing is pending for it)."""
        return self._groups.get(stamp)

    def discard_through(self, stamp: int) -> None:
        """Forget the group of ``stamp`` and every older one."""
        for old in [s for s in self._groups if s <= stamp]:
            del self._groups[old]

    def __len__(self) -> int:
        """Return the number of stamps with inputs pending."""
        return len(self._groups)
