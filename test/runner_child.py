"""
A node run by omp_ros.runner in a process of its own, for test_node_shutdown.py.

``python test/runner_child.py fault``: a node whose timer raises what rcl raises; the
RuntimeError run_node raises is printed on stdout, exit status 3.

``python test/runner_child.py hung_stop [FILE]``: a node whose stop never returns (as one held
in the middleware's C code); once it spins it says "spinning" on stdout, and makes FILE.

The runner's executor (rclpy's events executor) stays out of the test process: it re-enables
faulthandler on the stderr of the moment (a test's capture, closed after it: a later crash
of the worker printed nothing), and once its run has ended it holds what it held until it is
collected.
"""

from __future__ import annotations

from pathlib import Path
import sys
import threading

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


class HungStopNode(OmpNode):
    """A node that says it spins (once) and whose stop never returns."""

    NAME = 'hung_stop'
    said: Path | None = None  # the file it makes then, if any

    def __init__(self, **options):
        super().__init__(**options)
        self.spinning = self.steady_timer(TICK, self.say)

    def say(self) -> None:
        print('spinning', flush=True)
        if self.said is not None:
            self.said.touch()
        self.spinning.cancel()

    def stop_safe(self) -> None:
        threading.Event().wait()


def main(mode: str, said: str | None = None) -> int:
    node_class = {'fault': FaultyNode, 'hung_stop': HungStopNode}[mode]
    if said is not None:
        HungStopNode.said = Path(said)
    try:
        run_node(node_class, ['--ros-args'])
    except RuntimeError as err:
        print(err, flush=True)
        return EXIT_RAISED
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:]))
