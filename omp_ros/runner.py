"""
``main()`` of every node: init, spin, and a clean exit on SIGINT or SIGTERM.

Nodes spin with rclpy's events executor (C++; twice the throughput of the Python executor
here); a node that ``runs_own_thread`` spins with the Python executor instead (the events
executor keeps the GIL while it waits). Two patterns crash the events executor of rclpy 7.1.6
(a segfault, reported upstream): a task that raises while one node is on it, and a publisher or
subscription with event callbacks destroyed while it spins. Neither occurs here: no callback is
a coroutine (none makes a task), no node destroys an entity before its stop, and a stop takes
each node off the executor before it is destroyed. The executor spins in slices of SPIN_SLICE,
each taking every event that comes (not one event a call: a lockstep lap's fifty events a
period each paid the Python loop around the call). SIGINT and SIGTERM both end spinning: their
handler only sets a flag, which the loop reads once the slice is over (rclpy's own handlers are
not installed, since they shut the context down at once; an exception raised in a callback
would be logged by the executor as a fatal error). The handler takes no lock: a Python handler
runs between two steps of whatever the main thread was doing, its own handling of the signal
before too, and one that set a threading.Event or completed a Future (each behind a lock) met
that lock held by the handler it had interrupted when a second signal came at once, and the
process waited on itself for good. Then the node's ``stop_safe()`` can still publish (a servo
applies 0 V), the node is destroyed, and the process ends there with exit status 0
(``exit_now``: without rclpy's shutdown, the executor's and the participant's teardown, nor the
interpreter's, which took most of a node's stop or held it for seconds). An
ExternalShutdownException (the context shut down from elsewhere) ends it the same way. A
configuration error is one line on stderr naming the parameter, exit status 2, before the node
does anything; an error of rcl raised in a callback later is a fault (a traceback, exit status
1), not one of them.

``run_composed`` does the same for several nodes in one process (a composed graph,
omp_nodes.composed): each its own rclpy node (its name, parameters and topics, through the
middleware as between processes) on one executor, stopped stage by stage in the graph's order.
Either way a stop first takes what has come (a servo's last 0 V, for the recorder).

A stop is bounded: one still going STOP_LIMIT after it began has hung (in the middleware's C
code: a shared-memory port whose lock a killed process held, an acknowledgement never coming);
faulthandler's watchdog, a thread of its own that needs no GIL, prints every thread's stack on
stderr and ends the process with exit status 1. So a node whose launcher was killed (its
parent-death SIGTERM, with nobody left to send SIGKILL) ends too, and one whose launcher waits
says where it hung before the launcher's SIGKILL (2 x GRACE after its SIGINT) would.
"""

from __future__ import annotations

from contextlib import contextmanager
import faulthandler
import signal
import sys
import time

from omp_control.errors import ConfigError
from omp_control.parameters_file import ParametersLoader
from omp_ros.node import OmpNode
from omp_ros.processes import die_with_parent, exit_now, GRACE, release_shared_memory
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
import yaml

EXIT_CONFIG = 2
RCLError = rclpy_implementation.RCLError  # what rcl raises for arguments it refuses
SPIN_SLICE = 0.02  # [s] wall: the longest the executor waits before Python's signal handlers run
DRAIN = 0.01  # [s] wall: a stop goes on once the executor has waited this long for nothing
DRAIN_LIMIT = 1.0  # [s] wall: or once it has taken what came for this long
STOP_LIMIT = 2 * GRACE - 1.0  # [s] wall: a stop still going after this long has hung


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextmanager
def interruptible(args=None, handler=_interrupt):
    """
    Initialise rclpy with ``handler`` on SIGINT and SIGTERM (by default: KeyboardInterrupt).

    On leaving, a second signal is ignored while rclpy is shut down (it must not break the
    clean-up; SIGKILL still ends it); then the handlers found are given back. Left ignored,
    they would pass to every process this one starts after (an ignored signal survives exec).
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    found = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig in found:
            signal.signal(sig, signal.SIG_IGN)
        rclpy.try_shutdown()
        for sig, previous in found.items():
            signal.signal(sig, previous)


def run(node_class: type[OmpNode], args=None) -> int:
    """Build ``node_class`` and spin it until a stop; the process's exit status."""
    return run_composed([(node_class.NAME, node_class, {})], ((node_class.NAME,),), args)


def run_composed(nodes: list[tuple[str, type[OmpNode], dict]], stop_stages, args=None) -> int:
    """
    Build every node of ``nodes`` (name, class, its Node keywords) and spin them until a stop.

    All on one executor, in this process; on a stop each is stopped (its ``stop_safe``, then
    destroyed) stage by stage of ``stop_stages`` (tuples of names), each stage once the
    nodes left have taken what came (what the stopped ones said last); then the process ends
    with status 0 (exit_now). Returned: the exit status of a configuration refused.
    """
    managed = die_with_parent()  # started by a launcher: never outlive it
    problem = params_file_problem(sys.argv[1:] if args is None else list(args))
    if problem is not None:  # said here in one line, before rcl logs its own
        print(f'{nodes[0][0]}: error: --params-file: {problem}', file=sys.stderr, flush=True)
        return EXIT_CONFIG
    try:
        return _run(nodes, stop_stages, args, managed)  # once stopped, the process ends there
    except RCLError as err:  # rcl refused the arguments: a params file it cannot parse, ...
        reason = str(err).split(', at ')[0]  # without the C source locations
        print(f'{nodes[0][0]}: error: ros-args: {reason}', file=sys.stderr, flush=True)
        return EXIT_CONFIG
    finally:  # returned or raised, not ended: its stop, if it began, is over
        faulthandler.cancel_dump_traceback_later()


def params_file_problem(argv: list[str]) -> str | None:
    """Return why a ``--params-file`` of these arguments cannot be read as one, or None."""
    for path in (argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == '--params-file'):
        try:
            with open(path, encoding='utf-8') as fh:
                data = yaml.load(fh, Loader=ParametersLoader)
        except (OSError, UnicodeDecodeError) as err:
            return f'cannot read {path}: {getattr(err, "strerror", None) or err}'
        except yaml.YAMLError as err:
            return f'{path} is not valid YAML: {str(err).splitlines()[0]}'
        if data is not None and not _parameters_mapping(data):
            return (f'{path} is not a ROS 2 parameters file (node names, each with a '
                    "'ros__parameters:' mapping)")
    return None


def _parameters_mapping(data) -> bool:
    """Return whether ``data`` is what rcl reads: node (or namespace) names to mappings."""
    if not isinstance(data, dict) or not data:
        return False
    return all(isinstance(value, dict) if key == 'ros__parameters' else _parameters_mapping(value)
               for key, value in data.items())


def _run(nodes: list[tuple[str, type[OmpNode], dict]], stop_stages, args, managed: bool) -> int:
    """
    Build the nodes, spin them until a stop, stop them (within STOP_LIMIT); end the process.

    ``managed``: started by a launcher, which frees the process's shared memory once it has
    ended; run on its own (ros2 run, ros2 launch), it frees it itself as it ends.

    Returned: only the status of a configuration refused. Once every node is stopped and
    destroyed (its last words taken), the process ends at once (exit_now), with rclpy as it
    is: rclpy's shutdown (its logging's finalisation), the executor's teardown (the events of
    every entity it held) and the DDS participant's each held a stopped node's exit for
    seconds now and then, until the launcher's SIGTERM; the participant's peers see it go when
    its lease ends, as after any process's end.
    """
    built: dict[str, OmpNode] = {}
    caught = [0]  # the SIGINT or SIGTERM that came last (0: none); setting it takes no lock

    def on_signal(signum, frame):
        caught[0] = signum

    with interruptible(args, handler=on_signal):
        executor = None
        try:
            for name, node_class, options in nodes:
                try:
                    built[name] = node_class(**options)
                except ConfigError as err:
                    print(f'{name}: error: {err}', file=sys.stderr, flush=True)
                    return EXIT_CONFIG
                except (InvalidParameterTypeException, InvalidParameterValueException) as err:
                    # rclpy's own (use_sim_time), refused by rclpy: "<reason>: <parameter>"
                    reason, _, parameter = str(err).rpartition(': ')
                    print(f'{name}: error: {parameter}: {reason}', file=sys.stderr, flush=True)
                    return EXIT_CONFIG
            own_thread = any(node.runs_own_thread for node in built.values())
            executor = SingleThreadedExecutor() if own_thread else EventsExecutor()
            for node in built.values():
                executor.add_node(node)
            try:
                while rclpy.ok() and not caught[0]:
                    # a future a slice, never done: the Python executor adds a done callback to
                    # it each call
                    executor.spin_until_future_complete(Future(), timeout_sec=SPIN_SLICE)
            except RCLError as err:  # raised in a callback: a fault, no argument refused
                raise RuntimeError(f'a callback failed: {err}') from err
        except ExternalShutdownException:
            pass
        finally:
            # a stop that hangs ends (on the process's own stderr, whatever replaced sys.stderr)
            faulthandler.dump_traceback_later(STOP_LIMIT, exit=True, file=sys.__stderr__)
            _stop(built, stop_stages, executor)
        if not managed:  # no launcher of ours frees its participant's segment once it has ended
            release_shared_memory()
        exit_now(0)


def _stop(built: dict[str, OmpNode], stop_stages, executor) -> None:
    """
    Stop and destroy the nodes stage by stage.

    A stage's nodes stop (their timers cancelled, then ``stop_safe``) once the executor has
    taken what came (_drain), and are destroyed once the nodes left have taken what they
    said last (a servo's 0 V): a message its publisher's end takes with it unless taken
    before. Their timers end first: a timer of wall time (the realtime master's deadline
    check, every 2 ms) never let the drain wait DRAIN for nothing. The executor is neither
    shut down nor spun after the last stage: it holds that stage's entities until the
    process ends (exit_now), but its teardown is where faulthandler found a node's exit
    hanging, and a last spin of it hung a process whose peers had all gone.
    """
    staged = {name for stage in stop_stages for name in stage}
    for stage in [*stop_stages, [name for name in built if name not in staged]]:
        nodes = [built.pop(name) for name in stage if name in built]
        if not nodes:
            continue
        for timer in (timer for node in nodes for timer in node.timers):
            timer.cancel()  # their time-driven work ends with the stop
        if executor is not None and rclpy.ok():
            _drain(executor)  # what came before the stop
        for node in nodes:
            if executor is not None:
                executor.remove_node(node)
            if rclpy.ok():
                node.stop_safe()
        if built and executor is not None and rclpy.ok():
            _drain(executor)  # the nodes left take what the stopped ones said last
        for node in nodes:
            node.destroy_node()


def _drain(executor) -> None:
    """
    Spin until the executor has waited DRAIN for nothing (at most DRAIN_LIMIT).

    What arrived before the stop (a stopped node's last word: a servo's 0 V) is taken, so
    that a recorder still running writes it.
    """
    deadline = time.monotonic() + DRAIN_LIMIT
    while time.monotonic() < deadline:
        start = time.monotonic()
        executor.spin_once(timeout_sec=DRAIN)
        if time.monotonic() - start >= DRAIN:
            return
