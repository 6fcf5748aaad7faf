"""
The control-law arena: scenarios, figures, standings, and omp-compare.

Its scenarios are what they say, its figures are measured, its standings follow from them,
and omp-compare writes them or refuses bad input whole.
"""

import csv
import json
import math
import subprocess
import sys

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_cli.compare import main as compare_main
from omp_control.config import load_config
from omp_control.errors import ConfigError
from omp_sim.metrics import LATE_FROM
from omp_studies import arena
import pytest

pytestmark = pytest.mark.forks  # omp-compare's pool forks

FILES = [PAPER, EXPERIMENT]
BASE = load_config(FILES).params


@pytest.mark.parametrize('scenario', arena.SCENARIOS, ids=lambda s: s.name)
def test_each_scenario_is_the_experiment_with_its_track_and_changes(scenario):
    cfg = arena.scenario_config(FILES, scenario, 'sliding_mode')
    p = cfg.params
    assert p['controller.law'] == 'sliding_mode'
    assert p['master.error_source'] == 'camera'  # the experiment's camera and compass
    for name, value in scenario.overrides.items():
        assert p[name] == value, name
    track = (load_config([PAPER, REPO / 'config' / scenario.track]).params
             if scenario.track else BASE)
    assert p['path.type'] == track['path.type']
    assert p['initial.pose'] == track['initial.pose']
    assert cfg.duration == pytest.approx(min(arena.DURATION, track['simulation.duration']))


def test_the_scenarios_cover_what_a_fair_comparison_needs():
    """Every path type, the plant off by 30 %, latency, noise, supply, periods."""
    names = set(arena.BY_NAME)
    types = {load_config([PAPER, REPO / 'config' / s.track]).params['path.type']
             for s in arena.SCENARIOS if s.track} | {BASE['path.type']}
    assert types == {'circle', 'line', 'sinusoid', 'figure_eight', 'waypoints'}
    changed = {k for s in arena.SCENARIOS for k in s.overrides}
    assert {'plant.scale_m', 'plant.scale_I', 'plant.scale_delta', 'plant.scale_r',
            'sensors.delay_periods', 'camera.noise_std', 'compass.noise_std', 'plant.u_max',
            'controller.period'} <= changed
    assert {0.01, 0.15} == {s.overrides['controller.period'] for s in arena.SCENARIOS
                            if 'controller.period' in s.overrides}
    assert len(names) == len(arena.SCENARIOS)


def test_a_run_row_has_every_figure_and_the_laws_step_times():
    cfg = arena.scenario_config(FILES, arena.BY_NAME['circle'], 'backstepping', duration=12.0)
    row, series = arena.run_case(cfg, 'backstepping', 'circle')
    assert set(row) == set(arena.ROW_FIELDS)
    assert row['converged'] and not row['failed'] and row['steps'] == cfg.periods
    assert 0.0 < row['compute_p50_us'] <= row['compute_p99_us']
    assert 2.0 < row['convergence_time_s'] < 5.0
    assert row['max_late_xy'] <= 1e-3 and row['max_late_xy'] >= row['max_late_x']
    late = series['t'] >= LATE_FROM
    assert_allclose(row['max_late_xy'], series['e_xy'][late].max())
    assert_allclose(row['max_late_theta'], series['e_theta'][late].max())
    # the score from its parts
    J = (row['iae_x'] + row['iae_y']) / 1e-3 + row['iae_theta'] / math.radians(1.0) \
        + row['energy_v2_s']
    assert_allclose(arena.score(row), J)


def test_a_run_that_never_converges_scores_as_failed():
    """A supply of 10 mV cannot bring the platform to the line in 5 s."""
    cfg = arena.scenario_config(FILES, arena.BY_NAME['circle'], 'backstepping',
                                {'plant.u_max': 0.01}, duration=5.0)
    row, _ = arena.run_case(cfg)
    assert not row['converged'] and row['convergence_time_s'] is None
    assert arena.score(row) == arena.FAILED


def _row(law, scenario, iae, converged=True, p50=10.0):
    base = dict.fromkeys(arena.ROW_FIELDS, 0.0)
    base.update(law=law, scenario=scenario, converged=converged, failed='',
                iae_x=iae * 1e-3, iae_y=0.0, iae_theta=0.0, energy_v2_s=0.0,
                compute_p50_us=p50, compute_p99_us=2 * p50, max_late_xy=iae * 1e-5,
                max_late_theta=0.0, convergence_time_s=1.0 if converged else None)
    return base


def test_the_standings_follow_from_the_scores():
    rows = [_row('backstepping', 'a', 10.0), _row('backstepping', 'b', 30.0),
            _row('mpc', 'a', 20.0, p50=500.0), _row('mpc', 'b', 15.0, p50=700.0),
            _row('mppi', 'a', 5.0, converged=False, p50=3000.0), _row('mppi', 'b', 60.0),
            _row('computed_torque', 'a', 10.05), _row('computed_torque', 'b', 30.0)]
    s = arena.standings(rows)
    # mppi's 5 never converged; computed torque's 10.05 ties within 1 %
    assert s['scenarios']['a']['winners'] == ['backstepping', 'computed_torque']
    assert s['scenarios']['a']['margin'] == pytest.approx(2.0)
    assert s['scenarios']['b']['winners'] == ['mpc']
    assert s['scenarios']['b']['margin'] == pytest.approx(2.0)
    law = s['laws']
    assert (law['backstepping']['wins'], law['computed_torque']['wins'], law['mpc']['wins'],
            law['mppi']['wins']) == (1, 1, 1, 0)
    assert law['mppi']['converged'] == 1 and law['mppi']['failed_on'] == ['a']
    assert law['backstepping']['median_score_over_best'] == pytest.approx(1.5)  # 1 and 2
    assert law['mppi']['median_score_over_best'] == pytest.approx(4.0)
    assert law['mpc']['compute_p50_us'] == pytest.approx(600.0)
    assert law['mpc']['compute_over_baseline'] == pytest.approx(60.0)
    assert law['mpc']['compute_p99_us'] == pytest.approx(1400.0)


def test_compare_runs_each_case_as_a_single_run_does():
    """Worker processes change nothing but the times: the rows are the serial runs' rows."""
    laws, scenarios = ['kinematic_p', 'mpc'], ['circle', 'latency_1']
    rows, series = arena.compare(FILES, laws, scenarios, jobs=2, duration=4.0)
    assert [(r['law'], r['scenario']) for r in rows] == [(a, b) for a in laws for b in scenarios]
    timing = {'compute_p50_us', 'compute_p99_us'}
    for row in rows:
        cfg = arena.scenario_config(FILES, arena.BY_NAME[row['scenario']], row['law'],
                                    duration=4.0)
        alone, _ = arena.run_case(cfg, row['law'], row['scenario'])
        assert {k: v for k, v in row.items() if k not in timing} == \
            {k: v for k, v in alone.items() if k not in timing}
        assert len(series[row['law'], row['scenario']]['t']) == cfg.periods


@pytest.mark.parametrize('names, known', [(None, ['a', 'b']), ('b, a', ['a', 'b'])])
def test_pick_takes_all_or_the_named(names, known):
    assert arena.pick(names, known, '--laws') == (known if names is None else ['b', 'a'])


@pytest.mark.parametrize('names', ['lqr', '', 'backstepping,lqr'])
def test_pick_refuses_what_it_does_not_know_naming_the_option(names):
    with pytest.raises(ConfigError) as err:
        arena.pick(names, ['backstepping'], '--laws')
    assert err.value.field == '--laws'


def test_omp_compare_writes_results_summary_report_and_figures(tmp_path, capsys):
    out = tmp_path / 'cmp'
    code = compare_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--laws',
                         'backstepping,computed_torque', '--scenarios', 'circle,supply_1v',
                         '--duration', '4', '--jobs', '2', '--out', str(out)])
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [
        'errors.png', 'heatmap.png', 'metrics.png', 'report.md', 'results.csv', 'summary.json']
    with open(out / 'results.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert [(r['law'], r['scenario']) for r in rows] == [
        ('backstepping', 'circle'), ('backstepping', 'supply_1v'),
        ('computed_torque', 'circle'), ('computed_torque', 'supply_1v')]
    summary = json.loads((out / 'summary.json').read_text(encoding='utf-8'))
    assert summary['laws']['backstepping']['compute_over_baseline'] == 1.0
    assert set(summary['scenarios']) == {'circle', 'supply_1v'}
    report = (out / 'report.md').read_text(encoding='utf-8')
    assert '| backstepping | 2/2 |' in report  # both converge within 4 s
    assert '![heatmap](heatmap.png)' in report
    assert 'wrote' in capsys.readouterr().out


@pytest.mark.parametrize('argv, field', [
    (['--laws', 'lqr'], '--laws'),
    (['--scenarios', 'moon'], '--scenarios'),
    (['--duration', '-1'], '--duration'),
    (['--jobs', '0'], '--jobs'),
    (['--config', str(REPO / 'config' / 'missing.yaml')], 'config'),
])
def test_omp_compare_refuses_bad_input_in_one_line_writing_nothing(argv, field, tmp_path,
                                                                   capsys):
    out = tmp_path / 'cmp'
    code = compare_main(['--config', str(PAPER), *argv, '--out', str(out)])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert err.count('\n') == 1 and err.startswith(f'omp-compare: error: {field}')


def test_omp_compare_refuses_a_folder_holding_anything(tmp_path, capsys):
    (tmp_path / 'keep.txt').write_text('mine', encoding='utf-8')
    code = compare_main(['--config', str(PAPER), '--out', str(tmp_path)])
    assert code == 2 and [p.name for p in tmp_path.iterdir()] == ['keep.txt']
    assert capsys.readouterr().err.startswith('omp-compare: error: --out')


def test_a_figure_of_each_scenario_and_law(tmp_path):
    """Any set of laws and scenarios draws the three figures."""
    from omp_cli.api.arena_figures import write_arena_figures
    rows = [_row(law, s, 1.0) for law in ('a', 'b') for s in ('x', 'y', 'z')]
    t = np.linspace(0.0, 1.0, 11)
    series = {(r['law'], r['scenario']): {'t': t, 'e_xy': np.exp(-t), 'e_theta': t}
              for r in rows}
    assert write_arena_figures(rows, series, tmp_path) == [
        'errors.png', 'metrics.png', 'heatmap.png']
    assert all((tmp_path / f).stat().st_size > 1000 for f in ('errors.png', 'heatmap.png'))


@pytest.mark.nodes  # Dask's scheduler and workers are processes
def test_omp_compare_on_a_dask_cluster_gives_the_same_rows(tmp_path):
    argv = ['--config', str(PAPER), '--config', str(EXPERIMENT), '--laws', 'kinematic_p',
            '--scenarios', 'circle,line', '--duration', '3', '--jobs', '2', '--no-figures']
    assert compare_main([*argv, '--out', str(tmp_path / 'here')]) == 0
    # in a process of its own: Dask's threads outlive its cluster (conftest.py)
    done = subprocess.run(
        [sys.executable, '-m', 'omp_cli.compare', *argv, '--cluster', 'local', '--out',
         str(tmp_path / 'dask')], capture_output=True, text=True, cwd=REPO, timeout=240)
    assert done.returncode == 0, done.stderr

    def rows(name):
        with open(tmp_path / name / 'results.csv', encoding='utf-8') as f:
            return [{k: v for k, v in r.items() if not k.startswith('compute_')}
                    for r in csv.DictReader(f)]
    assert rows('dask') == rows('here') and len(rows('here')) == 2


def test_the_heatmap_is_legible_and_shows_what_its_colourbar_says(tmp_path):
    """2 laws x 2 scenarios: a readable size, every label inside, a 0.5 % loss apart from 1."""
    from omp_cli.api.arena_figures import write_arena_figures
    import matplotlib.image
    rows = [_row('a', 'x', 1.0), _row('b', 'x', 1.005), _row('a', 'y', 2.0),
            _row('b', 'y', 1.0, converged=False)]
    series = {(r['law'], r['scenario']): {'t': np.zeros(2), 'e_xy': np.ones(2),
                                          'e_theta': np.zeros(2)} for r in rows}
    write_arena_figures(rows, series, tmp_path)
    height, width = matplotlib.image.imread(tmp_path / 'heatmap.png').shape[:2]
    assert width >= 600 and height >= 400, (width, height)
    from omp_cli.api import arena_figures
    by = {(r['law'], r['scenario']): r for r in rows}
    fig = arena_figures._heatmap(['a', 'b'], ['x', 'y'], by)
    fig.canvas.draw()
    ax, bar = fig.axes
    assert sorted(t.get_text() for t in ax.texts) == ['1.000', '1.000', '1.005', 'X']
    assert bar.get_ylabel().startswith('score / best') and 'log' not in bar.get_ylabel()
    box = fig.bbox
    for text in [*ax.texts, ax.title, bar.yaxis.label, *ax.get_xticklabels(),
                 *ax.get_yticklabels()]:
        extent = text.get_window_extent()
        assert box.x0 <= extent.x0 and extent.x1 <= box.x1 and box.y0 <= extent.y0 and \
            extent.y1 <= box.y1, text.get_text()
