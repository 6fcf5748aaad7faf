"""
The documentation holds together: README.md and the pages of docs/.

README.md stays short; every relative link in it and in docs/*.md leads to a file (and, into a
markdown page, to a heading there); every markdown table in docs/ that holds measured figures
lies inside a results block naming an existing script, and every results block carries the
stamp its script writes (bench/table.py); every `make X` the pages name is a Makefile target.
"""

from __future__ import annotations

from pathlib import Path
import re
import sys

from helpers import REPO
import pytest

sys.path.insert(0, str(REPO / 'bench'))

from table import block_pattern, stamp  # noqa: E402

README_LINES = 250  # [lines] the most README.md may have
#: pages whose tables quote figures that no run of ours measures
QUOTED = {
    'paper.md': "the paper's own figures",
    'parameters.md': "the parameter table's ranges and defaults",
}
RESULTS = re.compile(r'<!-- results: (\S+) -->\n(.*?)<!-- /results -->', re.DOTALL)
STAMP = re.compile(
    r'^measured on \d+ cores, .+, Python [0-9.]+\w*, \d{4}-\d\d-\d\d \d\d:\d\d UTC, '
    r'by `python (\S+)( [^`]*)?`$', re.MULTILINE)
LINK = re.compile(r'\]\(([^)\s]+)\)')
FIGURE = re.compile(r'\d\.\d')
MAKE = re.compile(r'(?:`|^\s*)make ([a-z][\w-]*)', re.MULTILINE)


def pages() -> list[Path]:
    return [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]


def slug(heading: str) -> str:
    """Return the anchor GitHub gives a heading: lower case, punctuation gone, '-' for ' '."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def anchors(text: str) -> set[str]:
    """Return the anchors of every heading of a markdown text (code blocks left out)."""
    found, fenced = set(), False
    for line in text.splitlines():
        if line.startswith('```'):
            fenced = not fenced
        elif not fenced and line.startswith('#'):
            found.add(slug(line.lstrip('#')))
    return found


def broken_links(path: Path) -> list[str]:
    """Return every relative link of the page ``path`` that leads nowhere."""
    broken = []
    for target in LINK.findall(path.read_text(encoding='utf-8')):
        if re.match(r'[a-z]+:', target):  # http:, https:, mailto:
            continue
        name, _, anchor = target.partition('#')
        dest = (path.parent / name).resolve() if name else path
        if not dest.exists():
            broken.append(f'{path.name}: {target}: no such file')
        elif anchor and dest.exists() and dest.suffix == '.md' and anchor not in anchors(
                dest.read_text(encoding='utf-8')):
            broken.append(f'{path.name}: {target}: no such heading')
    return broken


def unstamped_tables(text: str, root: Path = REPO) -> list[str]:
    """
    Return what is wrong with the measured tables and the results blocks of a page.

    A table row holding a decimal figure outside a results block is one; so is a results block
    naming a script that does not exist, or without the stamp of that script.
    """
    problems = []
    for script, body in RESULTS.findall(text):
        if not (root / script).is_file():
            problems.append(f'results block of {script}: no such script')
        stamps = STAMP.findall(body)
        if len(stamps) != 1 or stamps[0][0] != script:
            problems.append(f'results block of {script}: no stamp of {script}')
    outside = RESULTS.sub('', text)
    fenced = False
    for line in outside.splitlines():
        if line.startswith('```'):
            fenced = not fenced
        elif not fenced and line.startswith('|') and FIGURE.search(line):
            problems.append(f'a measured table outside a results block: {line[:60]}')
    return problems


def unknown_make_targets(text: str, makefile: str) -> set[str]:
    """Return the `make X` a text names that the Makefile has no target for."""
    targets = set(re.findall(r'^([\w-]+):', makefile, re.MULTILINE))
    return set(MAKE.findall(text)) - targets


def test_the_readme_is_short():
    lines = (REPO / 'README.md').read_text(encoding='utf-8').count('\n')
    assert lines < README_LINES, f'README.md has {lines} lines'


@pytest.mark.parametrize('path', pages(), ids=lambda p: p.name)
def test_every_relative_link_resolves(path):
    assert broken_links(path) == []


@pytest.mark.parametrize('path', pages(), ids=lambda p: p.name)
def test_every_measured_table_is_written_by_its_script(path):
    if path.name in QUOTED and path.parent.name == 'docs':
        pytest.skip(QUOTED[path.name])
    assert unstamped_tables(path.read_text(encoding='utf-8')) == []


def test_the_pages_hold_the_results_of_the_benchmarks():
    scripts = {s for p in pages() for s, _ in RESULTS.findall(p.read_text(encoding='utf-8'))}
    assert {'bench/bench_core.py', 'bench/demo.py'} <= scripts, scripts


@pytest.mark.parametrize('path', pages(), ids=lambda p: p.name)
def test_every_make_target_named_exists(path):
    makefile = (REPO / 'Makefile').read_text(encoding='utf-8')
    assert unknown_make_targets(path.read_text(encoding='utf-8'), makefile) == set()


def block(script: str, table: str, stamped: str | None) -> str:
    return f'<!-- results: {script} -->\n{table}\n\n{stamped or ""}\n<!-- /results -->\n'


TABLE = '| what | measured |\n|---|---|\n| a step | 2.0 us |'


@pytest.mark.parametrize(
    ('text', 'expected'),
    [
        (block('bench/bench_core.py', TABLE,
               stamp([str(REPO / 'bench' / 'bench_core.py'), '--docs'])), []),
        (TABLE, ['a measured table outside a results block: | a step | 2.0 us |']),
        (block('bench/bench_core.py', TABLE, None),
         ['results block of bench/bench_core.py: no stamp of bench/bench_core.py']),
        (block('bench/bench_core.py', TABLE, stamp([str(REPO / 'bench' / 'bench_graph.py')])),
         ['results block of bench/bench_core.py: no stamp of bench/bench_core.py']),
        (block('bench/bench_nothing.py', TABLE, stamp([str(REPO / 'bench' / 'bench_nothing.py')])),
         ['results block of bench/bench_nothing.py: no such script']),
        ('| file | what |\n|---|---|\n| `config/track_line.yaml` | a line |', []),
        ('```\n| 1.5 |\n```', []),
    ],
)
def test_the_table_check_finds_what_is_unstamped(text, expected):
    assert unstamped_tables(text) == expected


def test_the_stamp_says_how_loaded_the_machine_was():
    line = stamp([str(REPO / 'bench' / 'bench_core.py'), '--docs'])
    assert re.search(r' cores, .+, load average \d+\.\d, Python ', line), line
    assert STAMP.fullmatch(line)


def test_the_stamp_matches_the_block_it_is_written_for():
    pattern = block_pattern('bench/bench_core.py')
    text = block('bench/bench_core.py', TABLE, stamp([str(REPO / 'bench' / 'bench_core.py')]))
    assert pattern.search(text) and unstamped_tables(text) == []


def test_the_link_check_finds_a_missing_file_and_heading(tmp_path):
    (tmp_path / 'a.md').write_text('# A page\n\n## The part\n', encoding='utf-8')
    page = tmp_path / 'b.md'
    page.write_text('[ok](a.md#the-part) [no file](c.md) [no heading](a.md#elsewhere) '
                    '[away](https://example.org/x) [here](#a-title)\n\n# A title\n',
                    encoding='utf-8')
    assert broken_links(page) == ['b.md: c.md: no such file',
                                  'b.md: a.md#elsewhere: no such heading']


@pytest.mark.parametrize(('heading', 'anchor'), [
    ('The comparison: `omp-compare`', 'the-comparison-omp-compare'),
    ('`ros2 run` and `ros2 launch`', 'ros2-run-and-ros2-launch'),
    ('Many runs at once: `omp-montecarlo`', 'many-runs-at-once-omp-montecarlo'),
])
def test_anchors_are_githubs(heading, anchor):
    assert slug(heading) == anchor


def test_the_make_check_finds_an_unknown_target():
    makefile = 'demo: x\n\tdo\ntest: x\n'
    text = 'Run `make demo`, then\n```sh\nmake test\nmake bogus\n```\nand `make nothing`.'
    assert unknown_make_targets(text, makefile) == {'bogus', 'nothing'}
