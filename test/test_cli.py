"""omp-sim end to end: the run folder it writes, and one clean error line for bad input."""

import ast
import csv
import json
import os
from pathlib import Path
import re
import subprocess
import sys

from helpers import PAPER as PAPER_CONFIG
from helpers import REPO
import numpy as np
from omp_cli.api.figures import ALONG_TRACK, FIGURES
from omp_cli.sim import main
from omp_control.config import config_from_parameters, write_parameters
from omp_control.parameters import PATH_KEYS
from omp_sim.trajectory import CSV_COLUMNS
import pytest
import yaml

pytestmark = pytest.mark.forks  # omp-sim's figure worker forks

SUMMARY_KEYS = {
    'convergence_time_s',
    'steady_wheel_speeds_rad_s',
    'steady_linear_velocity_m_s',
    'steady_angular_velocity_rad_s',
    'max_abs_error_after_convergence',
    'rms_error_after_convergence',
}


def test_run_folder_has_csv_summary_and_figures(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['--config', str(PAPER_CONFIG), '--out', str(out), '--duration', '12', '--period',
                 '0.075']) == 0
    with open(out / 'trajectory.csv', newline='') as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) - 1 == 12 / 0.075 + 1
    t = [float(r[0]) for r in rows[1:]]
    assert t[1] == pytest.approx(0.075) and t[-1] == pytest.approx(12.0)
    summary = json.loads((out / 'summary.json').read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert len(summary['steady_wheel_speeds_rad_s']) == 3
    assert set(summary['max_abs_error_after_convergence']) == {'x_m', 'y_m', 'theta_rad'}
    assert 2.0 <= summary['convergence_time_s'] <= 5.0
    for name in FIGURES:
        png = out / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 5000
    assert not (out / f'{ALONG_TRACK}.png').exists()  # the ground truth: no estimate
    printed = capsys.readouterr().out
    assert 'convergence time' in printed and 'paper' in printed
    assert [p.name for p in tmp_path.iterdir()] == ['run']  # no temporary folder left behind


def test_a_folder_holding_a_run_is_refused_or_replaced_whole(tmp_path, capsys):
    out = tmp_path / 'run'
    args = ['--config', str(PAPER_CONFIG), '--out', str(out), '--period', '0.075']
    assert main(args + ['--duration', '3']) == 0
    (out / 'notes.txt').write_text('mine')
    capsys.readouterr()
    assert main(args + ['--duration', '6', '--no-figures']) == 2
    assert capsys.readouterr().err == f'omp-sim: error: --out: {out} exists and is not empty\n'
    assert json.loads((out / 'summary.json').read_text())['run']['duration_s'] == 3.0  # untouched
    assert main(args + ['--duration', '6', '--no-figures', '--overwrite']) == 0
    assert json.loads((out / 'summary.json').read_text())['run']['duration_s'] == 6.0
    assert sorted(p.name for p in out.iterdir()) == [
        'params.yaml', 'summary.json', 'trajectory.csv']


def test_the_run_folder_is_made_as_the_user_makes_folders(tmp_path):
    out = tmp_path / 'run'
    args = ['--config', str(PAPER_CONFIG), '--out', str(out), '--duration', '1', '--no-figures']
    umask = os.umask(0o022)
    try:
        assert main(args) == 0
    finally:
        os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o755


@pytest.mark.parametrize('make', [lambda d: d / 'file' / 'sub', lambda d: d / 'file'])
def test_an_out_folder_through_a_file_is_refused(tmp_path, capsys, make):
    (tmp_path / 'file').write_text('not a folder')
    out = make(tmp_path)
    assert main(['--config', str(PAPER_CONFIG), '--out', str(out), '--duration', '1']) == 2
    err = capsys.readouterr().err
    assert err.startswith('omp-sim: error: --out: ') and err.count('\n') == 1


def mutate(tmp_path, change):
    """Write the paper's every parameter, in full, with ``change`` made to its sections."""
    write_parameters(tmp_path / 'full.yaml', config_from_parameters({}).params)
    document = yaml.safe_load((tmp_path / 'full.yaml').read_text())
    change(document['/**']['ros__parameters'])
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def setter(section, key, value):
    return lambda cfg: cfg[section].__setitem__(key, value)


def write(path, text):
    path.write_text(text)
    return path


BAD = {
    'unknown key': (setter('platform', 'mass', 4.5), 'platform.mass'),
    'unknown section': (lambda cfg: cfg.__setitem__('gps', {'rate': 1.0}), 'gps.rate'),
    'missing value': (  # a parameter without a default: a line's start
        lambda cfg: cfg.__setitem__('path', {'type': 'line', 'end': [1.0, 0.0]}), 'path.start'),
    'null value': (setter('controller', 'K1', None), 'controller.K1'),
    'missing section': (lambda cfg: cfg.__setitem__('path', {'type': 'waypoints'}),
                        'path.points'),
    'K1 of the wrong length': (setter('controller', 'K1', [1.2, 1.2]), 'controller.K1'),
    'integer for an integer parameter given as a double': (
        setter('camera', 'width', 235.0), 'camera.width'),
    'unknown choice': (setter('servo', 'mode', 'torque'), 'servo.mode'),
    'zero mass': (setter('platform', 'm', 0.0), 'platform.m'),
    'negative mass': (setter('platform', 'm', -4.5), 'platform.m'),
    'zero inertia': (setter('platform', 'I', 0), 'platform.I'),
    'negative radius': (setter('platform', 'r', -0.0364), 'platform.r'),
    'zero period': (setter('controller', 'period', 0.0), 'controller.period'),
    'period not a multiple of dt': (setter('controller', 'period', 0.0015), 'controller.period'),
    'zero plant step': (setter('plant', 'dt', 0.0), 'plant.dt'),
    'K1 not positive definite': (setter('controller', 'K1', [1.2, -1.2, 1.9]), 'controller.K1'),
    'K2 not symmetric': (
        setter('controller', 'K2', [[1, 2, 0], [0, 1, 0], [0, 0, 1]]), 'controller.K2'),
    'NaN': (setter('reference', 'v_R', float('nan')), 'reference.v_R'),
    'inf': (setter('plant', 'u_max', float('inf')), 'plant.u_max'),
    'NaN in a vector': (setter('initial', 'pose', [0.35, float('nan'), 1.761]), 'initial.pose'),
    'unknown path type': (setter('path', 'type', 'spiral'), 'path.type'),
    'key of another path type': (setter('path', 'wavelength', 1.0), 'path.wavelength'),
    'missing key of the path type': (lambda cfg: cfg.__setitem__('path', {
        'type': 'sinusoid', 'wavelength': 0.5, 'length': 1.0, 'origin': [0.0, 0.0],
        'heading': 0.0}), 'path.amplitude'),
    'bad path value': (setter('path', 'radius', -0.3), 'path.radius'),
    'string for a number': (setter('platform', 'L', '0.18'), 'platform.L'),
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_bad_configuration_is_one_line_naming_the_field(case, tmp_path, capsys):
    change, field = BAD[case]
    out = tmp_path / 'out'
    code = main(['--config', str(mutate(tmp_path, change)), '--out', str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count('\n') == 1 and err.startswith(f'omp-sim: error: {field}: '), err
    assert not out.exists()


@pytest.mark.parametrize(
    'make, field',
    [
        (lambda d: d / 'missing.yaml', 'config'),
        (lambda d: d, 'config'),  # a folder
        (lambda d: write(d / 'broken.yaml', 'platform: [1, 2\n'), 'config'),
        (lambda d: write(d / 'list.yaml', '- 1\n- 2\n'), 'config'),
        (lambda d: write(d / 'plain.yaml', 'platform: {m: 4.5}\n'), 'config'),
        (
            lambda d: write(
                d / 'node.yaml', '/**:\n  ros__parameters: {}\nmaster:\n  ros__parameters: {}\n'),
            'master',
        ),
    ],
)
def test_unreadable_configuration(make, field, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['--config', str(make(tmp_path)), '--out', str(out)]) == 2
    assert capsys.readouterr().err.startswith(f'omp-sim: error: {field}: ')
    assert not out.exists()


@pytest.mark.parametrize('option, value, field', [
    ('--duration', 'nan', 'simulation.duration'), ('--duration', '-1', 'simulation.duration'),
    ('--period', 'inf', 'controller.period'), ('--period', '0.0004', 'controller.period'),
    ('--period', '1000000', 'controller.period'),  # past the table's 10 s, as in a file
    ('--duration', '1e7', 'simulation.duration')])  # 1e10 periods: too large to hold
def test_bad_overrides(option, value, field, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['--config', str(PAPER_CONFIG), '--out', str(out), option, value]) == 2
    assert capsys.readouterr().err.startswith(f'omp-sim: error: {field}: ')
    assert not out.exists()


def test_later_config_files_override_earlier_ones(tmp_path):
    override = write(
        tmp_path / 'short.yaml',
        '/**:\n  ros__parameters:\n    simulation:\n      duration: 2.5\n'
        '    controller:\n      period: 0.075\n',
    )
    out = tmp_path / 'run'
    assert main(['--config', str(PAPER_CONFIG), '--config', str(override), '--out', str(out),
                 '--no-figures']) == 0
    run = json.loads((out / 'summary.json').read_text())['run']
    assert (run['duration_s'], run['period_s']) == (2.5, 0.075)


def test_components_mode_runs_the_graphs_components(tmp_path):
    out = tmp_path / 'run'
    experiment = PAPER_CONFIG.parent / 'paper_experiment.yaml'
    assert main(['--config', str(PAPER_CONFIG), '--config', str(experiment), '--out', str(out),
                 '--mode', 'components', '--duration', '6', '--no-figures']) == 0
    with open(out / 'trajectory.csv', newline='') as fh:
        header = next(csv.reader(fh))
    assert (
        header[: len(CSV_COLUMNS)] == list(CSV_COLUMNS)
        and 'e_x_meas' in header
        and 'line_found' in header
    )
    assert json.loads((out / 'summary.json').read_text())['run']['mode'] == 'components'


def test_a_camera_run_draws_its_along_track_estimate_against_the_truth(tmp_path):
    import matplotlib.image

    out = tmp_path / 'run'
    experiment = PAPER_CONFIG.parent / 'paper_experiment.yaml'
    assert main(['--config', str(PAPER_CONFIG), '--config', str(experiment), '--out', str(out),
                 '--mode', 'components', '--duration', '6']) == 0
    png = matplotlib.image.imread(out / f'{ALONG_TRACK}.png')
    assert png.shape[0] > 300 and np.ptp(png[..., :3]) > 0.5  # a figure, not a blank


def test_console_script_prints_no_traceback(tmp_path):
    """The installed entry point: exit status 2 and a single line on stderr."""
    script = Path(sys.executable).parent / 'omp-sim'
    bad = mutate(tmp_path, setter('platform', 'I', -0.12))
    proc = subprocess.run([str(script), '--config', str(bad), '--out', str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=60, env=dict(os.environ))
    assert proc.returncode == 2
    assert proc.stderr == 'omp-sim: error: platform.I: must be > 0, got -0.12\n'
    assert 'Traceback' not in proc.stdout + proc.stderr
    assert not (tmp_path / 'out').exists()


# omp_cli/ holds the commands only (what they share is in omp_cli/api/)
COMMANDS = sorted(p.stem for p in (REPO / 'omp_cli').glob('*.py') if p.stem != '__init__')


def test_every_command_has_its_module():
    entry_points = (REPO / 'setup.py').read_text(encoding='utf-8')
    commands = set(re.findall(r"'omp-([a-z-]+) = omp_cli\.([a-z_]+):main'", entry_points))
    assert commands and all(command.replace('-', '_') == module for command, module in commands)
    assert {module for _, module in commands} == set(COMMANDS)


@pytest.mark.parametrize('module', COMMANDS)
def test_a_command_module_ends_with_its_main_guard(module):
    """
    ``python -m omp_cli.<command>`` runs the whole command.

    Nothing it needs may come after the guard.
    """
    tree = ast.parse((REPO / 'omp_cli' / f'{module}.py').read_text(encoding='utf-8'))
    guards = [
        i
        for i, node in enumerate(tree.body)
        if isinstance(node, ast.If) and '__main__' in ast.unparse(node.test)
    ]
    assert guards == [len(tree.body) - 1]


@pytest.mark.parametrize('module', COMMANDS)
def test_a_command_runs_as_a_module(module):
    proc = subprocess.run(
        [sys.executable, '-m', f'omp_cli.{module}', '--help'], capture_output=True, text=True,
        timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith('usage: omp-'), proc.stderr


TRACKS = sorted((REPO / 'config').glob('track_*.yaml'))


def test_there_is_a_track_for_every_path_type():
    types = {
        yaml.safe_load(t.read_text())['/**']['ros__parameters']['path']['type'] for t in TRACKS}
    assert types | {'circle'} == {'circle', 'line', 'sinusoid', 'figure_eight', 'waypoints'}


@pytest.mark.parametrize('track', TRACKS, ids=lambda p: p.stem)
def test_a_track_layered_on_the_paper_runs_and_converges(track, tmp_path, capsys):
    """
    Run a track layered on the paper: its path replaces the circle's, and the law converges.

    The path.type is another, and the paper's law takes the platform into the 1 mm / 1 deg band
    within 5 s.
    """
    out = tmp_path / 'run'
    assert main(['--config', str(PAPER_CONFIG), '--config', str(track), '--out', str(out),
                 '--no-figures']) == 0
    params = yaml.safe_load((out / 'params.yaml').read_text())['/**']['ros__parameters']
    path = yaml.safe_load(track.read_text())['/**']['ros__parameters']['path']
    assert params['path'].items() >= path.items()  # the track's, the rest at their defaults
    assert set(params['path']) == {'type'} | {s.name[5:] for s in PATH_KEYS[path['type']]}
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['convergence_time_s'] is not None and summary['convergence_time_s'] <= 5.0


def test_a_short_run_prints_only_what_it_supports(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['--config', str(PAPER_CONFIG), '--out', str(out), '--duration', '1',
                 '--no-figures']) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['steady_wheel_speeds_rad_s'] is None and summary['convergence_time_s'] is None
    assert summary['linear_velocity_range_after_convergence_m_s'] is None
    assert 'steady w2' not in printed and 'speed from' not in printed
    assert '(no steady figures: the errors never stayed in the 1 mm / 1 deg band)' in printed
    assert 'no speed ranges' in printed


def test_a_run_that_did_not_converge_says_where_its_errors_are_from(tmp_path, capsys):
    weak = write(tmp_path / 'weak.yaml', '/**:\n  ros__parameters:\n    plant: {u_max: 0.02}\n')
    out = tmp_path / 'run'
    assert main(['--config', str(PAPER_CONFIG), '--config', str(weak), '--out', str(out),
                 '--duration', '8', '--no-figures']) == 0  # 0.02 V: too weak to converge in 8 s
    printed = capsys.readouterr().out
    assert json.loads((out / 'summary.json').read_text())['convergence_time_s'] is None
    assert 'max |e_x| from 5 s [mm]' in printed and 'after conv' not in printed


@pytest.mark.parametrize('track', [t for t in TRACKS if 'line' in t.stem], ids=lambda p: p.stem)
def test_only_the_papers_case_is_set_beside_the_paper(track, tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['--config', str(PAPER_CONFIG), '--config', str(track), '--out', str(out),
                 '--duration', '20', '--no-figures']) == 0
    printed = capsys.readouterr().out
    assert 'paper' not in printed.splitlines()[1] and '0.2056' not in printed
    assert "(not the paper's circle at its speed: nothing to set beside the paper's)" in printed
    assert json.loads((out / 'summary.json').read_text())['papers_case'] is False


FIXTURE = REPO / 'test' / 'fixtures' / 'paper_circle_bd4690f.yaml'


def test_without_a_config_it_runs_the_papers_simulation_as_a_file_of_an_earlier_release(
        tmp_path, capsys):
    """No --config: the defaults, the paper's; the full file of an earlier release: the same."""
    runs = {}
    for name, config in (('defaults', []), ('paper', ['--config', str(PAPER_CONFIG)]),
                         ('earlier', ['--config', str(FIXTURE)])):
        out = tmp_path / name
        assert main([*config, '--out', str(out), '--duration', '3', '--no-figures']) == 0
        runs[name] = (out / 'trajectory.csv').read_text()
    assert runs['defaults'] == runs['paper'] == runs['earlier']
    assert 'warning' not in capsys.readouterr().err


def test_an_old_law_parameter_name_runs_with_one_warning_line(tmp_path, capsys):
    old = write(tmp_path / 'old.yaml', '/**:\n  ros__parameters:\n    controller:\n'
                '      law: computed_torque\n      kp: [6.2, 6.2, 10.43]\n')
    new = write(tmp_path / 'new.yaml', '/**:\n  ros__parameters:\n    controller:\n'
                '      law: computed_torque\n')
    for name, config in (('old', old), ('new', new)):
        assert main(['--config', str(config), '--out', str(tmp_path / name), '--duration', '2',
                     '--no-figures']) == 0
    assert capsys.readouterr().err.splitlines() == [
        'warning: controller.kp is deprecated, use controller.computed_torque.kp (the old name '
        'is read for one release)']
    assert ((tmp_path / 'old' / 'trajectory.csv').read_text()
            == (tmp_path / 'new' / 'trajectory.csv').read_text())
