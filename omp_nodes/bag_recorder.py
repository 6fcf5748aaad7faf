"""
bag_recorder: records every topic of the graph into a rosbag2-compatible MCAP bag.

Every ``bag.discovery_period`` it looks for new topics (all but /rosout and
/parameter_events), subscribes to each in raw (serialized) form with a QoS the publishers
can all serve (reliable and transient local only where every publisher offers them, as
rosbag2 does) and writes each message with log_time = receive time on the node's clock
(sim time with use_sim_time; what comes before the first /clock is written at its time)
and publish_time equal to it: rclpy's events executor, which the nodes spin with for speed,
does not pass the message info that holds the send time (as in rosbag2 before Jazzy). The bag is
flushed every ``bag.flush_period`` seconds of wall time and of recorded time (in lockstep
the graph runs some 15 times faster than the wall clock), so a killed recorder loses at most
that much of either; on SIGINT or SIGTERM it is finalised (summary, footer, metadata.yaml).

Parameter ``bag.folder`` (required, no default) is the bag folder to create.
"""

from __future__ import annotations

from omp_bag.writer import BagWriter, INFINITE
from omp_control.parameters import BAG
from omp_ros.declare import declare
from omp_ros.msgs import message_class
from omp_ros.node import OmpNode
from omp_ros.runner import run
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

IGNORED = {'/rosout', '/parameter_events'}


def _duration(d) -> dict:
    ns = d.nanoseconds
    return (
        dict(INFINITE)
        if ns >= 9223372036854775807 or ns < 0
        else {'sec': ns // 10**9, 'nsec': ns % 10**9}
    )


def offered_profile(qos: QoSProfile) -> dict:
    """Return a publisher's QoS as rosbag2 writes it into offered_qos_profiles."""
    return {
        'history': qos.history.name.lower(), 'depth': qos.depth,
        'reliability': qos.reliability.name.lower(), 'durability': qos.durability.name.lower(),
        'deadline': _duration(qos.deadline), 'lifespan': _duration(qos.lifespan),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions}


def request_for(offers: list[QoSProfile]) -> QoSProfile:
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class BagRecorderNode(OmpNode):
    NAME = 'bag_recorder'

    def __init__(self):
        super().__init__()
        p = declare(self, BAG)
        self.bag = BagWriter(p['bag.folder'], chunk_size=p['bag.chunk_size'])
        self.early = []  # messages received before the clock started
        self.flush_ns = round(p['bag.flush_period'] * 1e9)  # [ns] of recorded time between flushes
        self.flushed_at = 0  # log time of the last flush
        self.steady_timer(p['bag.discovery_period'], self.discover)
        self.steady_timer(p['bag.flush_period'], self.bag.flush)
        self.discover()
        self.get_logger().info(f'recording into {self.bag.folder}')

    def discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in IGNORED or name in self.bag.topics or len(types) != 1:
                continue
            offers = [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
            if not offers:
                continue  # subscribe once a publisher tells us its QoS
            type_name = types[0]
            self.bag.add_topic(name, type_name, [offered_profile(q) for q in offers])
            self.create_subscription(message_class(type_name), name,
                                     lambda data, name=name: self.on_message(name, data),
                                     request_for(offers), raw=True)

    def on_message(self, topic: str, data: bytes) -> None:
        now = self.get_clock().now().nanoseconds
        if now == 0:  # sim time not started yet: keep it until the first /clock
            self.early.append((topic, data))
            return
        for early_topic, early_data in self.early:
            self.bag.write(early_topic, early_data, now)
        self.early.clear()
        self.bag.write(topic, data, now)
        if now - self.flushed_at >= self.flush_ns:
            self.bag.flush()
            self.flushed_at = now

    def destroy_node(self) -> None:
        now = max(self.get_clock().now().nanoseconds, 1)
        for topic, data in self.early:
            self.bag.write(topic, data, now)
        self.bag.close()
        super().destroy_node()


def main(args=None):
    return run(BagRecorderNode, args)
