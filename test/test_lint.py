"""
The ROS 2 Python style, as ament_python packages check it.

Ament_flake8 (with the flake8 plugins a ROS 2 machine installs: builtins, comprehensions,
docstrings, import order, quotes) and ament_pep257, over every Python file of the package, its
tests and its benchmarks.
"""

from ament_flake8.main import main_with_errors as flake8_main
from ament_pep257.main import main as pep257_main
from helpers import REPO
import pytest

pytestmark = pytest.mark.forks  # flake8's jobs fork

SOURCES = [
    str(REPO / name)
    for name in (
        'omp_control',
        'omp_perception',
        'omp_sim',
        'omp_studies',
        'omp_bag',
        'omp_ros',
        'omp_nodes',
        'omp_cli',
        'test',
        'bench',
        'launch',
        'tools',
        'setup.py',
    )
]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = flake8_main(argv=SOURCES)
    assert rc == 0, f'{len(errors)} code style errors:\n' + '\n'.join(errors)


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    assert pep257_main(argv=SOURCES) == 0, 'docstring style errors (see the output above)'
