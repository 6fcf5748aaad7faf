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
