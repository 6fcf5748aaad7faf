"""
The commands' usage in the documentation is their parsers' own (tools/usage.py).

Every command has a parser, named after the command and the same on every terminal; a stale
block fails the check (naming it and ``make docs``) and passes once rewritten; a marker naming
no command is refused; the blocks in docs/*.md and README.md are fresh.
"""

import importlib
import importlib.util
import re
import subprocess
import sys

from helpers import REPO
import pytest

SCRIPT = REPO / 'tools' / 'usage.py'
_spec = importlib.util.spec_from_file_location('usage', SCRIPT)
usage = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(usage)

MODULES = sorted(p.stem for p in (REPO / 'omp_cli').glob('*.py') if p.stem != '__init__')
ENTRY_POINTS = dict(re.findall(r"'(omp-[a-z-]+) = omp_cli\.([a-z_]+):main'",
                               (REPO / 'setup.py').read_text(encoding='utf-8')))
DOCS = sorted((REPO / 'docs').glob('*.md')) + [REPO / 'README.md']


def block(name: str, body: str) -> str:
    return f'<!-- usage: {name} -->\n```\n{body}```\n<!-- /usage -->\n'


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize('module', MODULES)
def test_every_command_has_a_parser_named_after_it(module):
    parser = importlib.import_module(f'omp_cli.{module}').parser()
    assert parser.prog == 'omp-' + module.replace('_', '-') and ENTRY_POINTS[parser.prog] == module
    assert parser.format_usage().startswith(f'usage: {parser.prog} ')


def test_there_is_a_block_for_every_command_and_it_is_its_help():
    blocks = usage.blocks()
    assert blocks and list(blocks) == sorted(ENTRY_POINTS)
    sim = importlib.import_module('omp_cli.sim').parser()
    assert blocks['omp-sim'] == sim.format_help() and '--config FILE' in blocks['omp-sim']


def test_the_usage_reads_the_same_on_every_terminal(monkeypatch):
    monkeypatch.setenv('COLUMNS', '40')
    narrow = usage.blocks()
    monkeypatch.setenv('COLUMNS', '250')
    wide = usage.blocks()
    assert narrow == wide
    lines = [line for text in wide.values() for line in text.splitlines()]
    assert max(len(line) for line in lines) <= 99
    assert max(len(line) for line in lines) > 90  # wrapped at 99, not at the terminal's 40


def test_a_stale_block_fails_the_check_and_passes_once_rewritten(tmp_path):
    doc = tmp_path / 'commands.md'
    text = ('# Commands\n\nThe simulation:\n\n' + block('omp-sim', 'usage: omp-sim --old\n')
            + '\nand a report:\n\n' + block('omp-report', usage.blocks()['omp-report'])
            + '\nThe end.\n')
    doc.write_text(text, encoding='utf-8')
    checked = run('--check', str(doc))
    assert checked.returncode == 1 and doc.read_text(encoding='utf-8') == text
    assert checked.stderr.splitlines() == [
        f'tools/usage.py: {doc}: the usage of omp-sim is stale',
        'tools/usage.py: refresh them with `make docs`']
    assert run(str(doc)).returncode == 0
    blocks = usage.blocks()
    assert doc.read_text(encoding='utf-8') == (
        '# Commands\n\nThe simulation:\n\n' + block('omp-sim', blocks['omp-sim'])
        + '\nand a report:\n\n' + block('omp-report', blocks['omp-report']) + '\nThe end.\n')
    assert run('--check', str(doc)).returncode == 0


@pytest.mark.parametrize('bad, what', [
    (block('omp-simulate', 'usage: omp-simulate\n'), '<!-- usage: omp-simulate -->: no such'),
    ('<!-- usage: omp-sim -->\nno fenced block\n', 'marker without its fenced block'),
])
def test_a_marker_naming_no_command_is_refused_and_nothing_written(tmp_path, bad, what):
    doc, other = tmp_path / 'bad.md', tmp_path / 'good.md'
    doc.write_text(bad, encoding='utf-8')
    other.write_text(block('omp-sim', 'stale\n'), encoding='utf-8')
    proc = run(str(other), str(doc))
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
    assert proc.stderr.startswith(f'tools/usage.py: error: {doc}: ') and what in proc.stderr
    assert doc.read_text(encoding='utf-8') == bad
    assert other.read_text(encoding='utf-8') == block('omp-sim', 'stale\n')


@pytest.mark.parametrize('doc', DOCS, ids=lambda p: p.name)
def test_the_usage_blocks_of_the_documentation_are_fresh(doc):
    text = doc.read_text(encoding='utf-8')
    new, stale = usage.refreshed(text, usage.blocks())
    assert not stale and new == text, f'{doc.name}: stale usage of {stale}: run make docs'
