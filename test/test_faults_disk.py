"""
The disk fills: a graph run recorded onto a tmpfs of 4 MiB (a mount namespace of its own).

The recorder stops at bag.min_free with the bag finalised and whole up to the stop; the graph
runs on to the end, the master commanding the platform throughout (it is never left to
itself); the run says where the bag ends and why, and exits 1.
"""

import errno
import json
import os
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticStatus
from helpers import can_mount, EXPERIMENT, in_process, PAPER, REPO
from nav_msgs.msg import Odometry
from omp_bag.reader import BagReader
from omp_control.config import write_parameters
from omp_nodes.bag_recorder import BagRecorderNode
from omp_ros import topics
from omp_ros.msgs import stamp_ns
import pytest
from rclpy.clock import ClockType
from rclpy.serialization import deserialize_message
from rclpy.time import Time

DISK = '4m'  # the tmpfs's size
MIN_FREE = 2 * 2**20  # [B] bag.min_free: half of it
DURATION = 10.0  # [s] of sim time: some 3 MiB of bag, more than the disk takes


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.skipif(not can_mount(), reason='needs root and unshare -m to mount a tmpfs')
def test_a_full_disk_ends_the_bag_finalised_and_the_graph_runs_on(tmp_path):
    full = tmp_path / 'min_free.yaml'
    write_parameters(full, {'bag.min_free': MIN_FREE})
    disk, out = tmp_path / 'disk', tmp_path / 'out'
    disk.mkdir()
    out.mkdir()
    script = (
        'mount -t tmpfs -o size=$DISK tmpfs "$MNT" || exit 99; '
        '"$PY" -m omp_cli.launch --config "$C1" --config "$C2" --config "$C3" '
        '--duration "$T" --record "$MNT/run" >"$OUT/stdout" 2>"$OUT/stderr"; echo $? >"$OUT/rc"; '
        'df -B1 --output=avail "$MNT" | tail -1 >"$OUT/free"; '
        '"$PY" -m omp_cli.bag_info "$MNT/run/bag" >"$OUT/info" 2>&1; '
        'cp -r "$MNT/run" "$OUT/run"')
    env = {**os.environ, 'DISK': DISK, 'MNT': str(disk), 'OUT': str(out), 'PY': sys.executable,
           'C1': str(PAPER), 'C2': str(EXPERIMENT), 'C3': str(full), 'T': str(DURATION),
           'PYTHONPATH': str(REPO)}
    done = subprocess.run(['unshare', '-m', 'sh', '-c', script], env=env, cwd=REPO, timeout=240)
    assert done.returncode == 0, 'the tmpfs could not be mounted'
    stderr = (out / 'stderr').read_text()
    assert (out / 'rc').read_text().strip() == '1', stderr
    summary = json.loads((out / 'run' / 'summary.json').read_text())
    at, reason = summary['recording_stopped']['at_s'], summary['recording_stopped']['reason']
    assert 0.0 < at < DURATION and 'bag.min_free' in reason and 'finalised' in reason
    assert f'omp-launch: error: the bag ends at {at:.3f} s of the run' in stderr
    assert summary['failed'].startswith('the bag ends at')
    # the graph ran on to the end, no node failed (silences under a loaded machine may come)
    assert 'graph run: 10 s of sim time' in (out / 'stdout').read_text()
    assert 'exited with status' not in stderr
    assert int((out / 'free').read_text()) > 0  # the run's own files had room
    info = (out / 'info').read_text()
    assert 'Damaged' not in info and 'Topic: /ground_truth/odom' in info
    reader = BagReader(out / 'run' / 'bag')
    sent = {}  # stamp [ns]: the bytes of each time it was recorded
    for m in reader.messages():
        if m.topic == '/ground_truth/odom':
            stamp = stamp_ns(deserialize_message(m.data, Odometry).header.stamp)
            sent.setdefault(stamp, []).append(bytes(m.data))
    assert not reader.damaged  # finalised: summary, footer and metadata.yaml agree
    period = round(0.075 * 1e9)
    start = round(1.0 * 1e9)  # run.clock_start
    # every period from t = 0 to the stop; a frame the lockstep plant sent again (its voltages
    # late under load) is recorded again, the same bytes
    truth = sorted(sent)
    assert truth == [start + k * period for k in range(len(truth))]
    assert all(len(set(copies)) == 1 for copies in sent.values())
    assert abs((truth[-1] - start) * 1e-9 - at) < 1.0


def test_the_recorder_stops_on_a_write_the_disk_refuses(tmp_path, domain):
    """ENOSPC before a flush saw it coming: the bag is finalised and said so, nothing raised."""
    with in_process(BagRecorderNode, tmp_path, domain, {'bag.folder': str(tmp_path / 'bag')}) \
            as (node, out):
        node.bag.add_topic('/t', 'std_msgs/msg/Empty', [])

        def refuse(*args):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        node.bag.write = refuse
        node.get_clock().set_ros_time_override(
            Time(nanoseconds=2 * 10**9, clock_type=ClockType.ROS_TIME))
        node.on_message('/t', b'\x00\x01\x00\x00')
        assert node.stopped == 'cannot write: No space left on device'
        (report,) = out[topics.DIAGNOSTICS]
        assert report.status[0].level == DiagnosticStatus.WARN
        assert report.status[0].name == topics.BAG_STATUS
        assert report.status[0].message.startswith('recording stopped')
        assert (tmp_path / 'bag' / 'metadata.yaml').is_file()
        node.on_message('/t', b'\x00\x01\x00\x00')  # after the stop: nothing more
        assert len(out[topics.DIAGNOSTICS]) == 1
