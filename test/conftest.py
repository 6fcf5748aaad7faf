"""
launch_testing-style fixtures: node processes on a private ROS domain, and a probe node.

``domain`` holds a ROS_DOMAIN_ID for the test; ``start_node`` starts a console script as its
own process on it (output collected, stopped at the end with SIGINT -> SIGTERM -> SIGKILL,
and its exit status checked to be 0 unless the test took it); ``probe`` is an rclpy node of
the test's own context on the same domain, to publish scripted inputs and await outputs.
Once a worker's tests are over, the shared memory of the node processes they ended is freed
(Fast DDS's segments, which a node's process leaves to its launcher: the nodes a test starts
and those of a launcher it killed have none left to free it).

The files run in this order (for --dist loadfile too: xdist's own sorts them by their count):
those marked ``forks`` first, then the rest, each group heaviest first, so that a worker's
last file is a short one. A file that forks (multiprocessing: flake8's jobs, the studies'
pools, omp-sim's figure worker) must come before any that starts DDS threads in the worker
process (an rclpy context: a probe, a node built in the process, a GraphRun): a process forked
while they run inherits their locks and objects without the threads, and its child segfaults
or hangs. DDS threads outlive their context, so a test that forks in a worker where they run
fails, naming the fork. Dask's distributed scheduler never runs in a worker process either:
its event-loop threads outlive the cluster, and a worker left with them crashed (a segfault)
in a later test. Its tests run the command in a process of their own; the test that first
imports ``distributed`` in a worker fails, naming it.
"""

from __future__ import annotations

from collections import Counter
import os
from pathlib import Path
import sys

from helpers import PAPER, Probe
from omp_ros.processes import (
    executable, ManagedProcess, node_env, remove_dead_segments, reserve_domain_id, segments)
import pytest

#: what a test of each mark weighs in its file's order (a graph run some 10 times a node test)
WEIGHTS = {'slow': 10, 'nodes': 1}

#: the forks made in this process while DDS threads ran in it, since the test began
FORKS_AFTER_DDS: list[str] = []
#: the test that imported Dask's distributed scheduler into this process, once one has
DASK_IMPORTED_BY: list[str] = []


def _dds_threads() -> list[str]:
    """Return the names of this process's DDS threads (Fast DDS names them dds.*)."""
    names = []
    for task in Path('/proc/self/task').iterdir():
        try:
            name = (task / 'comm').read_text().strip()
        except OSError:  # the thread ended meanwhile
            continue
        if name.startswith('dds.'):
            names.append(name)
    return names


def _before_fork() -> None:
    """Note a fork while DDS threads run in this process (the test fails after its call)."""
    threads = _dds_threads()
    if threads:
        FORKS_AFTER_DDS.append(', '.join(sorted(set(threads))))


if Path('/proc/self/task').is_dir():
    os.register_at_fork(before=_before_fork)


def pytest_configure(config):
    """Keep the order below for --dist loadfile (as --no-loadscope-reorder does)."""
    if hasattr(config.option, 'loadscopereorder'):  # xdist, not with -p no:xdist
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(items):
    """Order the tests' files: those that fork first, then by weight; a file keeps its order."""
    weight = Counter()
    group = {}
    for item in items:
        weight[item.path] += max(
            (w for mark, w in WEIGHTS.items() if item.get_closest_marker(mark)), default=0)
        forks = item.get_closest_marker('forks')
        # 0: forks only; 1: forks, then starts DDS threads (one such file); 2: the rest
        group[item.path] = 2 if forks is None else 1 if forks.kwargs.get('then_dds') else 0
    first = {path: i for i, path in enumerate(dict.fromkeys(item.path for item in items))}
    items.sort(key=lambda item: (group[item.path], -weight[item.path], first[item.path]))


def _no_fork_after_dds(item) -> None:
    """Fail a test that forked while DDS threads ran in its worker (see above)."""
    forks, FORKS_AFTER_DDS[:] = list(FORKS_AFTER_DDS), []
    assert not forks, (
        f'{item.path.name} forked while DDS threads ran in this process ({forks[0]}): '
        'mark its file forks, or fork before any test starts DDS (conftest.py: the order)')


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    FORKS_AFTER_DDS.clear()
    result = yield
    _no_fork_after_dds(item)
    return result


def _no_dask(item) -> None:
    """Fail the test that imported Dask's distributed scheduler into its worker (see above)."""
    if 'distributed' in sys.modules and not DASK_IMPORTED_BY:
        DASK_IMPORTED_BY.append(item.nodeid)
        raise AssertionError(
            f'{item.nodeid} imported distributed into the test process: run its cluster in '
            'a process of its own (conftest.py)')


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    result = yield
    _no_fork_after_dds(item)
    _no_dask(item)
    return result


@pytest.fixture(scope='session', autouse=True)
def _shared_memory_freed():
    """Remove the segments of the processes gone since the session began, as a launcher does."""
    before = segments()
    yield
    remove_dead_segments(before)


@pytest.fixture
def domain():
    number, sock = reserve_domain_id()
    yield number
    sock.close()


@pytest.fixture
def start_node(domain, tmp_path):
    started: list[ManagedProcess] = []

    def start(
        exe: str, *ros_args: str, config=(PAPER,), name: str | None = None
    ) -> ManagedProcess:
        argv = [executable(exe), '--ros-args']
        for f in config:
            argv += ['--params-file', str(f)]
        argv += list(ros_args)
        proc = ManagedProcess(name or exe, argv, node_env(domain), tmp_path / f'{name or exe}.log')
        started.append(proc)
        return proc

    yield start
    failures = []
    for proc in started:
        if proc.returncode is None or not proc.stopped_by_us:
            code = proc.stop()
            if code != 0:
                failures.append(f'{proc.name} exited with {code}:\n{proc.output()[-2000:]}')
    assert not failures, '\n'.join(failures)


@pytest.fixture
def probe(domain):
    p = Probe(domain)
    yield p
    p.close()
