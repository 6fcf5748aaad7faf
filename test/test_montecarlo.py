"""
Monte-Carlo runs: the batch engine, the draws and omp-montecarlo.

The batch engine equals the serial simulator, draws are repeatable and do not depend on how
the runs are shared out, and omp-montecarlo writes its study or refuses bad input whole.
"""

import csv
import json
import math
import subprocess
import sys

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from omp_cli.montecarlo import main as montecarlo_main
from omp_control.config import config_from_parameters, load_config
from omp_control.errors import ConfigError
from omp_sim.batch import batchable, simulate_batch
from omp_sim.ideal import simulate
from omp_studies import montecarlo as mc
import pytest
import yaml

pytestmark = pytest.mark.forks  # omp-montecarlo's pool forks

BASE = load_config(PAPER).params


def configs(n: int, seed: int = 0, **over):
    rng = np.random.default_rng(seed)
    return [config_from_parameters({
        **BASE, 'simulation.duration': 12.0, 'controller.period': 0.075, **over,
        'initial.pose': [0.3 + rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2),
                         math.pi / 2 + rng.uniform(-3.0, 3.0)],
        'initial.velocity': [rng.uniform(-0.05, 0.05), 0.0, rng.uniform(-0.2, 0.2)],
        'plant.scale_m': float(rng.uniform(0.7, 1.3)),
        'plant.scale_delta': float(rng.uniform(0.7, 1.3)),
        'plant.scale_r': float(rng.uniform(0.95, 1.05))}) for _ in range(n)]


@pytest.mark.parametrize('over', [
    {}, {'controller.period': 0.001, 'simulation.duration': 3.0},
    {'plant.u_max': 0.5},  # the supply's limit on every run
    {'controller.K1': [1.0, 0.2, 0.0, 0.2, 1.5, 0.0, 0.0, 0.0, 2.0]},  # a full gain matrix
])
def test_each_run_of_a_batch_equals_the_serial_simulation(over):
    cfgs = configs(6, **over)
    batch = simulate_batch(cfgs)
    for cfg, got in zip(cfgs, batch):
        want = simulate(cfg)
        for name, column in want.columns.items():
            np.testing.assert_allclose(got.columns[name], column, rtol=0, atol=1e-9,
                                       err_msg=name)


def test_only_alike_runs_share_a_batch():
    cfgs = configs(3)
    assert batchable(cfgs) and not batchable([])
    other = config_from_parameters({**cfgs[0].params, 'controller.law': 'computed_torque'})
    assert not batchable(cfgs + [other])
    rough = config_from_parameters({**cfgs[0].params, 'plant.coulomb': 0.01})
    assert not batchable([rough])
    slower = config_from_parameters({**cfgs[0].params, 'reference.v_R': 0.02})
    assert not batchable(cfgs + [slower])
    with pytest.raises(ValueError):
        simulate_batch(cfgs + [other])


SPEC = {'draws': {'start.e_x': {'uniform': [-0.05, 0.05]}, 'plant.scale_m': {'normal': [1, 0.1]},
                  'start.e_theta': {'fixed': 0.2}}}


def test_a_runs_draws_depend_on_the_seed_and_its_number_only():
    d = mc.Draws.from_mapping(SPEC)
    assert d.run(1, 7) == d.run(1, 7) != d.run(2, 7)
    reordered = mc.Draws.from_mapping({'draws': dict(reversed(SPEC['draws'].items()))})
    assert reordered.run(1, 7) == d.run(1, 7)  # not on the order of the file
    assert d.run(1, 7)['start.e_theta'] == 0.2 and d.run(1, 7)['start.e_y'] == 0.0
    assert abs(d.run(1, 3)['start.e_x']) <= 0.05 and d.run(1, 3)['plant.scale_I'] == 1.0


def test_the_rows_do_not_depend_on_shards_or_workers():
    d = mc.Draws.from_mapping(SPEC)
    files = [PAPER, EXPERIMENT]
    a = list(mc.montecarlo(files, d, 7, seed=5, jobs=1, shard=7))
    b = list(mc.montecarlo(files, d, 7, seed=5, jobs=2, shard=3))
    assert a == b and [r['run'] for r in a] == list(range(7))


@pytest.mark.nodes  # Dask's scheduler and workers are processes
def test_a_dask_cluster_gives_the_same_rows(tmp_path):
    # in a process of its own: Dask's threads outlive its cluster (conftest.py)
    here = list(mc.montecarlo([PAPER, EXPERIMENT], mc.Draws.from_mapping(SPEC), 5, seed=2,
                              jobs=1, shard=2))
    draws = tmp_path / 'draws.yaml'
    draws.write_text(yaml.safe_dump(SPEC), encoding='utf-8')
    out = tmp_path / 'mc'
    done = subprocess.run(
        [sys.executable, '-m', 'omp_cli.montecarlo', '--config', str(PAPER), '--config',
         str(EXPERIMENT), '--draws', str(draws), '--runs', '5', '--seed', '2', '--shard', '2',
         '--cluster', 'local', '--jobs', '2', '--no-figures', '--out', str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=240)
    assert done.returncode == 0, done.stderr
    with open(out / 'runs.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert [int(r['run']) for r in rows] == [r['run'] for r in here]
    for column in ('start.e_x', 'plant.scale_m', 'rms_x_m', 'max_theta_rad', 'energy_v2_s'):
        assert [float(r[column]) for r in rows] == [r[column] for r in here], column


def test_a_grid_visits_every_point_and_is_reproducible():
    d = mc.Draws.from_mapping({'grid': {'start.e_x': [-0.1, 0.1], 'start.e_y': [0.0, 0.2]},
                               'draws': {'plant.scale_m': {'uniform': [0.9, 1.1]}}})
    assert d.grid_size == 4
    points = {(d.run(1, i)['start.e_x'], d.run(1, i)['start.e_y']) for i in range(4)}
    assert points == {(-0.1, 0.0), (-0.1, 0.2), (0.1, 0.0), (0.1, 0.2)}
    assert d.run(1, 4)['start.e_x'] == d.run(1, 0)['start.e_x']  # round again


def test_a_run_starts_where_its_draws_say():
    values = {**mc.Draws.from_mapping(SPEC).run(1, 0), 'start.e_y': -0.03}
    cfg = mc.run_config(load_config(PAPER), values)
    again = config_from_parameters(cfg.params)  # as a file giving them would
    assert (again.pose0, again.velocity0, again.plant_platform) == (
        cfg.pose0, cfg.velocity0, cfg.plant_platform)
    assert cfg.pose0 == pytest.approx((0.3 + values['start.e_x'], -0.03, math.pi / 2 + 0.2))
    assert cfg.velocity0 == (0.0, 0.0, 0.0)
    assert cfg.plant_platform.m == pytest.approx(4.5 * values['plant.scale_m'])


@pytest.mark.parametrize('spec, field', [
    ({'draws': {'start.e_z': {'fixed': 1.0}}}, 'start.e_z'),
    ({'draws': {'start.e_x': {'uniform': [1.0]}}}, 'start.e_x'),
    ({'draws': {'start.e_x': {'uniform': [0.1, -0.1]}}}, 'start.e_x'),
    ({'draws': {'plant.scale_m': {'gamma': [1.0, 2.0]}}}, 'plant.scale_m'),
    ({'grid': {'start.e_x': []}}, 'start.e_x'),
    ({'grid': {'start.e_x': [0.0]}, 'draws': {'start.e_x': {'fixed': 0.0}}}, 'start.e_x'),
    ({'runs': 3}, 'draws'),
])
def test_bad_draws_are_refused_naming_the_field(spec, field):
    with pytest.raises(ConfigError) as err:
        mc.Draws.from_mapping(spec)
    assert err.value.field == field


def test_statistics_of_the_rows():
    rows = [{'converged': True, 'convergence_time_s': float(t), 'max_x_m': 1e-4, 'max_y_m': 1e-4,
             'max_theta_rad': 0.01, 'energy_v2_s': 1.0} for t in range(1, 11)]
    rows.append({**rows[0], 'converged': False})
    s = mc.statistics(rows)
    assert (s['runs'], s['converged']) == (11, 10)
    assert s['success_rate'] == pytest.approx(10 / 11)
    assert s['convergence_time_s']['p50'] == pytest.approx(5.5)
    assert s['convergence_time_s']['max'] == 10.0


def test_omp_montecarlo_writes_its_study(tmp_path, capsys):
    draws = tmp_path / 'draws.yaml'
    draws.write_text('grid:\n  start.e_x: [-0.2, 0.0, 0.2]\n  start.e_y: [-0.2, 0.2]\n'
                     'draws:\n  plant.scale_m: {uniform: [0.8, 1.2]}\n', encoding='utf-8')
    out = tmp_path / 'mc'
    assert montecarlo_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--draws',
                            str(draws), '--seed', '4', '--shard', '4', '--out', str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        'histograms.png', 'region.png', 'runs.csv', 'summary.json']
    with open(out / 'runs.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert [int(r['run']) for r in rows] == list(range(6))
    summary = json.loads((out / 'summary.json').read_text(encoding='utf-8'))
    assert summary['runs'] == 6 and summary['seed'] == 4
    assert summary['converged'] == sum(r['converged'] == 'True' for r in rows)
    assert '6 runs' in capsys.readouterr().out


@pytest.mark.parametrize('argv, field', [
    (['--draws', str(REPO / 'config' / 'missing.yaml')], '--draws'),
    (['--draws', str(REPO / 'config')], '--draws'),  # a folder
    (['--draws', str(REPO / 'resource' / 'omp_backstepping')], 'draws'),  # empty: no mapping
    (['--draws', str(REPO / 'config' / 'draws_start.yaml'), '--runs', '0'], '--runs'),
    (['--draws', str(REPO / 'config' / 'draws_start.yaml')], '--runs'),  # no grid: say how many
    (['--draws', str(REPO / 'config' / 'draws_start.yaml'), '--runs', '4', '--jobs', '0'],
     '--jobs'),
])
def test_omp_montecarlo_refuses_bad_input_writing_nothing(argv, field, tmp_path, capsys):
    out = tmp_path / 'mc'
    assert montecarlo_main(['--config', str(PAPER), *argv, '--out', str(out)]) == 2
    assert capsys.readouterr().err.startswith(f'omp-montecarlo: error: {field}')
    assert not out.exists()


@pytest.mark.parametrize('name', ['draws_start.yaml', 'draws_region.yaml'])
def test_the_draws_files_of_config_are_valid(name):
    d = mc.Draws.from_mapping(yaml.safe_load((REPO / 'config' / name).read_text()))
    assert d.distributions or d.grid


def test_a_draws_file_that_is_not_text_is_one_line(tmp_path, capsys):
    binary = tmp_path / 'draws.yaml'
    binary.write_bytes(bytes(range(256)))
    assert montecarlo_main(['--config', str(PAPER), '--draws', str(binary), '--runs', '2',
                            '--out', str(tmp_path / 'mc')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('omp-montecarlo: error: --draws: cannot read') and err.count('\n') == 1


@pytest.mark.nodes  # a Dask client
def test_a_scheduler_that_cannot_be_reached_is_one_line_writing_nothing(tmp_path):
    out = tmp_path / 'mc'
    argv = ['--config', str(PAPER), '--draws', str(REPO / 'config' / 'draws_start.yaml'),
            '--runs', '2', '--cluster', 'tcp://127.0.0.1:9', '--out', str(out)]
    # in a process of its own, as Dask's client is (conftest.py), its wait cut to 2 s
    program = ('import sys; from omp_studies import engine; engine.CONNECT_TIMEOUT = 2.0; '
               'from omp_cli.montecarlo import main; sys.exit(main(sys.argv[1:]))')
    done = subprocess.run([sys.executable, '-c', program, *argv], capture_output=True,
                          text=True, cwd=REPO, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith('omp-montecarlo: error: cluster: cannot reach a scheduler') \
        and done.stderr.count('\n') == 1, done.stderr
    assert not out.exists()


def test_a_draws_file_reads_numbers_as_a_parameters_file_does(tmp_path):
    draws = tmp_path / 'draws.yaml'
    draws.write_text('draws:\n  start.e_x: {uniform: [-1e-1, 1e-1]}\n  plant.scale_m: '
                     '{fixed: 1}\n', encoding='utf-8')
    from omp_cli.montecarlo import read_draws
    assert read_draws(str(draws)).distributions == {
        'start.e_x': ('uniform', [-0.1, 0.1]), 'plant.scale_m': ('fixed', [1.0])}


def test_the_runs_are_spread_over_the_workers(tmp_path, monkeypatch):
    shards = []

    def spy(files, draws, runs, seed, jobs, shard, progress, cluster):  # rows of no run
        shards.append(shard)
        return ({**dict.fromkeys(mc.ROW_FIELDS, 0.0), 'run': i, 'converged': False}
                for i in range(runs))
    monkeypatch.setattr('omp_cli.montecarlo.montecarlo', spy)
    for jobs, runs in ((2, 243), (3, 10), (2, 2000)):
        assert montecarlo_main(['--config', str(PAPER), '--draws',
                                str(REPO / 'config' / 'draws_start.yaml'), '--runs', str(runs),
                                '--jobs', str(jobs), '--no-figures',
                                '--out', str(tmp_path / f'{jobs}-{runs}')]) == 0
    assert shards == [122, 4, mc.SHARD]


def test_an_interrupted_study_keeps_the_runs_it_did(tmp_path, monkeypatch, capsys):
    def interrupted(files, draws, runs, seed, jobs, shard, progress, cluster):
        yield from ({**dict.fromkeys(mc.ROW_FIELDS, 0.5), 'run': i, 'converged': True}
                    for i in range(3))
        raise KeyboardInterrupt
    monkeypatch.setattr('omp_cli.montecarlo.montecarlo', interrupted)
    out = tmp_path / 'mc'
    assert montecarlo_main(['--config', str(PAPER), '--draws',
                            str(REPO / 'config' / 'draws_start.yaml'), '--runs', '10',
                            '--out', str(out)]) == 130
    assert capsys.readouterr().err.splitlines() == [
        f'omp-montecarlo: interrupted: wrote the 3 runs of 10 done to {out}/']
    assert sorted(p.name for p in out.iterdir()) == ['runs.csv', 'summary.json']
    with open(out / 'runs.csv', encoding='utf-8') as f:
        assert [int(r['run']) for r in csv.DictReader(f)] == [0, 1, 2]
    summary = json.loads((out / 'summary.json').read_text(encoding='utf-8'))
    assert summary['interrupted'] is True and summary['runs'] == 3
    assert summary['runs_asked'] == 10 and summary['converged'] == 3
