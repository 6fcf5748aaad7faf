"""
A node run by omp_ros.runner in a process of its own, for test_node_shutdown.py.

``python test/runner_child.py fault``: a node whose timer raises what rcl raises; the
RuntimeError run_node raises is printed on stdout, exit status 3.

``python test/runner_child.py stop``: a node that sends its process SIGINT once it spins; as
the runner ends the process (exit_now), the count of the node's entities (subscription,
timer, services) that still exist is printed as ``held: N``: each is destroyed with its node,
none kept by the executor.

The runner's executor (rclpy's events executor) stays out of the test process: it re-enables
faulthandler on the stderr of the moment (a test's capture, closed after it: a later crash
of the worker printed nothing), and once its run has ended it holds what it held until it is
collected.
"""

from __future__ import annotations

import os
import signal
import sys

from omp_ros import runner
from omp_ros.node import OmpNode
from omp_ros.runner import RCLError, run as run_node
from std_msgs.msg import String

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


class StoppedNode(OmpNode):
    """A node with a subscription and a timer that stops its process once it spins."""

    NAME = 'stopped'
    built: list[StoppedNode] = []  # every one made in this process

    def __init__(self, **options):
        super().__init__(**options)
        self.create_subscription(String, 'chatter', lambda msg: None, 10)
        self.steady_timer(TICK, lambda: os.kill(os.getpid(), signal.SIGINT))
        self.handles = [e.handle for e in (*self.subscriptions, *self.timers, *self.services)]
        self.built.append(self)


def main(mode: str) -> int:
    if mode == 'fault':
        try:
            run_node(FaultyNode, ['--ros-args'])
        except RuntimeError as err:
            print(err, flush=True)
            return EXIT_RAISED
        return 0
    exit_now = runner.exit_now

    def counted_exit(status: int):
        held = sum(h.pointer != 0 for node in StoppedNode.built for h in node.handles)
        print(f'held: {held}', flush=True)
        exit_now(status)

    runner.exit_now = counted_exit  # the runner ends the process there once stopped
    return run_node(StoppedNode, ['--ros-args'])


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
