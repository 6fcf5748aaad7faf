"""
A node run by omp_ros.runner in a process of its own, for test_node_shutdown.py.

``python test/runner_child.py fault``: a node whose timer raises what rcl raises; the
RuntimeError run_node raises is printed on stdout, exit status 3.

The runner's executor (rclpy's events executor) stays out of the test process: it re-enables
faulthandler on the stderr of the moment (a test's capture, closed after it: a later crash
of the worker printed nothing), and once its run has ended it holds what it held until it is
collected.
"""

from __future__ import annotations

import sys

from omp_ros.node import OmpNode
from omp_ros.runner import RCLError, run as run_node

EXIT_RAISED = 3
TICK = 0.01  # [s] wall: the nodes' timer period


class FaultyNode(OmpNode):
    """A node whose timer raises what rcl raises, once it spins."""

    NAME = 'faulty'

    def __init__(self, **options):
        super().__init__(**options)
        self.steady_timer(TICK, self.fail)

    def fail(self) -> None:
        raise RCLError('Transition is not registered.')


def main(mode: str) -> int:
    assert mode == 'fault', mode
    try:
        run_node(FaultyNode, ['--ros-args'])
    except RuntimeError as err:
        print(err, flush=True)
        return EXIT_RAISED
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
