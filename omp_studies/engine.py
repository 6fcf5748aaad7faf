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
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable, Iterator

from omp_control.errors import ConfigError

CONNECT_TIMEOUT = 30.0  # [s] wall: how long a scheduler's address is tried


def run_map(fn: Callable, work: Iterable, jobs: int = 1,
            cluster: str | None = None) -> Iterator:
    """Yield fn(item) for each item of ``work``, in order (see above)."""
    work = list(work)
    if cluster:
        yield from _dask(fn, work, jobs, cluster)
        return
    with ProcessPoolExecutor(max(1, jobs)) as pool:
        yield from pool.map(fn, work)


def _dask(fn: Callable, work: list, jobs: int, cluster: str) -> Iterator:
    from distributed import Client, LocalCluster  # only where a cluster is asked for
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
