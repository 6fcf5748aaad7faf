"""
A node's process forked from the fork server is what its console script would have been.

The fork server (omp_ros.forkserver) imports the nodes' modules once and forks each node's
process from itself; the node then runs under its own command line, environment and output,
a child of the process that asked for it, shown (ps) as its console script's would be,
with the exit status the interpreter would have given (a return, SystemExit, an exception's
1, a signal's), and with its parent-death signal from that process's end. A server gone is
said at the next start, and a graph's nodes not yet started then start as their console
scripts. test_composed runs the graph of forked processes beside the graph of
console scripts: they record the same run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import uuid

from helpers import EXPERIMENT, kill_marked, marked, MARKER, PAPER, REPO, wait_until
from omp_control.config import config_from_parameters, read_parameters
from omp_ros import supervisor
from omp_ros.forkserver import (
    AdoptedProcess, command_line, COMMAND_LINE_ROOM, Forker, ForkServerGone)
from omp_ros.processes import ManagedProcess, PARENT_VARIABLE
from omp_ros.supervisor import graph_nodes, GraphRun
import pytest

PROBE = 'forked_probe'  # test/forked_probe.py
WAIT = 30.0  # [s] wall: the longest a probe takes to start or end


@pytest.fixture
def env():
    """Return the environment of a fork server and of its probes: test/ on the path, a marker."""
    return {**os.environ, 'PYTHONPATH': os.pathsep.join([str(REPO / 'test'), str(REPO)]),
            MARKER: uuid.uuid4().hex}


@pytest.fixture
def forker(env):
    server = Forker([PROBE], {**env, PARENT_VARIABLE: str(os.getpid())})
    yield server
    server.close()
    kill_marked(env[MARKER])


def said(process: ManagedProcess) -> dict:
    """Return the probe's first line of output (its JSON)."""
    return json.loads(process.output().splitlines()[0])


def assert_shown_as(shown: str, argv: list[str]) -> None:
    """Fail unless /proc's command line ``shown`` is a console script's run with ``argv``."""
    line = command_line(argv).decode()
    assert shown.startswith(line) and not shown[len(line):].strip('\0'), shown


@pytest.mark.parametrize('args, status', [
    (['return', '0'], 0), (['return', '3'], 3), (['exit', '5'], 5), (['raise'], 1)])
def test_a_forked_process_has_its_own_command_line_environment_output_and_status(
        forker, env, args, status):
    argv = ['/bin/forked_probe', *args]
    process = ManagedProcess('probe', argv, {**env, 'PROBE': 'given'}, forker=forker,
                             module=PROBE)
    assert isinstance(process.proc, AdoptedProcess)
    assert process.proc.wait(WAIT) == status
    assert process.stop() == status
    probe = said(process)
    assert_shown_as(probe.pop('shown'), argv)
    assert probe == {'argv': argv, 'probe': 'given', 'parent': os.getpid(), 'managed': True,
                     'name': 'forked_probe'}
    assert ('ValueError: the probe fails as asked' in process.output()) == (args == ['raise'])


def test_a_command_line_longer_than_the_default_room_is_shown_whole(env):
    argv = ['forked_probe', 'return', '0', 'x' * 3 * COMMAND_LINE_ROOM]
    server = Forker([PROBE], {**env, PARENT_VARIABLE: str(os.getpid())}, [argv, argv[:3]])
    try:
        process = ManagedProcess('probe', argv, env, forker=server, module=PROBE)
        assert process.proc.wait(WAIT) == 0
        assert process.stop() == 0
        assert_shown_as(said(process)['shown'], argv)
    finally:
        server.close()


def test_a_forked_processs_end_by_a_signal_is_told_at_once_with_its_status(forker, env):
    told = threading.Event()
    codes = []
    process = ManagedProcess(
        'probe', ['forked_probe', 'sleep'], env, forker=forker, module=PROBE,
        on_exit=lambda: (codes.append(process.proc.poll()), told.set()))
    wait_until(process.output, WAIT, 'the probe to start')
    assert not told.wait(0.5)
    process.proc.send_signal(signal.SIGKILL)
    assert told.wait(WAIT)
    assert codes == [-signal.SIGKILL]
    assert process.stop() == -signal.SIGKILL


def test_a_module_the_server_could_not_import_fails_in_the_nodes_own_process(forker, env):
    process = ManagedProcess('probe', ['no_such_node'], env, forker=forker,
                             module='omp_nodes.no_such_node')
    assert process.proc.wait(WAIT) == 1
    assert process.stop() == 1
    assert "No module named 'omp_nodes.no_such_node'" in process.output()


def test_a_server_gone_is_said_at_the_next_start(forker, env):
    forker._server.kill()
    forker._server.wait()
    with pytest.raises(ForkServerGone, match='the fork server'):
        ManagedProcess('probe', ['forked_probe', 'sleep'], env, forker=forker, module=PROBE)


LAUNCHER = """
import os, sys, time
from omp_ros.forkserver import Forker
from omp_ros.processes import ManagedProcess, PARENT_VARIABLE
forker = Forker(['forked_probe'], {**os.environ, PARENT_VARIABLE: str(os.getpid())})
ManagedProcess('probe', ['forked_probe', 'sleep'], dict(os.environ), forker=forker,
               module='forked_probe')
forker.close()
print('started', flush=True)
time.sleep(600)
"""


def test_a_forked_process_ends_once_the_process_that_asked_for_it_is_killed(env):
    """Its parent is that process, not the server (gone by then): SIGKILL of it ends the node."""
    marker = env[MARKER]
    parent = subprocess.Popen([sys.executable, '-c', LAUNCHER], env=env, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert parent.stdout.readline() == 'started\n'
        probes = marked(marker)
        assert len(probes) == 2, probes  # the launcher and the node; the server has ended
        (node,) = set(probes) - {parent.pid}
        with open(f'/proc/{node}/stat') as fh:
            assert int(fh.read().rpartition(')')[2].split()[1]) == parent.pid
        parent.kill()
        parent.wait()
        wait_until(lambda: not marked(marker), WAIT, 'the node to end with its launcher')
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        kill_marked(marker)


class GoneForker(Forker):
    """A fork server killed as soon as it is started."""

    def __init__(self, *args):
        super().__init__(*args)
        self._server.kill()
        self._server.wait()


@pytest.mark.nodes
def test_a_graph_whose_fork_server_is_gone_starts_its_nodes_as_console_scripts(monkeypatch):
    monkeypatch.setattr(supervisor, 'Forker', GoneForker)
    overrides = {'simulation.duration': 3.0}  # [s] of sim time: 40 periods
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]), **overrides})
    run = GraphRun(cfg, [PAPER, EXPERIMENT], overrides)
    try:
        run.start()
        run.run_to_end(60.0)
    finally:
        codes = run.shutdown()
    assert codes == dict.fromkeys((s.name for s in graph_nodes(record=False)), 0)
    assert {type(p.proc) for p in run.processes.values()} == {subprocess.Popen}
