"""
The parent-death signal: a process ended by the kernel once the one that started it is gone.

Linux's prctl(PR_SET_PDEATHSIG): the signal asked for comes when the thread that forked this
process ends, whatever ended it (SIGKILL included). Below every layer that starts processes:
a node's process asks for it (omp_ros.processes.die_with_parent), and so does a study's worker
(omp_studies.engine.worker_start). The standard library only.
"""

from __future__ import annotations

import ctypes
import signal
import sys

PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when the thread that forked it ends


def parent_death_signal(sig: signal.Signals) -> bool:
    """Ask the kernel for ``sig`` once the parent is gone; whether it will (False: not Linux)."""
    if not sys.platform.startswith('linux'):
        return False
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return False
    return prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
