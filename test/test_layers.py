"""
The package's layers point one way.

Every import is read from the source (ast, nothing is imported), and one against the layer order, a
cycle, or a library outside its layer fails, naming the two files.

The order (docs/layout.md), bottom first: the platform and the law (omp_control), perception
(omp_perception), the simulation (omp_sim), the studies on it (omp_studies), bag I/O (omp_bag),
ROS plumbing (omp_ros), the nodes (omp_nodes), the command-line tools (omp_cli). A module may
import its own package and the packages below it; imports inside functions count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

from helpers import REPO
import pytest

LAYERS = ('omp_control', 'omp_perception', 'omp_sim', 'omp_studies', 'omp_bag', 'omp_ros',
          'omp_nodes', 'omp_cli')
ROS_MESSAGES = (
    'builtin_interfaces', 'diagnostic_msgs', 'geometry_msgs', 'nav_msgs', 'rcl_interfaces',
    'rosgraph_msgs', 'sensor_msgs', 'std_srvs')
#: Libraries confined to some layers: the ROS client library and messages to the plumbing and
#: the nodes, the MCAP library to bag I/O, plotting to the tools.
CONFINED = {'rclpy': ('omp_ros', 'omp_nodes'), 'mcap': ('omp_bag',), 'matplotlib': ('omp_cli',),
            **{m: ('omp_ros', 'omp_nodes') for m in ROS_MESSAGES}}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix('').parts)
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imports_of(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module ``module`` imports, anywhere in it (absolute names; relative ones resolved)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split('.')[
                    : len(module.split('.')) - node.level + (1 if is_package else 0)]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            found.add(name)
            # `from pkg import module`
            found.update(f'{name}.{alias.name}' for alias in node.names)
    return found


def read_modules(root: Path) -> dict[str, tuple[Path, set[str]]]:
    """Map module name -> (file, what it imports) for every module of the layered packages."""
    modules = {}
    for package in LAYERS:
        for path in sorted((root / package).rglob('*.py')):
            name = module_name(path, root)
            modules[name] = (
                path,
                imports_of(path.read_text(encoding='utf-8'), name, path.name == '__init__.py'))
    return modules


def violations(modules: dict[str, tuple[Path, set[str]]], root: Path) -> list[str]:
    """Every import against the layer order, every library outside its layers, every cycle."""
    def layer(name: str) -> int:
        return LAYERS.index(name.split('.')[0])

    def rel(path: Path) -> str:
        return str(path.relative_to(root))

    problems = []
    graph: dict[str, set[str]] = {}
    for name, (path, imported) in sorted(modules.items()):
        package = name.split('.')[0]
        graph[name] = {m for m in imported if m in modules and m != name}
        for target in sorted(graph[name]):
            if layer(target) > layer(name):
                problems.append(f'{rel(path)} imports {target} ({rel(modules[target][0])}): '
                                f'{target.split(".")[0]} is above {package}')
        for lib, allowed in CONFINED.items():
            if package not in allowed and any(
                    m == lib or m.startswith(lib + '.') for m in imported):
                problems.append(f'{rel(path)} imports {lib}, which only {", ".join(allowed)} may')
    problems += [
        f'import cycle: {rel(modules[a][0])} -> {rel(modules[b][0])} -> ... -> '
        f'{rel(modules[a][0])}'
        for a, b in cycles(graph)
    ]
    return problems


def cycles(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """
    Return the back edges (a, b) of a depth-first search.

    Each closes a cycle through a and b.
    """
    state, back = {}, []

    def visit(node):
        state[node] = 'open'
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 'open':
                back.append((nxt, node) if nxt != node else (node, node))
            elif nxt not in state:
                visit(nxt)
        state[node] = 'done'

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return back


def test_the_package_obeys_its_layers():
    modules = read_modules(REPO)
    assert len(modules) > 40 and {m.split('.')[0] for m in modules} == set(LAYERS)
    assert violations(modules, REPO) == []


def test_every_package_folder_is_a_layer():
    packages = {p.parent.name for p in REPO.glob('*/__init__.py')}
    assert packages == set(LAYERS)


def write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')


@pytest.mark.parametrize(
    ('files', 'expected'),
    [
        (
            {
                'omp_control/model.py': 'from omp_sim.plant import Plant\n',
                'omp_sim/plant.py': 'X = 1\n'},
            'omp_control/model.py imports omp_sim.plant (omp_sim/plant.py): '
            'omp_sim is above omp_control',
        ),
        (
            {
                'omp_sim/a.py': 'def f():\n    from omp_sim import b\n',
                'omp_sim/b.py': 'import omp_sim.a\n'},
            'import cycle: omp_sim/a.py -> omp_sim/b.py',
        ),
        (
            {'omp_sim/plant.py': 'import rclpy\n'},
            'omp_sim/plant.py imports rclpy, which only omp_ros, omp_nodes may'),
        (
            {'omp_ros/reader.py': 'from mcap.reader import make_reader\n'},
            'omp_ros/reader.py imports mcap, which only omp_bag may'),
        (
            {
                'omp_sim/__init__.py': '', 'omp_sim/a.py': 'from . import b\n',
                'omp_sim/b.py': 'from .a import x\n'},
            'import cycle: omp_sim/a.py -> omp_sim/b.py',
        ),
    ],
)
def test_the_check_names_both_files(tmp_path, files, expected):
    write(tmp_path, files)
    found = violations(read_modules(tmp_path), tmp_path)
    assert any(p.startswith(expected) for p in found), found


def test_a_clean_tree_passes(tmp_path):
    write(
        tmp_path,
        {
            'omp_control/model.py': 'import numpy\n',
            'omp_sim/plant.py': 'from omp_control import model\n',
            'omp_nodes/plant_sim.py': 'import rclpy\nfrom omp_sim.plant import x\n'},
    )
    assert violations(read_modules(tmp_path), tmp_path) == []


def test_the_layout_page_states_the_same_order():
    layout = (REPO / 'docs' / 'layout.md').read_text(encoding='utf-8')
    positions = [layout.find(f'`{package}/`') for package in LAYERS]
    assert -1 not in positions and positions == sorted(positions)
