"""
A node stopped while it works ends cleanly: exit 0 and nothing alarming in its log.

An error of rcl raised in a callback while the node spins is a fault of the node, not its
arguments refused (exit 2, "ros-args: ..."), as an impossible lifecycle transition once was.
A stopped node goes with its entities: none is left alive to the executor as its process ends.
Both run the runner in a process of their own (test/runner_child.py).

plant_sim's realtime loop runs on a thread of its own and publishes every clock period; a
SIGINT while it runs (the launcher stopping the graph at the end of the run) must end that
loop before the node's publishers go away, or the loop dies on a destroyed handle.
"""

from __future__ import annotations

import signal
import subprocess
import sys

from helpers import EXPERIMENT, PAPER, REPO, run, wait_until
from omp_control.config import write_parameters
from omp_nodes import wheel_servo
from omp_ros import topics
from omp_ros.processes import node_env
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


def child(mode: str, domain: int) -> subprocess.CompletedProcess:
    """Run test/runner_child.py ``mode`` on ``domain``: a node of the runner, its own process."""
    return subprocess.run(
        [sys.executable, str(REPO / 'test' / 'runner_child.py'), mode], capture_output=True,
        text=True, cwd=REPO, env={**node_env(domain), 'PYTHONPATH': str(REPO)}, timeout=120)


def test_an_rcl_error_in_a_callback_is_a_fault_not_arguments_refused(domain):
    done = child('fault', domain)
    assert done.returncode == runner_child.EXIT_RAISED, done.stderr
    assert 'a callback failed: Transition is not registered' in done.stdout, done.stderr
    assert 'ros-args' not in done.stderr


def test_a_stopped_node_is_destroyed_with_its_entities_none_left_to_the_executor(domain):
    done = child('stop', domain)
    assert done.returncode == 0, done.stderr
    assert 'held: 0' in done.stdout.splitlines(), done.stdout + done.stderr
