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

Parameter ``bag.folder`` (required, no default) is the bag folder to create;
``bag.compression`` compresses the MCAP chunks (lz4, zstd) and ``bag.max_size`` [B] and
``bag.max_duration`` [s] split the bag into files as rosbag2 does (omp_bag.writer). At each
flush it looks at the disk: with less than ``bag.min_free`` [B] free it finalises the bag,
says so in its log and on /diagnostics (the same report, stamped at the stop, again every
``bag.flush_period`` of wall time, so that a reader that comes later hears it too), and
records nothing more (it keeps running, so that the run goes on); a write the disk refuses
(ENOSPC before a flush saw it coming) stops it the same way. bag.min_free is the room the
bag's summary and the run's own files still need. On shutdown it logs what it wrote and the
CPU time it took. A clock that jumps (omp_ros.node) is logged; messages keep their receive
times on the new clock, so a bag of a replay restarted holds log times that go back, as
rosbag2's would.
"""

from __future__ import annotations

from functools import partial
import shutil
import time

from diagnostic_msgs.msg import DiagnosticArray
from omp_bag.writer import BagWriter, INFINITE, split_size_problem
from omp_control.errors import ConfigError
from omp_control.parameters import read_by, RECORDER_NODE
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import diagnostic, message_class
from omp_ros.node import OmpNode
from omp_ros.runner import run
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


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
    NAME = RECORDER_NODE

    def __init__(self, **options):
        super().__init__(**options)
        p = declare(self, read_by(RECORDER_NODE))
        problem = split_size_problem(p['bag.max_size'], p['bag.chunk_size'])
        if problem:
            raise ConfigError('bag.max_size', f'{problem}, got {p["bag.max_size"]}')
        self.bag = BagWriter(
            p['bag.folder'], chunk_size=p['bag.chunk_size'], compression=p['bag.compression'],
            max_bytes=p['bag.max_size'], max_duration=round(p['bag.max_duration'] * 1e9))
        self.min_free = p['bag.min_free']  # [B]
        self.stopped = ''  # why it stopped recording ('' = recording)
        self.stop_report = None  # its DiagnosticArray saying so, once stopped
        self.cpu0 = time.process_time()
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.early = []  # messages received before the clock started
        self.flush_ns = round(p['bag.flush_period'] * 1e9)  # [ns] of recorded time between flushes
        self.flushed_at = 0  # log time of the last flush
        self.steady_timer(p['bag.discovery_period'], self.discover)
        self.steady_timer(p['bag.flush_period'], self.flush)
        self.discover()
        self.get_logger().info(f'recording into {self.bag.folder}')

    def discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in topics.UNRECORDED or name in self.bag.topics or len(types) != 1:
                continue
            offers = [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
            if not offers:
                continue  # subscribe once a publisher tells us its QoS
            type_name = types[0]
            self.bag.add_topic(name, type_name, [offered_profile(q) for q in offers])
            self.create_subscription(message_class(type_name), name,
                                     partial(self.on_message, name), request_for(offers),
                                     raw=True)

    def flush(self) -> None:
        """Push the chunk in progress to the disk, and stop if the disk is nearly full."""
        if self.stopped:
            self.pub_diag.publish(self.stop_report)  # said again, for readers come since
            return
        try:
            self.bag.flush()
        except OSError as err:
            return self.stop(f'cannot write: {err.strerror or err}')
        free = shutil.disk_usage(self.bag.folder).free
        if free < self.min_free:
            self.stop(f'{free / 2**20:.0f} MiB left on the disk, less than bag.min_free '
                      f'({self.min_free / 2**20:.0f} MiB)')

    def stop(self, reason: str) -> None:
        """Finalise the bag and record nothing more, saying why."""
        self.stopped = reason
        try:
            self.bag.close()
            message = f'recording stopped, {self.bag.folder} finalised: {reason}'
        except OSError as err:  # no room for the summary: omp-bag-repair reads it to the damage
            message = (f'recording stopped, {self.bag.folder} not finalised '
                       f'({err.strerror or err}): {reason}')
        self.get_logger().error(message)
        self.stop_report = diagnostic(
            max(self.get_clock().now().nanoseconds, 1), topics.BAG_STATUS, False, message)
        self.pub_diag.publish(self.stop_report)

    def on_time_jump(self, before: int, after: int) -> None:
        """Count the recorded time to the next flush from the new time (log times go on)."""
        self.flushed_at = after

    def on_message(self, topic: str, data: bytes) -> None:
        if self.stopped:
            return
        now = self.now_ns()
        if now == 0:  # sim time not started yet: keep it until the first /clock
            self.early.append((topic, data))
            return
        try:
            if self.early:
                for early_topic, early_data in self.early:
                    self.bag.write(early_topic, early_data, now)
                self.early.clear()
            self.bag.write(topic, data, now)
        except OSError as err:  # the disk filled before a flush saw it
            return self.stop(f'cannot write: {err.strerror or err}')
        if now - self.flushed_at >= self.flush_ns:
            self.flush()
            self.flushed_at = now

    def destroy_node(self) -> None:
        if not self.stopped:
            now = max(self.get_clock().now().nanoseconds, 1)
            for topic, data in self.early:
                self.bag.write(topic, data, now)
            self.bag.close()
        files = self.bag.files
        self.get_logger().info(
            f'wrote {sum(f.count for f in files)} messages into {len(files)} file(s), '
            f'{sum((self.bag.folder / f.path).stat().st_size for f in files)} B '
            f'({self.bag.compression}); CPU {time.process_time() - self.cpu0:.3f} s')
        super().destroy_node()


def main(args=None):
    return run(BagRecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
