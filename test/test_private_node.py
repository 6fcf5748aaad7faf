"""A private node's spin: what came while it gathered is all taken at once."""

import copy
import time

from omp_ros import qos
from omp_ros.msgs import joint_state, serialized_stamp_ns, stamp_ns
from omp_ros.private import PrivateNode
import pytest
from rclpy.duration import Duration
from sensor_msgs.msg import JointState

DEPTH = 20  # [messages] the reader's queue: more than sent to each topic


@pytest.fixture
def pair(domain):
    """Yield a writer and a reader, each a PrivateNode on the test's domain, neither spun."""
    writer, reader = PrivateNode('test_writer', domain), PrivateNode('test_reader', domain)
    yield writer, reader
    reader.close()
    writer.close()


def matched(writer, reader, topics) -> tuple[list, dict]:
    """Return publishers of ``topics`` and what the reader takes of them (their stamps)."""
    got = {topic: [] for topic in topics}
    pubs = []
    for i, topic in enumerate(topics):
        profile = copy.copy(qos.RELIABLE)
        profile.depth = DEPTH
        if i % 2:
            reader.node.create_subscription(
                JointState, topic, lambda data, t=topic: got[t].append(serialized_stamp_ns(data)),
                profile, raw=True)
        else:
            reader.node.create_subscription(
                JointState, topic, lambda msg, t=topic: got[t].append(stamp_ns(msg.header.stamp)),
                profile)
        pubs.append(writer.node.create_publisher(JointState, topic, profile))
    deadline = time.monotonic() + 20.0
    while any(p.get_subscription_count() < 1 for p in pubs) or any(
            s.get_publisher_count() < 1 for s in reader.node.subscriptions):
        assert time.monotonic() < deadline, 'not matched'
        time.sleep(0.01)
    return pubs, got


@pytest.mark.parametrize('per_topic', [1, 2, 7])
def test_take_ready_takes_every_message_queued_on_every_topic(pair, per_topic):
    """Several messages on each of several topics: one take_ready takes them all, in order."""
    writer, reader = pair
    topics = [f'/take_ready_{i}' for i in range(3)]
    pubs, got = matched(writer, reader, topics)
    for k in range(per_topic):
        for pub in pubs:
            pub.publish(joint_state(k * 75_000_000, ('wheel_1',), effort=(float(k),)))
    for pub in pubs:  # acknowledged: in the reader's queues, none taken yet
        assert pub.wait_for_all_acked(Duration(seconds=20))
    assert not any(got.values())
    reader.take_ready()
    assert got == {t: [k * 75_000_000 for k in range(per_topic)] for t in topics}


def test_take_ready_without_messages_returns_at_once(pair):
    _, reader = pair
    t0 = time.monotonic()
    reader.take_ready()
    assert time.monotonic() - t0 < 1.0  # no wait of its own (a wait set of timeout 0)


def test_spin_until_gathers_between_takes(pair):
    """With ``gather``, spin_until calls it in place of each wait and takes what came."""
    writer, reader = pair
    pubs, got = matched(writer, reader, ['/gathered'])
    gathered = []

    def gather():
        gathered.append(time.monotonic())
        if len(gathered) == 3:  # messages arrive while it gathers
            for k in range(5):
                pubs[0].publish(joint_state(k, ('wheel_1',), effort=(0.0,)))
        time.sleep(0.02)

    assert reader.spin_until(lambda: len(got['/gathered']) == 5, 20.0, gather=gather)
    assert got['/gathered'] == list(range(5))
    assert len(gathered) >= 3


def test_take_ready_ends_while_a_stream_goes_on(pair):
    """A callback that feeds its own topic: take_ready returns, and spin_until by its timeout."""
    _, reader = pair
    profile = copy.copy(qos.RELIABLE)
    profile.depth = DEPTH
    pub = reader.node.create_publisher(JointState, '/fed', profile)
    runs = []
    ENOUGH = 100_000  # [callbacks] where the stream stops by itself: far past any bound

    def feed(msg):
        runs.append(None)
        if len(runs) < ENOUGH:
            pub.publish(msg)

    reader.node.create_subscription(JointState, '/fed', feed, profile)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() < 1:
        assert time.monotonic() < deadline, 'not matched'
        time.sleep(0.01)
    pub.publish(joint_state(0, ('wheel_1',), effort=(0.0,)))
    assert pub.wait_for_all_acked(Duration(seconds=20))
    reader.take_ready()
    assert 0 < len(runs) < ENOUGH
    assert not reader.spin_until(lambda: False, 0.3, gather=lambda: None)
    assert len(runs) < ENOUGH
