"""
The parent-death signal: a process ended by the kernel once the one that started it is gone.

Linux's prctl(PR_SET_PDEATHSIG): the signal asked for comes when the thread that forked this
process ends, whatever ended it (SIGKILL included). Below every layer that starts processes:
a node's process asks for it (omp_ros.processes.die_with_parent), and so does every local
worker of a command: a study's (omp_studies.engine), the figures' (omp_cli.api.run_folder),
the noise's (omp_sim.noise_ahead), each forked inside ``held_signals`` and calling
``worker_start`` first: it ignores SIGINT (Ctrl-C reaches the whole process group, and the
command ends its workers), dies of SIGTERM, and of the parent's end (elsewhere than Linux, a
thread of its own notices within PARENT_POLL). A launcher whose nodes a fork server forks
is a child subreaper while it asks for them (``child_subreaper``), so that each node becomes
its child. The standard library only.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when the thread that forked it ends
PR_SET_CHILD_SUBREAPER = 36  # prctl(2): orphans of this process's descendants become its own
PARENT_POLL = 0.5  # [s] wall: how often a worker without a parent-death signal looks for it
HELD = {signal.SIGINT, signal.SIGTERM}  # held from a worker's fork to its worker_start


def parent_death_signal(sig: signal.Signals) -> bool:
    """Ask the kernel for ``sig`` once the parent is gone; whether it will (False: not Linux)."""
    return _prctl(PR_SET_PDEATHSIG, int(sig))


def _prctl(option: int, value: int) -> bool:
    """Call prctl(2) with one argument; whether it took it (False: not Linux)."""
    if not sys.platform.startswith('linux'):
        return False
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return False
    return prctl(option, value, 0, 0, 0) == 0


@contextlib.contextmanager
def child_subreaper():
    """
    Be a child subreaper within the block: a descendant orphaned meanwhile becomes our child.

    Only within it, so that the descendants' orphans of other times go to init as before (a
    child of ours we never wait for would stay a zombie). OSError where prctl refuses it.
    """
    if not _prctl(PR_SET_CHILD_SUBREAPER, 1):
        raise OSError(ctypes.get_errno(), 'prctl(PR_SET_CHILD_SUBREAPER) refused')
    try:
        yield
    finally:
        _prctl(PR_SET_CHILD_SUBREAPER, 0)


@contextlib.contextmanager
def held_signals():
    """
    Hold SIGINT and SIGTERM in the command while it forks its workers (see above).

    One that comes meanwhile reaches the command as it leaves the block, once the worker is
    its; the workers are forked holding them, until worker_start.
    """
    held = signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def worker_start(parent: int) -> None:
    """
    In each worker: leave Ctrl-C to the command, and end with the command (see above).

    ``parent``: the command's process id. Any local worker of a command calls it first.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the command's handler, inherited
    signal.pthread_sigmask(signal.SIG_UNBLOCK, HELD)  # forked held: one that came is had now
    if not parent_death_signal(signal.SIGTERM):
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent was gone before the signal was set
        os._exit(1)


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os._exit(1)
