"""
A parameter the table does not have, under one of the project's sections, is refused.

By a node alone (``-p``, or a parameters file: rclpy ignores a name nothing declares) in one
line naming it, exit 2, as omp-launch refuses it in a ``--config`` file; ROS's own names
(use_sim_time, qos_overrides.*) and names outside the sections pass, and a name of the table
that another node reads passes too (a file is shared by the graph's nodes).
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

from helpers import EXPERIMENT, PAPER, REPO, run
from omp_cli import launch
from omp_control.errors import ConfigError
from omp_control.parameters import check_known, SECTIONS
import pytest

pytestmark = pytest.mark.nodes  # node processes

NODE_MODULES = sorted(p.stem for p in (REPO / 'omp_nodes').glob('*.py') if p.stem != '__init__')
UNKNOWN = ['servo.nosuch', 'servo.stale_period', 'master.line_lost_frame', 'camera.widht',
           'run.sede', 'bag.folders', 'controller.backstepping.k9',
           'controller.nolaw.gain', 'path.radius_m', 'platform.mass']
KNOWN = ['servo.kp', 'wheel', 'camera.width', 'path.radius', 'path.points', 'controller.law',
         'controller.mppi.samples', 'controller.mppi_samples', 'use_sim_time',
         'qos_overrides./clock.subscription.depth', 'start_type_description_service',
         'other.thing', 'servos.kp', 'controller', 'servo', 'wheel.x']


@pytest.mark.parametrize('name', UNKNOWN)
def test_a_name_under_a_section_the_table_has_not_is_refused(name):
    with pytest.raises(ConfigError) as err:
        check_known(['use_sim_time', 'servo.kp', name])
    assert str(err.value) == f'{name}: unknown parameter'


@pytest.mark.parametrize('name', KNOWN)
def test_the_tables_names_and_those_outside_its_sections_pass(name):
    check_known([name])


def test_the_sections_are_the_projects():
    assert {'servo', 'master', 'plant', 'camera', 'run', 'bag', 'controller'} <= SECTIONS
    assert not SECTIONS & {'use_sim_time', 'qos_overrides', 'wheel'}


def node_module(module: str, *ros_args: str) -> subprocess.CompletedProcess:
    """Run ``python -m omp_nodes.<module>`` on the experiment (killed after 30 s)."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}
    names = ['compass'] if module == 'composed' else []
    return subprocess.run(
        [sys.executable, '-m', f'omp_nodes.{module}', *names, '--ros-args', '--params-file',
         str(PAPER), '--params-file', str(EXPERIMENT), *ros_args],
        capture_output=True, text=True, env=env, timeout=30)


@pytest.mark.parametrize('module', NODE_MODULES)
def test_a_node_refuses_an_unknown_parameter_in_one_line(module):
    proc = node_module(module, '-p', 'wheel:=1', '-p', 'servo.nosuch:=1')
    err = proc.stderr
    assert proc.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].endswith(': error: servo.nosuch: unknown parameter'), err


def test_a_node_refuses_a_misspelt_name_in_a_parameters_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    master:\n      stale_period: 3\n')
    proc = node_module('backstepping_master', '--params-file', str(bad))
    err = proc.stderr
    assert proc.returncode == 2, err
    assert err.strip() == 'backstepping_master: error: master.stale_period: unknown parameter'


def test_a_node_takes_ros_own_names_and_those_outside_the_sections(start_node, probe):
    """It runs: its ~/matched_links answers."""
    start_node('compass', '-p', 'use_sim_time:=true', '-p',
               'qos_overrides./clock.subscription.depth:=3', '-p', 'other.thing:=1',
               '-p', 'servo.kp:=2.0', config=(PAPER, EXPERIMENT))
    probe.wait_matched_by('compass', ())


def test_omp_launch_refuses_an_unknown_name_of_a_config_before_it_starts(tmp_path: Path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    servo:\n      nosuch: 1\n')
    for composed in ([], ['--composed']):
        code, out, err = run(launch.main, ['--config', str(PAPER), '--config', str(bad),
                                           '--record', str(tmp_path / 'run'), *composed])
        assert (code, out, err) == (2, '', 'omp-launch: error: servo.nosuch: unknown parameter\n')
        assert not (tmp_path / 'run').exists()
