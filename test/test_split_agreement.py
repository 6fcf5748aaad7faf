"""
The sides of a graph across machines agree on the run, or the second refuses.

Two omp-launch processes split the graph on this machine (the same --domain, discovery on
localhost). The side without plant_sim asks plant_sim's parameter service for the run's
duration, period, mode, rate and clock start: a --duration given to one side only is refused
there in one line (exit 2), instead of a side waiting for a clock that never comes. It asks
before its master is active, so before the plant can run: a base station whose start is slow
after that (held here, test/held_launch.py) refuses all the same.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys

from helpers import EXPERIMENT, PAPER, REPO
from omp_ros.processes import reserve_domain_id
import pytest

pytestmark = pytest.mark.nodes
PLATFORM = 'plant_sim,wheel_servo_1,wheel_servo_2,wheel_servo_3'
BASE = 'line_detector,compass,backstepping_master,bag_recorder'
HELD = Path(__file__).with_name('held_launch.py')


def test_a_duration_given_to_one_side_only_is_refused_by_the_other(tmp_path):
    domain, lock = reserve_domain_id()
    common = ['--config', str(PAPER), '--config', str(EXPERIMENT), '--domain', str(domain)]
    platform = subprocess.Popen(
        [sys.executable, '-m', 'omp_cli.launch', *common, '--nodes', PLATFORM, '--duration', '3',
         '--no-record'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        base = subprocess.run(
            [sys.executable, str(HELD), 'start', *common, '--nodes', BASE, '--duration', '5',
             '--record', str(tmp_path / 'run')], capture_output=True, text=True, timeout=240,
            env={**os.environ, 'PYTHONPATH': str(REPO)}, cwd=REPO)
    finally:  # the platform's side stopped as Ctrl-C stops it: its nodes with it
        platform.send_signal(signal.SIGINT)
        try:
            platform.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            platform.kill()
            platform.communicate()
        lock.close()
    lines = base.stderr.splitlines()
    assert base.returncode == 2, base.stdout + base.stderr
    assert lines == ['omp-launch: error: simulation.duration: 5.0 here, 3.0 where plant_sim '
                     'runs: every side of the graph must run the same'], lines
    assert not (tmp_path / 'run').exists()
