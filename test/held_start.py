"""
omp-launch whose start holds, for test_split_absent.py: ``python test/held_start.py ARGS``.

Its side (the one without the plant) keeps waiting for its links once they are matched, as a
slow side would, while the other side's plant runs: the run never leaves its start. Until
/clock has come, and after, it looks around as the start's waits do (omp_ros.supervisor
GraphRun.look_around), so only what they check can end it.
"""

from __future__ import annotations

import sys

from omp_cli import launch
from omp_ros.supervisor import GraphRun


class HeldStart(GraphRun):
    """A GraphRun whose wait for its links goes on for as long as the bound allows."""

    def wait_matched(self, timeout: float) -> None:
        super().wait_matched(timeout)
        self.spin_until(lambda: False, timeout, lambda: ('backstepping_master', 'held'))


if __name__ == '__main__':
    launch.GraphRun = HeldStart
    sys.exit(launch.main(sys.argv[1:]))
