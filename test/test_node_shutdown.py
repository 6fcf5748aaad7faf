"""
A node stopped while it works ends cleanly: exit 0 and nothing alarming in its log.

An error of rcl raised in a callback while the node spins is a fault of the node, not its
arguments refused (exit 2, "ros-args: ..."), as an impossible lifecycle transition once was.

plant_sim's realtime loop runs on a thread of its own and publishes every clock period; a
SIGINT while it runs (the launcher stopping the graph at the end of the run) must end that
loop before the node's publishers go away, or the loop dies on a destroyed handle.
"""

from __future__ import annotations

import signal

from helpers import EXPERIMENT, PAPER, run, wait_until
from omp_control.config import write_parameters
from omp_nodes import wheel_servo
from omp_ros import topics
from omp_ros.node import OmpNode
from omp_ros.runner import RCLError, run as run_node
import pytest
from rosgraph_msgs.msg import Clock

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


class FaultyNode(OmpNode):
    """A node whose timer raises what rcl raises, once it spins."""

    NAME = 'faulty'

    def __init__(self, **options):
        super().__init__(**options)
        self.steady_timer(0.01, self.fail)

    def fail(self) -> None:
        raise RCLError('Transition is not registered.')


def test_an_rcl_error_in_a_callback_is_a_fault_not_arguments_refused(
        domain, monkeypatch, capfd):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    with pytest.raises(RuntimeError, match='a callback failed: Transition is not registered'):
        run_node(FaultyNode, ['--ros-args'])
    assert 'ros-args' not in capfd.readouterr().err
