"""
A node stopped while it works ends cleanly: exit 0 and nothing alarming in its log.

An error of rcl raised in a callback while the node spins is a fault of the node, not its
arguments refused (exit 2, "ros-args: ..."), as an impossible lifecycle transition once was.
The runner runs in a process of its own (test/runner_child.py); a stop that hangs still ends
its process within its bound, with every thread's stack. The machine's shared memory a
stopped node's participant held (Fast DDS's segment) goes once its launcher has seen it end,
or, run on its own, as its process ends.

plant_sim's realtime loop runs on a thread of its own and publishes every clock period; a
SIGINT while it runs (the launcher stopping the graph at the end of the run) must end that
loop before the node's publishers go away, or the loop dies on a destroyed handle.
"""

from __future__ import annotations

from datetime import timedelta
import os
import re
import signal
import subprocess
import sys
import time

from helpers import can_mount, EXPERIMENT, PAPER, REPO, run, wait_until
from omp_control.config import write_parameters
from omp_nodes import wheel_servo
from omp_ros import topics
from omp_ros.processes import executable, node_env
from omp_ros.runner import STOP_LIMIT
import pytest
from rosgraph_msgs.msg import Clock
import runner_child

pytestmark = pytest.mark.nodes


@pytest.mark.parametrize('stop_after', [3, 40])  # /clock messages seen: at once, and later
def test_plant_sim_stopped_mid_realtime_run_ends_cleanly(
        start_node, probe, tmp_path, stop_after):
    overrides = tmp_path / 'realtime.yaml'
    write_parameters(
        overrides, {'run.mode': 'realtime', 'run.rate': 1.0, 'simulation.duration': 600.0})
    clock = probe.collect(Clock, topics.CLOCK, 10)
    proc = start_node('plant_sim', config=(PAPER, EXPERIMENT, overrides))
    wait_until(lambda: len(clock) >= stop_after, 30, f'{stop_after} clock messages')
    assert proc.stop() == 0
    log = proc.output()
    assert 'Traceback' not in log and 'InvalidHandle' not in log, log[-3000:]


@pytest.mark.parametrize('argv', [
    ['--ros-args', '-p', 'servo.joints:=[a, b]'],
    ['--ros-args', '-p', 'servo.kp:=-2.0'],
])
def test_a_node_run_in_a_process_gives_back_its_signal_handlers(argv):
    """What the process had on SIGINT and SIGTERM it has again: not left ignored for children."""
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    code, _, err = run(wheel_servo.main, argv)
    assert code == 2, err
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def child_process(mode: str, domain: int) -> dict:
    """Return subprocess's arguments of test/runner_child.py ``mode`` on ``domain``."""
    return {'args': [sys.executable, str(REPO / 'test' / 'runner_child.py'), mode],
            'text': True, 'cwd': REPO, 'env': {**node_env(domain), 'PYTHONPATH': str(REPO)}}


def child(mode: str, domain: int) -> subprocess.CompletedProcess:
    """Run test/runner_child.py ``mode`` on ``domain``: a node of the runner, its own process."""
    return subprocess.run(**child_process(mode, domain), capture_output=True, timeout=120)


def test_an_rcl_error_in_a_callback_is_a_fault_not_arguments_refused(domain):
    done = child('fault', domain)
    assert done.returncode == runner_child.EXIT_RAISED, done.stderr
    assert 'a callback failed: Transition is not registered' in done.stdout, done.stderr
    assert 'ros-args' not in done.stderr


def test_a_stop_that_hangs_ends_the_process_with_its_stack_and_status_1(domain):
    """Its stop never returning, the node's process still ends, saying where it hung."""
    proc = subprocess.Popen(**child_process('hung_stop', domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        assert proc.stdout.readline() == 'spinning\n'
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    assert f'Timeout ({timedelta(seconds=STOP_LIMIT)})!' in err, err
    assert 'in stop_safe' in err and 'in _stop' in err, err


def test_a_signal_that_comes_while_the_last_is_handled_still_stops_the_node(domain):
    """
    The stop's handler run again at each of its steps, as a burst of signals runs it, ends.

    A handler that took a lock (a threading.Event's set) waited for good on the one its
    interrupted run held: a node sent a burst of signals was left running.
    """
    done = child('signalled', domain)
    assert (done.returncode, done.stdout) == (0, 'handled\n'), done.stderr


def test_a_process_releases_the_shared_memory_segment_it_holds_the_lock_of(tmp_path):
    """Its segment goes; another's, the ports, and what only looks like a lock, stay."""
    import fcntl
    from omp_ros.processes import release_shared_memory
    ours = ['fastrtps_0123456789abcdef', 'fastrtps_0123456789abcdef_el']
    theirs = ['fastrtps_fedcba9876543210', 'fastrtps_fedcba9876543210_el',  # not held here
              'fastrtps_port7411', 'fastrtps_port7411_el', 'sem.fastrtps_port7411_mutex',
              'fastrtps_port7413', 'fastrtps_port7413_sl', 'sem.fastrtps_port7413_mutex',
              'fastrtps_0123_el', 'unrelated_el']
    for name in [*ours, *theirs]:
        (tmp_path / name).write_bytes(b'\0' * 64)
    held = [open(tmp_path / name, 'rb') for name in (  # noqa: SIM115  (held to the end)
        'fastrtps_0123456789abcdef_el', 'fastrtps_port7411_el', 'fastrtps_port7413_sl',
        'fastrtps_0123_el', 'unrelated_el')]
    try:
        for f in held:
            fcntl.flock(f, fcntl.LOCK_SH if f.name.endswith('_sl') else fcntl.LOCK_EX)
        removed = release_shared_memory(tmp_path)
    finally:
        for f in held:
            f.close()
    assert sorted(removed) == sorted(ours)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(theirs)


def test_the_launcher_removes_the_segments_of_processes_gone_since_it_began(tmp_path):
    """Those made since, unlocked and old enough, go; the rest, and every port, stay."""
    import fcntl
    from omp_ros.processes import remove_dead_segments, segments, SEGMENT_AGE
    old = time.time() - 10 * SEGMENT_AGE
    before = ['fastrtps_1111111111111111', 'fastrtps_1111111111111111_el']  # a dead one's too
    dead = ['fastrtps_2222222222222222', 'fastrtps_2222222222222222_el']
    alive = ['fastrtps_3333333333333333', 'fastrtps_3333333333333333_el']
    newborn = ['fastrtps_4444444444444444', 'fastrtps_4444444444444444_el']
    ports = ['fastrtps_port7411', 'fastrtps_port7411_el', 'sem.fastrtps_port7411_mutex']
    for name in before:
        (tmp_path / name).write_bytes(b'\0' * 64)
        os.utime(tmp_path / name, (old, old))
    taken = segments(tmp_path)
    assert taken == {'fastrtps_1111111111111111_el'}
    for name in [*dead, *alive, *ports]:
        (tmp_path / name).write_bytes(b'\0' * 64)
        os.utime(tmp_path / name, (old, old))
    for name in newborn:
        (tmp_path / name).write_bytes(b'\0' * 64)
    with open(tmp_path / alive[1], 'rb') as held:  # its process's lock, as Fast DDS holds it
        fcntl.flock(held, fcntl.LOCK_EX)
        removed = remove_dead_segments(taken, tmp_path)
    assert sorted(removed) == sorted(dead)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [*before, *alive, *newborn, *ports])


@pytest.mark.slow
@pytest.mark.skipif(not can_mount(), reason='needs root and unshare -m to mount a tmpfs')
def test_a_graph_run_leaves_no_participants_shared_memory_segment_behind(tmp_path):
    """A stopped node's process ends at once, yet its segment of shared memory goes with it."""
    script = ('mount -t tmpfs -o size=256m tmpfs /dev/shm || exit 99; '
              '"$PY" -m omp_cli.launch --config "$C1" --config "$C2" --mode lockstep '
              '--duration 1 --no-record >"$OUT/stdout" 2>"$OUT/stderr" || exit 98; '
              'ls /dev/shm >"$OUT/left"')
    env = {**os.environ, 'OUT': str(tmp_path), 'PY': sys.executable, 'C1': str(PAPER),
           'C2': str(EXPERIMENT), 'PYTHONPATH': str(REPO)}
    done = subprocess.run(['unshare', '-m', 'sh', '-c', script], env=env, cwd=REPO, timeout=240)
    assert done.returncode == 0, (tmp_path / 'stderr').read_text() if done.returncode == 98 \
        else 'the tmpfs could not be mounted'
    left = (tmp_path / 'left').read_text().split()
    # a participant's segment and its lock (fastrtps_<16 hex digits>[_el]): 8 before, 0 now
    assert [name for name in left if re.fullmatch(r'fastrtps_[0-9a-f]{16}(_el)?', name)] == []


@pytest.mark.skipif(not can_mount(), reason='needs root and unshare -m to mount a tmpfs')
def test_a_node_run_on_its_own_leaves_no_shared_memory_segment_behind(tmp_path, domain):
    """Run by ros2 run, no launcher frees what it held: its process frees its segment itself."""
    script = ('mount -t tmpfs -o size=64m tmpfs /dev/shm || exit 99; '
              '"$EXE" --ros-args -p wheel:=1 & node=$!; '
              'for _ in $(seq 600); do ls /dev/shm | grep -q "^fastrtps_[0-9a-f]*_el$" && break; '
              'sleep 0.1; done; ls /dev/shm >"$OUT/held"; '
              'kill -INT $node; wait $node; echo $? >"$OUT/status"; ls /dev/shm >"$OUT/left"')
    env = {**node_env(domain), 'OUT': str(tmp_path), 'EXE': executable('wheel_servo')}
    done = subprocess.run(['unshare', '-m', 'sh', '-c', script], env=env, cwd=tmp_path,
                          timeout=240)
    assert done.returncode == 0, 'the tmpfs could not be mounted'
    segment = re.compile(r'fastrtps_[0-9a-f]{16}(_el)?')
    held = [name for name in (tmp_path / 'held').read_text().split() if segment.fullmatch(name)]
    assert len(held) == 2, held  # its participant's segment and lock, while it ran
    assert (tmp_path / 'status').read_text().split() == ['0']
    assert [n for n in (tmp_path / 'left').read_text().split() if segment.fullmatch(n)] == []
