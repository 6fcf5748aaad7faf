"""
No node process outlives the launcher that started it, however the launcher ends.

A managed process (omp_ros.processes) gets SIGTERM once its parent is gone (the parent-death
signal of omp_control.parent_death, asked for by ``die_with_parent`` first thing; the kernel
holds the signal asked), even a parent killed with SIGKILL, and one whose parent went before
it asked ends at once; its exit is told at once (``on_exit``). omp-launch
killed mid-run (the separate processes, a side of a graph across machines) leaves no process
of its own running, the plant included; SIGTERM and SIGHUP stop it as Ctrl-C does (the nodes
stopped, the run folder written), with the status of a process that signal ended. The
command ends once its nodes are stopped and its folder written, whether or not its own
participant's teardown would return (test/held_launch.py holds it). A node whose stop hangs
ends all the same, its launcher killed and nobody left to send SIGKILL.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
import uuid

from helpers import EXPERIMENT, kill_marked, marked, MARKER, PAPER, REPO
from omp_ros.processes import ManagedProcess, node_env, reserve_domain_id
import pytest

PLATFORM = 'plant_sim,wheel_servo_1,wheel_servo_2,wheel_servo_3'
BASE = 'line_detector,compass,backstepping_master,bag_recorder'


def end_all(procs, *markers: str) -> None:
    """Kill what is left of a test's launchers ``procs`` and of the processes ``markers`` mark."""
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for marker in markers:
        kill_marked(marker)


def wait_for(condition, timeout: float, what: str) -> None:
    """Wait until condition() (looked at every 50 ms); fail saying ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def kill_and_wait_for_its_children(parent: subprocess.Popen, marker: str) -> None:
    """SIGKILL ``parent``; fail unless every process ``marker`` marks is gone within 60 s."""
    parent.kill()
    parent.wait()
    wait_for(lambda: not marked(marker), 60.0, f'left running: {marked(marker)}')


SLEEPER = """
import pathlib, sys, time
time.sleep(float(sys.argv[1]))  # the parent may be gone before this process asks
from omp_ros.processes import die_with_parent
die_with_parent()
pathlib.Path(sys.argv[2]).touch()
time.sleep(600)
"""
PARENT = """
import os, signal, sys, time
from omp_ros.processes import ManagedProcess
if os.environ.get('DEAF'):  # what it starts inherits SIGTERM ignored and blocked
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
ManagedProcess('sleeper', [sys.executable, '-c', *sys.argv[1:]], os.environ)
time.sleep(600)
"""


ASK = """
import ctypes, signal, sys
from omp_control.parent_death import parent_death_signal
asked = parent_death_signal(signal.Signals[sys.argv[1]])
held = ctypes.c_int()
ctypes.CDLL(None).prctl(2, ctypes.byref(held), 0, 0, 0)  # PR_GET_PDEATHSIG
print(asked, signal.Signals(held.value).name)
"""


@pytest.mark.parametrize('sig', ['SIGTERM', 'SIGUSR1'])
def test_the_kernel_holds_the_parent_death_signal_asked(sig):
    out = subprocess.run([sys.executable, '-c', ASK, sig], capture_output=True, text=True,
                         env={**os.environ, 'PYTHONPATH': str(REPO)}, check=True).stdout
    assert out.split() == ['True', sig]


@pytest.mark.parametrize(
    'deaf', [False, True], ids=['sigterm_default', 'sigterm_ignored_by_its_parent'])
@pytest.mark.parametrize('before', [0.0, 1.0])
def test_a_managed_process_ends_once_its_parent_is_killed(tmp_path, before, deaf):
    """
    SIGKILL of the parent: the child ends, whether it asked before (0 s) or after (1 s).

    Also when the parent ignored and blocked SIGTERM (both pass to what it starts).
    """
    marker = uuid.uuid4().hex
    asked = tmp_path / 'asked'
    env = {**os.environ, 'PYTHONPATH': str(REPO), MARKER: marker}
    if deaf:
        env['DEAF'] = '1'
    parent = subprocess.Popen(
        [sys.executable, '-c', PARENT, SLEEPER, str(before), str(asked)], env=env)
    try:
        wait_for(lambda: len(marked(marker)) == 2, 30.0, 'no child')
        if not before:
            wait_for(asked.exists, 30.0, 'the child did not ask')
        kill_and_wait_for_its_children(parent, marker)
    finally:
        end_all([parent], marker)
    assert asked.exists() != bool(before)  # a child whose parent had gone went no further


HUNG_STOP = """
import sys
sys.path.insert(0, sys.argv[1])
import runner_child
sys.exit(runner_child.main('hung_stop', sys.argv[2]))
"""


@pytest.mark.nodes
def test_a_node_whose_stop_hangs_ends_once_its_parent_is_killed(domain, tmp_path):
    """Its parent-death SIGTERM starts a stop that never returns: nobody is left to SIGKILL it."""
    marker = uuid.uuid4().hex
    spinning = tmp_path / 'spinning'
    env = {**node_env(domain), 'PYTHONPATH': str(REPO), MARKER: marker}
    parent = subprocess.Popen(
        [sys.executable, '-c', PARENT, HUNG_STOP, str(REPO / 'test'), str(spinning)], env=env)
    try:
        wait_for(spinning.exists, 60.0, 'the node did not spin')
        kill_and_wait_for_its_children(parent, marker)
    finally:
        end_all([parent], marker)


def test_a_managed_processs_exit_is_told_at_once_with_its_status():
    """on_exit comes once the process has exited: its status is there to read."""
    told = threading.Event()
    codes = []
    process = ManagedProcess(
        'sleeper', [sys.executable, '-c', 'import time; time.sleep(600)'], dict(os.environ),
        on_exit=lambda: (codes.append(process.proc.poll()), told.set()))
    assert not told.wait(0.5)
    process.proc.send_signal(signal.SIGKILL)
    assert told.wait(30.0)
    assert codes == [-signal.SIGKILL]
    assert process.stop() == -signal.SIGKILL


def launcher(marker: str, *args: str, out: Path) -> subprocess.Popen:
    """Start omp-launch with ``args`` (its environment marked), its stderr to ``out``."""
    env = {**os.environ, 'PYTHONPATH': str(REPO), MARKER: marker}
    return subprocess.Popen(
        [sys.executable, '-m', 'omp_cli.launch', '--config', str(PAPER), '--config',
         str(EXPERIMENT), '--mode', 'realtime', '--duration', '60', *args],
        env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=open(out, 'w'))


def running(out: Path, proc: subprocess.Popen) -> bool:
    """Whether the realtime run is under way (its progress on stderr); fail if it ended."""
    assert proc.poll() is None, out.read_text()
    return '%' in out.read_text()


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGSEGV])
def test_a_launcher_killed_mid_run_leaves_no_node_running(tmp_path, sig):
    """
    SIGKILL of omp-launch mid-run: every node of it ends, the plant too.

    A fault in its C code (a segmentation fault, sent here) does the same, and prints the
    Python stack (faulthandler).
    """
    marker = uuid.uuid4().hex
    out = tmp_path / 'launch.err'
    proc = launcher(marker, '--no-record', out=out)
    try:
        wait_for(lambda: running(out, proc), 120.0, 'the run did not start')
        argv = list(marked(marker).values())
        assert len(argv) == 8 and any('plant_sim' in a for a in argv), argv  # launcher, 7 nodes
        proc.send_signal(sig)
        assert proc.wait(timeout=60) == -sig
        wait_for(lambda: not marked(marker), 60.0, f'left running: {marked(marker)}')
    finally:
        end_all([proc], marker)
    if sig == signal.SIGSEGV:
        err = out.read_text()
        assert 'Fatal Python error: Segmentation fault' in err and 'omp_cli/launch.py' in err, err


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_stop_the_graph_as_ctrl_c_does(tmp_path, sig):
    """The nodes stopped, the folder written (interrupted), 128 + the signal; no node left."""
    marker = uuid.uuid4().hex
    out = tmp_path / 'launch.err'
    proc = launcher(marker, '--record', str(tmp_path / 'run'), out=out)
    try:
        wait_for(lambda: running(out, proc), 120.0, 'the run did not start')
        proc.send_signal(sig)
        assert proc.wait(timeout=120) == 128 + sig, out.read_text()
        assert not marked(marker)
    finally:
        end_all([proc], marker)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['interrupted'] is True, summary
    assert 'Traceback' not in out.read_text()


@pytest.mark.nodes
@pytest.mark.slow
def test_the_command_ends_without_its_own_participants_teardown():
    """That teardown never returning (as rclpy's and Fast DDS's have hung), the run ends, 0."""
    marker = uuid.uuid4().hex
    env = {**os.environ, 'PYTHONPATH': str(REPO), MARKER: marker}
    try:
        done = subprocess.run(
            [sys.executable, str(Path(__file__).with_name('held_launch.py')), 'teardown',
             '--config', str(PAPER), '--config', str(EXPERIMENT), '--mode', 'lockstep',
             '--duration', '1', '--no-record'],
            env=env, cwd=REPO, capture_output=True, text=True, timeout=120)
    finally:
        end_all([], marker)
    assert done.returncode == 0, done.stderr[-3000:]
    assert 'graph run:' in done.stdout


@pytest.mark.nodes
@pytest.mark.slow
def test_a_side_of_a_split_graph_killed_mid_run_leaves_no_node_running(tmp_path):
    """SIGKILL of the platform's side: its plant and servos end; the base's stops on SIGINT."""
    domain, lock = reserve_domain_id()
    common = ['--domain', str(domain)]
    markers = {'platform': uuid.uuid4().hex, 'base': uuid.uuid4().hex}
    outs = {side: tmp_path / f'{side}.err' for side in markers}
    sides = {'platform': launcher(markers['platform'], *common, '--nodes', PLATFORM,
                                  '--recorded-elsewhere', out=outs['platform']),
             'base': launcher(markers['base'], *common, '--nodes', BASE, '--record',
                              str(tmp_path / 'run'), out=outs['base'])}
    try:
        wait_for(lambda: running(outs['platform'], sides['platform']), 120.0,
                 'the run did not start')
        argv = list(marked(markers['platform']).values())
        assert len(argv) == 5 and any('plant_sim' in a for a in argv), argv  # launcher, 4 nodes
        sides['platform'].kill()
        sides['platform'].wait()
        wait_for(lambda: not marked(markers['platform']), 60.0,
                 f"left running: {marked(markers['platform'])}")
        sides['base'].send_signal(signal.SIGINT)
        sides['base'].wait(timeout=120)
        assert not marked(markers['base'])
    finally:
        end_all(sides.values(), *markers.values())
        lock.close()
