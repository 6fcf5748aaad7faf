"""
The repository is a correct ament_python package: colcon builds it and `ros2 run` finds it.

colcon comes from pip; the build runs with this interpreter so that the installed scripts get
it in their shebang. `ros2 run PKG EXE` is the ament index lookup of PKG's prefix on
AMENT_PREFIX_PATH followed by the executable EXE under <prefix>/lib/PKG: done here by hand.
"""

import configparser
import os
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

pytestmark = pytest.mark.nodes  # a colcon build and an installed executable

REPO = Path(__file__).resolve().parents[1]
PKG = 'omp_backstepping'
IGNORE = shutil.ignore_patterns(
    '.git', '.venv', 'build', 'install', 'log', 'runs', '__pycache__', '*.egg-info',
    '.pytest_cache')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(REPO, ws / 'src' / PKG, ignore=IGNORE)
    proc = subprocess.run([sys.executable, '-m', 'colcon', 'build', '--base-paths', 'src'], cwd=ws,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws


def console_scripts(ws):
    entry_points = configparser.ConfigParser()
    entry_points.read(ws / 'build' / PKG / f'{PKG}.egg-info' / 'entry_points.txt')
    return dict(entry_points['console_scripts'])


def test_package_xml_is_format3_ament_python():
    root = ET.parse(REPO / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == PKG
    assert root.find('export/build_type').text == 'ament_python'
    assert 'rclpy' in [e.text for e in root.findall('exec_depend')]


#: The Python module each test dependency's rosdep key stands for.
TEST_MODULES = {'ament_flake8': 'ament_flake8', 'ament_pep257': 'ament_pep257',
                'python3-pytest': 'pytest', 'python3-hypothesis': 'hypothesis'}


def test_every_test_dependency_is_used_by_a_test():
    root = ET.parse(REPO / 'package.xml').getroot()
    declared = [e.text for e in root.findall('test_depend')]
    unknown = set(declared) - set(TEST_MODULES)
    assert not unknown, f'no module known for {unknown}'
    tests = ' '.join(p.read_text(encoding='utf-8') for p in (REPO / 'test').glob('*.py'))
    for key in declared:
        module = TEST_MODULES[key]
        used = f'import {module}' in tests or f'from {module}' in tests
        assert used, f'{key} is used by no test'


def test_every_console_script_is_installed_where_ros2_run_looks(workspace):
    scripts = console_scripts(workspace)
    assert 'omp-sim' in scripts
    lib = workspace / 'install' / PKG / 'lib' / PKG
    for name in scripts:
        exe = lib / name
        assert exe.is_file() and os.access(exe, os.X_OK), name
        assert exe.read_text().startswith(f'#!{sys.executable}')


def test_ament_index_finds_the_package_and_its_config(workspace):
    from ament_index_python.packages import (get_package_prefix, get_package_share_directory)

    prefix = workspace / 'install' / PKG
    env_before = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = str(prefix)
    try:
        assert Path(get_package_prefix(PKG)) == prefix
        share = Path(get_package_share_directory(PKG))
    finally:
        if env_before is None:
            os.environ.pop('AMENT_PREFIX_PATH')
        else:
            os.environ['AMENT_PREFIX_PATH'] = env_before
    assert (share / 'package.xml').is_file()
    assert sorted(p.name for p in (share / 'config').iterdir()) == sorted(
        p.name for p in (REPO / 'config').iterdir() if p.suffix in ('.yaml', '.json'))
    assert (share / 'launch' / 'graph.launch.py').is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).is_file()


def test_installed_executable_runs_from_the_install_space(workspace, tmp_path):
    prefix = workspace / 'install' / PKG
    site = next(prefix.glob('lib/python*/site-packages'))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    out = tmp_path / 'run'
    proc = subprocess.run(
        [
            str(prefix / 'lib' / PKG / 'omp-sim'), '--config',
            str(prefix / 'share' / PKG / 'config' / 'paper_circle.yaml'), '--out', str(out),
            '--duration', '2', '--period', '0.075', '--no-figures'],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / 'summary.json').is_file()
