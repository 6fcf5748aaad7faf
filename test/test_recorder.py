"""
The recorder under signals: SIGINT and SIGTERM lose nothing.

SIGKILL loses at most ~1 s, and omp-bag-repair makes the bag whole again.
"""

import signal
import subprocess
import time

from helpers import wait_until
from omp_bag.reader import BagReader
from omp_cli.bag_repair import main as repair_main
from omp_ros import qos
from omp_ros.msgs import decode, joint_state, to_stamp
from omp_ros.processes import executable, node_env
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
import yaml

pytestmark = pytest.mark.nodes  # node processes over DDS

TOPIC = '/test/joints'
RATE = 100.0  # [Hz] published, with /clock advancing 1/RATE each message


def publish_for(probe, recorder, n: int):
    """Publish n messages on TOPIC and /clock, at RATE, once the recorder subscribed to both."""
    clock = probe.publisher(Clock, '/clock', 10)
    pub = probe.publisher(JointState, TOPIC, qos.RELIABLE)
    wait_until(
        lambda: pub.get_subscription_count() >= 1 and clock.get_subscription_count() >= 1, 20,
        'the recorder')
    start = time.monotonic()
    for k in range(n):
        t = 1_000_000_000 + round(k * 1e9 / RATE)
        clock.publish(Clock(clock=to_stamp(t)))
        pub.publish(joint_state(t, ['j'], position=[k]))
        time.sleep(max(0.0, start + (k + 1) / RATE - time.monotonic()))
    return 1_000_000_000 + round((n - 1) * 1e9 / RATE)


def positions(bag):
    return [decode(m).position[0] for m in BagReader(bag).messages([TOPIC])]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_sigint_or_sigterm_loses_nothing(start_node, probe, tmp_path, sig):
    bag = tmp_path / 'bag'
    proc = start_node('bag_recorder', '-p', f'bag.folder:={bag}')
    publish_for(probe, proc, 300)
    time.sleep(0.5)  # what was sent is delivered
    proc.proc.send_signal(sig)
    assert proc.proc.wait(timeout=10) == 0
    proc.stopped_by_us = True
    assert positions(bag) == [float(k) for k in range(300)]  # every message, once, in order
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']}
    assert counts[TOPIC] == 300
    reader = BagReader(bag)
    list(reader.messages())
    assert not reader.damaged  # the summary and footer were written


def test_sigkill_loses_at_most_a_second_and_the_bag_can_be_repaired(
        start_node, probe, tmp_path, domain):
    from rosbags.rosbag2 import Reader

    bag = tmp_path / 'bag'
    proc = start_node('bag_recorder', '-p', f'bag.folder:={bag}')
    last = publish_for(probe, proc, 400)  # 4 s
    proc.proc.send_signal(signal.SIGKILL)
    proc.proc.wait(timeout=10)
    proc.stopped_by_us = True
    assert not (bag / 'metadata.yaml').exists()
    reader = BagReader(bag)
    kept = list(reader.messages([TOPIC]))
    assert reader.damaged
    # a prefix, intact
    assert [decode(m).position[0] for m in kept] == [float(k) for k in range(len(kept))]
    assert kept and last - kept[-1].log_time <= 1_000_000_000  # at most the last second lost
    replay = subprocess.run([executable('omp-replay'), str(bag), '--rate', '0', '--delay', '0'],
                            env=node_env(domain), capture_output=True, text=True, timeout=60)
    assert replay.returncode == 0 and 'no summary or footer' in replay.stderr

    assert repair_main([str(bag)]) == 0
    assert (bag / 'metadata.yaml').is_file() and list(bag.glob('*.mcap.damaged'))
    repaired = BagReader(bag)
    assert [m.data for m in repaired.messages([TOPIC])] == [
        m.data for m in kept
    ] and not repaired.damaged
    with Reader(bag) as r:  # a reader the project did not write
        assert sum(1 for c, _, _ in r.messages() if c.topic == TOPIC) == len(kept)
    assert repair_main([str(bag)]) == 0  # a whole bag: nothing to do


def test_a_disk_too_full_stops_the_recording_cleanly(start_node, probe, tmp_path):
    """Below bag.min_free the bag is finalised and said so; the node runs on and exits 0."""
    from diagnostic_msgs.msg import DiagnosticArray
    from omp_ros import topics

    bag = tmp_path / 'bag'
    reports = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
    proc = start_node('bag_recorder', '-p', f'bag.folder:={bag}', '-p',
                      f'bag.min_free:={2**62}')  # more than any disk has
    publish_for(probe, proc, 150)
    wait_until(lambda: (bag / 'metadata.yaml').is_file(), 10, 'the bag finalised')
    wait_until(lambda: reports, 10, 'the diagnostic')
    assert 'recording stopped' in reports[0].status[0].message
    assert 'bag.min_free' in reports[0].status[0].message
    # a reader that comes after the stop hears it too: the same report, stamped at the stop
    late = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
    wait_until(lambda: late, 10, 'the diagnostic said again')
    assert late[0].header.stamp == reports[0].header.stamp
    assert late[0].status[0].message == reports[0].status[0].message
    kept = positions(bag)
    assert kept == [float(k) for k in range(len(kept))]  # what it has, intact and in order
    reader = BagReader(bag)
    list(reader.messages())
    assert not reader.damaged  # finalised: summary, footer, metadata.yaml agree
    publish_for(probe, proc, 50)  # after the stop: nothing more is written, nothing breaks
    assert proc.stop() == 0
    assert positions(bag) == kept
    assert 'recording stopped' in proc.output()


@pytest.mark.parametrize('compression', ['lz4'])  # zstd: the default, in every graph bag
def test_the_recorder_compresses_and_splits(start_node, probe, tmp_path, compression):
    bag = tmp_path / 'bag'
    proc = start_node('bag_recorder', '-p', f'bag.folder:={bag}', '-p',
                      f'bag.compression:={compression}', '-p', 'bag.max_duration:=1.0')
    publish_for(probe, proc, 300)  # 3 s of /clock
    time.sleep(0.5)
    assert proc.stop() == 0
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(meta['relative_file_paths']) >= 3
    assert positions(bag) == [float(k) for k in range(300)]
    assert f'({compression}); CPU' in proc.output()
