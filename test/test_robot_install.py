"""
A robot-only install: `pip install .`, without extras, brings what the nodes need and no more.

The fast tests check, in this environment, that no module a node process imports pulls an
extra's package, and that a law or a figure needing a missing extra says what to install (the
extra's package hidden from the process). The slow ones build a fresh virtual environment
(this interpreter's ``venv``, the package copied out of the tree and installed with no index
from WHEELHOUSE, the robot-only wheels make's set-up downloads, or else from the package index
pip is configured with; nothing cached outside tmp_path), then run the graph there: the
paper's circle converges, and the mpc law is refused in one line, exit 2. Without the
wheelhouse, where the index is out of reach (tools/isolated cuts the network), they are
skipped, saying so.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

from omp_control.registry import INSTALL_EXTRA
from omp_sim.metrics import PAPER
import pytest

REPO = Path(__file__).resolve().parents[1]
CIRCLE = REPO / 'config' / 'paper_circle.yaml'
EXPERIMENT = REPO / 'config' / 'paper_experiment.yaml'
IGNORE = shutil.ignore_patterns(
    '.git', '.venv', 'build', 'install', 'log', 'runs', '__pycache__', '*.egg-info',
    '.pytest_cache')
#: the packages of the extra [studies], by the module each is imported as
EXTRA_MODULES = ('numba', 'scipy', 'osqp', 'matplotlib', 'dask', 'distributed')
#: every module a node process imports: the nodes', the plant's, the supervisor's, omp-launch's
NODE_MODULES = (
    'omp_nodes.plant_sim', 'omp_nodes.line_detector', 'omp_nodes.compass',
    'omp_nodes.wheel_servo', 'omp_nodes.backstepping_master', 'omp_nodes.bag_recorder',
    'omp_sim.plant', 'omp_ros.supervisor', 'omp_cli.launch')
#: the module each of package.xml's rosdep keys for Python stands for (a ROS key: its name)
ROSDEP_MODULES = {'python3-numpy': 'numpy', 'python3-opencv': 'cv2', 'python3-yaml': 'yaml'}
#: what pip says when the package index is out of reach (no network here)
UNREACHABLE = ('NewConnectionError', 'Network is unreachable', 'name resolution')
MPC = "controller.law: mpc needs OSQP: pip install 'omp_backstepping[studies]'"
WHEELHOUSE = Path(sys.prefix) / 'wheelhouse'  # the robot-only wheels (the Makefile's set-up)


def hidden(modules, code):
    """Return a ``python -c`` program running ``code`` with ``modules`` not importable."""
    return f'import sys; sys.modules.update(dict.fromkeys({list(modules)!r})); {code}'


def exec_depend_modules() -> list[str]:
    """Return the module each of package.xml's exec_depends stands for."""
    root = ET.parse(REPO / 'package.xml').getroot()
    return [ROSDEP_MODULES.get(e.text, e.text) for e in root.findall('exec_depend')]


def test_package_xml_names_no_extra_as_exec_depend():
    root = ET.parse(REPO / 'package.xml').getroot()
    python = [e.text for e in root.findall('exec_depend') if e.text.startswith('python3-')]
    assert sorted(python) == sorted(ROSDEP_MODULES)  # each known, none of an extra
    assert not set(exec_depend_modules()) & set(EXTRA_MODULES)


@pytest.mark.parametrize('module', NODE_MODULES)
def test_a_node_process_imports_no_extra(module):
    code = (f'import sys, {module}; '
            f'print(" ".join(m for m in {EXTRA_MODULES!r} if m in sys.modules))')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == []


#: what builds a run (the path, the law, the controller: omp_control.config's imports), the
#: camera's library, the bag's and the simulation: only the nodes that use each import it
RUN_MODULES = ('omp_control.config', 'omp_control.paths', 'omp_control.laws',
               'omp_control.controller', 'importlib.metadata')
NOT_IMPORTED = {
    'wheel_servo': (*RUN_MODULES, 'cv2', 'mcap', 'omp_sim'),
    'compass': (*RUN_MODULES, 'cv2', 'mcap', 'omp_sim'),
    'line_detector': (*RUN_MODULES, 'mcap', 'omp_sim'),
    'bag_recorder': (*RUN_MODULES[:-1], 'cv2', 'omp_sim'),  # mcap reads its metadata
    'backstepping_master': ('importlib.metadata', 'cv2', 'mcap', 'omp_sim'),
    'plant_sim': ('importlib.metadata', 'mcap'),
}


@pytest.mark.parametrize('node', sorted(NOT_IMPORTED))
def test_a_node_imports_only_what_it_uses(node):
    """A node's module loads no law, path, camera library or bag writer it does not use."""
    unused = NOT_IMPORTED[node]
    code = (f'import sys, omp_nodes.{node}; '
            f'print(" ".join(m for m in {unused!r} if m in sys.modules))')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == []


def test_mpc_without_osqp_is_refused_in_one_line(tmp_path):
    mpc = tmp_path / 'mpc.yaml'
    mpc.write_text('/**:\n  ros__parameters:\n    controller:\n      law: mpc\n')
    argv = ['omp-sim', '--config', str(CIRCLE), '--config', str(mpc), '--out',
            str(tmp_path / 'run'), '--duration', '1']
    code = f'sys.argv = {argv!r}; from omp_cli.sim import main; sys.exit(main())'
    proc = subprocess.run([sys.executable, '-c', hidden(['osqp'], code)], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert (proc.returncode, proc.stderr) == (2, f'omp-sim: error: {MPC}\n')
    assert not (tmp_path / 'run').exists()


def test_a_run_without_matplotlib_skips_its_figures_with_a_warning(tmp_path):
    out = tmp_path / 'run'
    argv = ['omp-sim', '--config', str(CIRCLE), '--out', str(out), '--duration', '2']
    code = f'sys.argv = {argv!r}; from omp_cli.sim import main; sys.exit(main())'
    proc = subprocess.run([sys.executable, '-c', hidden(['matplotlib'], code)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines() == [
        f'warning: figures skipped: they need matplotlib: {INSTALL_EXTRA}']
    assert (out / 'summary.json').is_file() and not list(out.glob('*.png'))


@pytest.mark.parametrize('prog, argv', [
    ('plot', ['RUN', '--out', 'OUT']),
    ('compare', ['--config', str(CIRCLE), '--laws', 'backstepping', '--out', 'OUT'])])
def test_a_tool_drawing_figures_without_matplotlib_names_the_extra_in_one_line(
        tmp_path, prog, argv):
    argv = [str(tmp_path / a.lower()) if a.isupper() else a for a in argv]
    code = (f'sys.argv = {["omp-" + prog, *argv]!r}; from omp_cli.{prog} import main; '
            'sys.exit(main())')
    proc = subprocess.run([sys.executable, '-c', hidden(['matplotlib'], code)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert (proc.returncode, proc.stderr) == (
        2, f'omp-{prog}: error: figures: they need matplotlib: {INSTALL_EXTRA}\n')
    assert not (tmp_path / 'out').exists()


@pytest.fixture(scope='module')
def robot_venv(tmp_path_factory):
    """Return a fresh virtual environment with the package installed without extras."""
    root = tmp_path_factory.mktemp('robot')
    shutil.copytree(REPO, root / 'src', ignore=IGNORE)  # the tree itself stays as it is
    venv = root / 'venv'
    start = time.monotonic()
    subprocess.run([sys.executable, '-m', 'venv', str(venv)], check=True, timeout=120)
    proc = subprocess.run(
        [str(venv / 'bin' / 'python'), '-m', 'pip', 'install', '--no-cache-dir', '--quiet',
         *(['--no-index', '--find-links', str(WHEELHOUSE)] if WHEELHOUSE.is_dir() else []),
         str(root / 'src')], capture_output=True, text=True, timeout=1200, env=venv_env(),
        cwd=root)
    if proc.returncode != 0 and any(sign in proc.stderr for sign in UNREACHABLE):
        pytest.skip('the package index is out of reach from here (no network)')
    assert proc.returncode == 0, proc.stderr[-4000:]
    print(f'robot-only virtual environment built in {time.monotonic() - start:.0f} s')
    return venv


def venv_env() -> dict:
    """Return this environment without PYTHONPATH: the venv's processes use its own package."""
    return {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}


def in_venv(venv: Path, argv: list, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    """Run a console script of the venv, DDS kept on this machine (tools/isolated)."""
    return subprocess.run([str(REPO / 'tools' / 'isolated'), str(venv / 'bin' / argv[0]),
                           *argv[1:]], capture_output=True, text=True, timeout=timeout,
                          env=venv_env(), cwd=cwd)


@pytest.mark.slow
@pytest.mark.nodes
def test_the_robot_install_brings_what_package_xml_says_and_no_extra(robot_venv):
    needed = exec_depend_modules() + ['mcap', 'lz4', 'zstandard']  # from pip: package.xml says
    code = ('import importlib.util, json, sys; '
            'print(json.dumps({m: bool(importlib.util.find_spec(m)) for m in sys.argv[1:]}))')
    proc = subprocess.run([str(robot_venv / 'bin' / 'python'), '-c', code, *needed,
                           *EXTRA_MODULES], capture_output=True, text=True, timeout=120,
                          env=venv_env())
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    assert [m for m in needed if not found[m]] == []
    assert [m for m in EXTRA_MODULES if found[m]] == []
    code = 'from omp_ros.processes import DDS_PROFILE; print(DDS_PROFILE.is_file())'
    proc = subprocess.run([str(robot_venv / 'bin' / 'python'), '-c', code], capture_output=True,
                          text=True, timeout=120, env=venv_env())
    assert (proc.returncode, proc.stdout) == (0, 'True\n'), proc.stderr  # the DDS profile


@pytest.mark.slow
@pytest.mark.nodes
def test_the_graph_converges_on_the_papers_circle(robot_venv, tmp_path):
    out = tmp_path / 'run'
    proc = in_venv(robot_venv, ['omp-launch', '--config', str(CIRCLE), '--config',
                                str(EXPERIMENT), '--mode', 'lockstep', '--duration', '10',
                                '--record', str(out)], tmp_path, 600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f'warning: figures skipped: they need matplotlib: {INSTALL_EXTRA}' in proc.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert not summary['failed'] and summary['convergence_time_s'] is not None
    err, band = summary['max_abs_error_after_convergence'], PAPER['error_band']
    assert all(err[axis] <= band[axis] for axis in ('x_m', 'y_m', 'theta_rad')), err
    assert not list(out.glob('*.png'))


@pytest.mark.slow
@pytest.mark.nodes
@pytest.mark.parametrize('argv, prog', [
    (['omp-launch', '--config', str(CIRCLE), '--no-record'], 'omp-launch'),
    (['backstepping_master', '--ros-args', '--params-file', str(CIRCLE)],
     'backstepping_master')])
def test_the_mpc_law_is_refused_in_one_line(robot_venv, tmp_path, argv, prog):
    mpc = tmp_path / 'mpc.yaml'
    mpc.write_text('/**:\n  ros__parameters:\n    controller:\n      law: mpc\n')
    option = '--params-file' if prog == 'backstepping_master' else '--config'
    proc = in_venv(robot_venv, [*argv, option, str(mpc)], tmp_path, 120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.splitlines()[-1:] == [f'{prog}: error: {MPC}']
