"""
The parameter table: each limit refused naming the field; numbers read as rcl reads them.

Every parameter has its default (the paper's), a range on both sides, a description and its
readers; a file names only what differs; a law's own parameters come with the law, and their
old names still read.
"""

import math
from pathlib import Path

from helpers import PAPER
from omp_control.config import (BYTES_PER_PERIOD, config_from_parameters, load_config,
                                MAX_RUN_BYTES, ParametersLoader, read_parameters,
                                write_parameters)
from omp_control.errors import ConfigError
from omp_control.parameters import ALL, ALL_PATH_KEYS, LAUNCH, NODES, PATH_KEYS, SIM
from omp_control.registry import BUILT_IN, own_parameters
import pytest
import yaml

NUMBERS = [s for s in (*ALL, *ALL_PATH_KEYS.values()) if s.kind in ('double', 'integer')]
BOUNDED = [s for s in NUMBERS if s.high is not None or s.low is not None]


def past(spec, limit, step):
    value = limit + step * max(1.0, abs(limit))
    return math.floor(value) if spec.kind == 'integer' and step > 0 else (
        math.ceil(value) if spec.kind == 'integer' else value)


@pytest.mark.parametrize('spec', [s for s in BOUNDED if s.high is not None], ids=lambda s: s.name)
def test_a_value_above_the_maximum_is_refused_naming_the_field(spec):
    value = past(spec, spec.high, 1.0)
    with pytest.raises(ConfigError) as err:
        spec.check(value)
    assert err.value.field == spec.name
    assert str(err.value) == f'{spec.name}: must be {spec.interval}, got {value!r}'


@pytest.mark.parametrize('spec', [s for s in BOUNDED if s.low is not None], ids=lambda s: s.name)
def test_a_value_below_the_minimum_is_refused_naming_the_field(spec):
    value = past(spec, spec.low, -1.0)
    with pytest.raises(ConfigError, match=f'^{spec.name}: must be '):
        spec.check(value)


@pytest.mark.parametrize(('spec', 'words'), [
    (next(s for s in ALL if s.name == 'controller.period'), 'in (0, 10] s'),
    (next(s for s in ALL if s.name == 'platform.beta'), 'in [0, 10000] N s/m'),
    (next(s for s in ALL if s.name == 'run.seed'), 'in [0, 2.14748e+09]'),
    (next(s for s in ALL if s.name == 'sensors.delay_periods'), 'in [0, 100]')])
def test_the_interval_reads_as_it_is(spec, words):
    assert spec.interval == words


@pytest.mark.parametrize(('text', 'value'), [
    ('1e-1', 0.1), ('1.0e12', 1e12), ('1E+3', 1000.0), ('7.5e-2', 0.075), ('.5', 0.5),
    ('-2.5', -2.5), ('10', 10), ('-3', -3), ('abc', 'abc'), ('1.2.3', '1.2.3'), ('true', True)])
def test_numbers_are_read_as_rcl_reads_them(text, value):
    got = yaml.load(text, Loader=ParametersLoader)
    assert got == value and type(got) is type(value)


def test_a_file_with_exponents_configures_like_one_with_decimals(tmp_path):
    (tmp_path / 'exp.yaml').write_text(
        '/**:\n  ros__parameters:\n    controller: {period: 7.5e-2}\n    plant: {u_max: 1.2e1}\n')
    flat = read_parameters(tmp_path / 'exp.yaml')
    assert flat == {'controller.period': 0.075, 'plant.u_max': 12.0}


def test_the_size_bound_fits_the_longest_runs_people_make():
    # an hour at the paper's 1 ms and a day at the experiment's 75 ms fit; the bound is real
    for duration, period in ((3600.0, 0.001), (86400.0, 0.075)):
        assert (duration / period + 1) * BYTES_PER_PERIOD <= MAX_RUN_BYTES
    assert (1e7 / 0.001) * BYTES_PER_PERIOD > MAX_RUN_BYTES


# --- defaults, ranges and readers -----------------------------------------------------------

SPECS = [*ALL, *ALL_PATH_KEYS.values(), *(s for law in BUILT_IN for s in own_parameters(law))]
#: given per run or per path: no value would make sense for every file
NO_DEFAULT = {'bag.folder', 'wheel', 'path.size'} | {
    s.name for kind in ('line', 'sinusoid', 'waypoints') for s in PATH_KEYS[kind]}
FIXTURE = Path(__file__).parent / 'fixtures' / 'paper_circle_bd4690f.yaml'


@pytest.mark.parametrize('spec', SPECS, ids=lambda s: s.name)
def test_each_parameter_has_a_valid_default_a_description_and_its_readers(spec):
    assert spec.description and spec.readers
    assert set(spec.readers) <= {*NODES, SIM, LAUNCH}
    if spec.name in NO_DEFAULT:
        assert spec.default is None
    else:
        value = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        assert spec.check(value) == value


@pytest.mark.parametrize('spec', [s for s in SPECS if s.kind in ('double', 'double_array')],
                         ids=lambda s: s.name)
def test_every_float_is_bounded_on_both_sides_element_by_element(spec):
    for i in range(max(spec.lengths or (2,))):
        low, high = spec.bounds(i)
        assert high is not None and (low is not None or spec.positive), (spec.name, i)


@pytest.mark.parametrize('name, value, words', [
    ('camera.glare_offset', [1e9, 0.0], 'element 0 must be in [-1, 1] m, got 1000000000.0'),
    ('initial.pose', [0.35, -0.03, 1e6], 'element 2 must be in [-100, 100] rad, got 1000000.0'),
    ('line_detector.rows', [0.1, 1.5], 'element 1 must be in [0, 1], got 1.5'),
    ('master.plan_blend', -5.0, 'must be in [0, 3600] s, got -5.0'),
])
def test_a_value_out_of_its_range_is_refused_element_by_element(name, value, words):
    with pytest.raises(ConfigError) as err:
        config_from_parameters({name: value})
    assert str(err.value) == f'{name}: {words}'


def test_no_parameter_given_is_the_papers_simulation():
    cfg = config_from_parameters({})
    assert cfg.params == load_config(PAPER).params
    assert cfg.params['platform.m'] == 4.5 and cfg.params['controller.K1'] == [1.2, 1.2, 1.9]
    assert (cfg.period, cfg.duration) == (0.001, 148.4)
    assert cfg.path.length == pytest.approx(0.6 * math.pi)


def test_a_file_names_only_what_differs_from_the_defaults(tmp_path):
    write_parameters(tmp_path / 'heavy.yaml', {'platform.m': 9.0})
    params = load_config(tmp_path / 'heavy.yaml').params
    assert params == {**config_from_parameters({}).params, 'platform.m': 9.0}


def test_a_laws_own_parameters_are_taken_only_when_it_runs():
    plain = config_from_parameters({}).params
    assert not any(name.startswith('controller.mppi.') for name in plain)
    mppi = config_from_parameters({'controller.law': 'mppi'}).params
    assert mppi['controller.mppi.samples'] == 1000 and mppi['controller.mppi.dt'] == 0.075
    # another law's, given in a shared file, is checked all the same
    with pytest.raises(ConfigError, match='^controller.mpc.horizon: must be in'):
        config_from_parameters({'controller.mpc.horizon': 0})


@pytest.mark.parametrize('old, new, value', [
    ('controller.mppi_samples', 'controller.mppi.samples', 7),
    ('controller.kp', 'controller.computed_torque.kp', [1.0, 2.0, 3.0]),
    ('controller.smc_lambda', 'controller.sliding_mode.lambda', [2.0, 2.0, 3.0]),
])
def test_an_old_law_parameter_name_is_read_as_the_new_one_with_a_warning(old, new, value, capsys):
    law = new.split('.')[1]
    params = config_from_parameters({'controller.law': law, old: value}).params
    assert params[new] == value and old not in params
    assert capsys.readouterr().err.splitlines() == [
        f'warning: {old} is deprecated, use {new} (the old name is read for one release)']


def test_a_new_name_wins_over_its_old_one(capsys):
    params = config_from_parameters({'controller.law': 'mppi', 'controller.mppi_samples': 7,
                                     'controller.mppi.samples': 9}).params
    assert params['controller.mppi.samples'] == 9


def test_the_file_of_an_earlier_release_configures_as_it_did():
    """Every parameter added since takes the value that file would have had to give."""
    old = read_parameters(FIXTURE)
    params = load_config(FIXTURE).params
    since = {'bag.discovery_period': 0.2}  # defaults changed since: the file keeps its own
    assert params == {**load_config(PAPER).params, **since}
    assert set(old) - {'use_sim_time'} < set(params)


def test_the_registered_laws_are_looked_up_only_for_a_name_the_table_does_not_know(monkeypatch):
    """
    The scan (importlib.metadata over sys.path): a start-up cost known names do not pay.

    A registered law's parameter in another law's run is accepted all the same.
    """
    import omp_control.parameters as parameters

    looked = []
    extra = parameters.Spec('controller.theirs.gain', 'double', '1', "a registered law's")

    def registered():
        looked.append(True)
        return (extra,)

    monkeypatch.setattr(parameters, 'registered_parameters', registered)
    params = load_config(PAPER).params
    assert not looked
    params = config_from_parameters({**params, 'controller.theirs.gain': 2.0}).params
    assert looked and params['controller.theirs.gain'] == 2.0
    with pytest.raises(ConfigError, match='^controller.nosuch: unknown parameter'):
        config_from_parameters({**params, 'controller.nosuch': 2.0})
