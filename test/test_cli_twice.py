"""
An option given twice: with another value it is refused in one line, the same value again holds.

argparse keeps the last value of an option given twice, so that the first (a long line's
``--duration 100`` before a pasted ``--duration 1``) would be lost unseen. Every option of
every command that takes one value is tried, with values its type takes.
"""

import argparse
import importlib

from helpers import REPO
from omp_cli.api.command import Parser
import pytest

COMMANDS = sorted(p.stem for p in (REPO / 'omp_cli').glob('*.py') if p.stem != '__init__')
CANDIDATES = ['1', '2', '0.5', '3x4', '5x6', 'compass', 'plant_sim', 'a', 'b']  # values to try


def single_value_options():
    """Yield (command, option, its argv words for one value, for another value)."""
    for name in COMMANDS:
        parser = importlib.import_module(f'omp_cli.{name}').parser()
        for action in parser._actions:
            if not action.option_strings or action.nargs == 0 or action.const is not None:
                continue  # a positional (given once), a flag, or --lowpass [HZ]
            if isinstance(action, argparse._AppendAction):
                continue  # --config FILE ...: repeated on purpose
            words = [v for v in (action.choices or CANDIDATES) if _takes(parser, action, v)]
            count = action.nargs if isinstance(action.nargs, int) else 1
            yield name, action.option_strings[-1], [words[0]] * count, [words[1]] * count


def _takes(parser: Parser, action, word: str) -> bool:
    try:
        parser._get_values(action, [word])
    except argparse.ArgumentError:
        return False
    return True


CASES = list(single_value_options())


def test_every_command_has_such_options():
    assert {name for name, *_ in CASES} == set(COMMANDS) - {'bag_info', 'bag_repair', 'report'}


@pytest.mark.parametrize('name, option, first, second', CASES,
                         ids=[f'{n} {o}' for n, o, *_ in CASES])
def test_an_option_given_twice_with_another_value_is_refused(name, option, first, second,
                                                             capsys):
    parser = importlib.import_module(f'omp_cli.{name}').parser()
    with pytest.raises(SystemExit) as stop:
        parser.parse_args([option, *first, option, *second])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count('\n') == 1, err
    assert err.startswith(f'{parser.prog}: error: argument {option}') and 'given twice' in err


@pytest.mark.parametrize('name, option, first, second', CASES[:1] + CASES[-1:] + [
    ('sim', '--duration', ['nan'], None)])  # nan is nan again: refused for what it is
def test_the_same_value_again_holds(name, option, first, second, capsys):
    parser = importlib.import_module(f'omp_cli.{name}').parser()
    try:
        parser.parse_args([option, *first, option, *first])
    except SystemExit:  # refused for a missing required option, not for the repeat
        pass
    assert 'given twice' not in capsys.readouterr().err
