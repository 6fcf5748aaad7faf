"""
launch/graph.launch.py, read statically (launch is not on the package index).

Every executable it starts is one of the package's console scripts, and the nodes are the
ones omp-launch starts (omp_ros.supervisor.graph_nodes) under the same names; every
parameters file it names is in config/; every launch argument it reads is declared, with a
default and a description; every parameter it sets is in the parameter table. The checker
itself fails on a launch file that names what does not exist.
"""

import ast
import re

from helpers import REPO
from omp_control.parameters import ALL
from omp_ros.supervisor import graph_nodes
import pytest

LAUNCH = REPO / 'launch' / 'graph.launch.py'
SCRIPTS = set(re.findall(r"'([a-z_]+) = omp_nodes\.[a-z_]+:main'",
                         (REPO / 'setup.py').read_text(encoding='utf-8')))
NODE_PARAMETERS = {'wheel', 'bag.folder'}  # declared by the nodes beside the table's


def problems(source: str) -> list[str]:
    """Return what the launch file ``source`` names that does not exist."""
    tree = ast.parse(source)
    found = []
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]

    def name_of(call):
        return getattr(call.func, 'id', getattr(call.func, 'attr', None))
    declared = {c.args[0].value: {k.arg for k in c.keywords}
                for c in calls if name_of(c) == 'DeclareLaunchArgument'}
    for name, keywords in declared.items():
        if not {'default_value', 'description'} <= keywords:
            found.append(f'launch argument {name} has no default or no description')
    for c in calls:
        if name_of(c) == 'LaunchConfiguration' and c.args[0].value not in declared:
            found.append(f'launch argument {c.args[0].value} is read but never declared')
        if name_of(c) == 'node':  # node(executable, name=None, extra=None)
            executable = c.args[0].value
            if executable not in SCRIPTS:
                found.append(f'executable {executable} is no console script of setup.py')
        if name_of(c) == 'Node':  # the composed graph's: Node(..., executable=...)
            executable = next((k.value.value for k in c.keywords if k.arg == 'executable'
                               and isinstance(k.value, ast.Constant)), None)
            if executable is not None and executable not in SCRIPTS:
                found.append(f'executable {executable} is no console script of setup.py')
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef)) and ast.get_docstring(n)}
    strings = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str) and id(n) not in docs]  # the files it opens
    for text in strings:
        for f in re.findall(r'[\w.-]+\.yaml', text):
            if not (REPO / 'config' / f).is_file():
                found.append(f'parameters file {f} is not in config/')
    table = {s.name for s in ALL} | NODE_PARAMETERS
    for d in (n for n in ast.walk(tree) if isinstance(n, ast.Dict)):
        for key in d.keys:
            if isinstance(key, ast.Constant) and key.value not in table:
                found.append(f'parameter {key.value} is not in the parameter table')
    return found


def test_the_launch_file_names_only_what_exists():
    assert problems(LAUNCH.read_text(encoding='utf-8')) == []


@pytest.mark.parametrize('old, new, what', [
    ("node('compass')", "node('compas')", 'executable compas'),
    ('paper_experiment.yaml', 'paper_experiments.yaml', 'paper_experiments.yaml'),
    ("LaunchConfiguration('mode')", "LaunchConfiguration('speed')", 'speed'),
    ("'run.mode'", "'run.moed'", 'run.moed'),
    ("default_value='camera',\n", '\n', 'error_source has no default'),
    ("executable='composed_graph'", "executable='composed_grap'", 'executable composed_grap'),
])
def test_the_checker_finds_what_does_not_exist(old, new, what):
    source = LAUNCH.read_text(encoding='utf-8')
    assert old in source
    found = problems(source.replace(old, new, 1))
    assert any(what in p for p in found), found


def test_it_starts_the_nodes_omp_launch_starts_under_their_names():
    source = LAUNCH.read_text(encoding='utf-8')
    started = re.findall(r"node\('([a-z_]+)'(?:, f?'([a-z_{}]+)')?", source)
    names = set()
    for executable, name in started:
        names |= ({name.replace('{i}', str(i)) for i in (1, 2, 3)} if '{i}' in (name or '')
                  else {name or executable})
    assert names == {s.name for s in graph_nodes(record=True)}
    assert {e for e, _ in started} == {s.executable for s in graph_nodes(record=True)}
