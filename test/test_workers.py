"""
No worker process outlives its command, whatever ends the command.

A command's local workers (omp_studies.engine.run_map) end when the command is killed outright
(SIGKILL: the kernel's parent-death signal, or the worker's own watch where there is none),
and SIGTERM ends a command as Ctrl-C does: its workers gone, exit status 143, no output
folder and no staging folder left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from helpers import PAPER, REPO
import psutil
import pytest

pytestmark = pytest.mark.forks  # the studies' pools and the figure worker fork

WAIT = 60.0  # [s] wall: the longest a check waits for a process to appear or to end
SLEEPER = """
import sys, time
from omp_control import parent_death
from omp_studies import engine
if sys.argv[1] == 'poll':
    parent_death.parent_death_signal = lambda sig: False  # the watch of platforms without it
list(engine.run_map(time.sleep, [600.0] * 4, jobs=2))
"""


def children_of(proc: subprocess.Popen, count: int) -> list[psutil.Process]:
    """Wait until ``proc`` has ``count`` child processes (its workers) and return them."""
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        kids = parent.children(recursive=True)
        if len(kids) >= count:
            return kids
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f'{count} workers never started')


def gone(processes: list[psutil.Process]) -> list[psutil.Process]:
    """Wait (at most WAIT) for the processes to end; return those still alive."""
    _, alive = psutil.wait_procs(processes, timeout=WAIT)
    for p in alive:
        p.kill()
    return alive


def env() -> dict:
    return {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}


@pytest.mark.parametrize('watch', ['signal', 'poll'])
def test_workers_end_when_their_command_is_killed_outright(watch):
    proc = subprocess.Popen([sys.executable, '-c', SLEEPER, watch], env=env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    workers = children_of(proc, 2)
    proc.kill()
    proc.wait()
    assert gone(workers) == []


def test_sigterm_ends_a_study_and_its_workers_leaving_nothing(tmp_path):
    out = tmp_path / 'compare'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'omp_cli.compare', '--config', str(PAPER), '--laws',
         'backstepping,sliding_mode', '--scenarios', 'circle', '--duration', '600', '--jobs',
         '2', '--out', str(out)], env=env(), cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    workers = children_of(proc, 2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == 143, err
    assert 'Traceback' not in err and err.strip().splitlines()[-1].startswith('omp-compare: ')
    assert gone(workers) == []
    assert list(tmp_path.iterdir()) == []  # neither the folder nor a staging folder
