"""
Where many independent runs go: worker processes on this machine, or a Dask cluster.

``run_map(fn, work, jobs, cluster)`` yields ``fn(item)`` for every item of ``work``, in the
order of ``work``, as each is done: over ``jobs`` local worker processes, or with
``cluster`` over the workers of Dask's distributed scheduler (``local``: a LocalCluster of
``jobs`` workers on this machine; anything else: a scheduler's address, ``tcp://host:8786``,
whose workers have this package installed; one that cannot be reached is a ConfigError
naming ``cluster``). The results do not depend on where they ran,
since every item carries all its run needs (its seeds included). Monte-Carlo studies, the
control-law comparison and the tuning share it.

No local worker outlives its command: a command that stops early (an error, Ctrl-C, SIGTERM,
a consumer that stops reading) terminates its workers at once, and a worker whose parent is
gone, whatever killed it (SIGKILL included), ends by itself: the kernel sends it SIGTERM
(Linux's parent-death signal), and elsewhere a thread of its own notices
(omp_control.parent_death: held_signals, worker_start). Workers ignore SIGINT (Ctrl-C
reaches the whole process group, and the command ends them) and die of SIGTERM.
"""

from __future__ import annotations

import multiprocessing
import os
from typing import Callable, Iterable, Iterator

from omp_control.errors import ConfigError
from omp_control.parent_death import held_signals, worker_start
from omp_control.registry import MissingExtra

CONNECT_TIMEOUT = 30.0  # [s] wall: how long a scheduler's address is tried


def run_map(fn: Callable, work: Iterable, jobs: int = 1,
            cluster: str | None = None) -> Iterator:
    """Yield fn(item) for each item of ``work``, in order (see above)."""
    work = list(work)
    if cluster:
        yield from _dask(fn, work, jobs, cluster)
        return
    with held_signals():
        pool = multiprocessing.get_context().Pool(
            max(1, jobs), initializer=worker_start, initargs=(os.getpid(),))
    try:
        yield from pool.imap(fn, work, chunksize=1)
        pool.close()
    finally:
        pool.terminate()  # at once: nothing runs on for results nobody will read
        pool.join()


def _dask(fn: Callable, work: list, jobs: int, cluster: str) -> Iterator:
    try:  # only where a cluster is asked for
        from distributed import Client, LocalCluster
    except ModuleNotFoundError:  # the extra [studies]
        raise MissingExtra('cluster', "needs Dask's distributed scheduler") from None
    local = (LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                          dashboard_address=None) if cluster == 'local' else None)
    try:
        try:
            client = Client(local if local is not None else cluster, timeout=CONNECT_TIMEOUT)
        except (OSError, ValueError, TypeError) as err:
            raise ConfigError('cluster', f'cannot reach a scheduler at {cluster!r}: '
                              f'{str(err).splitlines()[0]}') from None
        with client:
            # pure=False: an item is work to do, not a value to share between calls
            for future in client.map(fn, work, pure=False):
                yield future.result()
    finally:
        if local is not None:
            local.close()
