"""
omp-launch with a part of it held, for the tests: ``python test/held_launch.py PART ARGS``.

``start``: its side (the one without the plant) keeps waiting for its links once they are
matched, as a slow side would, while the other side's plant runs: the run never leaves its
start (test_split_absent.py, test_split_agreement.py). It looks around as the start's waits
do (omp_ros.supervisor GraphRun.look_around), so only what they check can end it.

``teardown``: the destruction of the launcher's own participant never returns, as Fast DDS's
or rclpy's teardown has hung in a node's process (test_launch_refusals.py). The command (run
as itself, ARGS its own) ends at once after its stop, without it.
"""

from __future__ import annotations

import sys
import threading

from omp_cli import launch
from omp_ros.private import PrivateNode
from omp_ros.supervisor import GraphRun


class HeldStart(GraphRun):
    """A GraphRun whose wait for its links goes on for as long as the bound allows."""

    def wait_matched(self, timeout: float) -> None:
        super().wait_matched(timeout)
        self.spin_until(lambda: False, timeout, lambda: ('backstepping_master', 'held'))


def never_returns(self) -> None:
    """Hang, as PrivateNode.close in place of its teardown."""
    threading.Event().wait()


if __name__ == '__main__':
    part, sys.argv[1:] = sys.argv[1], sys.argv[2:]
    if part == 'start':
        launch.GraphRun = HeldStart
    else:
        PrivateNode.close = never_returns
    launch.main()
