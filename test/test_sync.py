"""The exact-time synchroniser the master and the plant wait for a period's inputs with."""

import itertools

from omp_control.sync import ExactTimeSync
import pytest

KEYS = ('line', 'heading', 'w1', 'w2', 'w3')
P = 75_000_000  # [ns] a period


@pytest.mark.parametrize('order', list(itertools.permutations(KEYS))[::17])
def test_a_period_completes_once_every_input_is_in_whatever_the_order(order):
    sync = ExactTimeSync(KEYS, max_age=4 * P)
    for key in order[:-1]:
        assert sync.add(P, key, key.upper()) is None
    assert sync.add(P, order[-1], order[-1].upper()) == {k: k.upper() for k in KEYS}
    assert len(sync) == 0  # handed out once, then forgotten


def test_inputs_of_other_stamps_do_not_complete_a_period():
    sync = ExactTimeSync((1, 2, 3), max_age=4 * P)
    sync.add(P, 1, 0.5)
    sync.add(P, 2, 0.6)
    assert sync.add(2 * P, 3, 0.7) is None  # wheel 3 answered the next frame, not this one
    assert sync.group(P) == {1: 0.5, 2: 0.6} and sync.group(2 * P) == {3: 0.7}
    assert sync.add(P, 3, 0.8) == {1: 0.5, 2: 0.6, 3: 0.8}


def test_a_repeat_replaces_the_value_it_repeats():
    sync = ExactTimeSync((1, 2), max_age=4 * P)
    sync.add(P, 1, 1.0)
    sync.add(P, 1, 2.0)
    assert sync.add(P, 2, 3.0) == {1: 2.0, 2: 3.0}


def test_completing_a_period_forgets_every_older_one():
    sync = ExactTimeSync((1, 2), max_age=10 * P)
    sync.add(P, 1, 0.0)  # period 1 never completes
    sync.add(2 * P, 1, 0.0)
    assert sync.add(2 * P, 2, 0.0) is not None
    assert sync.group(P) is None and len(sync) == 0


@pytest.mark.parametrize(('age', 'kept'), [(4 * P, True), (4 * P + 1, False)])
def test_periods_older_than_max_age_are_dropped(age, kept):
    sync = ExactTimeSync((1, 2), max_age=4 * P)
    sync.add(P, 1, 0.0)
    sync.add(P + age, 1, 0.0)  # a newer input, ``age`` later
    assert (sync.group(P) is not None) == kept


def test_discard_through_forgets_that_period_and_the_older_ones():
    sync = ExactTimeSync((1, 2), max_age=10 * P)
    for k in (1, 2, 3):
        sync.add(k * P, 1, float(k))
    sync.discard_through(2 * P)
    assert sync.group(P) is None and sync.group(2 * P) is None and sync.group(3 * P) == {1: 3.0}


def test_an_unknown_input_is_an_error():
    with pytest.raises(KeyError, match='speed'):
        ExactTimeSync((1, 2, 3), max_age=P).add(P, 'speed', 1.0)
