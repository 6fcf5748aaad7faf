"""``main()`` of every node: init, spin, and a clean exit on SIGINT or SIGTERM.

Nodes spin with rclpy's events executor (C++; twice the throughput of the Python executor
here). SIGINT and SIGTERM both end spinning with KeyboardInterrupt (rclpy's own handlers are not
installed, since they shut the context down at once; the executor waits at most 0.1 s at a
time, so that Python's handler runs even when no message arrives): the node's ``stop_safe()``, if it has
one, can still publish (a servo applies 0 V), then the node is destroyed and rclpy shut
down, exit status 0. An ExternalShutdownException (the context shut down from elsewhere)
ends it the same way. A configuration error is one line on stderr naming the parameter,
exit status 2, before the node does anything.
"""

from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from omp_control.errors import ConfigError

EXIT_CONFIG = 2


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(make_node: Callable[[], Node], args=None, program: str = "") -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    try:
        node = make_node()
        # the events executor keeps the GIL while it waits: a node with a thread of its own
        # (plant_sim in realtime) spins with the Python executor, which lets go of it
        executor = SingleThreadedExecutor() if getattr(node, "runs_own_thread", False) else EventsExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ConfigError as err:
        print(f"{program or 'node'}: error: {err}", file=sys.stderr, flush=True)
        return EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # shutting down: a second signal must not
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # break the clean-up (SIGKILL still ends it)
        if node is not None:
            stop = getattr(node, "stop_safe", None)
            if stop is not None and rclpy.ok():
                stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
