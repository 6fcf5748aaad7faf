"""
OmpNode: the base of every node of the graph.

What each node needs around its core object, written once: dropping a bad message (counted,
and logged with its reason at most every few seconds), timers on the steady wall clock (for
waits that must not stop with sim time), subscriptions decoded from their bytes (one per
wheel), the two hooks the
runner (omp_ros.runner) calls: ``runs_own_thread`` picks the executor, ``stop_safe`` runs on
a stop before the node is destroyed; the keywords of rclpy's Node (``cli_args``: a node of a
composed graph gets its own name and parameters so, beside the others in one process); and
the ``~/matched_links`` service (std_srvs/Trigger), whose message is a JSON list of
``[kind, topic, matched]``, one per publisher ('pub': the subscriptions DDS has matched to
it) and subscription ('sub': the publishers). An endpoint shows in the ROS graph before DDS
has matched it, and a best-effort message sent before the match is lost: a graph that looks
connected can still drop the first seconds of camera frames, so a supervisor compares these
counts with the graph (omp_ros.supervisor).

Clock jumps: on sim time, /clock going back (a bag replay restarted, a plant restarted) or
jumping ahead by more than CLOCK_TOLERANCE (and more than ``clock_step``, the largest step
the node's own timing makes) is noticed through rclpy's time-jump callback: counted in
``time_jumps``, logged, and handed to ``on_time_jump``, where a node resets what depends on
time (watchdogs, synchronisers, estimates). The first /clock (from 0, "not set") is no jump.
"""

from __future__ import annotations

import json
from typing import Callable

from omp_control.errors import BadMessage
from omp_control.parameters import check_known
from omp_ros.msgs import CLOCK_TOLERANCE, decode_joint_state, JointStateData
from omp_ros.type_support import defer_generator
from rclpy.clock import Clock, ClockType, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

DROP_LOG_PERIOD = 5.0  # [s] wall: at most one log line per this period about dropped messages
OWN_TOPICS = ('/rosout', '/parameter_events')  # every node's: not links of the graph


class OmpNode(Node):
    """A node of the graph; ``NAME`` is its default node name (and its executable's)."""

    NAME = ''
    #: True for a node with a thread of its own (the realtime plant): rclpy's events executor
    #: keeps the GIL while it waits, so such a node spins with the Python executor instead.
    runs_own_thread = False

    def __init__(self, **options):
        """``options``: rclpy Node's keywords (a composed graph's ``cli_args`` per node)."""
        defer_generator()  # its first message type support, without rosidl's generator
        super().__init__(self.NAME, **options)
        check_known(self._parameter_overrides)  # a misspelt name would be ignored
        self.dropped = 0  # messages refused since the start
        self.time_jumps = 0  # clock jumps noticed since the start
        self.clock_step = 0  # [ns] a step ahead up to this is the node's own timing, no jump
        self.create_service(Trigger, '~/matched_links', self.on_matched_links)
        self._clock_handle = self.get_clock().handle  # the node's clock for now_ns
        self._jump_handle = self.get_clock().create_jump_callback(JumpThreshold(
            min_forward=Duration(nanoseconds=round(CLOCK_TOLERANCE * 1e9)),
            min_backward=Duration(nanoseconds=-1), on_clock_change=False),
            post_callback=self._on_jump)

    def now_ns(self) -> int:
        """
        Return the node's clock's time now [ns]: ``get_clock().now().nanoseconds``.

        Read from the clock itself, without the Time object rclpy's now() builds: a quarter of
        its cost, and a composed graph's nodes read it some forty times a period.
        """
        with self._clock_handle:
            return self._clock_handle.get_now().nanoseconds

    def _on_jump(self, jump: TimeJump) -> None:
        after = self.now_ns()
        delta = jump.delta.nanoseconds
        before = after - delta
        if before <= 0 or 0 < delta <= self.clock_step:
            return  # the clock's first value, or a step of the node's own timing
        self.time_jumps += 1
        self.get_logger().warn(
            f'clock jumped {"back" if delta < 0 else "ahead"} {abs(delta) * 1e-9:.3f} s '
            f'({before * 1e-9:.3f} s -> {after * 1e-9:.3f} s; {self.time_jumps} so far): '
            'what depends on time starts over')
        self.on_time_jump(before, after)

    def on_time_jump(self, before: int, after: int) -> None:
        """Reset what depends on time after the clock jumped from ``before`` to ``after`` [ns]."""

    def matched_links(self) -> list[tuple[str, str, int]]:
        """Return (kind, topic, how many DDS has matched) for each publisher and subscription."""
        out = [('pub', p.topic_name, p.get_subscription_count()) for p in self.publishers]
        out += [('sub', s.topic_name, s.get_publisher_count()) for s in self.subscriptions]
        return [link for link in out if link[1] not in OWN_TOPICS]

    def on_matched_links(self, request, response):
        response.success, response.message = True, json.dumps(self.matched_links())
        return response

    def drop(self, what: str, err: BadMessage) -> None:
        """Count a refused message and log why (throttled)."""
        self.dropped += 1
        self.get_logger().warn(f'dropped {what} ({self.dropped} so far): {err}',
                               throttle_duration_sec=DROP_LOG_PERIOD)

    def steady_timer(self, period: float, callback: Callable[[], None]):
        """Create a timer every ``period`` [s] of wall time, whatever the node's clock does."""
        return self.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def subscribe_decoded(self, msg_type, topic: str, decode: Callable[[bytes], object],
                          callback: Callable[[object], None], qos, what: str):
        """
        Subscribe to ``topic`` in serialized form; ``callback`` gets ``decode`` of the bytes.

        The decoders of omp_ros.msgs (decode_joint_state, decode_imu, ...) give the fields a
        node reads at a fifth to a third of rclpy's deserialisation to a message object;
        bytes that do not decode are dropped as ``what``.
        """
        def on_data(data: bytes) -> None:
            try:
                msg = decode(data)
            except BadMessage as err:
                return self.drop(what, err)
            callback(msg)

        return self.create_subscription(msg_type, topic, on_data, qos, raw=True)

    def subscribe_wheels(self, topic_of: Callable[[int], str],
                         callback: Callable[[int, JointStateData], None], qos, what: str) -> None:
        """Subscribe to each wheel i = 1, 2, 3's ``topic_of(i)``: ``callback(i, msg)``."""
        for i in (1, 2, 3):
            self.subscribe_decoded(JointState, topic_of(i), decode_joint_state,
                                   lambda msg, i=i: callback(i, msg), qos, what)

    def stop_safe(self) -> None:
        """Act on a stop while the node can still publish (by default, nothing)."""
