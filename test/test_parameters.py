"""The parameter table: each limit refused naming the field; numbers read as rcl reads them."""

import math

from omp_control.config import BYTES_PER_PERIOD, MAX_RUN_BYTES, ParametersLoader, read_parameters
from omp_control.errors import ConfigError
from omp_control.parameters import ALL, ALL_PATH_KEYS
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
