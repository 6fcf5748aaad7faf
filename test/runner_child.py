"""
A node run by omp_ros.runner in a process of its own, for test_node_shutdown.py.

``python test/runner_child.py fault``: a node whose timer raises what rcl raises; the
RuntimeError run_node raises is printed on stdout, exit status 3.

``python test/runner_child.py hung_stop [FILE]``: a node whose stop never returns (as one held
in the middleware's C code); once it spins it says "spinning" on stdout, and makes FILE.

``python test/runner_child.py signalled``: a node that, once it spins, runs the runner's own
SIGTERM handler, which runs itself again at each line it and what it calls step to, as a
second signal coming at once would: once the handler is done, it says "handled" on stdout,
and the node then stops as after a SIGTERM.

The runner's executor (rclpy's events executor) stays out of the test process: it re-enables
faulthandler on the stderr of the moment (a test's capture, closed after it: a later crash
of the worker printed nothing), and once its run has ended it holds what it held until it is
collected.
"""

from __future__ import annotations

from pathlib import Path
import signal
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


class SignalledNode(OmpNode):
    """A node that runs the runner's SIGTERM handler, a second signal at each of its lines."""

    NAME = 'signalled'

    def __init__(self, **options):
        super().__init__(**options)
        self.once = self.steady_timer(TICK, self.signalled)

    def signalled(self) -> None:
        self.once.cancel()
        handler = signal.getsignal(signal.SIGTERM)

        def again(frame, event, arg):
            """Trace the handler's frames: the handler run once more before each line."""
            if event == 'line':
                sys.settrace(None)  # the second run is not traced itself
                handler(signal.SIGTERM, None)
                sys.settrace(again)
            return again

        sys.settrace(again)
        try:
            handler(signal.SIGTERM, None)
        finally:
            sys.settrace(None)
        print('handled', flush=True)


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
    node_class = {'fault': FaultyNode, 'hung_stop': HungStopNode, 'signalled': SignalledNode}[mode]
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
