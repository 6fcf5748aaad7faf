"""
``main()`` of every node: init, spin, and a clean exit on SIGINT or SIGTERM.

Nodes spin with rclpy's events executor (C++; twice the throughput of the Python executor
here); a node that ``runs_own_thread`` spins with the Python executor instead (the events
executor keeps the GIL while it waits). SIGINT and SIGTERM both end spinning: their handler
sets a flag that the spin loop reads between slices of at most SPIN_SLICE (rclpy's own
handlers are not installed, since they shut the context down at once; an exception raised in
a callback would be logged by the executor as a fatal error). Then the node's ``stop_safe()``
can still publish (a servo applies 0 V), the node is destroyed and rclpy shut down, exit
status 0. An ExternalShutdownException
(the context shut down from elsewhere) ends it the same way. A configuration error is one
line on stderr naming the parameter, exit status 2, before the node does anything.
"""

from __future__ import annotations

from contextlib import contextmanager
import signal
import sys
import threading

from omp_control.config import ParametersLoader
from omp_control.errors import ConfigError
from omp_ros.node import OmpNode
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.signals import SignalHandlerOptions
import yaml

EXIT_CONFIG = 2
RCLError = rclpy_implementation.RCLError  # what rcl raises for arguments it refuses
SPIN_SLICE = 0.1  # [s] wall: the longest the executor waits before Python's signal handlers run


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextmanager
def interruptible(args=None, handler=_interrupt):
    """
    Initialise rclpy with ``handler`` on SIGINT and SIGTERM (by default: KeyboardInterrupt).

    On leaving, a second signal is ignored (it must not break the clean-up) and rclpy is shut down.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # shutting down: a second signal must not
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # break the clean-up (SIGKILL still ends it)
        rclpy.try_shutdown()


def run(node_class: type[OmpNode], args=None) -> int:
    """Build ``node_class`` and spin it until a stop; the process's exit status."""
    problem = params_file_problem(sys.argv[1:] if args is None else list(args))
    if problem is not None:  # said here in one line, before rcl logs its own
        print(f'{node_class.NAME}: error: --params-file: {problem}', file=sys.stderr, flush=True)
        return EXIT_CONFIG
    try:
        return _run(node_class, args)
    except RCLError as err:  # rcl refused the arguments: a params file it cannot parse, ...
        reason = str(err).split(', at ')[0]  # without the C source locations
        print(f'{node_class.NAME}: error: ros-args: {reason}', file=sys.stderr, flush=True)
        return EXIT_CONFIG


def params_file_problem(argv: list[str]) -> str | None:
    """Return why a ``--params-file`` of these arguments cannot be read as YAML, or None."""
    for path in (argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == '--params-file'):
        try:
            with open(path, encoding='utf-8') as fh:
                yaml.load(fh, Loader=ParametersLoader)
        except (OSError, UnicodeDecodeError) as err:
            return f'cannot read {path}: {getattr(err, "strerror", None) or err}'
        except yaml.YAMLError as err:
            return f'{path} is not valid YAML: {str(err).splitlines()[0]}'
    return None


def _run(node_class: type[OmpNode], args) -> int:
    node = None
    stop = threading.Event()  # SIGINT or SIGTERM came
    with interruptible(args, handler=lambda signum, frame: stop.set()):
        try:
            node = node_class()
            executor = SingleThreadedExecutor() if node.runs_own_thread else EventsExecutor()
            executor.add_node(node)
            while rclpy.ok() and not stop.is_set():
                executor.spin_once(timeout_sec=SPIN_SLICE)
        except ConfigError as err:
            print(f'{node_class.NAME}: error: {err}', file=sys.stderr, flush=True)
            return EXIT_CONFIG
        except ExternalShutdownException:
            pass
        finally:
            if node is not None:
                if rclpy.ok():
                    node.stop_safe()
                node.destroy_node()
    return 0
