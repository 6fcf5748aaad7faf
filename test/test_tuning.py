"""
One tuning procedure for every law, and the gains it stored.

It changes only the law's TUNABLE gains, spends exactly its budget and never does worse than
the table; the stored tuned gains reach the scores their file says.
"""

import re

from helpers import EXPERIMENT, PAPER, REPO
from omp_cli.tune import main as tune_main
from omp_control.config import config_from_parameters, load_config, read_parameters
from omp_control.errors import ConfigError
from omp_control.laws import BUILT_IN, tunable
from omp_studies import arena, tuning
import pytest

pytestmark = pytest.mark.forks  # omp-tune's pool forks

FILES = [PAPER, EXPERIMENT]
TUNED = REPO / 'config' / 'tuned_gains.yaml'


@pytest.mark.parametrize('law', sorted(BUILT_IN))
def test_every_built_in_law_names_positive_gains_to_tune(law):
    params = config_from_parameters({**load_config(FILES).params, 'controller.law': law}).params
    names = tunable(law)
    assert names and all(n.startswith('controller.') for n in names)
    knobs = tuning._knobs(params, names)
    assert len(knobs) >= len(names)


def test_a_diagonal_is_tuned_as_x_and_y_together_and_theta():
    params = {'controller.a': [2.0, 2.0, 5.0], 'controller.b': 3.0}
    knobs = tuning._knobs(params, ['controller.a', 'controller.b'])
    assert knobs == [('controller.a', 0), ('controller.a', 2), ('controller.b', None)]
    gains = tuning._gains(params, knobs, [0.6931471805599453, 0.0, -0.6931471805599453])
    assert gains == {'controller.a': [4.0, 4.0, 5.0], 'controller.b': 1.5}


@pytest.mark.parametrize('value, what', [([1.0, -1.0, 1.0], 'positive'),
                                         ([1.0] * 9, 'diagonal'), (0.0, 'positive')])
def test_a_gain_that_cannot_be_tuned_is_refused_naming_it(value, what):
    with pytest.raises(ConfigError) as err:
        tuning._knobs({'controller.k': value}, ['controller.k'])
    assert err.value.field == 'controller.k' and what in str(err.value)


@pytest.mark.slow
def test_a_tuning_spends_its_budget_and_does_no_worse_than_the_table():
    tuned = tuning.tune(FILES, 'kinematic_p', budget=7, duration=6.0)
    assert tuned.evaluations == 7
    assert tuned.cost <= tuned.default_cost < arena.FAILED
    assert set(tuned.gains) == set(tunable('kinematic_p'))
    again = tuning.tune(FILES, 'kinematic_p', budget=7, duration=6.0)
    assert again == tuned  # deterministic


def _header_scores(path) -> dict:
    """Return {law: (J with the table's gains, J tuned)} from the tuned file's comments."""
    rows = re.findall(r'^# (\w+) +([\d.]+) +([\d.]+) +(\d+)$', path.read_text(encoding='utf-8'),
                      re.MULTILINE)
    return {law: (float(a), float(b)) for law, a, b, _ in rows}


@pytest.mark.slow
def test_the_stored_gains_are_every_laws_and_reach_the_score_their_file_says():
    scores = _header_scores(TUNED)
    assert set(scores) == set(BUILT_IN)
    stored = read_parameters(TUNED)
    assert set(stored) == {n for law in BUILT_IN for n in tunable(law)}
    for law, (table, tuned) in scores.items():
        assert tuned <= table
        cfg = arena.scenario_config([*FILES, TUNED], arena.BY_NAME[tuning.SCENARIO], law,
                                    duration=tuning.DURATION)
        row, _ = arena.run_case(cfg)
        assert arena.score(row) == pytest.approx(tuned, abs=0.01), law


def test_the_papers_table_stays_the_default():
    """The tuned backstepping gains apply only where the tuned file is given."""
    params = load_config(FILES).params
    assert params['controller.K1'] == [1.2, 1.2, 1.9]
    assert params['controller.K2'] == [4.3346, 4.3346, 4.9617]


def test_omp_tune_writes_a_parameters_file_that_runs(tmp_path, capsys):
    out = tmp_path / 'tuned.yaml'
    code = tune_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--laws',
                      'computed_torque', '--budget', '3', '--duration', '4', '--out', str(out)])
    printed = capsys.readouterr()
    assert code == 0 and 'computed_torque' in printed.out
    assert 'omp-tune [' in printed.err and '100.0%' in printed.err  # its progress bar
    params = load_config([PAPER, EXPERIMENT, out]).params
    assert set(read_parameters(out)) == {
        'controller.computed_torque.kp', 'controller.computed_torque.kd'}
    assert params['controller.law'] == 'backstepping'  # the file sets gains, not the law
    assert list(_header_scores(out)) == ['computed_torque']
    assert tune_main(['--config', str(PAPER), '--out', str(out)]) == 2  # exists
    assert 'omp-tune: error: --out' in capsys.readouterr().err


@pytest.mark.parametrize('argv, field', [(['--budget', '1'], '--budget'),
                                         (['--laws', 'lqr'], '--laws'),
                                         (['--duration', '0'], '--duration')])
def test_omp_tune_refuses_bad_options_writing_nothing(argv, field, tmp_path, capsys):
    out = tmp_path / 'tuned.yaml'
    assert tune_main(['--config', str(PAPER), *argv, '--out', str(out)]) == 2
    assert capsys.readouterr().err.startswith(f'omp-tune: error: {field}')
    assert not out.exists()


def test_omp_tune_writes_no_gains_that_no_run_scored(tmp_path, capsys):
    out = tmp_path / 'tuned.yaml'
    code = tune_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--laws',
                      'computed_torque', '--budget', '3', '--duration', '0.01', '--out', str(out)])
    err = [line for line in capsys.readouterr().err.splitlines() if 'error' in line]
    assert code == 1 and not out.exists() and list(tmp_path.iterdir()) == []
    assert len(err) == 1 and err[0].startswith('omp-tune: error: no run of computed_torque scored')
