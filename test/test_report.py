"""
omp-report tells how a run ended: its failure, its stops, every figure it has.

A camera run started with no line in view fails (the platform never moves): report.md says so
as omp-sim prints it, lists the controlled stop, shows the camera run's along-track figure
beside the others, and says what was run in words.
"""

from __future__ import annotations

import json

from helpers import EXPERIMENT, PAPER
from omp_cli import report, sim
from omp_cli.api.run_folder import format_outcome
import pytest

pytestmark = pytest.mark.forks  # omp-sim's figure worker forks


@pytest.fixture(scope='module')
def failed_run(tmp_path_factory):
    """Run the camera loop 3 s from 20 cm off the circle: the line never in view."""
    root = tmp_path_factory.mktemp('failed')
    off = root / 'off.yaml'
    off.write_text('/**:\n  ros__parameters:\n    initial: {pose: [0.5, 0.0, 1.6]}\n')
    out = root / 'run'
    assert sim.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--config', str(off),
                     '--mode', 'components', '--duration', '3', '--out', str(out)]) == 1
    return out


def test_the_report_of_a_failed_run_says_how_it_ended(failed_run):
    assert report.main([str(failed_run)]) == 0
    text = (failed_run / 'report.md').read_text()
    summary = json.loads((failed_run / 'summary.json').read_text())
    assert summary['failed'] and summary['stops']
    outcome = text[text.index('## Outcome'):text.index('| |')]
    for line in format_outcome(summary):
        assert f'- {line}\n' in outcome
    assert f"RUN FAILED: {summary['failed']}" in outcome


def test_the_report_shows_every_figure_the_run_has(failed_run):
    report.main([str(failed_run)])
    text = (failed_run / 'report.md').read_text()
    pngs = sorted(p.stem for p in failed_run.glob('*.png'))
    assert 'along_track' in pngs
    assert sorted(line[2:line.index(']')] for line in text.splitlines()
                  if line.startswith('![')) == pngs


def test_the_run_line_is_words_not_json(failed_run):
    report.main([str(failed_run)])
    [run_line] = [line for line in (failed_run / 'report.md').read_text().splitlines()
                  if line.startswith('Run: ')]
    assert '{' not in run_line and '"' not in run_line
    assert 'config paper_circle.yaml, paper_experiment.yaml, off.yaml' in run_line
    assert 'mode components' in run_line and 'duration 3 s' in run_line


TIMELINE = {'plant_sim': {'spawn': 0.61, 'ready': 3.1, 'first_output': 3.157, 'stop': 90.247,
                          'exit': 90.335},
            'bag_recorder': {'spawn': 0.607, 'ready': 3.101, 'stop': 90.689, 'exit': 90.835},
            'graph': {'plant_started': 3.203, 'end_reached': 90.195}}


def with_timeline(run_dir, timeline) -> dict:
    """Return the summary of the run in ``run_dir`` as a graph run's with ``timeline``."""
    summary = json.loads((run_dir / 'summary.json').read_text())
    summary['run']['timeline'] = timeline
    return summary


def test_a_graph_runs_timeline_is_a_table_of_its_own(failed_run):
    text = report.report(with_timeline(failed_run, TIMELINE), [])
    [run_line] = [line for line in text.splitlines() if line.startswith('Run: ')]
    assert 'timeline' not in run_line and '{' not in run_line
    table = text[text.index("## The graph's timeline"):].split('\n\n')[2].splitlines()
    assert table[0] == ('| | spawn | ready | first output | plant started | end reached | stop '
                        '| exit |')
    assert table[2] == '| plant_sim | 0.610 | 3.100 | 3.157 |  |  | 90.247 | 90.335 |'
    assert table[3] == '| bag_recorder | 0.607 | 3.101 |  |  |  | 90.689 | 90.835 |'
    assert table[4] == '| graph |  |  |  | 3.203 | 90.195 |  |  |'


@pytest.mark.parametrize('timeline', [None, {}, {'plant_sim': 'x'}, {'a': {'spawn': 'soon'}}])
def test_a_summary_without_a_timeline_has_no_table(failed_run, timeline):
    text = report.report(with_timeline(failed_run, timeline), [])
    assert "## The graph's timeline" not in text
