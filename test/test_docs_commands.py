"""
The commands of README.md and docs/ are commands of ours, as written.

Every ``omp-*`` command the pages name is a console script of setup.py, and README's table of
commands names every console script; each command line of a shell block parses with its
command's own parser (its optional ``[...]`` parts given and left out), and every option an
inline command names is one of its command's; every file of the repository a page names
exists (or is written by a command of that page); every bench script a page runs exists and
has the options it is given; the run folder's files hold the columns and keys
docs/simulation.md lists.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
from pathlib import Path
import re
import shlex
import subprocess
import sys

from helpers import REPO, run
import pytest

pytestmark = pytest.mark.forks  # omp-sim's noise worker forks

ENTRY_POINTS = dict(re.findall(r"'([\w-]+) = (omp_\w+\.\w+):main'",
                               (REPO / 'setup.py').read_text(encoding='utf-8')))
COMMANDS = {name: module for name, module in ENTRY_POINTS.items() if name.startswith('omp-')}
FENCE = re.compile(r'^```(\w*)\n(.*?)^```', re.MULTILINE | re.DOTALL)
INLINE = re.compile(r'(?<!`)`([^`\n]+)`(?!`)')
NAMED = re.compile(r'(?<![\w/-])omp-[a-z][a-z-]*[a-z]')
OPTION = re.compile(r'(?<![\w-])--[a-z][a-z0-9-]*')
PREFIX = re.compile(r'^(?:tools/isolated\s+)?(?:\.venv/bin/)?')
BENCH = re.compile(r'^(?:tools/isolated\s+)?(?:(?:\.venv/bin/)?python\s+)?(bench/\w+\.py)(.*)$')
REPO_PATH = re.compile(r'(?<![\w/.~-])((?:config|bench|tools|test|launch|omp_\w+)/[\w./*-]+\w)')
#: the run folder's summary keys docs/simulation.md need not name: the figures of the table
TABLE_KEYS = ('linear_velocity_range_after_convergence_m_s',
              'angular_velocity_range_after_convergence_rad_s')
#: the names docs/simulation.md gives in the summary's item that are no key of a short omp-sim
#: run's summary: a graph run's, an interrupted run's, and the axes of a figure
NOT_OF_A_SHORT_RUN = ('timeline', 'interrupted_at_s', 'interrupted', 'outages', 'periods',
                      'recording_stopped', 'x_m', 'y_m', 'theta_rad')


def pages() -> list[Path]:
    """Return README.md and docs/*.md but the generated parameter reference."""
    return [REPO / 'README.md',
            *(p for p in sorted((REPO / 'docs').glob('*.md')) if p.name != 'parameters.md')]


def without_usage(text: str) -> str:
    """Return ``text`` without its usage blocks (the parsers' own help: test_usage.py)."""
    return re.sub(r'<!-- usage: \S+ -->.*?<!-- /usage -->', '', text, flags=re.DOTALL)


def shell_lines(text: str) -> list[str]:
    """Return the command lines of the shell blocks of ``text``, continued lines joined."""
    lines = []
    for language, body in FENCE.findall(without_usage(text)):
        if language in ('sh', 'bash', 'console'):
            joined = re.sub(r'\s*\\\n\s*', ' ', body)
            lines += [line.split(' #')[0].strip() for line in joined.splitlines()]
    return [line for line in lines if line and not line.startswith('#')]


def segments(line: str) -> list[str]:
    """Return the simple commands of a shell line (split at ``&&``, ``;``, ``&``, ``|``)."""
    return [s.strip() for s in re.split(r'&&|;|\|\||(?<![<>])&|\|', line) if s.strip()]


def command_of(text: str) -> tuple[str, str] | None:
    """Return the ``omp-*`` command a simple command runs and the rest of it, or None."""
    bare = PREFIX.sub('', text.strip())
    name, _, rest = bare.partition(' ')
    return (name, rest) if name in COMMANDS or NAMED.fullmatch(name) else None


def inline_commands(text: str) -> list[str]:
    """Return the inline code spans of ``text`` (outside fenced blocks) that run a command."""
    outside = FENCE.sub('', without_usage(text))
    return [span for span in INLINE.findall(outside) if ' ' in span.strip()
            and (command_of(span) or BENCH.match(span.strip()))]


def parser_of(name: str) -> argparse.ArgumentParser:
    return importlib.import_module(COMMANDS[name]).parser()


def options(parser) -> set[str]:
    return set(parser._option_string_actions)


def written(text: str) -> set[str]:
    """Return the files the commands of a page write (``--out FILE``)."""
    return set(re.findall(r'--out\s+(\S+)', text))


CASES = [(page, line) for page in pages()
         for line in shell_lines(page.read_text(encoding='utf-8'))]
SHELL_COMMANDS = [(page, segment) for page, line in CASES for segment in segments(line)
                  if command_of(segment)]
INLINE_CASES = [(page, span) for page in pages()
                for span in inline_commands(page.read_text(encoding='utf-8')) if command_of(span)]
BENCH_CASES = sorted({(page, m.group(1), m.group(2).strip())
                      for page, text in ((p, p.read_text(encoding='utf-8')) for p in pages())
                      for span in [*INLINE.findall(FENCE.sub('', without_usage(text))),
                                   *(s for line in shell_lines(text) for s in segments(line))]
                      for m in [BENCH.match(span.strip())] if m})


def cases(found) -> list:
    """Return ``found``'s (page, what, ...) as pytest parameters named by page and what."""
    return [pytest.param(*case, id=f'{case[0].name}: {case[1]} {case[2] if len(case) > 2 else ""}'
                         .strip()[:70]) for case in found]


@pytest.mark.parametrize('page', pages(), ids=lambda p: p.name)
def test_every_command_named_is_a_console_script(page):
    named = set(NAMED.findall(page.read_text(encoding='utf-8'))) - {'omp-'}
    assert named <= set(COMMANDS), sorted(named - set(COMMANDS))


def test_the_readme_names_every_console_script_in_its_table():
    table = re.findall(r'^\| `([\w-]+)` \|', (REPO / 'README.md').read_text(encoding='utf-8'),
                       re.MULTILINE)
    assert sorted(table) == sorted(ENTRY_POINTS)


@pytest.mark.parametrize(('page', 'segment'), cases(SHELL_COMMANDS))
def test_every_command_line_of_a_shell_block_parses(page, segment):
    name, rest = command_of(segment)
    for form in (re.sub(r'\s*\[[^\]]*\]', '', rest), re.sub(r'\[([^\]]*)\]', r'\1', rest)):
        parsed, _, err = run(parser_of(name).parse_args, shlex.split(form))
        assert isinstance(parsed, argparse.Namespace), f'{name} {form}: {err}'


@pytest.mark.parametrize(('page', 'span'), cases(INLINE_CASES))
def test_every_option_of_an_inline_command_is_its_commands(page, span):
    name, rest = command_of(span)
    assert set(OPTION.findall(rest)) <= options(parser_of(name)), span


@pytest.mark.parametrize(('page', 'script', 'rest'), cases(BENCH_CASES))
def test_every_bench_script_run_has_its_options(page, script, rest):
    source = (REPO / script).read_text(encoding='utf-8')
    declared = set(re.findall(r"add_argument\(\s*'(--[\w-]+)'", source)) | {'--help'}
    assert set(OPTION.findall(rest)) <= declared, f'{script} {rest}'


@pytest.mark.parametrize('script', sorted({s for _, s, _ in BENCH_CASES}))
def test_every_bench_script_run_starts_and_parses(script):
    done = subprocess.run([sys.executable, str(REPO / script), '--help'], capture_output=True,
                          text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0 and done.stdout.startswith('usage: '), done.stderr


@pytest.mark.parametrize('page', pages(), ids=lambda p: p.name)
def test_every_file_named_exists(page):
    text = page.read_text(encoding='utf-8')
    missing = [path for path in set(REPO_PATH.findall(text))
               if not any(REPO.glob(path)) and path not in written(text)]
    assert missing == []


@pytest.mark.parametrize('page', pages(), ids=lambda p: p.name)
def test_every_marker_a_test_command_selects_is_declared(page):
    declared = set(re.findall(r'^    (\w+):', (REPO / 'setup.cfg').read_text(encoding='utf-8'),
                              re.MULTILINE))
    lines = shell_lines(page.read_text(encoding='utf-8'))
    selected = {word for line in lines for expression in re.findall(r'-m "([^"]*)"', line)
                for word in re.findall(r'\w+', expression)} - {'not', 'and', 'or'}
    assert selected <= declared


def listed(section: str) -> list[str]:
    """Return the names in backticks of a run folder file's item of docs/simulation.md."""
    text = (REPO / 'docs' / 'simulation.md').read_text(encoding='utf-8')
    item = re.search(rf'^- `DIR/{re.escape(section)}`: (.*?)(?=^- |^$)', text,
                     re.MULTILINE | re.DOTALL)
    return re.findall(r'`([\w,]+)`', item.group(1))


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('run') / 'run'
    sim = importlib.import_module('omp_cli.sim')
    code, _, err = run(sim.main, ['--config', str(REPO / 'config' / 'paper_circle.yaml'),
                                  '--duration', '3', '--no-figures', '--out', str(out)])
    assert code == 0, err
    return out


def test_the_trajectory_has_the_columns_simulation_md_lists(short_run):
    with open(short_run / 'trajectory.csv', encoding='utf-8', newline='') as fh:
        header = next(csv.reader(fh))
    assert ','.join(header) == listed('trajectory.csv')[0]


def test_the_summary_has_the_keys_simulation_md_lists(short_run):
    keys = set(json.loads((short_run / 'summary.json').read_text(encoding='utf-8')))
    documented = set(listed('summary.json'))
    assert keys - set(TABLE_KEYS) <= documented, sorted(keys - set(TABLE_KEYS) - documented)
    assert keys >= documented - set(NOT_OF_A_SHORT_RUN), sorted(documented - keys)


def test_the_command_finder_reads_a_page_as_a_shell_would():
    page = ('Run `omp-plot RUN --out DIR` or `python bench/bench_core.py --docs`.\n\n'
            '```sh\n.venv/bin/omp-sim --config a.yaml \\\n    [--mode components] --out runs/x'
            '   # a note\nomp-track p.csv --out t.yaml && omp-bag-info b &\n```\n')
    assert shell_lines(page) == [
        '.venv/bin/omp-sim --config a.yaml [--mode components] --out runs/x',
        'omp-track p.csv --out t.yaml && omp-bag-info b &']
    assert [s for line in shell_lines(page) for s in segments(line)][1:] == [
        'omp-track p.csv --out t.yaml', 'omp-bag-info b']
    assert inline_commands(page) == ['omp-plot RUN --out DIR', 'python bench/bench_core.py --docs']
    assert command_of('tools/isolated .venv/bin/omp-launch --duration 1') == (
        'omp-launch', '--duration 1')


@pytest.mark.parametrize(('name', 'argv'), [
    ('omp-report', ['--lowpass', 'runs/x']),
    ('omp-plot', ['--lowpass', 'runs/x', '--out', 'figures']),
])
def test_a_run_after_lowpass_is_one_line_saying_to_give_it_first(name, argv):
    code, _, err = run(parser_of(name).parse_args, argv)
    assert code == 2 and err == (f'{name}: error: argument --lowpass: HZ must be a number, got '
                                 "'runs/x': give the run before --lowpass\n")
    assert parser_of(name).parse_args(['runs/x', '--lowpass', *argv[2:]]).lowpass == 0.5
