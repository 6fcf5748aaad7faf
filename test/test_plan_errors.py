"""
A run that follows a path from /plan is measured against the path it follows.

The lockstep graph follows the paper's circle; at 5 s a planner publishes a circle 2 cm over
and 2 cm larger on /plan, which the master takes. The run's errors (its summary, trajectory.csv
and figures) are against the reference the master followed, blended onto the new path from the
time it took it, and the column ``path_index`` says which path each row follows. The graph
runs composed (its nodes in one process: test_composed.py checks it equals the graph of a
process a node).
"""

from __future__ import annotations

import csv
import json
import math

from geometry_msgs.msg import PoseStamped
from helpers import PAPER
from nav_msgs.msg import Path as PathMsg
import numpy as np
from omp_bag.reader import BagReader
from omp_cli import launch
from omp_control.config import load_config
from omp_ros import qos, topics
from omp_ros.recorded import followed_paths
import pytest

pytestmark = pytest.mark.nodes
PLAN_AT = 5.0  # [s] of sim time
TH = np.linspace(0.0, 2.0 * math.pi, 61)
SHIFTED = np.column_stack([0.02 + 0.32 * np.cos(TH), 0.32 * np.sin(TH)])  # [m]


def path_message(points) -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = topics.ODOM_FRAME
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = topics.ODOM_FRAME
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        msg.poses.append(pose)
    return msg


class Planned(launch.GraphRun):
    """The graph run, a planner's path published on /plan once PLAN_AT s have run."""

    def run_to_end(self, wall_timeout, progress=None):
        # latched, so that the recorder, which subscribes once it sees the topic, has it too
        publisher = self.node.create_publisher(PathMsg, topics.PLAN, qos.LATCHED)
        self.spin_until(lambda: publisher.get_subscription_count() >= 2, 60.0, None)
        self.spin_until(lambda: self.sim_time >= PLAN_AT, 60.0, None)
        publisher.publish(path_message(SHIFTED))
        super().run_to_end(wall_timeout, progress)


def test_errors_are_measured_against_the_path_the_master_follows(tmp_path, monkeypatch):
    monkeypatch.setattr(launch, 'GraphRun', Planned)
    out = tmp_path / 'run'
    short = tmp_path / 'run.yaml'
    short.write_text('/**:\n  ros__parameters:\n    controller: {period: 0.075}\n')
    assert launch.main(['--config', str(PAPER), '--config', str(short), '--duration', '25',
                        '--record', str(out), '--composed']) == 0
    cfg = load_config([PAPER, short])
    [(taken_at, path)] = followed_paths(
        BagReader(out / 'bag').messages([topics.PLAN, topics.DIAGNOSTICS]), cfg)
    assert PLAN_AT <= taken_at < PLAN_AT + 1.0 and path.closed
    assert path.length == pytest.approx(2 * math.pi * 0.32, rel=1e-3)
    with open(out / 'trajectory.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r['t']) for r in rows])
    index = np.array([float(r['path_index']) for r in rows])
    # one switch, from the configured path to the plan, at the row of the time it was taken
    # (the CSV's t has 10 digits: a row at taken_at may read a hair below it)
    first = int(np.argmax(index == 1.0))
    assert first > 0 and np.all(index[:first] == 0.0) and np.all(index[first:] == 1.0)
    assert t[first - 1] < taken_at <= t[first] + 1e-9 * max(1.0, t[first])
    e = np.array([[float(r['e_x']), float(r['e_y'])] for r in rows])
    late = t >= 20.0  # on the new circle: 2 cm off the configured one, within 1 mm of its own
    assert np.abs(e[late]).max() < 1e-3
    assert (out / 'path.png').is_file()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['failed'] is None
    assert max(summary['max_abs_error_after_convergence'][k] for k in ('x_m', 'y_m')) < 1e-3
