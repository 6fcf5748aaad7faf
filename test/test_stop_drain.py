"""
A node's stop takes what came before it, and no more: omp_ros.runner's drain.

A stopping node takes the messages waiting for it (a servo's last 0 V, for a recorder still
running), but not what others go on sending meanwhile: a node stopping while another process
publishes every millisecond ends after at most as many callbacks as its queues hold. Nor do
its timers keep it busy: the realtime master's 2 ms deadline check (a timer of wall time) used
to hold every stop of it for the whole DRAIN_LIMIT; the timers wait while it drains and go on
after. Counted in callbacks, never timed: the quiet a drain waits for is made QUIET here, so
that a callback slowed by a loaded machine is not taken for it.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time

from helpers import EXPERIMENT, in_process, PAPER, wait_until
from omp_nodes.backstepping_master import MasterNode
from omp_ros import runner
from omp_ros.processes import node_env
from omp_ros.runner import _drain, _queued_at_most, DRAIN_LIMIT
import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int32
from std_srvs.srv import Trigger

pytestmark = pytest.mark.nodes  # rclpy nodes on a private domain

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
FAST = 0.001  # [s] wall: the other process's publishing period
QUIET = 0.2  # [s] wall: the drain's DRAIN in these tests
#: another process publishing an Int32 on /fast every FAST, counting up, until it is ended
PUBLISHER = f"""
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int32
rclpy.init()
node = Node('fast_publisher', start_parameter_services=False)
pub = node.create_publisher(Int32, 'fast', QoSProfile(depth=10,
                            reliability=ReliabilityPolicy.RELIABLE))
count = iter(range(10**9))
node.create_timer({FAST}, lambda: pub.publish(Int32(data=next(count))))
rclpy.spin(node)
"""
EXECUTORS = {'events': EventsExecutor, 'single-threaded': SingleThreadedExecutor}


@pytest.fixture
def context(domain):
    rclpy.init(domain_id=domain)
    yield
    rclpy.try_shutdown()


@pytest.fixture(autouse=True)
def quiet(monkeypatch):
    monkeypatch.setattr(runner, 'DRAIN', QUIET)


def spin_until(executor, done, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


@pytest.mark.parametrize('kind', EXECUTORS)
def test_a_node_stopping_while_another_publishes_fast_takes_what_came_before_and_ends(
        context, domain, kind):
    """What waited is all taken; of what came meanwhile, no more than the queues hold."""
    node = Node('stopping', start_parameter_services=False)
    fast, last = [], []
    node.create_subscription(Int32, 'fast', lambda m: fast.append(m.data), RELIABLE)
    node.create_subscription(Int32, 'last', lambda m: last.append(m.data), RELIABLE)
    word = Node('last_word', start_parameter_services=False)
    say = word.create_publisher(Int32, 'last', RELIABLE)
    executor = EXECUTORS[kind]()
    executor.add_node(node)
    other = subprocess.Popen([sys.executable, '-c', PUBLISHER], env=node_env(domain))
    try:
        spin_until(executor, lambda: len(fast) >= 50, 60, 'the fast publisher')
        spin_until(executor, lambda: say.get_subscription_count() >= 1, 20, 'the match')
        for i in range(5):  # the last words: in the node's queue before its stop
            say.publish(Int32(data=i))
        assert say.wait_for_all_acked(Duration(seconds=10))
        before = len(fast)
        taken = _drain(executor, [node])
        during = len(fast) - before
        assert last == [0, 1, 2, 3, 4]
        queued = _queued_at_most([node])
        assert queued == 20 + len(list(node.services))  # two queues of depth 10, its services
        assert taken == during + len(last) <= queued
        assert other.poll() is None  # it went on publishing all along
    finally:
        other.terminate()
        other.wait()
        executor.shutdown()
        node.destroy_node()
        word.destroy_node()


@pytest.mark.parametrize('kind', EXECUTORS)
def test_a_fast_wall_timer_does_not_hold_the_stop_and_ticks_again_after(context, kind):
    """A 2 ms timer of wall time runs no tick while the node drains, and goes on after."""
    node = Node('ticking', start_parameter_services=False)
    ticks = []
    node.create_timer(0.002, lambda: ticks.append(time.monotonic()),
                      clock=Clock(clock_type=ClockType.STEADY_TIME))
    executor = EXECUTORS[kind]()
    executor.add_node(node)
    try:
        spin_until(executor, lambda: len(ticks) >= 10, 20, 'ticks')
        before = len(ticks)
        start = time.monotonic()
        assert _drain(executor, [node]) == 0
        assert len(ticks) == before
        assert time.monotonic() - start < 3 * DRAIN_LIMIT  # generous: the old drain took all
        spin_until(executor, lambda: len(ticks) >= before + 10, 20, 'ticks after the drain')
    finally:
        executor.shutdown()
        node.destroy_node()


def test_the_realtime_masters_stop_runs_none_of_its_timers(tmp_path, domain):
    """Its deadline check every 2 ms of wall time used to keep its stop for DRAIN_LIMIT."""
    with in_process(MasterNode, tmp_path, domain, {'run.mode': 'realtime'},
                    (PAPER, EXPERIMENT)) as (node, _):
        ticked = []
        for timer in node.timers:
            timer.callback = lambda callback=timer.callback: (ticked.append(1), callback())
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            wait_until(lambda: (executor.spin_once(timeout_sec=0.01), len(ticked) >= 10)[1], 20,
                       "the master's timers")
            ticked.clear()
            assert _drain(executor, [node]) == 0
            assert not ticked
        finally:
            executor.shutdown()


@pytest.mark.parametrize('depths, services, clients, expected', [
    ((10,), 0, 0, 10),
    ((5, 10, 1), 2, 1, 19),
    ((), 1, 0, 1),
    ((10, None), 0, 0, math.inf),  # None: keep all
])
def test_the_queues_bound_what_can_wait(context, depths, services, clients, expected):
    node = Node('queues', start_parameter_services=False)
    own = len(list(node.services))  # rclpy's own: ~/get_type_description
    try:
        for i, depth in enumerate(depths):
            profile = (QoSProfile(history=HistoryPolicy.KEEP_ALL) if depth is None
                       else QoSProfile(depth=depth))
            node.create_subscription(Int32, f'topic_{i}', lambda m: None, profile)
        for i in range(services):
            node.create_service(Trigger, f'service_{i}', lambda request, response: response)
        for i in range(clients):
            node.create_client(Trigger, f'other_{i}')
        assert _queued_at_most([node]) == expected + own
    finally:
        node.destroy_node()
